"""DART at equal labels on the Reacher: against BC, a fixed-noise baseline, DAgger, and over alpha.

Notebook 07b's section 2 at its settings (targets anywhere, 50 steps, success within 2 cm), with
every arm given the same 4500 expert labels per training seed (90 expert episodes), 5 training
seeds:

- ``BC``: 90 undisturbed demonstrations.
- ``fixed noise``: 90 demonstrations with a constant isotropic noise N(0, s^2 I) in the executed
  actions, labelled with the expert's clean action (as DART labels), where 2 s^2 is the average of
  DART's (alpha = 1) tr(Sigma_k) over its three rounds for the same training seed: the same average
  noise magnitude, without DART's shape or schedule. No episodes are held out (nothing is estimated).
- ``DART alpha=a``: 3 rounds of 30 demonstrations, round 1 undisturbed, then Sigma from the round
  before times a (400 gradient steps per round to estimate it; 20 % of each round held out).
- ``DAgger``: 3 rounds of 30 episodes, round 1 the expert's, every visited state labelled.

Every final dataset is fitted by the same learner (``ensemble.train``, 64-64 tanh, batch 256,
Adam 5e-3) in one batched pass, keeping copies at each budget of ``BUDGETS`` gradient steps. Each
arm's budget is the one with the highest mean closed-loop success on 100 VALIDATION episode seeds
(from 2e8), disjoint from the 100 TEST episode seeds (from 1e8) on which the results are reported:
every arm at its best under the same labels, chosen without looking at the test episodes.
Intervals: ``mean_ci`` / ``difference_ci`` (5 seeds crossed with the same 100 test episodes,
paired by episode).

The claims are read against one margin fixed before the run, ``MARGIN`` = 0.1 of success (ten
episodes in a hundred: the smallest change a class watching the 100 test episodes would call a
difference; notebook 07b states it before its experiment). "A beats B": the lower end of A - B
above +MARGIN. "A is not worse than B": the lower end above -MARGIN (non-inferiority). "A and B
are equivalent": both ends inside +-MARGIN. The last lines say which claims hold.

Usage::

    python benchmarks/bench_dart.py      # about 5 CPU minutes on one thread
"""

from __future__ import annotations

import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402

from ilcourse import collect  # noqa: E402
from ilcourse.algos import dagger, dart, ensemble  # noqa: E402
from ilcourse.data import Transitions  # noqa: E402
from ilcourse.evaluation import difference_ci, evaluate, mean_ci  # noqa: E402
from ilcourse.experts import expert_for  # noqa: E402

torch.set_num_threads(1)

TASK = collect.Task("targets anywhere", collect.REACHER, {"horizon": 50, "tolerance": 0.02})
SEEDS, ROUNDS, PER_ROUND = range(5), 3, 30
ALPHAS = (0.5, 1.0, 2.0, 4.0)
MARGIN = 0.1                      # fixed before the run (module docstring), never tuned to its numbers
BUDGETS = (1500, 3000, 6000, 12000)
TEST = collect.episode_seeds(TASK, 100, start=10**8)
VAL = collect.episode_seeds(TASK, 100, start=2 * 10**8)


def round_fit(data, seed):
    policy, _ = ensemble.train(data, n_members=1, n_steps=400, lr=5e-3, seed=seed)
    return policy.member(0)


def collect_arms():
    """Per arm, one final dataset per training seed; DART's noise traces for the fixed-noise match."""
    data = {"BC": [], "fixed noise": [], **{f"DART alpha={a:g}": [] for a in ALPHAS}, "DAgger": []}
    labels = {m: [] for m in data}
    traces = []
    for s in SEEDS:
        seed = 1000 * (s + 1)
        demos = collect.collect([TASK], ROUNDS * PER_ROUND, seed=seed)
        data["BC"].append(demos.transitions()), labels["BC"].append(demos.n_steps)
        for a in ALPHAS:
            _, hist = dart.train(TASK, n_rounds=ROUNDS, episodes_per_round=PER_ROUND, alpha=a, fit=round_fit,
                                 seed=seed)
            data[f"DART alpha={a:g}"].append(Transitions.from_trajectories(hist["trajectories"]))
            labels[f"DART alpha={a:g}"].append(hist["n_labels"][-1])
            if a == 1.0:
                traces.append(hist["noise_trace"])
        act_dim = TASK.make_env().action_space.shape[0]
        variance = float(np.mean(traces[-1])) / act_dim          # same average tr(Sigma), isotropic
        noisy = collect.collect([TASK], ROUNDS * PER_ROUND, seed=seed, noise_cov=variance)
        data["fixed noise"].append(noisy.transitions()), labels["fixed noise"].append(noisy.n_steps)
        env = TASK.make_env()
        _, hist = dagger.train(env, expert_for(env), n_rounds=ROUNDS, episodes_per_round=PER_ROUND,
                               bc_kwargs=dict(n_steps=400, lr=5e-3, val_fraction=0.0), eval_episodes=0,
                               seed=seed)
        data["DAgger"].append(hist["data"]), labels["DAgger"].append(hist["labels"][-1])
    return data, labels, traces


def main():
    t0 = time.process_time()
    data, labels, traces = collect_arms()
    arms = list(data)
    print(f"DART (alpha=1) tr(Sigma_k) per round, per seed: {np.round(traces, 4).tolist()}")
    print(f"fixed-noise variance per seed (s^2, per action dimension): "
          f"{np.round(np.mean(traces, axis=1) / 2, 4).tolist()}")
    _, hist = ensemble.train([d for m in arms for d in data[m]], n_steps=max(BUDGETS), lr=5e-3, seed=0,
                             snapshots=BUDGETS)
    n = len(SEEDS)
    val, chosen, success = {}, {}, {}
    for i, m in enumerate(arms):
        val[m] = {b: np.mean([evaluate(TASK.make_env, p, VAL).success.mean()
                              for p in hist["snapshots"][b].subset(range(n * i, n * i + n)).members()])
                  for b in BUDGETS}
        chosen[m] = max(BUDGETS, key=lambda b: val[m][b])
        members = hist["snapshots"][chosen[m]].subset(range(n * i, n * i + n)).members()
        success[m] = np.stack([evaluate(TASK.make_env, p, TEST).success for p in members]).astype(float)

    print(f"\n{'arm':16s} {'labels':>6s}  validation success at " + " / ".join(map(str, BUDGETS))
          + "   budget   test success [95 %]")
    for m in arms:
        ci = mean_ci(success[m])
        print(f"{m:16s} {np.mean(labels[m]):6.0f}  " + "  ".join(f"{val[m][b]:.2f}" for b in BUDGETS)
              + f"{chosen[m]:>16d}   {ci.estimate:.3f} [{ci.low:.3f}, {ci.high:.3f}]")
    print("\npaired differences on the test episodes [95 %]:")
    others = [f"DART alpha={a:g}" for a in ALPHAS if a != 1.0]
    pairs = [("DART alpha=1", "BC"), ("DART alpha=1", "fixed noise"), ("fixed noise", "BC"),
             ("DART alpha=1", "DAgger")] + [(o, "fixed noise") for o in others] \
        + [(o, "DART alpha=1") for o in others]
    diffs = {}
    for a, b in pairs:
        diffs[a, b] = ci = difference_ci(success[a], success[b])
        print(f"  {a:14s} - {b:14s} {ci.estimate:+.3f} [{ci.low:+.3f}, {ci.high:+.3f}]")
    print(f"\nclaims at the margin {MARGIN} (fixed before the run):")
    claims = [(f"{a} beats BC by more than {MARGIN}", diffs[a, "BC"].low > MARGIN)
              for a in ("DART alpha=1", "fixed noise")]
    d = diffs["DART alpha=1", "DAgger"]
    claims += [(f"DART is not worse than DAgger by {MARGIN} (non-inferiority)", d.low > -MARGIN),
               (f"DART and DAgger are equivalent within +-{MARGIN}", -MARGIN < d.low and d.high < MARGIN)]
    claims += [(f"{a} and {b} are equivalent within +-{MARGIN}",
                -MARGIN < diffs[a, b].low and diffs[a, b].high < MARGIN)
               for a, b in [("DART alpha=1", "fixed noise")] + [(o, "DART alpha=1") for o in others]]
    for text, holds in claims:
        print(f"  {'holds        ' if holds else 'NOT supported'}  {text}")
    print(f"\n{time.process_time() - t0:.0f} CPU s")


if __name__ == "__main__":
    main()
