"""``ilcourse demo coverage``: offline BC against dataset size, diversity, coverage (notebook 07a)."""

from __future__ import annotations

import argparse

from ilcourse.demos.registry import (
    EPISODES_KNOB,
    Result,
    demo,
    knob,
    positive_float,
    positive_int,
    with_default,
)


@demo(
    "coverage",
    notebook="07a_offline_imitation (sections 3-4: success vs dataset size and diversity; coverage radius)",
    help="Offline BC on the Reacher (T = 50, 2 cm tolerance, targets in the right half, demonstrations "
    "under small disturbances): success grows with the number of demonstrations at a fixed budget of "
    "gradient steps, broad data beats narrow data of the same size, and the episodes that fail are the "
    "ones that strayed far from their training states. Lecture settings: one training seed (the "
    "notebook: 5), sizes 10, 30, 100 (the notebook: 5, 10, 20, 50, 100), the notebook's 1500 gradient "
    "steps and 60-degree narrow wedge, 100 evaluation episodes.",
    knobs=[knob("--sizes", type=positive_int, nargs="+", default=[10, 30, 100], metavar="N",
                help="dataset sizes in episodes; the narrow set has the largest (default %(default)s)"),
           knob("--narrow", type=positive_float, default=60.0, metavar="DEGREES",
                help="width of the narrow dataset's wedge of targets, <= 180 (default %(default)s)"),
           knob("--steps", type=positive_int, default=1500,
                help="gradient steps per network, the same for every dataset (default %(default)s)"),
           with_default(EPISODES_KNOB, 100)],
)
def coverage(args, progress) -> Result:
    import math

    import matplotlib.pyplot as plt
    import numpy as np
    from matplotlib.ticker import NullFormatter

    from ilcourse import collect, diagnose
    from ilcourse.algos import ensemble
    from ilcourse.evaluation import difference_ci, mean_ci
    from ilcourse.viz import plots

    if args.narrow > 180:
        raise argparse.ArgumentTypeError(f"--narrow must be <= 180 degrees (the training half), "
                                         f"got {args.narrow}")
    sizes = sorted(set(args.sizes))
    half = math.radians(args.narrow) / 2
    # The notebook's settings: horizon, tolerance, disturbance variance, regions, learning rate.
    H = {"horizon": 50, "tolerance": 0.02}
    right_half = collect.TargetSector(-math.pi / 2, math.pi / 2)
    train = collect.Task("right half", collect.REACHER, H, region=right_half)
    narrow = collect.Task("narrow wedge", collect.REACHER, H, region=collect.TargetSector(-half, half))
    progress(f"collect {sizes[-1]} broad and {sizes[-1]} narrow demonstrations")
    (pool,) = collect.independent_draws([train], sizes[-1], [args.seed], noise_cov=0.05**2)
    narrow_pool = collect.independent_draws([narrow], sizes[-1], [args.seed], noise_cov=0.05**2)
    progress(f"train {len(sizes) + 1} BC networks ({args.steps} steps each, one batched pass)")
    conditions = [[pool.select(n=n)] for n in sizes] + [narrow_pool]
    policies, _ = ensemble.train_conditions(conditions, n_steps=args.steps, lr=5e-3, seed=args.seed)
    runs = {}
    for name, policy in zip([*sizes, "narrow"], policies):
        progress(f"evaluate {name}")
        runs[name] = diagnose.evaluate_members(policy, train, args.episodes, keep_trajectories=True)
    progress("coverage radius of every visited state")
    visits = diagnose.coverage_vs_failure([c[0] for c in conditions], [runs[k][0] for k in runs])
    centres, fail_by_bin = diagnose.failure_by_distance(visits["state_distance"], visits["state_failed"])
    eval_seeds = runs["narrow"][0].episode_seeds
    expert_rate = np.mean([t.is_success for t in collect.rollout_expert(train, eval_seeds)])

    rate = {k: mean_ci(diagnose.success_matrix(v)[0]) for k, v in runs.items()}
    with plots.style():
        fig, ax = plt.subplots(1, 2, figsize=(11, 4), layout="constrained")
        est = np.array([rate[n].estimate for n in sizes])
        err = [est - [rate[n].low for n in sizes], [rate[n].high for n in sizes] - est]
        ax[0].errorbar(sizes, est, yerr=err, marker="o", capsize=3, label="broad (the whole right half)")
        ax[0].errorbar([sizes[-1]], [rate["narrow"].estimate], marker="s", color="C3", capsize=3, ls="none",
                       yerr=[[rate["narrow"].estimate - rate["narrow"].low],
                             [rate["narrow"].high - rate["narrow"].estimate]],
                       label=f"narrow ({args.narrow:g} degree wedge)")
        ax[0].axhline(expert_rate, color="k", ls="--", lw=1, label="expert")
        ax[0].set(xscale="log", xlabel="demonstrations (episodes, log scale)", ylim=(0, 1.05),
                  ylabel=f"success on the right half ({args.episodes} episodes)",
                  title=f"success vs dataset size ({args.steps} steps each)")
        ax[0].legend(loc="lower right")
        ax[1].plot(centres, fail_by_bin, marker="o")
        ax[1].set(xscale="log", xlabel="distance to nearest training state r(s) (log)", ylim=(0, 1),
                  ylabel="P(episode fails | visited s)", title="failure vs coverage (deciles of r(s))")
        ax[1].xaxis.set_minor_formatter(NullFormatter())  # a narrow log range: minor labels would overlap

    ok = diagnose.success_matrix(runs[sizes[-1]]), diagnose.success_matrix(runs["narrow"])
    broad_gain = difference_ci(*ok)
    lines = [f"success ({args.episodes} held-out episodes, 95% interval over episodes; "
             f"expert {expert_rate:.2f}):"]
    lines += [f"  {str(k):>6}{' episodes' if k != 'narrow' else f' ({sizes[-1]} episodes)'}: "
              f"{r.estimate:.2f} [{r.low:.2f}, {r.high:.2f}]" for k, r in rate.items()]
    lines.append(f"broad - narrow at {sizes[-1]} episodes: {broad_gain.estimate:.2f} "
                 f"[{broad_gain.low:.2f}, {broad_gain.high:.2f}]")
    failed, far = visits["episode_failed"], visits["episode_max"] > np.median(visits["episode_max"])
    lines.append(f"failure rate of episodes that stayed near (largest r(s) <= median "
                 f"{np.median(visits['episode_max']):.2f}): {failed[~far].mean():.2f}; "
                 f"strayed far: {failed[far].mean():.2f}")

    # Replay: the narrow policy's episode that strayed furthest, against the expert from the same start.
    narrow_episodes = runs["narrow"][0]
    worst = int(np.argmax(visits["episode_max"][-len(narrow_episodes.success):]))
    expert = collect.rollout_expert(train, [int(eval_seeds[worst])])[0]
    return Result(fig, (narrow_episodes.trajectories[worst], train.make_env(), expert), lines)
