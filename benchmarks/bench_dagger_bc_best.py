"""Notebook 04's DAgger against BC at its best, at equal labels, on the Reacher.

The notebook trains BC at 16,000 labels for 10,000 steps of 1,024 (its time budget). Whether that
is BC at its best is settled here. ``bench_dagger.py --bc-cost`` showed BC's success on the selection
episodes still rising at its largest budget (batch 1,024: 0.444 at 10,000 steps, 0.506 at 20,000),
so this run trains further: the same 5-seed ensemble (one batched pass, member m is seed m) with
copies at 10,000, 20,000, 40,000 and 80,000 steps. The copy BC is compared at is chosen, by a rule
stated before the run, on the 100 selection episodes 20,000-20,099 (disjoint from the evaluation
episodes): the highest selection success. DAgger runs with notebook 04's protocol exactly (7 rounds
of 20 episodes, warm start, 300 steps a round). Both arms are then evaluated on the notebook's 100
evaluation episodes 10,000-10,099, and DAgger - BC is the paired crossed interval
(``evaluation.difference_ci``).

    OMP_NUM_THREADS=1 python benchmarks/bench_dagger_bc_best.py            # ~15 CPU minutes
    OMP_NUM_THREADS=1 python benchmarks/bench_dagger_bc_best.py --smoke    # the code path, seconds

Results (2026-12-24, one thread on a loaded machine; 54 CPU s for DAgger's 5 seeds, 965 for BC to 80,000
steps)::

    BC at 10,000 steps, selection episodes: 0.444 [0.355, 0.537]
    BC at 20,000 steps, selection episodes: 0.506 [0.416, 0.595]
    BC at 40,000 steps, selection episodes: 0.504 [0.358, 0.650]
    BC at 80,000 steps, selection episodes: 0.530 [0.373, 0.682]
    chosen on the selection episodes: 80,000 steps
    evaluation episodes 10000-10099:
      DAgger                         0.906 [0.833, 0.949]
      BC at its best (80,000 steps)   0.520 [0.352, 0.684]
      BC at the notebook's 10,000 steps 0.462 [0.387, 0.539]
      DAgger - BC at its best        0.386 [0.180, 0.592]
      DAgger - BC at the notebook's  0.444 [0.368, 0.520]

BC's selection success plateaus near 0.5 from 20,000 steps on; at its best it gains about 0.06 over the
notebook's budget, and DAgger still beats it, by more than 0.18 (the notebook asserts 0.3 against the
10,000-step BC). The DAgger and 10,000-step rows equal notebook 04's printed ones.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np
import torch

from ilcourse.algos import dagger as dg
from ilcourse.algos import ensemble
from ilcourse.data import Transitions, rollout
from ilcourse.evaluation import difference_ci, evaluate, mean_ci
from ilcourse.experts import expert_for

# Notebook 04's protocol, copied from its DAgger cell.
PROTOCOL = dict(n_rounds=7, episodes_per_round=20, warm_start=True, eval_episodes=50, eval_seed=10_000,
                bc_kwargs=dict(n_steps=300, val_fraction=0.0, lr=3e-3))
TRAIN_SEEDS = [0, 100, 200, 300, 400]
EVAL_SEEDS = range(10_000, 10_100)
SELECT_SEEDS = range(20_000, 20_100)
BC_BATCH, BC_LR = 1024, 3e-3
SNAPSHOTS = (10_000, 20_000, 40_000, 80_000)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--smoke", action="store_true", help="the code path only (2 seeds, tiny budgets)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    env = gym.make("ilcourse/Reacher-v0")
    pi_expert = expert_for(env)
    seeds, snapshots, protocol = TRAIN_SEEDS, SNAPSHOTS, dict(PROTOCOL)
    eval_seeds, select_seeds = EVAL_SEEDS, SELECT_SEEDS
    if args.smoke:
        seeds, snapshots = TRAIN_SEEDS[:2], (50, 100)
        protocol.update(n_rounds=1, episodes_per_round=2, eval_episodes=2)
        eval_seeds, select_seeds = range(10_000, 10_005), range(20_000, 20_005)

    cpu = time.process_time()
    dagger_policies, bc_data = [], []
    for seed in seeds:
        demos = rollout(env, pi_expert, 20, seed=50_000 + seed)
        policy, _ = dg.train(env, pi_expert, beta="pure", initial_data=Transitions.from_trajectories(demos),
                              seed=seed, **protocol)
        dagger_policies.append(policy)
        by_expert = [t for n in range(1, protocol["n_rounds"] + 1)
                     for t in rollout(env, pi_expert, protocol["episodes_per_round"], seed=seed + 1000 * n)]
        bc_data.append(Transitions.from_trajectories(demos + by_expert))
    cpu_dagger = time.process_time() - cpu
    cpu = time.process_time()
    _, history = ensemble.train(bc_data, n_steps=max(snapshots), batch_size=BC_BATCH, lr=BC_LR, seed=0,
                                snapshots=snapshots)
    cpu_bc = time.process_time() - cpu
    print(f"{len(seeds)} seeds, {len(bc_data[0]):,} labels each arm; CPU: DAgger {cpu_dagger:.0f} s, "
          f"BC to {max(snapshots):,} steps of {BC_BATCH} {cpu_bc:.0f} s")

    def success(policies, episodes):
        return np.stack([evaluate(env, p, episodes).success.astype(float) for p in policies])

    selection = {n: success(history["snapshots"][n].members(), select_seeds) for n in snapshots}
    for n in snapshots:
        print(f"BC at {n:6,d} steps, selection episodes: {mean_ci(selection[n])}")
    best = max(snapshots, key=lambda n: selection[n].mean())  # the rule, stated before the run
    bc = success(history["snapshots"][best].members(), eval_seeds)
    dagger = success(dagger_policies, eval_seeds)
    notebook = success(history["snapshots"][min(snapshots)].members(), eval_seeds)
    print(f"chosen on the selection episodes: {best:,} steps")
    print(f"evaluation episodes {eval_seeds.start}-{eval_seeds.stop - 1}:")
    print(f"  DAgger                         {mean_ci(dagger)}")
    print(f"  BC at its best ({best:,} steps)   {mean_ci(bc)}")
    print(f"  BC at the notebook's {min(snapshots):,} steps {mean_ci(notebook)}")
    print(f"  DAgger - BC at its best        {difference_ci(dagger, bc)}")
    print(f"  DAgger - BC at the notebook's  {difference_ci(dagger, notebook)}")


if __name__ == "__main__":
    main()
