"""DAgger on ilcourse/Reacher-v0: labels and seconds to 0.9 success; BC's budget at equal labels.

The target: >= 0.9 success in <= 30 s on one core. Retraining from scratch with 200 epochs
(and early stopping) every round takes 87 s for 20,000 labels.
What makes DAgger fast is the training protocol of each round, compared here side by side in one
run (same demonstrations, same collection seeds, same evaluation episodes):

- ``cold, 200 epochs``: bc.train's defaults every round (from scratch, 10 % validation split,
  early stopping). This is ``dagger.train``'s default.
- ``cold, 40 epochs``: from scratch, 40 epochs, no validation split.
- ``warm, N steps``: continue from the previous round's weights (the observation normaliser is
  kept, fitted once on the demonstrations) for a fixed budget of N gradient steps per round.

Protocol: 20 expert demonstrations (2,000 labels), then rounds of 10 collection episodes
(1,000 new labels each, pure beta: the learner drives from round 1 on). After each round the
learner is evaluated on the same 100 episode seeds (batched, ``ilcourse.evaluation``).
"seconds to 0.9" counts collection + training (the cost of DAgger itself), not the evaluation,
which is measurement: DAgger is run a second time for exactly the rounds it needed, without
evaluation, on one thread (``torch.set_num_threads(1)``). On a machine shared with other jobs
compare the CPU column, which contention does not inflate much; on an idle one the two agree.

Measured (2026-12-14, training seed 0; a 2-core machine shared with ~8 other jobs, load ~16, so
the CPU column is the one to read; wall on an idle core is close to it):

    protocol                 rounds  labels to 0.9  s to 0.9 wall  CPU   success after 18 rounds
    cold, 200 epochs            12        14000          374.0      83.4   0.98
    cold, 40 epochs, no val      9        11000           43.4      10.1   0.96
    warm, 500 steps/round        9        11000           24.8       5.4   0.97
    warm, 250 steps/round       11        13000           12.4       3.6   0.97

``--seeds``: the fast protocol (warm, 500 steps a round) from 20 demonstrations to 20,000 labels
(18 rounds), training seeds 0, 100, ..., 400 (demonstrations 50,000 + seed), each final policy on
the same 100 held-out episodes 10,000-10,099; CPU seconds of collection + training on one thread
(measured 2026-12-20 on the shared 2-core machine, load ~8):

     seed  labels  CPU s  success (100 episodes)
        0   20000   14.2                    0.95
      100   20000   10.6                    0.99
      200   20000   12.8                    0.95
      300   20000   12.1                    0.97
      400   20000   11.3                    0.94
    success, 5 seeds x the same 100 episodes: 0.960 [0.907, 0.983]

``dagger.train``'s defaults are not this protocol (they retrain from scratch with ``bc.train``'s
defaults, the first row above): notebook 07b calls ``dagger.train`` with its own ``bc_kwargs`` and the
default ``warm_start=False``, and a warm default would change its numbers.

``--bc-budget``: BC at notebook 04's 16,000 labels (its 20 demonstrations plus the expert driving
DAgger's 140 collection episodes), trained from scratch under each budget of ``BC_BUDGETS`` and
scored by closed-loop success on 30 selection episodes (20,000-20,029), disjoint from the
evaluation episodes. Measured:

    budget                               success on the selection episodes (5 seeds x 30)
    1,000 steps                          0.087 [0.015, 0.378]
    3,000 steps                          0.287 [0.109, 0.568]
    10,000 steps                         0.420 [0.290, 0.562]
    bc.train defaults (early stopping)   0.380 [0.276, 0.496]
    chosen: 10,000 steps

Per seed (0, 100, ..., 400), 10,000 steps: 0.43 0.40 0.43 0.30 0.53, 20-23 CPU s each; bc.train's
defaults stopped after 10,716-11,400 steps of 256 (11-14 CPU s): 0.37 0.33 0.37 0.30 0.53. The best
budget is the largest tried, so BC may gain a little from longer training still.

``--bc-budget-ensemble``: the same BC (batch 1,024, lr 3e-3), the 5 seeds trained in one batched
``ensemble.train`` pass of 20,000 steps with copies at each budget (150 CPU s on a loaded machine;
at batch 1,024 the batched pass saves little over 5 separate runs):

    1,000 steps    0.087 [0.028, 0.241]
    3,000 steps    0.193 [0.107, 0.324]
    10,000 steps   0.493 [0.353, 0.635]
    20,000 steps   0.533 [0.350, 0.708]   (chosen; its interval overlaps 10,000's almost entirely)

Notebook 04 trains BC this way (one batched pass) at 10,000 steps: of two budgets the selection
episodes cannot tell apart, the cheaper one (20,000 would double the notebook's BC training time).

``--bc-cost``: what BC at its best costs, for notebook 04's time budget. BC at 16,000 labels is the
larger part of the notebook's run (the notebook's cell that trains DAgger and BC took 139 CPU s on
the loaded 2-core machine, of which the 10,000 steps of 1,024 are about 75, half of what
``--bc-budget-ensemble`` measured for 20,000; the course budget for the whole notebook is 120). This
mode trains the same 5-seed ensemble at minibatches of 256, 512 and 1,024 (lr 3e-3), keeps copies at
2,500, 5,000, 10,000 and 20,000 steps (the CPU of a copy is the pass's pro rata: every step costs
the same), and scores each on 100 selection episodes (20,000-20,099, disjoint from the evaluation
episodes), printing the training CPU seconds beside each interval. The rule for the notebook, stated
before the run: the best setting is the one with the highest selection success; a cheaper one
replaces it only if it is equivalent to it within 0.05 (its ``difference_ci`` against the best,
paired by episode, has a lower end >= -0.05), so that a small selection set cannot make BC weaker by
more than that; the notebook says which setting it took and what the best scored. Results
(2026-12-24, one thread on a loaded machine, so the CPU seconds are inflated)::

     batch   steps   CPU s  success on the selection episodes
       256   2,500     7.6  0.130 [0.046, 0.316]
       256   5,000    15.3  0.220 [0.105, 0.405]
       256  10,000    30.6  0.244 [0.167, 0.341]
       256  20,000    61.1  0.408 [0.246, 0.593]
       512   2,500    12.3  0.164 [0.085, 0.292]
       512   5,000    24.5  0.240 [0.146, 0.369]
       512  10,000    49.1  0.390 [0.251, 0.549]
       512  20,000    98.2  0.490 [0.309, 0.674]
      1024   2,500    27.1  0.146 [0.076, 0.263]
      1024   5,000    54.3  0.304 [0.236, 0.382]
      1024  10,000   108.6  0.444 [0.355, 0.537]
      1024  20,000   217.2  0.506 [0.416, 0.595]
    best: batch 1024, 20,000 steps, 0.506 [0.416, 0.595]
    cheapest equivalent to it within 0.05: batch 1024, 20,000 steps (217 CPU s)

So by the rule BC's best here is the largest budget, and success is still rising at 20,000 steps:
convergence is not reached within this sweep. Notebook 04 keeps 10,000 steps for its time budget
and says so; ``bench_dagger_bc_best.py`` trains BC further (to 80,000 steps, chosen on the same
selection episodes) and compares DAgger with that BC on the notebook's evaluation episodes.

Usage::

    python benchmarks/bench_dagger.py              # all protocols, training seed 0 (a few minutes)
    python benchmarks/bench_dagger.py --quick      # the recommended protocol only
    python benchmarks/bench_dagger.py --seeds      # the recommended protocol, 5 seeds x 100 episodes
    python benchmarks/bench_dagger.py --bc-budget  # BC's budget at notebook 04's labels (~10 minutes)
    python benchmarks/bench_dagger.py --bc-budget-ensemble  # the same in one pass, up to 20,000 steps
    python benchmarks/bench_dagger.py --bc-cost    # BC's cost against its success, 3 batch sizes (~6 CPU min)
    python benchmarks/bench_dagger.py --bc-cost --smoke  # the same code path in seconds (2 seeds, tiny)
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

import ilcourse  # noqa: E402, F401  (registers the envs)
from ilcourse.algos import bc, ensemble  # noqa: E402
from ilcourse.algos import dagger as dg  # noqa: E402
from ilcourse.data import Transitions, rollout  # noqa: E402
from ilcourse.evaluation import difference_ci, evaluate, mean_ci  # noqa: E402
from ilcourse.experts import expert_for  # noqa: E402

torch.set_num_threads(1)

PROTOCOLS = {
    "cold, 200 epochs": dict(bc_kwargs={}, warm_start=False),
    "cold, 40 epochs, no val": dict(bc_kwargs=dict(n_epochs=40, val_fraction=0.0), warm_start=False),
    "warm, 500 steps/round": dict(bc_kwargs=dict(n_steps=500, val_fraction=0.0), warm_start=True),
    "warm, 250 steps/round": dict(bc_kwargs=dict(n_steps=250, val_fraction=0.0), warm_start=True),
}
RECOMMENDED = "warm, 500 steps/round"
TRAIN_SEEDS = [0, 100, 200, 300, 400]   # as notebook 04: demonstrations 50,000 + seed
EVAL_SEEDS = range(10_000, 10_100)      # the held-out episodes every claim is evaluated on
SELECT_SEEDS = range(20_000, 20_030)    # BC's budget is chosen here: disjoint from EVAL_SEEDS
# BC at notebook 04's 16,000 labels: its training budgets. "steps": a fixed number of Adam steps on
# all the labels (batch 1024, lr 3e-3, no validation split); "bc.train defaults": batch 256, lr 1e-3,
# early stopping on a 10 % validation split's MSE (patience 20, at most 200 epochs).
BC_FAST = dict(batch_size=1024, lr=3e-3, val_fraction=0.0)
BC_BUDGETS = {
    "1,000 steps": dict(BC_FAST, n_steps=1_000),
    "3,000 steps": dict(BC_FAST, n_steps=3_000),
    "10,000 steps": dict(BC_FAST, n_steps=10_000),
    "bc.train defaults (early stopping)": dict(),
}


def to_success(kwargs: dict, demos: Transitions, pi_expert, n_rounds: int, seed: int):
    """Phase 1: evaluate after every round and find the first round with success >= 0.9.
    Phase 2: run DAgger again for exactly that many rounds WITHOUT evaluation and time it (the same
    seeds give the same data and weights), in wall-clock and CPU seconds."""
    env = gym.make("ilcourse/Reacher-v0")
    _, h = dg.train(env, pi_expert, n_rounds=n_rounds, episodes_per_round=10, beta="pure",
                    initial_data=demos, eval_episodes=100, eval_seed=10_000, seed=seed, **kwargs)
    reached = [n for n, s in zip(h["round"], h["success"]) if s >= 0.9]
    if not reached:
        return h, None, None, None
    wall, cpu = time.perf_counter(), time.process_time()
    dg.train(env, pi_expert, n_rounds=reached[0], episodes_per_round=10, beta="pure",
             initial_data=demos, eval_episodes=0, seed=seed, **kwargs)
    return h, reached[0], time.perf_counter() - wall, time.process_time() - cpu


def protocols(args) -> None:
    env = gym.make("ilcourse/Reacher-v0")
    pi_expert = expert_for(env)
    demos = Transitions.from_trajectories(rollout(env, pi_expert, 20, seed=50_000))
    print(f"ilcourse/Reacher-v0 (defaults), {len(demos)} demonstration labels, 10 episodes a round, "
          f"pure beta, evaluation on 100 episodes; torch threads = {torch.get_num_threads()}")
    print(f"{'protocol':30s} {'rounds':>6s} {'labels to 0.9':>13s} {'s to 0.9 (wall)':>15s} "
          f"{'(CPU)':>7s} {'final success':>13s}")
    chosen = {RECOMMENDED: PROTOCOLS[RECOMMENDED]} if args.quick else PROTOCOLS
    for name, kwargs in chosen.items():
        h, n, wall, cpu = to_success(kwargs, demos, pi_expert, args.rounds, args.seed)
        if n is None:
            print(f"{name:30s} {'-':>6s} {'not reached':>13s} {'-':>15s} {'-':>7s} {h['success'][-1]:13.2f}")
        else:
            print(f"{name:30s} {n:6d} {h['labels'][n - 1]:13d} {wall:15.1f} {cpu:7.1f} "
                  f"{h['success'][-1]:13.2f}")
        print(f"{'':30s} success by round: {np.round(h['success'], 2).tolist()}", flush=True)


def seeds_table(args) -> None:
    """The fast protocol from 20 demonstrations to 20,000 labels (18 rounds of 10 episodes), each
    of the 5 training seeds timed in CPU seconds on one thread (collection + training; the
    evaluation afterwards is not counted), then evaluated on the same 100 held-out episodes."""
    env = gym.make("ilcourse/Reacher-v0")
    pi_expert = expert_for(env)
    kwargs = PROTOCOLS[RECOMMENDED]
    print(f"{RECOMMENDED}, 10 episodes a round, pure beta, {args.rounds} rounds; "
          f"torch threads = {torch.get_num_threads()}")
    print(f"{'seed':>5s} {'labels':>7s} {'CPU s':>6s} {'success (100 episodes)':>23s}")
    rows = []
    for seed in TRAIN_SEEDS:
        demos = Transitions.from_trajectories(rollout(env, pi_expert, 20, seed=50_000 + seed))
        cpu = time.process_time()
        policy, h = dg.train(env, pi_expert, n_rounds=args.rounds, episodes_per_round=10, beta="pure",
                             initial_data=demos, eval_episodes=0, seed=seed, **kwargs)
        cpu = time.process_time() - cpu
        result = evaluate(env, policy, EVAL_SEEDS)
        rows.append(result.success.astype(float))
        print(f"{seed:5d} {h['labels'][-1]:7d} {cpu:6.1f} {result.success_rate:23.2f}", flush=True)
    print(f"success, {len(rows)} seeds x the same {len(EVAL_SEEDS)} episodes: {mean_ci(np.stack(rows))}")


def bc_data(env, pi_expert, seed: int) -> Transitions:
    """Notebook 04's BC data for one training seed: its 20 demonstrations and 7 x 20 more expert
    episodes on DAgger's collection seeds (seed + 1000 n, n = 1..7): 16,000 labels."""
    trajs = rollout(env, pi_expert, 20, seed=50_000 + seed)
    for n in range(1, 8):
        trajs += rollout(env, pi_expert, 20, seed=seed + 1000 * n)
    return Transitions.from_trajectories(trajs)


def bc_budget(args) -> None:
    """BC at notebook 04's 16,000 labels: each budget of BC_BUDGETS for every training seed, scored
    by closed-loop success on the SELECT_SEEDS episodes (not the evaluation episodes)."""
    env = gym.make("ilcourse/Reacher-v0")
    pi_expert = expert_for(env)
    scores = {name: [] for name in BC_BUDGETS}
    print(f"BC at 16,000 labels; success on the {len(SELECT_SEEDS)} selection episodes "
          f"{SELECT_SEEDS.start}-{SELECT_SEEDS.stop - 1}, one column per training seed")
    for seed in TRAIN_SEEDS:
        data = bc_data(env, pi_expert, seed)
        for name, kwargs in BC_BUDGETS.items():
            cpu = time.process_time()
            policy, h = bc.train(data, seed=seed, **kwargs)
            cpu = time.process_time() - cpu
            result = evaluate(env, policy, SELECT_SEEDS)
            scores[name].append(result.success.astype(float))
            print(f"  seed {seed:3d} {name:36s} {h['n_steps']:6d} steps {cpu:5.1f} s CPU  "
                  f"success {result.success_rate:.2f}", flush=True)
    print(f"{'budget':36s} success on the selection episodes ({len(TRAIN_SEEDS)} seeds)")
    for name, s in scores.items():
        print(f"{name:36s} {mean_ci(np.stack(s))}")
    best = max(scores, key=lambda name: np.mean(scores[name]))
    print(f"chosen: {best}")


# The same BC, the 5 training seeds trained together in one batched pass (ensemble.train: member m is
# seed m, on its own data, with its own initial weights and minibatches), with a copy kept at each
# budget, so the whole sweep costs one run; notebook 04 trains BC this way at the chosen budget.
ENSEMBLE_BUDGETS = (1_000, 3_000, 10_000, 20_000)


def bc_budget_ensemble(args) -> None:
    """BC_FAST's budgets for all training seeds at once: ensemble.train on the 5 seeds' datasets,
    scored on the SELECT_SEEDS episodes; the budget with the highest mean success is chosen."""
    env = gym.make("ilcourse/Reacher-v0")
    pi_expert = expert_for(env)
    datasets = [bc_data(env, pi_expert, seed) for seed in TRAIN_SEEDS]
    cpu = time.process_time()
    _, h = ensemble.train(datasets, n_steps=max(ENSEMBLE_BUDGETS), batch_size=BC_FAST["batch_size"],
                          lr=BC_FAST["lr"], seed=0, snapshots=ENSEMBLE_BUDGETS)
    cpu = time.process_time() - cpu
    print(f"ensemble BC, {len(TRAIN_SEEDS)} seeds in one pass of {max(ENSEMBLE_BUDGETS):,} steps: "
          f"{cpu:.0f} s CPU; success on the {len(SELECT_SEEDS)} selection episodes")
    scores = {}
    for n_steps in ENSEMBLE_BUDGETS:
        members = h["snapshots"][n_steps].members()
        scores[n_steps] = np.stack([evaluate(env, m, SELECT_SEEDS).success.astype(float) for m in members])
        print(f"  {n_steps:6,d} steps  {mean_ci(scores[n_steps])}  "
              f"per seed {scores[n_steps].mean(1).round(2)}", flush=True)
    print(f"chosen: {max(scores, key=lambda n: scores[n].mean()):,} steps")


# --bc-cost: the settings whose CPU cost and selection success are compared (stated before the run).
COST_BATCHES = (256, 512, 1024)
COST_SNAPSHOTS = (2_500, 5_000, 10_000, 20_000)
COST_SELECT_SEEDS = range(20_000, 20_100)  # 100 selection episodes, disjoint from EVAL_SEEDS
COST_MARGIN = 0.05  # a cheaper setting must be within this of the best (difference_ci's lower end)


def bc_cost(args) -> None:
    """BC at 16,000 labels, 5 seeds in one ensemble pass per batch size with copies at COST_SNAPSHOTS:
    training CPU seconds (pro rata of the pass) and success on COST_SELECT_SEEDS at every copy; the
    cheapest setting equivalent to the best within COST_MARGIN."""
    env = gym.make("ilcourse/Reacher-v0")
    pi_expert = expert_for(env)
    seeds, snapshots, select = TRAIN_SEEDS, COST_SNAPSHOTS, COST_SELECT_SEEDS
    if args.smoke:  # the code path only: 2 seeds, tiny budgets, 5 episodes; the numbers mean nothing
        seeds, snapshots, select = TRAIN_SEEDS[:2], (50, 100), range(20_000, 20_005)
    datasets = [bc_data(env, pi_expert, seed) for seed in seeds]
    print(f"BC at {len(datasets[0]):,} labels, {len(seeds)} seeds in one ensemble pass per batch size "
          f"(lr 3e-3); success on the {len(select)} selection episodes {select.start}-{select.stop - 1}")
    print(f"{'batch':>6s} {'steps':>7s} {'CPU s':>7s}  success on the selection episodes")
    scores, cost = {}, {}
    for batch in COST_BATCHES:
        cpu = time.process_time()
        _, h = ensemble.train(datasets, n_steps=max(snapshots), batch_size=batch, lr=BC_FAST["lr"], seed=0,
                              snapshots=snapshots)
        cpu = time.process_time() - cpu
        for n_steps in snapshots:
            cost[batch, n_steps] = cpu * n_steps / max(snapshots)  # every step costs the same: pro rata
            scores[batch, n_steps] = np.stack([evaluate(env, m, select).success.astype(float)
                                               for m in h["snapshots"][n_steps].members()])
            print(f"{batch:6d} {n_steps:7,d} {cost[batch, n_steps]:7.1f}  {mean_ci(scores[batch, n_steps])}",
                  flush=True)
    best = max(scores, key=lambda key: scores[key].mean())
    keep = [key for key in scores if difference_ci(scores[key], scores[best]).low >= -COST_MARGIN]
    chosen = min(keep, key=lambda key: cost[key])  # the best itself is always kept
    print(f"best: batch {best[0]}, {best[1]:,} steps, {mean_ci(scores[best])}")
    print(f"cheapest equivalent to it within {COST_MARGIN}: batch {chosen[0]}, {chosen[1]:,} steps "
          f"({cost[chosen]:.0f} CPU s), {mean_ci(scores[chosen])}, "
          f"difference {difference_ci(scores[chosen], scores[best])}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="only the recommended protocol")
    parser.add_argument("--seeds", action="store_true",
                        help="the recommended protocol, 5 training seeds x 100 held-out episodes")
    parser.add_argument("--bc-budget", action="store_true",
                        help="choose BC's training budget at notebook 04's 16,000 labels")
    parser.add_argument("--bc-budget-ensemble", action="store_true",
                        help="the same sweep with the 5 seeds trained in one ensemble pass")
    parser.add_argument("--bc-cost", action="store_true",
                        help="BC's training CPU against its selection success, 3 batch sizes x 4 budgets")
    parser.add_argument("--smoke", action="store_true", help="with --bc-cost: the code path only, in seconds")
    parser.add_argument("--rounds", type=int, default=18, help="DAgger rounds (18: 20,000 labels)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    if args.seeds:
        seeds_table(args)
    elif args.bc_budget:
        bc_budget(args)
    elif args.bc_budget_ensemble:
        bc_budget_ensemble(args)
    elif args.bc_cost:
        bc_cost(args)
    else:
        protocols(args)


if __name__ == "__main__":
    main()
