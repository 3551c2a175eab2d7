"""GAIL on the fast task (Steer) at the evidence standard: the runs notebook 06 cannot afford live.

Sections (run one or all; each prints its table and appends JSON lines to
``artifacts/bench_gail.jsonl``):

- ``demos``: GAIL vs BC by number of demonstrations (1, 4, 10), 5 training seeds each, every policy
  evaluated on the same 100 episode seeds; success with a two-level bootstrap interval and the paired
  interval of GAIL - BC; env steps and CPU seconds per GAIL run. BC trains to convergence (early
  stopping on held-out pairs), GAIL for a fixed 40k env steps.
- ``bias``: the termination bias on the continuous task: GAIL with each reward form on the
  terminating env vs -log(1 - D) with the absorbing goal (fixed horizon).
- ``q3``: question 3 on the continuous task: obstacle, left blocked, demonstrations from the
  left-going expert in the open world; BC, GAIL, GAIL + task reward, PPO with the task reward.

    .venv/bin/python benchmarks/bench_gail.py [demos|bias|q3] [--seeds 5] [--demos 1 4 10]

Measured (2026-12-15, one thread per run, CPU seconds; the machine was shared by ~20 processes, so
only CPU times mean anything):

    demos (5 training seeds x 100 episode seeds, 95 % two-level bootstrap intervals; GAIL 39936 env
    steps, 10-18 CPU s per run; BC 0 env steps, 0.1-0.2 CPU s per run, early stopping)
      demos  pairs   GAIL                BC                  GAIL - BC (paired by episode)
        1      50    0.27 [0.09, 0.51]   0.04 [0.01, 0.07]   +0.23 [+0.06, +0.46]
        4     200    0.97 [0.91, 1.00]   0.68 [0.51, 0.83]   +0.29 [+0.17, +0.41]
       10     500    0.94 [0.88, 1.00]   0.97 [0.94, 0.99]   -0.02 [-0.09, +0.02]
      (the shape of Ho & Ermon's table: GAIL ahead at few demonstrations, BC catching up with more)
    q3 --seeds 5 (obstacle, left blocked; demonstrations from the left-going expert, open world;
    5 training seeds x the same 100 episode seeds; GAIL 8.5 CPU s/run, PPO 3.9)
      BC 0.00 [0.00, 0.00] | GAIL 0.27 [0.07, 0.51] (seeds: 0.73, 0.06, 0.19, 0.36, 0.00) |
      GAIL + task reward 0.96 [0.93, 0.99] | PPO, task reward 0.86 [0.64, 0.99] (seeds: 0.99, 0.90,
      0.98, 0.42, 1.00)
    Not yet measured: the ``bias`` section (its exact version is in notebook 06, section 6).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from ilcourse.algos import bc, gail, ppo
from ilcourse.data import Transitions, rollout
from ilcourse.envs.steer import SteerEnv, SteerExpert
from ilcourse.evaluation import bootstrap_ci, evaluate, paired_bootstrap_ci

torch.set_num_threads(1)
OUT = Path(__file__).resolve().parents[1] / "artifacts" / "bench_gail.jsonl"
EPISODES = range(100)
PPO_KW = {"n_epochs": 10, "n_minibatches": 4}  # what GAIL needs on Steer at 40k steps (measured)


def demonstrations(n: int, seed: int, absorbing=True, obstacle=False) -> Transitions:
    env = SteerEnv(absorbing_goal=absorbing, obstacle=obstacle)
    episodes = rollout(env, SteerExpert(env, side="left"), n, seed=10_000 + 100 * seed)
    return Transitions.from_trajectories(episodes)


def run(algo: str, seed: int, *, n_demos=4, absorbing=True, obstacle=False, blocked=None,
        reward_form="log(D)-log(1-D)", task_reward_weight=0.0, steps=40_000) -> dict:
    def make():
        return SteerEnv(absorbing_goal=absorbing, obstacle=obstacle, blocked_side=blocked)

    data = demonstrations(n_demos, seed, absorbing, obstacle)
    t0 = time.process_time()
    env_steps = 0
    if algo == "gail":
        pi, h = gail.train(make, data, total_steps=steps, reward_form=reward_form, seed=seed,
                           disc_features=SteerEnv.controlled_features(obstacle),
                           task_reward_weight=task_reward_weight, ppo_kwargs=PPO_KW)
        env_steps = h["env_steps"][-1]
    elif algo == "ppo":
        pi, h = ppo.train(make, total_steps=steps, seed=seed)
        env_steps = h["env_steps"][-1]
    else:
        pi, _ = bc.train(data, seed=seed)
    cpu = time.process_time() - t0
    res = evaluate(make, pi, EPISODES)
    return {"algo": algo, "seed": seed, "n_demos": n_demos, "absorbing": absorbing, "obstacle": obstacle,
            "blocked": blocked, "reward_form": reward_form, "task_reward_weight": task_reward_weight,
            "success": res.success.astype(float).tolist(), "returns": res.returns.tolist(),
            "mean_length": float(res.lengths.mean()), "env_steps": env_steps, "cpu_seconds": cpu}


def save(rows):
    OUT.parent.mkdir(exist_ok=True)
    with OUT.open("a") as f:
        for r in rows:
            f.write(json.dumps(r) + "\n")


def summary(name, rows):
    s = np.array([r["success"] for r in rows])
    ci = bootstrap_ci(s) if len(rows) > 1 else bootstrap_ci(s[0])
    cpu = np.mean([r["cpu_seconds"] for r in rows])
    steps = np.mean([r["env_steps"] for r in rows])
    length = np.mean([r["mean_length"] for r in rows])
    print(f"  {name:28s} success {ci.estimate:.2f} [{ci.low:.2f}, {ci.high:.2f}]  mean length {length:5.1f}  "
          f"env steps {steps:8.0f}  CPU s/run {cpu:5.1f}", flush=True)
    return s


def section_demos(seeds, counts=(1, 4, 10)):
    print("GAIL vs BC on Steer (absorbing goal), by number of demonstrations; 100 episode seeds")
    for n in counts:
        g = [run("gail", s, n_demos=n) for s in seeds]
        b = [run("bc", s, n_demos=n) for s in seeds]
        save(g + b)
        print(f" {n} demonstrations ({len(demonstrations(n, 0))} pairs):")
        sg, sb = summary("GAIL", g), summary("BC", b)
        d = paired_bootstrap_ci(sg, sb)
        print(f"  GAIL - BC (paired)           {d.estimate:+.2f} [{d.low:+.2f}, {d.high:+.2f}]", flush=True)


def section_bias(seeds):
    print("Termination bias on Steer (4 demonstrations)")
    configs = [(False, "-log(1-D)"), (False, "log(D)"), (False, "log(D)-log(1-D)"), (True, "-log(1-D)")]
    for absorbing, form in configs:
        rows = [run("gail", s, absorbing=absorbing, reward_form=form) for s in seeds]
        save(rows)
        summary(f"{form} {'absorbing' if absorbing else 'terminating'}", rows)


def section_q3(seeds):
    print("Question 3 on Steer: obstacle, LEFT blocked, demonstrations from the left-going expert "
          "(open world)")
    for name, algo, w in [("BC", "bc", 0.0), ("GAIL", "gail", 0.0), ("GAIL + task reward", "gail", 1.0),
                          ("PPO, task reward", "ppo", 0.0)]:
        rows = [run(algo, s, obstacle=True, blocked="left", task_reward_weight=w) for s in seeds]
        save(rows)
        summary(name, rows)


if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument("section", nargs="?", default="all", choices=["all", "demos", "bias", "q3"])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--demos", type=int, nargs="+", default=[1, 4, 10], help="demonstration counts")
    args = parser.parse_args()
    seeds = range(args.seeds)
    if args.section in ("all", "demos"):
        section_demos(seeds, args.demos)
    for name, fn in [("bias", section_bias), ("q3", section_q3)]:
        if args.section in ("all", name):
            fn(seeds)
