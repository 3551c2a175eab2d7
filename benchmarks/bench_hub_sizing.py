"""How big a hub the course needs: memory and CPU of one student's server and kernel, measured.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_hub_sizing.py [--notebooks 00_welcome ...]
        [--concurrency 1 2 4] [--parallel 1] [--resume] [--out benchmarks/results/hub_sizing.json]

Run it on an idle machine for the wall times (``--parallel 1``, the default: one notebook at a
time). Peak memory and CPU seconds do not depend on the machine's load, wall times do: every
wall time is stored with the load average (``os.getloadavg``) at its start and end and the
kernel's CPU seconds (user + system), so a result measured on a shared machine says so.
``--parallel N`` measures the per-notebook pass N notebooks at a time (one server each): the
memory figures are unchanged, the wall times of that pass are then not an idle machine's.
The JSON is rewritten after every measurement; ``--resume`` keeps the notebooks (and the
concurrency runs) already in it, so an interrupted run continues where it stopped.

A student's server is a Jupyter server on 127.0.0.1 (as the hub's single-user server runs it,
one BLAS/torch thread) with the course notebooks; each notebook is opened in a session and its
code cells executed one by one through the kernel's websocket, as a student running it top to
bottom. Measured (psutil, every 0.2 s, the server plus every process under it):

1. per notebook, one student: the peak resident memory (RSS) of server + kernel, and the kernel's
   CPU seconds and the wall time (with the load average);
2. the two heaviest notebooks (most kernel CPU seconds) with 1, 2 and 4 students at once (one
   server each, all started together): the wall time and kernel CPU seconds of each run, with
   the load average at its start and end.

Derived (the rules are in ``derive``): GiB per student (guarantee and limit), students per core
for a lab session, and what a class of 100 needs. Everything goes to one JSON file; README's
"Running a class" and deploy/values.yaml quote it (tests/test_deploy.py compares).
"""

import argparse
import json
import math
import os
import secrets
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
import urllib.error
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import nbformat
import psutil

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "hub"))
from kernel_client import Kernel, request  # noqa: E402 - hub/ is not a package

OUT = ROOT / "benchmarks" / "results" / "hub_sizing.json"
GiB = 2**30


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    """One student's Jupyter server on loopback, serving a copy of the notebooks."""

    def __init__(self, notebooks: Path, work: Path):
        self.root = work
        shutil.copytree(notebooks, work / "notebooks")
        self.port, self.token = free_port(), secrets.token_hex(16)
        env = os.environ | {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "MPLBACKEND": "Agg",
                            "JUPYTER_RUNTIME_DIR": str(work / "runtime"),
                            "IPYTHONDIR": str(work / "ipython"), "PYTHONHASHSEED": "0"}
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "jupyter_server", "--ServerApp.ip=127.0.0.1",
             f"--ServerApp.port={self.port}", "--ServerApp.port_retries=0",
             f"--IdentityProvider.token={self.token}", f"--ServerApp.root_dir={work / 'notebooks'}",
             "--ServerApp.open_browser=False", "--allow-root"],
            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        self.url = f"http://127.0.0.1:{self.port}"
        deadline = time.time() + 120
        while True:
            try:
                request(f"{self.url}/api/status", self.token, timeout=5)
                return
            except (urllib.error.URLError, OSError):
                if time.time() > deadline or self.proc.poll() is not None:
                    raise RuntimeError("the Jupyter server did not start") from None
                time.sleep(0.3)

    def rss(self) -> int:
        try:
            procs = [psutil.Process(self.proc.pid)]
            procs += procs[0].children(recursive=True)
        except psutil.NoSuchProcess:
            return 0
        total = 0
        for p in procs:
            try:
                total += p.memory_info().rss
            except psutil.NoSuchProcess:
                pass
        return total

    def stop(self):
        for p in [psutil.Process(self.proc.pid), *psutil.Process(self.proc.pid).children(True)]:
            try:
                p.kill()  # every process of this server, by its id
            except psutil.NoSuchProcess:
                pass
        self.proc.wait(timeout=30)


def run_notebook(server: Server, name: str) -> dict:
    """Execute every code cell of notebooks/<name>.ipynb in a fresh kernel; peak RSS, CPU, wall."""
    nb = nbformat.read(server.root / "notebooks" / f"{name}.ipynb", as_version=4)
    peak, stop = [server.rss()], threading.Event()

    def sample():
        while not stop.is_set():
            peak[0] = max(peak[0], server.rss())
            time.sleep(0.2)

    sampler = threading.Thread(target=sample)
    sampler.start()
    load_start = load()
    start = time.time()
    kernel = Kernel(server.url, server.token, f"{name}.ipynb")
    errors, cpu = 0, 0.0
    try:
        for cell in nb.cells:
            if cell.cell_type == "code":
                errors += kernel.run(cell.source, timeout=1800)["status"] != "ok"
        kernel_proc = [p for p in psutil.Process(server.proc.pid).children(True)
                       if "ipykernel" in " ".join(p.cmdline())]
        cpu = sum(sum(p.cpu_times()[:4]) for p in kernel_proc)
    finally:
        wall = time.time() - start
        kernel.shutdown()
        stop.set()
        sampler.join()
    return {"peak_rss_gib": round(peak[0] / GiB, 3), "kernel_cpu_s": round(cpu, 1),
            "wall_s": round(wall, 1), "load_average_start": load_start,
            "load_average_end": load(), "cells_failed": errors}


def load() -> list[float]:
    """The machine's 1-, 5- and 15-minute load averages (processes running or waiting)."""
    return [round(x, 2) for x in os.getloadavg()]


def write(out: Path, result: dict) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(".tmp")
    tmp.write_text(json.dumps(result, indent=2) + "\n")
    tmp.replace(out)


def derive(per_notebook: dict, concurrent: dict, cores: int) -> dict:
    """The sizing rules, from the measurements.

    - memory guarantee: the largest peak of any notebook (server + kernel), rounded up to
      0.25 GiB; limit: twice that (a second kernel, or a notebook left open while the next runs);
    - students per core: the largest number k of students at once (of the runs made: 1, 2, 4)
      whose slowdown of the heaviest notebook against one student alone stays at most 1.5,
      divided by this machine's cores. The slowdown is the measured mean wall time over the one
      alone when the machine was otherwise idle (load average below the core count through every
      run); on a loaded machine the wall times measure the other jobs, so the slowdown is
      estimated from the measured CPU seconds instead: k kernels of one thread each, needing
      c_k CPU seconds each, share the cores, so they take at least max(c_1, k c_k / cores)
      against c_1 alone ("basis" says which);
    - a class of 100: 100 guarantees of memory, 100 / students-per-core cores.
    """
    guarantee = math.ceil(max(r["peak_rss_gib"] for r in per_notebook.values()) * 4) / 4
    sizing = {"memory_guarantee_gib": guarantee, "memory_limit_gib": 2 * guarantee,
              "heaviest_notebook": max(per_notebook, key=lambda n: per_notebook[n]["kernel_cpu_s"]),
              "largest_peak_notebook": max(per_notebook,
                                           key=lambda n: per_notebook[n]["peak_rss_gib"])}
    measured = [n for n in concurrent if "1" in concurrent[n] and n in per_notebook
                and "kernel_cpu_s" in concurrent[n]["1"]]
    if measured:
        heaviest = max(measured, key=lambda n: per_notebook[n]["kernel_cpu_s"])
        runs = concurrent[heaviest]
        idle = all(max(r["load_average_start"][0], r["load_average_end"][0]) < cores
                   for r in runs.values())
        mean = {int(k): sum(r["kernel_cpu_s"]) / len(r["kernel_cpu_s"]) for k, r in runs.items()}
        basis = "wall times on an idle machine" if idle else \
            "CPU seconds of the concurrency runs (their wall times were measured under load)"
    else:  # no concurrency run: the one-student CPU seconds, the same for each of k students
        heaviest, idle = sizing["heaviest_notebook"], False
        mean = dict.fromkeys((1, 2, 4), per_notebook[heaviest]["kernel_cpu_s"])
        basis = ("CPU seconds of one student alone, assumed the same for each of k students "
                 "(no concurrency run in this result: rerun on an idle machine)")
    if idle:
        slowdown = {int(k): r["mean_wall_s"] / runs["1"]["mean_wall_s"] for k, r in runs.items()}
    else:
        slowdown = {k: max(mean[1], k * c / cores) / mean[1] for k, c in mean.items()}
    per_core = max(k for k, x in slowdown.items() if x <= 1.5) / cores
    return sizing | {"cpu_guarantee": round(min(1.0, 1 / per_core), 2), "cpu_limit": 1,
                     "students_per_core": per_core, "class_of_100": {
                         "memory_gib": round(100 * guarantee, 1),
                         "cores": math.ceil(100 / per_core)},
                     "concurrency_notebook": heaviest,
                     "slowdown": {str(k): round(x, 2) for k, x in sorted(slowdown.items())},
                     "basis": basis,
                     "slowdown_rule": "at most 1.5 x one student alone"}


def _without_out(argv: list[str]) -> list[str]:
    """The command line as recorded: --out (a scratch path while measuring) left out."""
    kept, skip = [], False
    for arg in argv:
        if skip or arg.startswith("--out="):
            skip = False
            continue
        if arg == "--out":
            skip = True
            continue
        kept.append(arg)
    return kept


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--notebooks", nargs="*", default=None, help="stems (default: all)")
    parser.add_argument("--concurrency", nargs="*", type=int, default=[1, 2, 4])
    parser.add_argument("--parallel", type=int, default=1,
                        help="notebooks measured at once in the per-notebook pass (1 on an idle "
                             "machine; more only changes that pass's wall times)")
    parser.add_argument("--heavy", nargs="*", default=None,
                        help="the notebooks of the concurrency runs (default: the two with the "
                             "most kernel CPU seconds)")
    parser.add_argument("--no-per-notebook", action="store_true",
                        help="skip the per-notebook pass (only the concurrency runs of --heavy)")
    parser.add_argument("--resume", action="store_true",
                        help="keep the measurements already in --out")
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args(argv)
    every = sorted(p.stem for p in (ROOT / "notebooks").glob("*.ipynb"))
    names = args.notebooks or every
    started = time.time()
    old = json.loads(args.out.read_text()) if args.resume and args.out.exists() else {}
    cores = os.cpu_count()
    result = {"command": "OMP_NUM_THREADS=1 nice -n 15 .venv/bin/python benchmarks/bench_hub_sizing.py "
                         + " ".join(_without_out(argv if argv is not None else sys.argv[1:])),
              "machine": {"cores": cores,
                          "memory_gib": round(psutil.virtual_memory().total / GiB, 1),
                          "load_average_at_start": old.get("machine", {}).get(
                              "load_average_at_start", load())},
              "notebooks_measured": [], "all_notebooks": False,
              "idle_server_rss_gib": old.get("idle_server_rss_gib"),
              "per_notebook": {n: r for n, r in old.get("per_notebook", {}).items() if n in names},
              "concurrent": old.get("concurrent", {}), "complete": False}

    def save():
        result["notebooks_measured"] = sorted(result["per_notebook"])
        result["all_notebooks"] = set(every) <= set(result["per_notebook"])
        result["machine"]["load_average_at_end"] = load()
        write(args.out, result)

    with tempfile.TemporaryDirectory(prefix="bench-hub-") as work:
        work = Path(work)
        todo = [] if args.no_per_notebook else [n for n in names if n not in result["per_notebook"]]
        lock = threading.Lock()

        def measure(worker: int, queue: list[str]):
            server = Server(ROOT / "notebooks", work / f"one-{worker}")
            try:
                if result["idle_server_rss_gib"] is None:
                    result["idle_server_rss_gib"] = round(server.rss() / GiB, 3)
                while True:
                    with lock:
                        if not queue:
                            return
                        name = queue.pop(0)
                    measured = run_notebook(server, name)
                    with lock:
                        result["per_notebook"][name] = measured
                        save()
                    print(name, measured, flush=True)
            finally:
                server.stop()

        if todo:
            with ThreadPoolExecutor(max_workers=args.parallel) as pool:
                list(pool.map(lambda w: measure(w, todo), range(min(args.parallel, len(todo)))))
        per_notebook = result["per_notebook"]
        heavy = args.heavy or sorted(per_notebook, key=lambda n: -per_notebook[n]["kernel_cpu_s"])[:2]
        for name in heavy:
            runs_of = result["concurrent"].setdefault(name, {})
            for k in args.concurrency:
                if str(k) in runs_of:
                    continue
                servers = [Server(ROOT / "notebooks", work / f"{name}-{k}-{i}") for i in range(k)]
                load_start = load()
                try:
                    with ThreadPoolExecutor(max_workers=k) as pool:
                        runs = list(pool.map(lambda s, name=name: run_notebook(s, name), servers))
                finally:
                    for s in servers:
                        s.stop()
                walls = [r["wall_s"] for r in runs]
                runs_of[str(k)] = {"wall_s": walls, "mean_wall_s": round(sum(walls) / k, 1),
                                   "kernel_cpu_s": [r["kernel_cpu_s"] for r in runs],
                                   "load_average_start": load_start, "load_average_end": load(),
                                   "cells_failed": sum(r["cells_failed"] for r in runs)}
                save()
                print(name, k, runs_of[str(k)], flush=True)
    if not result["per_notebook"]:
        save()
        return 0
    result["sizing"] = derive(result["per_notebook"], result["concurrent"], cores)
    result["complete"] = result["all_notebooks"] and all(
        str(k) in result["concurrent"].get(n, {}) for n in heavy for k in (1, 2, 4))
    result["seconds"] = round(time.time() - started) + old.get("seconds", 0)
    save()
    print(json.dumps(result["sizing"], indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
