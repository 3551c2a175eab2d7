"""A resident-memory cap per student from a cgroup v2, where this machine has a writable one.

The local-process spawner ignores ``mem_limit``. ``make hub`` caps each student in one of two ways:

1. preferred: a cgroup v2 child per student, ``<cgroup>/ilcourse-hub/<student>``, with
   ``memory.max`` (resident memory, page cache included, over the server and every kernel) and
   ``memory.swap.max = 0``; the hub (root) moves the student's server into it right after the
   spawn, and every kernel the server starts is born inside it;
2. fallback: an address-space limit (``prlimit --as``) per process on the server, inherited by each
   kernel (hub/jupyterhub_config.py).

:func:`find` decides, and says why when it falls back: no cgroup2 mount, no ``memory`` controller
in the cgroup v2 hierarchy (a hybrid machine whose memory controller is on cgroup v1), or a
hierarchy root cannot write to.
"""

import os
from pathlib import Path

PARENT = "ilcourse-hub"  # the folder of the students' cgroups, under the hub's own cgroup


def _cgroup2_mount(mounts: Path) -> Path | None:
    for line in mounts.read_text().splitlines():
        fields = line.split()
        if len(fields) >= 3 and fields[2] == "cgroup2":
            return Path(fields[1])
    return None


def _own_cgroup(self_cgroup: Path) -> str:
    for line in self_cgroup.read_text().splitlines():
        if line.startswith("0::"):
            return line[3:].strip() or "/"
    return "/"


def find(mounts: Path = Path("/proc/self/mounts"),
         self_cgroup: Path = Path("/proc/self/cgroup")) -> tuple[Path | None, str]:
    """(the cgroup v2 folder to create the students' cgroups in, or None; why)."""
    mount = _cgroup2_mount(mounts)
    if mount is None:
        return None, "no cgroup2 file system is mounted"
    base = mount / _own_cgroup(self_cgroup).lstrip("/")
    controllers = (base / "cgroup.controllers").read_text().split() if (
        base / "cgroup.controllers").is_file() else []
    if "memory" not in controllers:
        return None, (f"the cgroup v2 hierarchy at {base} offers no memory controller "
                      f"(cgroup.controllers: {' '.join(controllers) or 'empty'}); on this "
                      "machine memory is a cgroup v1 controller, if any")
    if not os.access(base, os.W_OK) or not os.access(base / "cgroup.subtree_control", os.W_OK):
        return None, f"{base} is not writable by this process"
    return base, f"cgroup v2 with the memory controller at {base}"


def prepare(base: Path) -> Path:
    """``<base>/ilcourse-hub`` with the memory controller enabled for its children.

    cgroup v2 lets a non-root cgroup enable controllers for its children only while it holds no
    process itself, so the processes of ``base`` (the hub's own) first move to ``<base>/hub``.
    """
    procs = base / "cgroup.procs"
    if procs.exists() and procs.read_text().split() and base.parent != base:
        (base / "hub").mkdir(exist_ok=True)
        for pid in procs.read_text().split():
            try:
                (base / "hub" / "cgroup.procs").write_text(pid)
            except OSError:
                pass  # ended meanwhile
    parent = base / PARENT
    parent.mkdir(exist_ok=True)
    for folder in (base, parent):
        control = folder / "cgroup.subtree_control"  # the kernel creates it with the folder
        if "memory" not in (control.read_text().split() if control.exists() else []):
            control.write_text("+memory")
    return parent


def cap(parent: Path, student: str, pid: int, memory_bytes: int) -> Path:
    """Put process ``pid`` (the student's server) into ``<parent>/<student>`` capped at
    ``memory_bytes`` of memory, no swap; its later children (kernels) are born inside."""
    group = parent / student
    group.mkdir(exist_ok=True)
    (group / "memory.max").write_text(str(int(memory_bytes)))
    if (group / "memory.swap.max").exists():
        (group / "memory.swap.max").write_text("0")
    (group / "cgroup.procs").write_text(str(int(pid)))
    return group


def release(parent: Path, student: str) -> None:
    """Remove the student's cgroup once the server has stopped (an empty cgroup is removable)."""
    try:
        (parent / student).rmdir()
    except OSError:
        pass  # still has processes, or already gone
