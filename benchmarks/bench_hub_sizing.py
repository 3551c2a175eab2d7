"""How big a hub the course needs: memory and CPU of one student's server and kernel, measured.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_hub_sizing.py [--notebooks 00_welcome ...]
        [--concurrency 1 2 4] [--out benchmarks/results/hub_sizing.json]

A student's server is a Jupyter server on 127.0.0.1 (as the hub's single-user server runs it,
one BLAS/torch thread) with the course notebooks; each notebook is opened in a session and its
code cells executed one by one through the kernel's websocket, as a student running it top to
bottom. Measured (psutil, every 0.2 s, the server plus every process under it):

1. per notebook, one student: the peak resident memory (RSS) of server + kernel, and the kernel's
   CPU seconds and the wall time;
2. the two heaviest notebooks (most kernel CPU seconds) with 1, 2 and 4 students at once (one
   server each, all started together): the wall time of each run.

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
            "wall_s": round(wall, 1), "cells_failed": errors}


def derive(per_notebook: dict, concurrent: dict, cores: int) -> dict:
    """The sizing rules, from the measurements.

    - memory guarantee: the heaviest notebook's peak (server + kernel), rounded up to 0.25 GiB;
      limit: twice that (a second kernel, or a notebook left open while the next one runs);
    - students per core: the largest number of students at once whose slowdown of the heaviest
      notebook (wall time against one student alone) stays at most 1.5, per core of this machine;
    - a class of 100: 100 guarantees of memory, 100 / students-per-core cores.
    """
    guarantee = math.ceil(max(r["peak_rss_gib"] for r in per_notebook.values()) * 4) / 4
    heaviest = max(concurrent, key=lambda n: per_notebook[n]["kernel_cpu_s"])
    alone = concurrent[heaviest]["1"]["mean_wall_s"]
    fitting = [int(k) for k, v in concurrent[heaviest].items() if v["mean_wall_s"] <= 1.5 * alone]
    per_core = max(fitting) / cores
    return {"memory_guarantee_gib": guarantee, "memory_limit_gib": 2 * guarantee,
            "cpu_guarantee": round(min(1.0, 1 / per_core), 2), "cpu_limit": 1,
            "students_per_core": per_core, "class_of_100": {
                "memory_gib": round(100 * guarantee, 1), "cores": math.ceil(100 / per_core)},
            "heaviest_notebook": heaviest}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--notebooks", nargs="*", default=None, help="stems (default: all)")
    parser.add_argument("--concurrency", nargs="*", type=int, default=[1, 2, 4])
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args(argv)
    names = args.notebooks or sorted(p.stem for p in (ROOT / "notebooks").glob("*.ipynb"))
    started = time.time()
    with tempfile.TemporaryDirectory(prefix="bench-hub-") as work:
        work = Path(work)
        server = Server(ROOT / "notebooks", work / "one")
        try:
            idle = server.rss()
            per_notebook = {}
            for name in names:
                per_notebook[name] = run_notebook(server, name)
                print(name, per_notebook[name], flush=True)
        finally:
            server.stop()
        heavy = sorted(names, key=lambda n: -per_notebook[n]["kernel_cpu_s"])[:2]
        concurrent = {}
        for name in heavy:
            concurrent[name] = {}
            for k in args.concurrency:
                servers = [Server(ROOT / "notebooks", work / f"{name}-{k}-{i}") for i in range(k)]
                try:
                    with ThreadPoolExecutor(max_workers=k) as pool:
                        runs = list(pool.map(lambda s, name=name: run_notebook(s, name), servers))
                finally:
                    for s in servers:
                        s.stop()
                walls = [r["wall_s"] for r in runs]
                concurrent[name][str(k)] = {"wall_s": walls,
                                            "mean_wall_s": round(sum(walls) / k, 1)}
                print(name, k, concurrent[name][str(k)], flush=True)
    cores = os.cpu_count()
    result = {"command": "OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_hub_sizing.py "
                         + " ".join(argv if argv is not None else sys.argv[1:]),
              "machine": {"cores": cores, "memory_gib": round(psutil.virtual_memory().total / GiB, 1),
                          "load_average_at_end": [round(x, 2) for x in os.getloadavg()]},
              "notebooks_measured": names, "all_notebooks": len(names) == len(
                  list((ROOT / "notebooks").glob("*.ipynb"))),
              "idle_server_rss_gib": round(idle / GiB, 3), "per_notebook": per_notebook,
              "concurrent": concurrent, "sizing": derive(per_notebook, concurrent, cores),
              "seconds": round(time.time() - started)}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result["sizing"], indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
