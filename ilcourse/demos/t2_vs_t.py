"""``ilcourse demo t2-vs-t``: the exact T^2 vs T plot of BC's cost on two tabular chains (notebook 03)."""

from __future__ import annotations

import argparse
from collections.abc import Callable

from ilcourse.demos.registry import HORIZON_KNOB, Result, demo, knob, probability, with_default


@demo(
    "t2-vs-t",
    notebook="03_compounding_errors (section 4)",
    help="The exact T^2 vs T plot: BC's cost on the cliff chain grows like T^2 epsilon, on the "
    "self-correcting chain like T epsilon (exact DP, no sampling). Lecture settings = the notebook's: "
    "epsilon 0.001, horizons 10 .. 200.",
    knobs=[with_default(HORIZON_KNOB, 200),
           knob("--epsilon", type=probability, default=1e-3,
                help="BC's per-step error on the expert's states (default %(default)s)")],
)
def t2_vs_t(args, progress) -> Result:
    import matplotlib.pyplot as plt
    import numpy as np

    from ilcourse import theory
    from ilcourse.envs.dp import optimal_expert
    from ilcourse.envs.tabular import TabularMDP, cliff_chain, self_correcting_chain
    from ilcourse.theory import imitate_with_error
    from ilcourse.viz import plots

    if args.horizon < 2:
        raise argparse.ArgumentTypeError(f"--horizon must be >= 2 for a slope, got {args.horizon}")
    # The notebook's horizons 10, 20, 50, 100, 200 scaled to end at --horizon.
    horizons = np.unique(np.maximum(2, np.round(np.array([0.05, 0.1, 0.25, 0.5, 1.0]) * args.horizon)))
    horizons = horizons.astype(int)
    chains: dict[str, Callable[[int], TabularMDP]] = {"cliff": cliff_chain,
                                                      "self-correcting": self_correcting_chain}
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), layout="constrained", sharey=True)
    lines = []
    for ax, (name, make_chain) in zip(axes, chains.items()):
        terms = []
        for T in horizons:
            progress(f"{name} chain, T = {T}")
            mdp = make_chain(int(T))
            pi_expert = optimal_expert(mdp)
            pi_bc = imitate_with_error(mdp, pi_expert, args.epsilon, theory.visited_states(mdp, pi_expert))
            terms.append(theory.bc_gap_decomposition(mdp, pi_bc, pi_expert))
        gap = np.array([r["gap"] for r in terms])
        eps = np.array([r["epsilon"] for r in terms])
        plots.cost_vs_bound(horizons, gap, eps, ax=ax, label="BC",
                            title=f"{name} chain, $\\epsilon$ = {args.epsilon:g}")
        ax.set_ylabel(r"$J(\pi_{BC}) - J(\pi^*)$  (exact)")
        lines.append(f"{name:>15}: J - J* = {np.array2string(gap, precision=4)} at T = {horizons.tolist()}, "
                     f"fitted exponent {theory.fit_exponent(horizons, gap):.2f}")
    return Result(fig, None, lines)
