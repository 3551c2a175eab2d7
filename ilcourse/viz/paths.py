"""Paths of Steer episodes seen from above (notebook 02b): where each policy went round the obstacle."""

from __future__ import annotations

import matplotlib.pyplot as plt


def draw_paths(ax, trajectories, env, title: str = ""):
    """Agent paths from above over their layouts: obstacle a shaded disk, goal a star, a black
    cross where an episode crashed (``info["crashed"]`` on its last step). One colour a layout."""
    if not hasattr(ax, "plot"):
        raise TypeError(f"ax must be a matplotlib Axes, got {type(ax).__name__}")
    L = env.OBS_LAYOUT
    for i, t in enumerate(trajectories):
        colour = f"C{i % 10}"
        ax.plot(*t.obs[:, L["agent_xy"]].T, "-", color=colour, lw=1.5)
        ax.plot(*t.obs[0, L["goal_xy"]], "*", color=colour, ms=11)
        ax.add_patch(plt.Circle(t.obs[0, L["obstacle_xy"]], env.obstacle_radius, color=colour, alpha=0.2))
        if t.infos and t.infos[-1].get("crashed"):
            ax.plot(*t.obs[-1, L["agent_xy"]], "x", color="k", ms=9, mew=2)
    ax.set(xlim=(-1, 1), ylim=(-1, 1), aspect="equal", xlabel="x", ylabel="y", title=title)
    return ax
