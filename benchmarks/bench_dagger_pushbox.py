"""DAgger against BC on PushBox at equal labels (notebook 04b).

    .venv/bin/python benchmarks/bench_dagger_pushbox.py --start behind --box-friction 0.05   # section 3
    .venv/bin/python benchmarks/bench_dagger_pushbox.py --start behind --box-friction 0.05 --budgets 4000 \
        --hidden 128 128 --eval-horizon 200
    .venv/bin/python benchmarks/bench_dagger_pushbox.py --start behind --box-friction 0.05 --loop scratch
    .venv/bin/python benchmarks/bench_dagger_pushbox.py --start behind --box-friction 0.05 --demos 10 40
    .venv/bin/python benchmarks/bench_dagger_pushbox.py --start random [--rounds 8 12 16]
    .venv/bin/python benchmarks/bench_dagger_pushbox.py --start behind [--rounds 6 10 16]
    .venv/bin/python benchmarks/bench_dagger_pushbox.py --start behind --demos 5 10 20 40 80

Every arm: 5 training seeds x the same 100 episode seeds, intervals for that crossed design
(``ilcourse.evaluation.mean_ci`` and ``difference_ci``). Printed figures, no timing asserts.

``--start behind --box-friction 0.05`` (notebook 04b, section 3): a slippery box pushed from behind
(pusher-box friction 0.04 instead of 0.64), goal tolerance 0.05, horizon 100, relative observations.
DAgger: 180 initial expert labels, 10 rounds of 5 collection episodes cut at 40 steps,
beta_n = 0.5^(n-1), the loop's learners warm-started with 300 Adam steps a round (``--loop scratch``:
instead, every round's learners trained from scratch by ``ensemble.train`` for ``--loop-steps`` steps,
all seeds in one pass). BC: the first |D| labels of the same seed's stream of expert episodes. Both
arms' FINAL policies from scratch, by one trainer (``ensemble.train``, 10 members: 0-4 BC, 5-9 DAgger,
minibatches of 256, lr 3e-3, hidden ``--hidden``), each arm's budget among ``--budgets`` chosen by its
success on 30 selection episodes (seeds 20,000-20,029) disjoint from the evaluation episodes; evaluated
at horizon ``--eval-horizon`` (default 100). Measured (one thread, 2-core machine loaded 30-60):

    budgets 1000 2000 4000, hidden 64-64, horizon 100 (labels per seed 1,806-2,024):
        BC at its best (2000 steps; selection 0.60 0.71 0.61)  0.672 [0.562, 0.766]
        DAgger at its best (4000; selection 0.43 0.53 0.63)    0.590 [0.505, 0.670]
        DAgger's own warm-started last learner                 0.584 [0.437, 0.718]
        DAgger - BC -0.082 [-0.197, +0.033]
        squared action error, own states / expert's states: BC 0.777 / 0.074 = 10.6 [7.6, 14.8],
        DAgger 0.663 / 0.190 = 3.5 [2.0, 6.0]                                    | 78 s CPU
    --budgets 4000 (both arms 4,000 steps), hidden 64-64:
        horizon 100: BC 0.638 [0.549, 0.719], DAgger 0.590 [0.505, 0.670], DAgger - BC -0.048 [-0.140, 0.044]
        horizon 200: BC 0.642 [0.563, 0.714], DAgger 0.596 [0.511, 0.676], DAgger - BC -0.046 [-0.138, 0.046]
        training MSE on its own D at 4,000 steps: BC 0.009-0.015, DAgger 0.022-0.030  | 67 s CPU
    --budgets 4000 --hidden 128 128, horizon 100:
        BC 0.672 [0.592, 0.743], DAgger 0.602 [0.448, 0.738], DAgger - BC -0.070 [-0.198, 0.058] | 110 s CPU
    --loop scratch (every round's learners from scratch, 2,000 steps; labels per seed 1,906-2,051;
    measured by the same loop in a probe script, which printed each budget rather than the pairing):
        BC (2000 steps; selection 0.76 0.68) 0.764 [0.570, 0.888]
        DAgger (4000 steps; selection 0.41 0.51) 0.454 [0.321, 0.594]
        the loop's last learner 0.362 [0.303, 0.425]
        DAgger - BC at 2,000 steps each -0.408 [-0.525, -0.291], at 4,000 each -0.250 [-0.425, -0.075]
        | 121 s CPU
    BC against demonstrations (a probe, not ``--demos``: the best of budgets 1000 2000 4000 read off
    the evaluation episodes themselves, so an upper estimate): 10 demos (~257 labels) 0.19 [0.07, 0.42];
    40 demos (~1,009 labels) 0.59 [0.50, 0.68]; ~80 demos (the ~1,900 labels above) 0.67 [0.56, 0.77].
    (The grippy box, 0.8, the same way: 10 demos 0.86 [0.73, 0.93], 40 demos 0.99 [0.96, 1.00].)

DAgger does not beat BC on the slippery box: BC compounds (own/expert error 10.6), DAgger's D holds
the recoveries, but its final learner still errs on its own states (3.5x its expert-state error) and
fits the expert's push worse (0.19 vs 0.07); a longer horizon or a wider network does not change the
ranking, and neither do loop learners trained from scratch in every round (worse for DAgger).

``--start random`` (notebook 04b, section 2's paragraph): PushBox's default starts, horizon 100,
goal tolerance 0.1, relative observations; 180 initial expert labels; rounds of 5 collection
episodes cut at 40 steps, beta_n = 0.5^(n-1); warm-started training of 300 Adam steps a round;
BC on the first |D| labels of the same seed's expert stream, from scratch, for 300 x (1 + rounds)
steps. Measured (one thread, 2-core machine):

    rounds  labels per seed  DAgger                 BC                     DAgger - BC (paired)
       8      ~1,650         0.478 [0.359, 0.600]   0.328 [0.247, 0.421]   +0.150 [-0.010, +0.310]
      12      ~2,400         0.604 [0.484, 0.713]   0.512 [0.385, 0.637]   +0.092 [-0.100, +0.284]
      16      ~3,200         0.676 [0.536, 0.790]   0.704 [0.502, 0.849]   -0.028 [-0.147, +0.091]

``--start behind`` with the default, grippy box (notebook 04b, section 2's last paragraph): goal
tolerance 0.05; the same DAgger protocol, DAgger's own warm-started learner; BC at equal labels AT ITS
BEST: the 5 seeds in one ``ensemble.train`` pass (minibatches of 256, lr 3e-3), its budget (1,000 /
2,000 / 4,000 / 8,000 Adam steps) chosen by closed-loop success on the 30 selection episodes.
``--demos`` prints BC at its best against the number of demonstrations instead. Measured:

    --demos 5 20 80
        5 demos (   113 labels): BC at its best (8000 steps) 0.550 [0.362, 0.725] | 38 s CPU
       20 demos (   444 labels): BC at its best (4000 steps) 0.946 [0.896, 0.973] | 33 s CPU
       80 demos ( 1,780 labels): BC at its best (4000 steps) 0.998 [0.969, 1.000] | 38 s CPU
    --rounds 10 (~1,600 labels a seed; BC's grid 1,000 / 2,000 / 4,000 steps)
        DAgger 0.594 [0.435, 0.736] | BC at its best 0.994 [0.963, 0.999]
        BC - DAgger +0.400 [+0.238, +0.562]
    --rounds 16
        16    2,564  DAgger 0.660 [0.497, 0.793] | BC at its best (8000 steps; selection 0.91 0.97 0.99 1.0)
                     0.994 [0.910, 1.000] | DAgger - BC -0.334 [-0.474, -0.194] | own/expert error:
                     DAgger 6.064 [4.921, 7.902], BC 27.750 [1.618, 92.679] | 84 s CPU

From behind a grippy box BC does not plateau: pushing is stable and BC reaches the expert.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from ilcourse import stats, utils
from ilcourse.algos import bc, ensemble
from ilcourse.algos import dagger as dg
from ilcourse.data import Transitions, rollout
from ilcourse.envs.pushbox import PushBoxEnv, PushBoxExpert
from ilcourse.evaluation import difference_ci, evaluate, mean_ci, ratio_ci

TRAIN_SEEDS = [0, 100, 200, 300, 400]
TRAIN_KWARGS = dict(n_steps=300, val_fraction=0.0, lr=3e-3)  # notebook 04b's per-round budget
EPISODE_SEEDS = range(10_000, 10_100)
SELECTION_SEEDS = range(20_000, 20_030)
BC_BUDGETS = (1000, 2000, 4000, 8000)


def dagger_runs(env, pi_expert, streams, n_rounds):
    settings = dict(n_rounds=n_rounds, episodes_per_round=5, beta=utils.exponential_beta(0.5),
                    collect_max_steps=40, warm_start=True, bc_kwargs=TRAIN_KWARGS, eval_episodes=0)
    return [dg.train(env, pi_expert, initial_data=streams[s][np.arange(180)], seed=s, **settings)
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


def repositioning_share(pi_expert, obs) -> float:
    """The share of states at which the expert is NOT in its pushing cone (it re-positions)."""
    L = pi_expert.L
    out = []
    for o in obs:
        box = o[L["box_xy"]]
        d = pi_expert.box_target(o) - box
        d = d / max(np.linalg.norm(d), 1e-9)
        rel = o[L["agent_xy"]] - box
        along, lateral = rel @ d, rel @ np.array([-d[1], d[0]])
        out.append(along < 0 and abs(lateral) < np.tan(np.radians(20)) * -along)
    return 1.0 - float(np.mean(out))


def scratch_loop(env, pi_expert, streams, n_rounds, loop_steps):
    """DAgger's loop with every round's learners trained from scratch (all seeds in one pass)."""
    data = [streams[s][np.arange(180)] for s in TRAIN_SEEDS]
    learners = ensemble.train(data, n_steps=loop_steps, seed=0)[0].members()
    for n in range(2, n_rounds + 2):  # rounds 1..N collect with pi_mix of pi_n, beta_n = 0.5^(n-1)
        for i, s in enumerate(TRAIN_SEEDS):
            pi_mix = dg.MixturePolicy(pi_expert, learners[i], 0.5 ** (n - 1), seed=s + n)
            trajs = rollout(env, pi_mix, 5, seed=s + 1000 * n, max_steps=40)
            data[i] = data[i] + dg.label_with_expert(trajs, pi_expert)
        learners = ensemble.train(data, n_steps=loop_steps, seed=n)[0].members()
    return data


def compare_refit(env, eval_env, pi_expert, streams, n_rounds, args) -> None:
    """Notebook 04b's section 3: both arms' final policies from scratch, each at its best."""
    cpu = time.process_time()
    if args.loop == "warm":
        dagger_data = [h["data"] for _, h in dagger_runs(env, pi_expert, streams, n_rounds)]
    else:
        dagger_data = scratch_loop(env, pi_expert, streams, n_rounds, args.loop_steps)
    labels = [len(d) for d in dagger_data]
    data = {"BC": [streams[s][np.arange(n)] for s, n in zip(TRAIN_SEEDS, labels)], "DAgger": dagger_data}
    budgets = tuple(args.budgets)
    _, fit = ensemble.train(data["BC"] + data["DAgger"], hidden=tuple(args.hidden), n_steps=max(budgets),
                            batch_size=256, lr=3e-3, seed=0, snapshots=budgets)
    expert_eps = evaluate(eval_env, pi_expert, EPISODE_SEEDS, keep_trajectories=True).trajectories
    success = {}
    for arm, idx in (("BC", range(5)), ("DAgger", range(5, 10))):
        selection = {k: np.mean([evaluate(env, fit["snapshots"][k].member(m), SELECTION_SEEDS).success_rate
                                 for m in idx]) for k in budgets}
        best = max(budgets, key=selection.get)
        policies = [fit["snapshots"][best].member(m) for m in idx]
        results = [evaluate(eval_env, p, EPISODE_SEEDS, keep_trajectories=True) for p in policies]
        success[arm] = np.stack([r.success.astype(float) for r in results])
        own = np.stack([stats.episode_action_errors(p, pi_expert, r.trajectories)
                        for p, r in zip(policies, results)])
        on_expert = np.stack([stats.episode_action_errors(p, pi_expert, expert_eps) for p in policies])
        shares = [repositioning_share(pi_expert, d.obs) for d in data[arm]]
        print(f"{arm:6s} ({best} steps; selection {[round(float(v), 2) for v in selection.values()]}) "
              f"{mean_ci(success[arm])} | error own {mean_ci(own)} expert {mean_ci(on_expert)} ratio "
              f"{ratio_ci(own, on_expert)} | re-positioning share of D {np.round(shares, 3).tolist()}",
              flush=True)
    diff = difference_ci(success["DAgger"], success["BC"])
    print(f"{n_rounds:6d}  {int(np.mean(labels)):>7,d}  DAgger - BC {diff} "
          f"| {time.process_time() - cpu:.0f} s CPU", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--start", choices=PushBoxEnv.STARTS, default="random")
    parser.add_argument("--rounds", type=int, nargs="+", default=None)
    parser.add_argument("--demos", type=int, nargs="+", default=None)
    parser.add_argument("--box-friction", type=float, default=PushBoxEnv.box_friction)
    parser.add_argument("--budgets", type=int, nargs="+", default=[2000, 4000])
    parser.add_argument("--hidden", type=int, nargs="+", default=[64, 64])
    parser.add_argument("--eval-horizon", type=int, default=100)
    parser.add_argument("--loop", choices=("warm", "scratch"), default="warm")
    parser.add_argument("--loop-steps", type=int, default=2000)
    args = parser.parse_args()
    torch.set_num_threads(1)
    tolerance = 0.1 if args.start == "random" else 0.05
    kwargs = dict(relative_obs=True, goal_tolerance=tolerance, start=args.start,
                  box_friction=args.box_friction)
    env = PushBoxEnv(horizon=100, **kwargs)
    pi_expert = PushBoxExpert(env)
    print(f"PushBox start={args.start!r}, box friction {args.box_friction}, goal tolerance {tolerance}: "
          f"{len(TRAIN_SEEDS)} seeds x {len(EPISODE_SEEDS)} paired episodes")
    if args.box_friction != PushBoxEnv.box_friction and not args.demos:
        streams = {s: Transitions.from_trajectories(rollout(env, pi_expert, 160, seed=70_000 + s))
                   for s in TRAIN_SEEDS}
        eval_env = PushBoxEnv(horizon=args.eval_horizon, **kwargs)
        for n_rounds in args.rounds or [10]:
            compare_refit(env, eval_env, pi_expert, streams, n_rounds, args)
        return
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
