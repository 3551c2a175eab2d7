"""Question 4's blind diagnostic (notebook 07a, section 5): the protocol file, and its cases at scale.

    .venv/bin/python benchmarks/bench_diagnose.py --write-protocol   (about 20 s CPU)
    .venv/bin/python benchmarks/bench_diagnose.py --check-protocol   (rebuilds it, compares)

``--write-protocol`` fixes the protocol BEFORE any test case exists: it trains REFERENCE systems
with the deployed system's recipe (100 disturbed demonstrations of the right half, 1500 BC steps)
on training seeds the notebook never uses, runs each on reference episodes of its own training
distribution (episode seeds the notebook's cases never use), computes the four per-episode
statistics of ``ilcourse.diagnose.deployment_statistics`` and writes each statistic's threshold
(the 99th percentile of its sampling distribution over the reference runs) with the recipe and
every seed range it used to ``ilcourse/protocols/q4_diagnostic.json``. The notebook only reads
that file (and prints its sha256); its cases are drawn from other seed ranges.

``--check-protocol`` rebuilds the thresholds and prints them beside the committed ones (torch's
CPU kernels are deterministic for one thread, so they agree to rounding on one machine).
"""

from __future__ import annotations

import argparse
import json
import math
import pathlib
import time

import torch

from ilcourse import collect, diagnose
from ilcourse.algos import ensemble

torch.set_num_threads(1)

# The deployed system's recipe (notebook 07a, section 3): what the reference systems are built with.
RECIPE = {
    "task": "Reacher, targets with polar angle in [-pi/2, pi/2] (the right half)",
    "env_kwargs": {"horizon": 50, "tolerance": 0.02},
    "n_demonstrations": 100,
    "demo_noise_variance": 0.05**2,
    "bc_steps": 1500,
    "lr": 5e-3,
    "hidden": [64, 64],
    "batch_size": 256,
}
# Seed ranges the protocol uses; the notebook's cases use none of them.
SEEDS = {
    "reference_training_seeds": [100, 101, 102, 103, 104],      # data seeds 1000 (s + 1): 101000 ...
    "reference_episode_start": 2 * 10**8,                       # 100 reference episodes from here
    "n_reference_episodes": 100,
    "heldout_expert_start": 6 * 10**7,                          # 50 held-out expert episodes from here
    "n_heldout_expert": 50,
    "bootstrap_seed": 0,
    "n_boot": 4000,
    "quantile": 0.99,
}
OUT = pathlib.Path(__file__).resolve().parents[1] / "ilcourse" / diagnose.PROTOCOL_PATH


def train_task() -> collect.Task:
    return collect.Task("right half", collect.REACHER, RECIPE["env_kwargs"],
                        region=collect.TargetSector(-math.pi / 2, math.pi / 2))


def build_protocol() -> dict:
    task, s = train_task(), SEEDS
    noise = RECIPE["demo_noise_variance"]
    draws = collect.independent_draws([task], RECIPE["n_demonstrations"], s["reference_training_seeds"],
                                      noise_cov=noise)
    (systems,), _ = ensemble.train_conditions([draws], n_steps=RECIPE["bc_steps"], lr=RECIPE["lr"],
                                              seed=s["reference_training_seeds"][0],
                                              hidden=tuple(RECIPE["hidden"]), batch_size=RECIPE["batch_size"])
    heldout_seeds = collect.episode_seeds(task, s["n_heldout_expert"], start=s["heldout_expert_start"])
    heldout = collect.rollout_expert(task, heldout_seeds, noise_cov=noise)
    runs = diagnose.evaluate_members(systems, task, s["n_reference_episodes"],
                                     start=s["reference_episode_start"], keep_trajectories=True)
    per_episode = []
    for member, draw, ep in zip(systems.members(), draws, runs):
        reference = diagnose.system_reference(member, draw.trajectories, draw.episode_seeds, heldout)
        per_episode.append(diagnose.deployment_statistics(task.make_env, ep.trajectories, reference))
    thresholds = diagnose.protocol_thresholds(per_episode, quantile=s["quantile"], n_boot=s["n_boot"],
                                              seed=s["bootstrap_seed"])
    return {
        "name": "07a question 4: a blind diagnostic of a deployment gap",
        "written_by": "benchmarks/bench_diagnose.py --write-protocol",
        "tests_in_order": [{"statistic": n, "per_episode": k, "names": label}
                           for n, k, label in diagnose.PROTOCOL_TESTS],
        "rule": "name the label of the first test whose statistic exceeds its threshold; "
                "'none / not one of these' when none does",
        "recipe": RECIPE,
        "seeds": s,
        "thresholds": thresholds,
        "reference_statistics_per_system": [diagnose.protocol_summary(p) for p in per_episode],
        "reference_success_per_system": [float(ep.success.mean()) for ep in runs],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument("--write-protocol", action="store_true")
    group.add_argument("--check-protocol", action="store_true")
    args = parser.parse_args()
    t0 = time.process_time()
    protocol = build_protocol()
    print(f"built in {time.process_time() - t0:.1f} s CPU")
    for name, value in protocol["thresholds"].items():
        print(f"  {name:18s} threshold {value:.4f}")
    if args.write_protocol:
        OUT.parent.mkdir(exist_ok=True)
        OUT.write_text(json.dumps(protocol, indent=2) + "\n")
        print(f"wrote {OUT}")
    else:
        committed, digest = diagnose.load_protocol()
        print(f"committed protocol sha256 {digest}")
        for name, value in protocol["thresholds"].items():
            print(f"  {name:18s} rebuilt {value:.4f}  committed {committed['thresholds'][name]:.4f}")


if __name__ == "__main__":
    main()
