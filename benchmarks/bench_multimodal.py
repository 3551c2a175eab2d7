"""Notebook 02b's bimodal Steer task, the fuller sweep: every policy of the notebook plus the two
chunked ones of 07b's discussion (an MSE chunk predictor with ACT's temporal ensembling, and the
flow-matching policy's sampled chunks), 5 training seeds x the same 100 episodes, with intervals
and CPU seconds per arm.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_multimodal.py [--seeds 5] [--flow-steps 3000]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from ilcourse.algos import bc, chunking, flow_matching
from ilcourse.data import Transitions
from ilcourse.demos.multimodal import CHUNK, bimodal_demos, make_env, train_mixture
from ilcourse.envs.steer import mode_switches, passed_side
from ilcourse.evaluation import difference_ci, evaluate, mean_ci
from ilcourse.policies import MixtureChunkPolicy


def outcomes(env, policies, episodes):
    runs = [evaluate(env, p, episodes, keep_trajectories=True) for p in policies]
    return {"success": np.stack([r.success.astype(float) for r in runs]),
            "crash": np.array([[t.infos[-1].get("crashed", False) for t in r.trajectories]
                               for r in runs], float),
            "left": np.array([[passed_side(t) == "left" for t in r.trajectories] for r in runs], float),
            "switches": np.array([[mode_switches(t) for t in r.trajectories] for r in runs], float)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--flow-steps", type=int, default=3000)
    args = parser.parse_args()
    torch.set_num_threads(1)
    env = make_env()
    seeds, episodes = range(args.seeds), range(10_000, 10_100)
    demos = {s: bimodal_demos(env, 50, s) for s in seeds}
    arms, cpu = {}, {}

    def arm(name, build):
        start = time.process_time()
        arms[name] = outcomes(env, [build(s) for s in seeds], episodes)
        cpu[name] = time.process_time() - start

    arm("MSE", lambda s: bc.train(Transitions.from_trajectories(demos[s]), loss="mse", n_epochs=1500, lr=3e-3,
                                  val_fraction=0.1, patience=80, seed=s)[0])
    mixtures = {s: train_mixture(demos[s], seed=s) for s in seeds}
    for execute in (1, 2, 3, 4, 6):
        arm(f"mixture, execute {execute} of {CHUNK}",
            lambda s, e=execute: MixtureChunkPolicy(mixtures[s], CHUNK, 2, execute=e, seed=s))

    def mse_chunks(s):
        policy, _ = chunking.train(demos[s], CHUNK, n_members=1, n_steps=3000, lr=3e-3, seed=s)
        return chunking.ChunkedPolicy(policy.member(0), CHUNK, 2, mode="ensemble")

    arm("MSE chunks, temporal ensemble", mse_chunks)

    def flow(s):
        f, _ = flow_matching.train(chunking.chunk_targets(demos[s], CHUNK), n_steps=args.flow_steps, seed=s)
        return flow_matching.FlowChunkPolicy(f, CHUNK, 2, execute=4)

    arm("flow matching, execute 4 of 6", flow)
    for name, r in arms.items():
        print(f"{name:32s} success {mean_ci(r['success'])} | crashed {mean_ci(r['crash'])} | "
              f"left {mean_ci(r['left'])} | switches {mean_ci(r['switches'])} | {cpu[name]:.0f} s CPU")
    base = arms["MSE"]["success"]
    for name, r in arms.items():
        if name != "MSE":
            print(f"{name:32s} - MSE: {difference_ci(r['success'], base)}")


if __name__ == "__main__":
    main()
