"""JupyterHub for a lab room on one machine (`make hub`, hub/README.md).

Every setting comes from an ``ILCOURSE_HUB_*`` variable that ``hub/hub.py`` sets (its defaults are
there, in one place); this file only turns them into JupyterHub's traits. Read by
``jupyterhub -f hub/jupyterhub_config.py``.

- Who gets in: the roster (a CSV of user names, ``role`` student / ta / instructor) and nothing
  else; ``allow_all`` and ``allow_existing_users`` are off, so a name outside the roster is refused
  at login, whatever the authenticator.
- Who sees whom: a student reaches only their own server; TAs and instructors get
  ``access:servers`` and ``admin:servers`` on every student (open, start, stop), instructors are
  also hub admins.
- Where students work: each is their own OS user (the local-process spawner switches to that
  account), in their own home (mode 700), from the single-user environment of ``hub/hub.py``.
- Limits per student: a memory cap (a cgroup v2 ``memory.max`` per student where the hub can
  write one, hub/cgroup.py; else an address-space cap, ``prlimit --as``, on the server and so on
  every kernel it starts), one BLAS/OpenMP/torch thread, idle servers stopped by
  jupyterhub-idle-culler.
"""

import json
import os
import shutil
import sys
from pathlib import Path

from jupyterhub.spawner import LocalProcessSpawner

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import cgroup  # noqa: E402 - hub/cgroup.py

c = get_config()  # noqa: F821 - JupyterHub's config loader defines get_config

env = os.environ
state = env["ILCOURSE_HUB_STATE"]  # the hub's own folder (mode 700): database, secrets, logs
settings = json.loads(env["ILCOURSE_HUB_SETTINGS"])  # written by hub/hub.py: see its defaults

# --- where it listens (the one setting: ILCOURSE_HUB_URL, 127.0.0.1 by default) ------------------
c.JupyterHub.bind_url = settings["url"]
c.JupyterHub.hub_bind_url = f"http://127.0.0.1:{settings['hub_port']}"  # hub <-> proxy, loopback
c.ConfigurableHTTPProxy.api_url = f"http://127.0.0.1:{settings['proxy_api_port']}"
c.ConfigurableHTTPProxy.command = [settings["proxy"]]
c.ConfigurableHTTPProxy.auth_token = settings["proxy_token"]
c.ConfigurableHTTPProxy.debug = False
if settings.get("ssl_cert"):  # a lab's LAN: serve https (hub/README.md, "On a LAN")
    c.JupyterHub.ssl_cert = settings["ssl_cert"]
    c.JupyterHub.ssl_key = settings["ssl_key"]

c.JupyterHub.db_url = f"sqlite:///{os.path.join(state, 'jupyterhub.sqlite')}"
c.JupyterHub.cookie_secret_file = os.path.join(state, "jupyterhub_cookie_secret")
c.JupyterHub.pid_file = os.path.join(state, "jupyterhub.pid")
c.JupyterHub.cleanup_servers = True  # stopping the hub stops every student's server
c.JupyterHub.cleanup_proxy = True

# --- who gets in: the roster only -------------------------------------------------------------
roster = settings["roster"]  # {name: role}
c.JupyterHub.authenticator_class = settings["authenticator"]
c.Authenticator.allowed_users = set(roster)
c.Authenticator.admin_users = {u for u, role in roster.items() if role == "instructor"}
c.Authenticator.allow_all = False
c.Authenticator.allow_existing_users = False
if settings["authenticator"] == "shared-password":
    # A lab room: the instructor says the password in the room; names outside the roster fail.
    c.SharedPasswordAuthenticator.user_password = settings["shared_password"]
    c.SharedPasswordAuthenticator.admin_password = settings["admin_password"]

staff = sorted(u for u, role in roster.items() if role in ("ta", "instructor"))
students = sorted(u for u, role in roster.items() if role == "student")
c.JupyterHub.load_groups = {"students": {"users": students}, "staff": {"users": staff}}
c.JupyterHub.load_roles = [
    # TAs and instructors open, start and stop students' servers (not each other's files).
    {"name": "course-staff", "groups": ["staff"],
     "scopes": ["access:servers!group=students", "admin:servers!group=students",
                "read:users!group=students", "list:users"]},
    # The service that `make collect`, the tests and the culler use (token in the state folder).
    {"name": "course-service", "services": ["course-admin"],
     "scopes": ["admin:users", "admin:servers", "tokens", "access:servers", "list:users",
                "read:users", "read:hub"]},
    {"name": "idle-culler", "services": ["idle-culler"],
     "scopes": ["list:users", "read:users:activity", "read:servers", "delete:servers"]},
]
c.JupyterHub.services = [
    {"name": "course-admin", "api_token": settings["service_token"]},
    {"name": "idle-culler",
     "command": [sys.executable, "-m", "jupyterhub_idle_culler",
                 f"--timeout={settings['idle_timeout']}", "--cull-every=60"]},
]

# --- where each student works: their own OS user, their own home -------------------------------
memory_bytes = int(settings["mem_mb"]) * 2**20
cgroup_parent = Path(settings["cgroup"]) if settings.get("cgroup") else None


class CappedSpawner(LocalProcessSpawner):
    """The local-process spawner, with each student's server moved into their own cgroup
    (memory.max) right after it starts, when hub/hub.py found a writable cgroup v2."""

    async def start(self):
        url = await super().start()
        if cgroup_parent is not None:
            cgroup.cap(cgroup_parent, self.user.name, self.pid, memory_bytes)
        return url

    async def stop(self, now=False):
        await super().stop(now=now)
        if cgroup_parent is not None:
            cgroup.release(cgroup_parent, self.user.name)


c.JupyterHub.spawner_class = CappedSpawner
c.Spawner.notebook_dir = "~"
c.Spawner.default_url = "/lab"
c.Spawner.start_timeout = settings["start_timeout"]
c.Spawner.http_timeout = settings["start_timeout"]
python = os.path.join(settings["singleuser_env"], "bin", "python")
prlimit = shutil.which("prlimit") or "/usr/bin/prlimit"
if cgroup_parent is not None:  # the cgroup caps resident memory over server + kernels
    c.Spawner.cmd = [python, "-m", "jupyterhub.singleuser"]
else:
    # The fallback: rlimits are inherited, so the cap binds the server and every kernel it
    # starts (per process, address space: a torch kernel maps more than it touches).
    c.Spawner.cmd = [prlimit, f"--as={memory_bytes}", "--", python, "-m", "jupyterhub.singleuser"]
threads = str(settings["threads"])
c.Spawner.environment = {
    # One student cannot take every core: numpy/BLAS, OpenMP and torch read these at import.
    "OMP_NUM_THREADS": threads, "MKL_NUM_THREADS": threads, "OPENBLAS_NUM_THREADS": threads,
    "NUMEXPR_NUM_THREADS": threads, "MPLBACKEND": "Agg",
    **settings.get("environment", {}),  # e.g. the test's process tag
}
