"""Notebook 02b's bimodal Steer task, the fuller sweep, 5 training seeds x the same 100 episodes.

Two groups of arms, every one trained on the same demonstrations (50 layouts, each demonstrated
once round the left and once round the right):

- ``--part chunking``: the chunking comparison of 02b's going-further part. Predicting a chunk
  of 6 actions with three heads: an MSE regressor (played 4 actions a chunk, and with ACT's
  temporal ensembling), the 2-component mixture (02b, committed for 4 steps) and the
  flow-matching policy (``algos.flow_matching``, execute 4 of each sampled chunk).
- ``--part mixture``: MSE BC and the mixture played 1, 2, 3, 4 and 6 steps a draw.

``--episodes`` sets the first of the 100 episode seeds (10,000 by default, 02b's evaluation
episodes); choose a setting on other seeds (say ``--episodes 20000``), never on those.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_multimodal.py --part chunking [--seeds 5]

Prints, per arm, success, crashes into the obstacle and the share of episodes that went round on
the left (``mean_ci`` over seeds x episodes), and CPU seconds (training and evaluation).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from ilcourse.algos import bc, chunking, flow_matching, mixture_chunks
from ilcourse.data import Transitions
from ilcourse.demos.multimodal import CHUNK, EXECUTE, bimodal_demos, make_env
from ilcourse.envs.steer import mode_switches, passed_side
from ilcourse.evaluation import difference_ci, evaluate, mean_ci
from ilcourse.policies import MixtureChunkPolicy


class RecedingChunks:
    """An MSE chunk regressor played like the mixture: predict a chunk, play its first ``execute``."""

    def __init__(self, net, chunk: int, act_dim: int, execute: int):
        self.net, self.chunk, self.act_dim, self.execute = net, chunk, act_dim, execute
        self.reset()

    def reset(self) -> None:
        self.plan = []

    def __call__(self, obs):
        if not self.plan:
            seq = np.asarray(self.net(obs), np.float32).reshape(self.chunk, self.act_dim)
            self.plan = list(seq[: self.execute])
        return self.plan.pop(0)


def outcomes(env, policies, episodes):
    runs = [evaluate(env, p, episodes, keep_trajectories=True) for p in policies]
    return {"success": np.stack([r.success.astype(float) for r in runs]),
            "crash": np.array([[t.infos[-1].get("crashed", False) for t in r.trajectories]
                               for r in runs], float),
            "left": np.array([[passed_side(t) == "left" for t in r.trajectories] for r in runs], float),
            "switches": np.array([[mode_switches(t) for t in r.trajectories] for r in runs], float)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--part", choices=("chunking", "mixture"), default="chunking")
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--episodes", type=int, default=10_000, help="first episode seed (of 100)")
    parser.add_argument("--flow-steps", type=int, default=flow_matching.DEFAULT_STEPS)
    parser.add_argument("--flow-execute", type=int, default=EXECUTE)
    args = parser.parse_args()
    torch.set_num_threads(1)
    env = make_env()
    seeds, episodes = range(args.seeds), range(args.episodes, args.episodes + 100)
    demos = {s: bimodal_demos(env, 50, s) for s in seeds}
    arms, cpu = {}, {}

    def arm(name, build):
        start = time.process_time()
        arms[name] = outcomes(env, [build(s) for s in seeds], episodes)
        cpu[name] = time.process_time() - start
        r = arms[name]
        print(f"{name:36s} success {mean_ci(r['success'])} | crashed {mean_ci(r['crash'])} | "
              f"left {mean_ci(r['left'])} | {cpu[name]:.0f} s CPU", flush=True)

    start = time.process_time()
    mixtures = {s: mixture_chunks.train(demos[s], seed=s, n_steps=3000, chunk=CHUNK) for s in seeds}
    mixture_cpu = time.process_time() - start
    print(f"mixtures trained: {mixture_cpu:.0f} s CPU for {args.seeds} seeds", flush=True)
    if args.part == "mixture":
        arm("MSE", lambda s: bc.train(Transitions.from_trajectories(demos[s]), loss="mse", n_epochs=1500,
                                      lr=3e-3, val_fraction=0.1, patience=80, seed=s)[0])
        for execute in (1, 2, 3, 4, 6):
            arm(f"mixture, execute {execute} of {CHUNK}",
                lambda s, e=execute: MixtureChunkPolicy(mixtures[s], CHUNK, 2, execute=e, seed=s))
        for name, r in arms.items():
            print(f"{name:36s} mode switches per episode {mean_ci(r['switches'])}")
        return

    mse_nets = {s: chunking.train(demos[s], CHUNK, n_members=1, n_steps=3000, lr=3e-3, seed=s)[0].member(0)
                for s in seeds}
    arm(f"MSE chunks, execute {EXECUTE} of {CHUNK}", lambda s: RecedingChunks(mse_nets[s], CHUNK, 2, EXECUTE))
    arm("MSE chunks, temporal ensemble",
        lambda s: chunking.ChunkedPolicy(mse_nets[s], CHUNK, 2, mode="ensemble"))
    arm(f"mixture chunks, execute {EXECUTE} of {CHUNK}",
        lambda s: MixtureChunkPolicy(mixtures[s], CHUNK, 2, execute=EXECUTE, seed=s))

    def flow(s):
        f, _ = flow_matching.train(chunking.chunk_targets(demos[s], CHUNK), n_steps=args.flow_steps, seed=s)
        return flow_matching.FlowChunkPolicy(f, CHUNK, 2, execute=args.flow_execute)

    arm(f"flow chunks, execute {args.flow_execute} of {CHUNK}", flow)
    base = arms[f"MSE chunks, execute {EXECUTE} of {CHUNK}"]["success"]
    for name, r in arms.items():
        if not name.startswith("MSE chunks"):
            print(f"success, {name} - MSE chunks: {difference_ci(r['success'], base)}")


if __name__ == "__main__":
    main()
