"""GAIL on the fast task (Steer) at the evidence standard: the runs notebook 06 cannot afford live.

Sections (run one or all; each prints its table, appends JSON lines to ``artifacts/bench_gail.jsonl``
and stores its per-episode successes in ``benchmarks/results/gail_vs_bc.json``):

- ``demos``: GAIL vs BC AT ITS BEST by number of demonstrations (1, 4, 10), 5 training seeds each,
  every policy evaluated on the same 100 episode seeds; success with an interval for 5 seeds crossed
  with the same episodes (``mean_ci``) and the paired interval of GAIL - BC (``difference_ci``); env
  steps and CPU seconds per run. GAIL runs a fixed 40k env steps.
- ``bias``: the termination bias on the continuous task: GAIL with each reward form on the
  terminating env (``accept_termination_bias=True``) and with the absorbing goal (fixed horizon).
- ``q3``: question 3 on the continuous task: obstacle, left blocked, demonstrations from the
  left-going expert in the open world; BC at its best, GAIL, GAIL + task reward, PPO with the task
  reward.

    .venv/bin/python benchmarks/bench_gail.py [demos|bias|q3] [--seeds 5] [--demos 1 4 10]

BC at its best, on the same demonstrations as GAIL. With 50-500 pairs and minibatches of 256, the
number of gradient steps decides how far BC fits them, and its validation MSE does not tell which
budget drives best in closed loop (notebook 02). So BC's budget is CHOSEN BY CLOSED-LOOP SUCCESS on
held-out episode seeds (``SELECTION_EPISODES``, disjoint from the evaluation seeds ``EPISODES`` and
from the demonstrations' seeds): every candidate in ``BC_BUDGETS`` (``bc.train``'s defaults, early
stopping on 10 % held-out pairs; or a fixed number of gradient steps on all pairs) is trained with
the same 5 seeds, the candidate with the highest mean success on the selection episodes is kept
(ties: the defaults, then the smaller budget), and only it is evaluated on ``EPISODES``. The
selection is repeated for every data set (number of demonstrations, task). "GAIL beats BC" is
claimed only where ``difference_ci(GAIL, BC).low >= MARGIN``, a margin fixed before the runs; "not
better than BC by the margin" where the interval's upper end is below it.

Every method trains on all of its demonstrations (``heldout_fraction=0`` for GAIL). Measured on a
2-core machine shared with other jobs (CPU seconds of one thread per run; 5 training seeds x the
same 100 episode seeds, 95 % crossed-design intervals; stored with the per-episode successes in
``benchmarks/results/gail_vs_bc.json``):

    demos, BC's selection (mean success on the selection episodes, by budget):
      demos  pairs  defaults  50     100    200    400    800    1600   -> chosen
        1     50    0.046     0.034  0.038  0.042  0.028  0.012  0.006  -> defaults
        4    200    0.706     0.716  0.854  0.900  0.930  0.880  0.574  -> 400 steps
    demos, evaluation (GAIL 39936 env steps, 17 CPU s per run; BC 0.5-1.5 CPU s per run)
      demos GAIL              BC at its best    BC, defaults      GAIL - BC best       GAIL - BC defaults
        1   0.42 [0.07, 0.87] 0.04 [0.01, 0.09] 0.04 [0.01, 0.09] +0.38 [-0.16, +0.92] +0.38 [-0.16, +0.92]
        4   0.97 [0.80, 1.00] 0.90 [0.73, 0.97] 0.68 [0.41, 0.87] +0.07 [-0.06, +0.19] +0.29 [+0.04, +0.54]
      Neither count meets the claim "GAIL beats BC" (lower end >= 0.05) against BC at its best.
      (10 demonstrations not re-run with the selection; against bc.train's defaults: GAIL 0.93
      [0.86, 0.97], BC 0.97 [0.89, 0.99], GAIL - BC -0.04 [-0.08, -0.00].)
    q3 (obstacle, left blocked; demonstrations from the left-going expert, open world)
      BC's selection: 0.000 for every budget up to 800 steps, 0.004 at 1600 -> 1600 steps
      BC at its best 0.00 [0.00, 0.06] (per seed 0.00, 0.02, 0.00, 0.00, 0.00) | BC, defaults
      0.00 [0.00, 0.01] | GAIL 0.42 [0.18, 0.71] (seeds: 0.80, 0.22, 0.50, 0.26, 0.33) |
      GAIL - BC at its best +0.42 [+0.12, +0.72]: GAIL beats BC (lower end >= 0.05) |
      GAIL + task reward 0.89 [0.45, 0.99] (seeds: 0.99, 1.00, 0.90, 0.98, 0.57) | PPO, task reward
      0.91 [0.68, 0.98] (seeds: 0.94, 0.93, 0.99, 0.73, 0.94)
    bias (4 demonstrations; success, mean episode length on the terminating env)
      terminating: -log(1-D) 0.00 [0.00, 0.01] (50.0) | log(D) 0.81 [0.29, 0.98] (23.3) |
                   logit 0.78 [0.28, 0.97] (24.3)
      absorbing:   -log(1-D) 0.05 [0.00, 0.47] | log(D) 0.43 [0.17, 0.73] | logit 0.97 [0.80, 1.00]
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
from ilcourse.evaluation import difference_ci, evaluate, mean_ci

torch.set_num_threads(1)
ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "artifacts" / "bench_gail.jsonl"
RESULTS = ROOT / "benchmarks" / "results" / "gail_vs_bc.json"
EPISODES = range(100)  # every reported success rate: the same 100 episode seeds for every policy
SELECTION_EPISODES = range(1000, 1100)  # BC's budget is chosen here, never on EPISODES
BC_BUDGETS = (None, 50, 100, 200, 400, 800, 1600)  # None: bc.train's defaults (early stopping)
MARGIN = 0.05  # "GAIL beats BC": the paired interval's lower end >= MARGIN (fixed before the runs)
PPO_KW = {"n_epochs": 10, "n_minibatches": 4}  # what GAIL needs on Steer at 40k steps (measured)


def demonstrations(n: int, seed: int, absorbing=True, obstacle=False) -> list:
    env = SteerEnv(absorbing_goal=absorbing, obstacle=obstacle)
    return rollout(env, SteerExpert(env, side="left"), n, seed=10_000 + 100 * seed)


def env_maker(absorbing=True, obstacle=False, blocked=None):
    return lambda: SteerEnv(absorbing_goal=absorbing, obstacle=obstacle, blocked_side=blocked)


def train_bc(data: list, seed: int, budget):
    """BC on every pair of ``data``: ``budget`` gradient steps (no validation split), or, for
    ``budget=None``, ``bc.train``'s defaults (early stopping on 10 % held-out pairs)."""
    pairs = Transitions.from_trajectories(data)
    if budget is None:
        return bc.train(pairs, seed=seed)[0]
    return bc.train(pairs, n_steps=budget, val_fraction=0.0, seed=seed)[0]


def run(algo: str, seed: int, *, n_demos=4, absorbing=True, obstacle=False, blocked=None,
        reward_form="log(D)-log(1-D)", task_reward_weight=0.0, steps=40_000, bc_budget=None,
        episodes=EPISODES) -> dict:
    make = env_maker(absorbing, obstacle, blocked)
    data = demonstrations(n_demos, seed, absorbing, obstacle)
    t0 = time.process_time()
    env_steps = 0
    if algo == "gail":
        # Every demonstration trains (heldout_fraction=0), as for BC; the terminating env of the
        # ``bias`` section is run with its bias accepted, to measure it.
        pi, h = gail.train(make, data, heldout_fraction=0.0, accept_termination_bias=not absorbing,
                           total_steps=steps, reward_form=reward_form, seed=seed,
                           disc_features=SteerEnv.controlled_features(obstacle),
                           task_reward_weight=task_reward_weight, ppo_kwargs=PPO_KW)
        env_steps = h["env_steps"][-1]
    elif algo == "ppo":
        pi, h = ppo.train(make, total_steps=steps, seed=seed)
        env_steps = h["env_steps"][-1]
    else:
        pi = train_bc(data, seed, bc_budget)
    cpu = time.process_time() - t0
    res = evaluate(make, pi, episodes)
    return {"algo": algo, "seed": seed, "n_demos": n_demos, "absorbing": absorbing, "obstacle": obstacle,
            "blocked": blocked, "reward_form": reward_form, "task_reward_weight": task_reward_weight,
            "bc_budget": bc_budget, "episodes": [int(episodes[0]), int(episodes[-1]) + 1],
            "success": res.success.astype(float).tolist(), "returns": res.returns.tolist(),
            "mean_length": float(res.lengths.mean()), "env_steps": env_steps, "cpu_seconds": cpu}


def bc_at_its_best(seeds, **task) -> tuple[list, dict]:
    """BC's budget chosen by closed-loop success on SELECTION_EPISODES (module docstring); returns the
    chosen budget's runs on EPISODES and the selection table {budget: mean selection success}."""
    table = {}
    for budget in BC_BUDGETS:
        rows = [run("bc", s, bc_budget=budget, episodes=SELECTION_EPISODES, **task) for s in seeds]
        table[budget] = float(np.mean([r["success"] for r in rows]))
    best = max(BC_BUDGETS, key=lambda b: (table[b], -(b or 0)))  # ties: the defaults, then the smaller budget
    name = lambda b: "early stopping" if b is None else f"{b} steps"  # noqa: E731
    print("  BC's budget by success on the held-out selection episodes: "
          + ", ".join(f"{name(b)} {table[b]:.3f}" for b in BC_BUDGETS) + f" -> {name(best)}", flush=True)
    return [run("bc", s, bc_budget=best, **task) for s in seeds], {name(b): v for b, v in table.items()}


def save(rows):
    OUT.parent.mkdir(exist_ok=True)
    with OUT.open("a") as f:
        for r in rows:
            f.write(json.dumps(r) + "\n")


def store(section: str, key: str, entry: dict):
    """Keep the per-episode successes of ``section`` / ``key`` in RESULTS (other entries untouched)."""
    data = json.loads(RESULTS.read_text()) if RESULTS.exists() else {}
    data.setdefault("protocol", {
        "command": "OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_gail.py [demos|q3]",
        "evaluation_episodes": [EPISODES.start, EPISODES.stop],
        "selection_episodes": [SELECTION_EPISODES.start, SELECTION_EPISODES.stop],
        "bc_budgets": ["early stopping" if b is None else b for b in BC_BUDGETS],
        "margin": MARGIN, "gail_env_steps": 40_000, "ppo_kwargs": PPO_KW})
    data.setdefault(section, {})[key] = entry
    RESULTS.parent.mkdir(exist_ok=True)
    RESULTS.write_text(json.dumps(data, indent=1) + "\n")


def summary(name, rows):
    s = np.array([r["success"] for r in rows])
    ci = mean_ci(s) if len(rows) > 1 else mean_ci(s[0])
    cpu = np.mean([r["cpu_seconds"] for r in rows])
    steps = np.mean([r["env_steps"] for r in rows])
    length = np.mean([r["mean_length"] for r in rows])
    per_seed = ", ".join(f"{x:.2f}" for x in s.mean(axis=1))
    print(f"  {name:28s} success {ci.estimate:.2f} [{ci.low:.2f}, {ci.high:.2f}]  mean length {length:5.1f}  "
          f"env steps {steps:8.0f}  CPU s/run {cpu:5.1f}  (per seed: {per_seed})", flush=True)
    return s


def arm(rows) -> dict:
    s = np.array([r["success"] for r in rows])
    ci = mean_ci(s)
    return {"success": s.astype(int).tolist(), "interval": [ci.estimate, ci.low, ci.high],
            "per_seed": s.mean(1).round(3).tolist(),
            "cpu_seconds_per_run": float(np.mean([r["cpu_seconds"] for r in rows])),
            "env_steps": float(np.mean([r["env_steps"] for r in rows])),
            "bc_budget": rows[0]["bc_budget"] if rows[0]["algo"] == "bc" else None}


def verdict(d) -> str:
    if d.low >= MARGIN:
        return f"GAIL beats BC (lower end >= margin {MARGIN})"
    if d.high < MARGIN:
        return f"GAIL is not better than BC by the margin {MARGIN} (upper end below it)"
    return "not established either way"


def compare(name, g, b):
    d = difference_ci(np.array([r["success"] for r in g]), np.array([r["success"] for r in b]))
    print(f"  {name:28s} {d.estimate:+.2f} [{d.low:+.2f}, {d.high:+.2f}]: {verdict(d)}", flush=True)
    return d


def section_demos(seeds, counts=(1, 4, 10)):
    print("GAIL vs BC at its best on Steer (absorbing goal), by number of demonstrations; 100 episode seeds")
    for n in counts:
        pairs = len(Transitions.from_trajectories(demonstrations(n, 0)))
        print(f" {n} demonstrations ({pairs} pairs):", flush=True)
        b, table = bc_at_its_best(seeds, n_demos=n)
        b0 = [run("bc", s, n_demos=n) for s in seeds]  # bc.train's defaults, for comparison
        g = [run("gail", s, n_demos=n) for s in seeds]
        save(g + b + b0)
        summary("GAIL", g)
        budget = b[0]["bc_budget"]
        summary(f"BC at its best ({budget} steps)" if budget else "BC at its best (early stop)", b)
        summary("BC, bc.train defaults", b0)
        d = compare("GAIL - BC at its best", g, b)
        d0 = compare("GAIL - BC, defaults", g, b0)
        store("demos", str(n), {"pairs": pairs, "gail": arm(g), "bc_best": arm(b), "bc_defaults": arm(b0),
                                "bc_selection": table, "gail_minus_bc_best": [d.estimate, d.low, d.high],
                                "gail_minus_bc_defaults": [d0.estimate, d0.low, d0.high],
                                "verdict": verdict(d)})


def section_bias(seeds):
    print("Termination bias on Steer (4 demonstrations)")
    configs = [(absorbing, form) for absorbing in (False, True) for form in gail.REWARD_FORMS]
    for absorbing, form in configs:
        rows = [run("gail", s, absorbing=absorbing, reward_form=form) for s in seeds]
        save(rows)
        summary(f"{form} {'absorbing' if absorbing else 'terminating'}", rows)


def section_q3(seeds):
    print("Question 3 on Steer: obstacle, LEFT blocked, demonstrations from the left-going expert "
          "(open world)")
    task = {"obstacle": True, "blocked": "left"}
    b, table = bc_at_its_best(seeds, **task)
    rows = {"BC at its best": b, "BC, bc.train defaults": [run("bc", s, **task) for s in seeds]}
    for name, algo, w in [("GAIL", "gail", 0.0), ("GAIL + task reward", "gail", 1.0),
                          ("PPO, task reward", "ppo", 0.0)]:
        rows[name] = [run(algo, s, task_reward_weight=w, **task) for s in seeds]
    entry = {"bc_selection": table}
    for name, r in rows.items():
        save(r)
        summary(name, r)
        entry[name] = arm(r)
    d = compare("GAIL - BC at its best", rows["GAIL"], b)
    entry["gail_minus_bc_best"], entry["verdict"] = [d.estimate, d.low, d.high], verdict(d)
    store("q3", "4", entry)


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
