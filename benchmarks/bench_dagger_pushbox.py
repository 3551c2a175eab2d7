"""DAgger against BC on PushBox at equal labels, for both start distributions (notebook 04b).

    .venv/bin/python benchmarks/bench_dagger_pushbox.py --start random [--rounds 8 12 16]
    .venv/bin/python benchmarks/bench_dagger_pushbox.py --start behind [--rounds 6 10 16]
    .venv/bin/python benchmarks/bench_dagger_pushbox.py --start behind --demos 5 10 20 40 80

Every arm: 5 training seeds x the same 100 episode seeds, intervals for that crossed design
(``ilcourse.evaluation.mean_ci`` and ``difference_ci``). Printed figures, no timing asserts.

``--start random`` (notebook 04b, section 2's paragraph): PushBox's default starts, horizon 100,
goal tolerance 0.1, relative observations; 180 initial expert labels; rounds of 5 collection
episodes cut at 40 steps, beta_n = 0.5^(n-1); warm-started training of 300 Adam steps a round;
BC on the first |D| labels of the same seed's expert stream, from scratch, for 300 x (1 + rounds)
steps. Measured (one thread, 2-core machine):

    rounds  labels per seed  DAgger                 BC                     DAgger - BC (paired)
       8      ~1,650         0.478 [0.359, 0.600]   0.328 [0.247, 0.421]   +0.150 [-0.010, +0.310]
      12      ~2,400         0.604 [0.484, 0.713]   0.512 [0.385, 0.637]   +0.092 [-0.100, +0.284]
      16      ~3,200         0.676 [0.536, 0.790]   0.704 [0.502, 0.849]   -0.028 [-0.147, +0.091]

``--start behind`` (notebook 04b, section 3): starts behind the box, goal tolerance 0.05; the same
DAgger protocol; BC at equal labels AT ITS BEST: the 5 seeds in one ``ensemble.train`` pass
(minibatches of 256, lr 3e-3), its budget (1,000 / 2,000 / 4,000 / 8,000 Adam steps) chosen by
closed-loop success on 30 selection episodes (seeds 20,000-20,029) disjoint from the evaluation
episodes. ``--demos`` prints BC at its best against the number of demonstrations instead (does
BC's success plateau as demonstrations of the same kind grow?). Measured (one thread, 2-core machine):

    --demos 5 20 80
        5 demos (   113 labels): BC at its best (8000 steps) 0.550 [0.362, 0.725] | 38 s CPU
       20 demos (   444 labels): BC at its best (4000 steps) 0.946 [0.896, 0.973] | 33 s CPU
       80 demos ( 1,780 labels): BC at its best (4000 steps) 0.998 [0.969, 1.000] | 38 s CPU

BC does not plateau: from behind, pushing is stable and BC reaches the expert. Notebook 04b's
section 3 (10 rounds, ~1,600 labels a seed, BC's grid 1,000 / 2,000 / 4,000 steps) measured DAgger
0.594 [0.435, 0.736] against BC at its best 0.994 [0.963, 0.999], BC - DAgger +0.400 [+0.238,
+0.562]; DAgger's error on its own states is 38 [14, 188] times BC's on BC's own.
With more rounds DAgger stays behind:

    --rounds 16
        16    2,564  DAgger 0.660 [0.497, 0.793] | BC at its best (8000 steps; selection 0.91 0.97 0.99 1.0)
                     0.994 [0.910, 1.000] | DAgger - BC -0.334 [-0.474, -0.194] | own/expert error:
                     DAgger 6.064 [4.921, 7.902], BC 27.750 [1.618, 92.679] | 84 s CPU
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from ilcourse import stats
from ilcourse.algos import bc, ensemble
from ilcourse.algos import dagger as dg
from ilcourse.data import Transitions, rollout
from ilcourse.envs.pushbox import PushBoxEnv, PushBoxExpert
from ilcourse.evaluation import difference_ci, evaluate, mean_ci

TRAIN_SEEDS = [0, 100, 200, 300, 400]
TRAIN_KWARGS = dict(n_steps=300, val_fraction=0.0, lr=3e-3)  # notebook 04b's per-round budget
EPISODE_SEEDS = range(10_000, 10_100)
SELECTION_SEEDS = range(20_000, 20_030)
BC_BUDGETS = (1000, 2000, 4000, 8000)


def dagger_runs(env, pi_expert, streams, n_rounds):
    settings = dict(n_rounds=n_rounds, episodes_per_round=5, beta=dg.exponential_beta(0.5),
                    collect_max_steps=40, warm_start=True, bc_kwargs=TRAIN_KWARGS, eval_episodes=0)
    return [dg.dagger(env, pi_expert, initial_data=streams[s][np.arange(180)], seed=s, **settings)
            for s in TRAIN_SEEDS]


def bc_at_its_best(env, datasets):
    """BC on one dataset per seed, its step budget chosen on the selection episodes."""
    _, fit = ensemble.train(datasets, n_steps=max(BC_BUDGETS), batch_size=256, lr=3e-3, seed=0,
                            snapshots=BC_BUDGETS)
    selection = {k: np.mean([evaluate(env, m, SELECTION_SEEDS).success_rate
                             for m in fit["snapshots"][k].members()]) for k in BC_BUDGETS}
    best = max(BC_BUDGETS, key=selection.get)
    return fit["snapshots"][best].members(), best, selection


def success_of(env, policies, keep=False):
    results = [evaluate(env, p, EPISODE_SEEDS, keep_trajectories=keep) for p in policies]
    return np.stack([r.success.astype(float) for r in results]), results


def compare_random(env, pi_expert, streams, n_rounds: int) -> None:
    cpu = time.process_time()
    runs = dagger_runs(env, pi_expert, streams, n_rounds)
    labels = [h["labels"][-1] for _, h in runs]
    bcs = [bc.train(streams[s][np.arange(n)], seed=s, **{**TRAIN_KWARGS, "n_steps": 300 * (1 + n_rounds)})[0]
           for s, n in zip(TRAIN_SEEDS, labels)]
    dagger_s, _ = success_of(env, [p for p, _ in runs])
    bc_s, _ = success_of(env, bcs)
    print(f"{n_rounds:6d}  {int(np.mean(labels)):>7,d}  DAgger {mean_ci(dagger_s)} | "
          f"BC {mean_ci(bc_s)} | DAgger - BC {difference_ci(dagger_s, bc_s)} | per seed "
          f"{(dagger_s.mean(1) - bc_s.mean(1)).round(2).tolist()} | {time.process_time() - cpu:.0f} s CPU",
          flush=True)


def compare_behind(env, pi_expert, streams, n_rounds: int) -> None:
    cpu = time.process_time()
    runs = dagger_runs(env, pi_expert, streams, n_rounds)
    labels = [h["labels"][-1] for _, h in runs]
    datasets = [streams[s][np.arange(n)] for s, n in zip(TRAIN_SEEDS, labels)]  # equal labels
    members, best, selection = bc_at_its_best(env, datasets)
    dagger_s, dagger_r = success_of(env, [p for p, _ in runs], keep=True)
    bc_s, bc_r = success_of(env, members, keep=True)
    expert_eps = evaluate(env, pi_expert, EPISODE_SEEDS, keep_trajectories=True).trajectories
    ratios = {}
    for name, policies, results in (("DAgger", [p for p, _ in runs], dagger_r), ("BC", members, bc_r)):
        e = [stats.on_policy_vs_expert_error(p, pi_expert, r.trajectories, expert_eps)
             for p, r in zip(policies, results)]
        ratios[name] = stats.ratio_bootstrap_ci(np.stack([x["on_learner"] for x in e]),
                                                np.stack([x["on_expert"] for x in e]))
    print(f"{n_rounds:6d}  {int(np.mean(labels)):>7,d}  DAgger {mean_ci(dagger_s)} | BC at its best "
          f"({best} steps; selection {[round(float(v), 2) for v in selection.values()]}) {mean_ci(bc_s)} | "
          f"DAgger - BC {difference_ci(dagger_s, bc_s)} | own/expert error: DAgger {ratios['DAgger']}, "
          f"BC {ratios['BC']} | {time.process_time() - cpu:.0f} s CPU", flush=True)


def bc_against_demos(env, pi_expert, demos: list[int]) -> None:
    for n in demos:
        cpu = time.process_time()
        data = [Transitions.from_trajectories(rollout(env, pi_expert, n, seed=70_000 + s))
                for s in TRAIN_SEEDS]
        members, best, _ = bc_at_its_best(env, data)
        s, _ = success_of(env, members)
        n_labels = int(np.mean([len(d) for d in data]))
        print(f"{n:5d} demos ({n_labels:>6,d} labels): BC at its best ({best} steps) {mean_ci(s)} | "
              f"{time.process_time() - cpu:.0f} s CPU", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--start", choices=PushBoxEnv.STARTS, default="random")
    parser.add_argument("--rounds", type=int, nargs="+", default=None)
    parser.add_argument("--demos", type=int, nargs="+", default=None)
    args = parser.parse_args()
    torch.set_num_threads(1)
    tolerance = 0.1 if args.start == "random" else 0.05
    env = PushBoxEnv(horizon=100, relative_obs=True, goal_tolerance=tolerance, start=args.start)
    pi_expert = PushBoxExpert(env)
    print(f"PushBox start={args.start!r}, goal tolerance {tolerance}: {len(TRAIN_SEEDS)} seeds x "
          f"{len(EPISODE_SEEDS)} paired episodes")
    if args.demos:
        bc_against_demos(env, pi_expert, args.demos)
        return
    rounds = args.rounds or ([8, 12, 16] if args.start == "random" else [6, 10, 16])
    need = max(rounds) * 5 * 40 + 180  # labels BC may need: every round's episodes at the cap
    n_demos = int(np.ceil(need / 20)) + 10  # expert episodes last 21-34 steps
    streams = {s: Transitions.from_trajectories(rollout(env, pi_expert, n_demos, seed=70_000 + s))
               for s in TRAIN_SEEDS}
    print(f"{'rounds':>6s}  {'labels':>7s}")
    for n_rounds in rounds:
        (compare_random if args.start == "random" else compare_behind)(env, pi_expert, streams, n_rounds)


if __name__ == "__main__":
    main()
