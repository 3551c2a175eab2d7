"""Seconds each ``ilcourse demo`` takes at its lecture settings (the target: <= 30 s on a laptop CPU).

    MPLBACKEND=Agg python benchmarks/bench_demos.py            # every demo
    MPLBACKEND=Agg python benchmarks/bench_demos.py bc-drift   # some

Each demo runs as the lecturer runs it, in a fresh process (imports included), with ``--html`` so
its 3D replay page is built too. Printed: wall-clock seconds and the process's CPU seconds (on a
shared or loaded machine the wall clock is inflated, CPU time much less so). Not a timed test.

Measured (2-core machine shared with other jobs, 2026-12-15): coverage 10.2 s CPU (34 s wall under
contention; 9.5 and 9.0 s CPU in two more runs, seeds 0 and 1).
"""

import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ilcourse.demos import DEMOS


def cpu_of_children() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def main(names) -> int:
    env = dict(os.environ, MPLBACKEND="Agg")
    failed = 0
    print(f"{'demo':<16} {'wall s':>7} {'cpu s':>7}  status")
    with tempfile.TemporaryDirectory() as tmp:
        for name in names or list(DEMOS):
            html, figure = Path(tmp) / f"{name}.html", Path(tmp) / f"{name}.png"
            cpu0, t0 = cpu_of_children(), time.perf_counter()
            done = subprocess.run([sys.executable, "-m", "ilcourse", "demo", name, "--html", str(html),
                                   "--figure", str(figure)], capture_output=True, text=True, env=env)
            wall, cpu = time.perf_counter() - t0, cpu_of_children() - cpu0
            ok = done.returncode == 0 and html.exists()
            failed += not ok
            print(f"{name:<16} {wall:>7.1f} {cpu:>7.1f}  {'ok' if ok else 'FAILED: ' + done.stderr[-500:]}",
                  flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
