"""A lab room on one machine: JupyterHub for the roster, each student their own OS user.

    python hub/hub.py start  --roster hub/roster.csv --tree DIR [--url http://127.0.0.1:8000] ...
    python hub/hub.py links  --url URL --repo REPO --notebooks DIR
    python hub/hub.py remove --roster hub/roster.csv        # the roster's OS accounts, homes too
    python hub/hub.py roster-values --roster hub/roster.csv # the roster for deploy/values.yaml

``start`` (what ``make hub`` runs, as root: it creates accounts):

1. reads the roster (CSV with a ``username`` column and an optional ``role``: student, ta,
   instructor) and creates one OS account per name (home under ``--homes``, mode 700, a random
   password written to ``<state>/passwords.csv``, mode 600, for the instructor to hand out);
2. publishes the student course tree ``--tree`` (``make student-repo`` output) as a git
   repository students can read (``<state>/../course``), the only course files they can read;
3. builds the single-user environment (the student lock + requirements/hub.txt) once;
4. prints one nbgitpuller link per notebook and runs JupyterHub until Ctrl-C.

The hub's own files (database, cookie secret, proxy token, service token, passwords) live in
``--state`` (mode 700, root): no student can read them. Nothing of the instructor checkout
(solutions, hidden tests, autograders) is inside anything a student can read, provided the
checkout itself is not world-readable (``start`` warns if it is).
"""

import argparse
import csv
import json
import os
import re
import secrets
import shutil
import signal
import subprocess
import sys
import urllib.parse
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HUB = ROOT / "hub"
sys.path.insert(0, str(HUB))
import cgroup  # noqa: E402 - hub/cgroup.py

CONFIG = HUB / "jupyterhub_config.py"
PROXY = HUB / "node_modules" / ".bin" / "configurable-http-proxy"
STUDENT_LOCK = ROOT / "requirements" / "student.lock"
HUB_REQUIREMENTS = ROOT / "requirements" / "hub.txt"
# A POSIX account name JupyterHub and useradd both accept.
NAME = re.compile(r"^[a-z_][a-z0-9_-]{0,30}$")
ROLES = ("student", "ta", "instructor")

# Every default in one place. The address is the one setting that decides who can reach the hub.
DEFAULTS = {
    "url": "http://127.0.0.1:8000",   # a lab's LAN: https://0.0.0.0:443 with --ssl-cert/--ssl-key
    "hub_port": 8081, "proxy_api_port": 8001,
    "mem_mb": 4096,                   # memory per student: cgroup v2 memory.max where writable,
                                      # else address space per process (prlimit --as)
    "memory_cap": "auto",             # auto (cgroup v2 if writable, else prlimit), prlimit
    "threads": 1,                     # BLAS/OpenMP/torch threads per kernel
    "idle_timeout": 3600,             # seconds without activity before a server is stopped
    "start_timeout": 120,
    "authenticator": "pam",           # the OS accounts' passwords; hub/README.md: OAuth, LTI
}


def read_roster(path: Path) -> dict[str, str]:
    """{username: role} from a CSV with a ``username`` column (and optionally ``role``)."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows or "username" not in rows[0]:
        raise ValueError(f"roster {path}: expected a CSV with a 'username' column, got "
                         f"{list(rows[0]) if rows else 'no rows'}")
    roster = {}
    for row in rows:
        name, role = row["username"].strip(), (row.get("role") or "student").strip()
        if not NAME.match(name):
            raise ValueError(f"roster {path}: {name!r} is not a valid account name "
                             "(lower-case letters, digits, '_' or '-', at most 31 characters)")
        if role not in ROLES:
            raise ValueError(f"roster {path}: role of {name!r} must be one of {ROLES}, got {role!r}")
        roster[name] = role
    return roster


def create_accounts(roster: dict[str, str], homes: Path, state: Path) -> dict[str, str]:
    """One OS account per roster name (home ``homes/<name>``, mode 700); {name: new password}.

    Existing accounts are kept as they are (their password is not changed).
    """
    homes.mkdir(parents=True, exist_ok=True)
    os.chmod(homes, 0o711)  # students may pass through, not list who else is there
    passwords = {}
    for name in roster:
        if subprocess.run(["id", "-u", name], capture_output=True).returncode == 0:
            continue
        subprocess.run(["useradd", "--create-home", "--home-dir", str(homes / name), "--shell",
                        "/bin/bash", "--user-group", name], check=True)
        os.chmod(homes / name, 0o700)
        passwords[name] = secrets.token_urlsafe(9)
        subprocess.run(["chpasswd"], input=f"{name}:{passwords[name]}\n", text=True, check=True)
    if passwords:
        out = state / "passwords.csv"
        with open(os.open(out, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o600), "a") as f:
            f.writelines(f"{n},{p}\n" for n, p in passwords.items())
    return passwords


def trust_repo(names, repo: Path) -> None:
    """List the course repository under ``safe.directory`` in each account's ~/.gitconfig.

    git refuses to read a repository another user owns ("dubious ownership") unless the reader's
    own (global) git config trusts it; a variable (GIT_CONFIG_COUNT) is not enough for git 2.39.
    """
    import pwd

    for name in names:
        account = pwd.getpwnam(name)
        config = Path(account.pw_dir) / ".gitconfig"
        known = config.read_text() if config.exists() else ""
        for path in (str(repo), str(repo / ".git")):
            if f"directory = {path}\n" not in known:
                subprocess.run(["git", "config", "--file", str(config), "--add", "safe.directory",
                                path], check=True)
        os.chown(config, account.pw_uid, account.pw_gid)


def remove_accounts(names, kill=True) -> list[str]:
    """Delete these OS accounts and their homes, ending each of their processes by its id first."""
    import psutil

    removed = []
    for name in names:
        try:
            uid = int(subprocess.run(["id", "-u", name], capture_output=True, text=True,
                                     check=True).stdout)
        except subprocess.CalledProcessError:
            continue
        if kill:
            for proc in psutil.process_iter(["uids"]):
                if proc.info["uids"] and uid in (proc.info["uids"].real, proc.info["uids"].effective):
                    try:
                        os.kill(proc.pid, signal.SIGKILL)
                    except ProcessLookupError:
                        pass
        subprocess.run(["userdel", "--remove", name], capture_output=True)
        removed.append(name)
    return removed


def publish_tree(tree: Path, repo: Path, message: str = "course material") -> Path:
    """Copy the student course tree into a git repository students can read; commit it.

    Only this repository is shown to students (nbgitpuller clones it into each home). A later
    call commits what changed, which nbgitpuller merges into each student's copy.
    """
    repo.mkdir(parents=True, exist_ok=True)
    git = ["git", "-C", str(repo), "-c", "user.name=ilcourse", "-c", "user.email=ilcourse@localhost"]
    if not (repo / ".git").is_dir():
        subprocess.run(["git", "init", "-q", "-b", "main", str(repo)], check=True)
    for item in repo.iterdir():
        if item.name != ".git":
            shutil.rmtree(item) if item.is_dir() else item.unlink()
    shutil.copytree(tree, repo, dirs_exist_ok=True,
                    ignore=shutil.ignore_patterns(".git", "__pycache__", ".ipynb_checkpoints"))
    subprocess.run([*git, "add", "-A"], check=True)
    if subprocess.run([*git, "diff", "--cached", "--quiet"]).returncode:
        subprocess.run([*git, "commit", "-q", "-m", message], check=True)
    subprocess.run(["chmod", "-R", "a+rX", str(repo)], check=True)
    return repo


def lock_python_problems(base: str, lock: Path = STUDENT_LOCK) -> list[str]:
    """The pins of ``lock`` whose Requires-Python the interpreter ``base`` does not satisfy
    (read from this checkout's installed copies of the same pins; the lock equals them)."""
    import importlib.metadata

    from packaging.specifiers import SpecifierSet

    version = subprocess.run([base, "-c", "import platform; print(platform.python_version())"],
                             capture_output=True, text=True, check=True).stdout.strip()
    problems = []
    for line in lock.read_text().splitlines():
        name, sep, pinned = line.split("#")[0].strip().partition("==")
        if not sep:
            continue
        try:
            dist = importlib.metadata.distribution(name)
        except importlib.metadata.PackageNotFoundError:
            continue
        needs = dist.metadata.get("Requires-Python")
        if dist.version == pinned and needs and version not in SpecifierSet(needs):
            problems.append(f"{name}=={pinned} requires Python {needs}, {base} is {version}")
    return problems


def build_env(env: Path, mode: str = "install", package: Path | None = None,
              base_python: str | None = None) -> Path:
    """The students' Python environment, with an interpreter every account can run.

    ``install``: a venv from ``base_python`` (Debian's /usr/bin/python3 by default) with the student
    lock and requirements/hub.txt, then the course package from ``package`` (the published student
    tree; not editable, without its dependencies: the lock pinned them), as deploy/image's
    postBuild does for the cluster's image (what students get; the slow, real one). The base
    interpreter must satisfy every pin's Requires-Python (checked first: Debian 12's 3.11.2 is
    older than some pins need) and be runnable by every account (not under a mode-700 home).
    ``overlay``: a venv whose site-packages point at this
    checkout's .venv (same Python minor version): seconds instead of minutes, for the tests and a
    quick look; it needs this checkout's .venv to be readable by the students' accounts.
    """
    python = env / "bin" / "python"
    if python.exists():
        return env
    base = base_python or shutil.which("python3", path="/usr/bin") or sys.executable
    lock = STUDENT_LOCK if STUDENT_LOCK.is_file() else ROOT / "requirements" / "lock.txt"
    if mode == "install":
        problems = lock_python_problems(base, lock)
        if problems:
            raise ValueError(f"{base} cannot install {lock.name}: " + "; ".join(problems)
                             + " (give a newer interpreter every account can run: --python)")
    subprocess.run([base, "-m", "venv", str(env)], check=True)
    site = next((env / "lib").glob("python3.*")) / "site-packages"
    if mode == "overlay":
        ours = Path(sys.prefix) / "lib" / f"python{sys.version_info[0]}.{sys.version_info[1]}"
        (site / "ilcourse-overlay.pth").write_text(
            f"import site; site.addsitedir({str(ours / 'site-packages')!r})\n")
        for sub in ("etc/jupyter", "share/jupyter"):  # server extensions (nbgitpuller), lab assets
            (env / sub).parent.mkdir(parents=True, exist_ok=True)
            (env / sub).symlink_to(Path(sys.prefix) / sub)
    else:
        subprocess.run([str(python), "-m", "pip", "install", "--quiet", "-r", str(lock), "-r",
                        str(HUB_REQUIREMENTS)], check=True)
        if package is not None:  # a kernel in ~/course/notebooks must import ilcourse
            subprocess.run([str(python), "-m", "pip", "install", "--quiet", "--no-deps",
                            str(package)], check=True)
    subprocess.run(["chmod", "-R", "a+rX", str(env)], check=True)
    return env


def pull_link(url: str, repo: str, notebook: str, branch: str = "main") -> str:
    """The nbgitpuller link that clones (first time) or merges (later) ``repo`` into the home and
    opens ``notebook`` (a path inside the repository) in JupyterLab."""
    target = Path(repo).name
    query = urllib.parse.urlencode({"repo": repo, "branch": branch, "targetpath": target,
                                    "urlpath": f"lab/tree/{target}/{notebook}"})
    return f"{url.rstrip('/')}/hub/user-redirect/git-pull?{query}"


def links(url: str, repo: Path) -> dict[str, str]:
    """{notebook: its nbgitpuller link} for every notebook of the published tree."""
    return {nb.relative_to(repo).as_posix(): pull_link(url, str(repo), nb.relative_to(repo).as_posix())
            for nb in sorted(repo.glob("notebooks/*.ipynb"))}


def hub_command(state: Path, settings: dict) -> tuple[list[str], dict]:
    """The jupyterhub command line and environment for these settings (hub/jupyterhub_config.py)."""
    env = os.environ | {"ILCOURSE_HUB_STATE": str(state),
                        "ILCOURSE_HUB_SETTINGS": json.dumps(settings)}
    cmd = [sys.executable, "-m", "jupyterhub", "-f", str(CONFIG)]
    return cmd, env


def hub_settings(overrides: dict, roster: dict[str, str], state: Path, repo: Path, env: Path) -> dict:
    """Every setting jupyterhub_config.py reads: DEFAULTS with ``overrides`` (None: the default),
    secrets created once and kept in ``state``."""

    def secret(name):
        path = state / name
        if not path.exists():
            with open(os.open(path, os.O_WRONLY | os.O_CREAT, 0o600), "w") as f:
                f.write(secrets.token_hex(32))
        return path.read_text().strip()

    chosen = {k: v for k, v in overrides.items() if v is not None}
    cap = chosen.get("memory_cap", DEFAULTS["memory_cap"])
    if cap not in ("auto", "prlimit"):
        raise ValueError(f"memory_cap must be 'auto' or 'prlimit', got {cap!r}")
    base, why = cgroup.find() if cap == "auto" else (None, "prlimit chosen")
    return {**DEFAULTS, "ssl_cert": None, "ssl_key": None, "environment": {}, **chosen,
            "cgroup": str(cgroup.prepare(base)) if base is not None else None, "cgroup_why": why,
            "roster": roster, "proxy": str(PROXY), "proxy_token": secret("proxy_token"),
            "service_token": secret("service_token"), "course_repo": str(repo),
            "singleuser_env": str(env)}


def start(args) -> int:
    if os.geteuid() != 0:
        sys.exit("make hub: run as root (it creates one OS account per student)")
    if not PROXY.exists():
        sys.exit("make hub: the proxy is missing: cd hub && npm ci")
    roster = read_roster(args.roster)
    state = args.state.resolve()
    state.mkdir(parents=True, exist_ok=True)
    os.chmod(state, 0o700)
    if os.stat(ROOT).st_mode & 0o005:
        print(f"make hub: warning: {ROOT} is readable by every account, students included "
              f"(its notebooks hold the solutions): chmod 700 {ROOT}", file=sys.stderr)
    create_accounts(roster, args.homes.resolve(), state)
    repo = publish_tree(args.tree.resolve(), (args.public / "course").resolve())
    trust_repo(roster, repo)
    try:
        env = build_env((args.public / "env").resolve(), args.env_mode, package=repo,
                        base_python=args.python)
    except ValueError as err:
        sys.exit(f"make hub: {err}")
    overrides = {k: v for k, v in vars(args).items() if k in DEFAULTS or k.startswith("ssl_")}
    settings = hub_settings(overrides, roster, state, repo, env)
    for notebook, link in links(settings["url"], repo).items():
        print(f"{notebook}: {link}")
    print(f"memory cap per student, {settings['mem_mb']} MB: "
          + ("cgroup v2 memory.max" if settings["cgroup"] else "prlimit --as (address space)")
          + f" ({settings['cgroup_why']})")
    print(f"passwords of new accounts: {state / 'passwords.csv'} (root only)")
    cmd, environ = hub_command(state, settings)
    # Its own process group: Ctrl-C or a SIGTERM to this command reaches the hub, the proxy and
    # the culler at once (the hub alone waits for the culler, which does not stop on its own).
    hub = subprocess.Popen(cmd, env=environ, cwd=state, start_new_session=True)

    def stop(signum, frame):
        os.killpg(hub.pid, signal.SIGTERM)

    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    return hub.wait()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("start")
    p.add_argument("--roster", type=Path, default=HUB / "roster.csv")
    p.add_argument("--tree", type=Path, required=True, help="the student course tree")
    p.add_argument("--url", default=None, help=f"where the hub listens ({DEFAULTS['url']})")
    p.add_argument("--hub-port", type=int, default=None)
    p.add_argument("--proxy-api-port", type=int, default=None)
    p.add_argument("--mem-mb", type=int, default=None)
    p.add_argument("--memory-cap", choices=("auto", "prlimit"), default=None,
                   help="auto: a cgroup v2 memory.max per student where writable, else prlimit")
    p.add_argument("--threads", type=int, default=None)
    p.add_argument("--idle-timeout", type=int, default=None)
    p.add_argument("--ssl-cert", default=None)
    p.add_argument("--ssl-key", default=None)
    p.add_argument("--state", type=Path, default=Path("/srv/ilcourse-hub/state"))
    p.add_argument("--public", type=Path, default=Path("/srv/ilcourse-hub"))
    p.add_argument("--homes", type=Path, default=Path("/home"))
    p.add_argument("--env-mode", choices=("install", "overlay"), default="install")
    p.add_argument("--python", default=None,
                   help="the interpreter of the students' venv (default /usr/bin/python3)")
    p = sub.add_parser("links")
    p.add_argument("--url", default=DEFAULTS["url"])
    p.add_argument("--repo", type=Path, required=True)
    p = sub.add_parser("roster-values", help="the roster as deploy/values.yaml's Authenticator block")
    p.add_argument("--roster", type=Path, required=True)
    p = sub.add_parser("remove")
    p.add_argument("--roster", type=Path, required=True)
    args = parser.parse_args(argv)
    if args.command == "start":
        return start(args)
    if args.command == "links":
        for notebook, link in links(args.url, args.repo.resolve()).items():
            print(f"{notebook}: {link}")
        return 0
    if args.command == "roster-values":
        roster = read_roster(args.roster)
        print(json.dumps({"hub": {"config": {"Authenticator": {
            "allow_all": False, "allowed_users": sorted(roster),
            "admin_users": sorted(u for u, r in roster.items() if r == "instructor")}}}}, indent=2))
        return 0
    print("removed:", " ".join(remove_accounts(read_roster(args.roster))))
    return 0


if __name__ == "__main__":
    sys.exit(main())
