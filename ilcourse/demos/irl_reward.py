"""``ilcourse demo irl-reward``: MaxEnt IRL recovers a gridworld reward up to a constant (notebook 05)."""

from __future__ import annotations

from ilcourse.demos.registry import Result, demo, knob, positive_float, positive_int


@demo(
    "irl-reward",
    notebook="05_inverse_rl (section 5: what the data identifies)",
    help="MaxEnt IRL recovers the gridworld's reward map, up to a constant, from a soft-optimal expert "
    "(one free reward per state). Lecture settings = the notebook's: the expert's exact occupancy, "
    "rationality 20; --demos N fits N sampled demonstrations instead.",
    knobs=[knob("--demos", type=positive_int, default=None,
                help="fit N sampled demonstrations (default: the expert's exact occupancy)"),
           knob("--rationality", type=positive_float, default=20.0,
                help="the expert's inverse temperature: reward = rationality x theta_true "
                "(default %(default)s)")],
)
def irl_reward(args, progress) -> Result:
    import matplotlib.pyplot as plt
    import numpy as np

    from ilcourse import theory
    from ilcourse.algos import irl_common, maxent_irl
    from ilcourse.envs.dp import soft_optimal_policy
    from ilcourse.envs.tabular import gridworld
    from ilcourse.viz import plots

    grid = gridworld()
    r_true = grid.features @ (args.rationality * grid.theta_true)
    progress("the soft-optimal expert")
    pi_expert, _ = soft_optimal_policy(grid, r_true)
    one_hot = np.eye(grid.n_states)  # one free reward per state
    progress("MaxEnt IRL")
    if args.demos is None:
        reward, _, history = maxent_irl.train(grid, expert_policy=pi_expert, features=one_hot)
    else:
        demos = irl_common.sample_demonstrations(grid, pi_expert, args.demos, seed=args.seed)
        reward, _, history = maxent_irl.train(grid, demos, features=one_hot)
    reachable = theory.state_distributions(grid, pi_expert).sum(axis=0) > 0
    side = int(round(np.sqrt(grid.n_states)))

    def centred(r):  # rewards are identified up to a constant: compare them centred, walls blank
        return np.where(reachable, r - r[reachable].mean(), np.nan).reshape(side, side)

    with plots.style():
        fig, axes = plt.subplots(1, 2, figsize=(8, 3.6), layout="constrained")
        for ax, r, title in zip(axes, [r_true, reward], ["true reward", "MaxEnt IRL reward"]):
            image = ax.imshow(centred(r), cmap="viridis")
            ax.set(title=title + " (centred)", xlabel="column", ylabel="row")
        fig.colorbar(image, ax=axes, label="reward minus its mean (walls blank)")
    error = np.nanmax(np.abs(centred(reward) - centred(r_true)))
    source = "exact occupancy" if args.demos is None else f"{args.demos} sampled demonstrations"
    lines = [f"MaxEnt IRL from the expert's {source}: {len(history['theta'])} gradient steps, "
             f"converged {history['converged']}",
             f"largest error of the centred reward on reachable cells: {error:.2e}"]
    return Result(fig, None, lines)
