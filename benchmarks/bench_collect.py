"""Throughput of multi-task expert collection: 2 worker processes vs 1, and whole episodes per
process vs Gymnasium's AsyncVectorEnv (one inter-process round trip per STEP).

    .venv/bin/python benchmarks/bench_collect.py [--episodes 400]   (episodes in all, over 6 tasks)

Prints steps per second of each way and the ratios, measured side by side in one run. On an idle
2-core machine the 2-worker ratio approaches 2 (episodes are independent); on a loaded one it
shows what the load leaves.

Measured 2026-12-15 on the idle 2-core machine (load ~1.5 from the shell): with the default 400
episodes (18,608 steps, 0.5-0.7 s a run, so starting the workers weighs) 2 workers / 1 = 1.34x;
with ``--episodes 3000`` (140,616 steps) 27.2k -> 44.7k steps/s = 1.65x. Whole episodes per
process vs AsyncVectorEnv on the Reacher: 6.9x (400) and 9.2x (3000). (Under load ~15 the session
before measured 0.79-0.92x for 2 workers and 2.8-3.8x against AsyncVectorEnv.)
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

from ilcourse import collect
from ilcourse.experts import expert_for


def _async_vector(task, n_episodes: int, n_envs: int = 2) -> int:
    """The same expert episodes stepped through AsyncVectorEnv (the expert acts in this process)."""
    envs = gym.vector.AsyncVectorEnv([task.make_env] * n_envs)
    pi_expert = expert_for(task.make_env(), **task.expert_kwargs)
    steps = 0
    for start in range(0, n_episodes, n_envs):
        obs, _ = envs.reset(seed=[start + i for i in range(n_envs)])
        done = np.zeros(n_envs, dtype=bool)
        while not done.all():  # Reacher episodes all last `horizon` steps
            obs, _, term, trunc, _ = envs.step(np.stack([pi_expert(o) for o in obs]))
            steps += n_envs
            done |= term | trunc
    envs.close()
    return steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=400, help="episodes in all, split over the tasks")
    args = parser.parse_args()
    tasks = collect.reacher_tasks(n_sectors=4, horizon=50) + collect.pushbox_tasks(horizon=100)
    rates = {}
    for n_workers in (1, 2):
        t0 = time.perf_counter()
        demos = collect.collect(tasks, max(1, args.episodes // len(tasks)), n_workers=n_workers)
        seconds = time.perf_counter() - t0
        rates[n_workers] = demos.n_steps / seconds
        print(f"collect, {n_workers} worker(s): {demos.n_steps} steps in {seconds:.2f} s "
              f"= {rates[n_workers]:,.0f} steps/s")
    print(f"ratio 2 workers / 1 worker: {rates[2] / rates[1]:.2f}x")

    task = tasks[0]
    n = max(2, args.episodes // 4)
    t0 = time.perf_counter()
    steps = _async_vector(task, n)
    async_rate = steps / (time.perf_counter() - t0)
    t0 = time.perf_counter()
    demos = collect.collect([task], n, n_workers=2)
    whole_rate = demos.n_steps / (time.perf_counter() - t0)
    print(f"Reacher, 2 processes: AsyncVectorEnv {async_rate:,.0f} steps/s, whole episodes per "
          f"process {whole_rate:,.0f} steps/s, ratio {whole_rate / async_rate:.2f}x")


if __name__ == "__main__":
    main()
