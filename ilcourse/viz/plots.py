"""Plots for covariate shift: where each policy goes, how far apart, and what it costs.

Every function draws on ``ax=`` if given (else on a new figure), returns the Axes it drew on
(an array of two Axes for side-by-side panels), and uses one palette (``COLORS``) and one
style (``style()``). Nothing here needs a display: it works under the Agg backend.

    from ilcourse.viz import plots
    plots.visitation_density(expert_xy, learner_xy, bounds=((0, 1), (0, 1)))
    plots.divergence_over_time(np.arange(T + 1), plots.per_step_distance(expert, learner))
"""

from __future__ import annotations

import re
from collections.abc import Callable
from contextlib import contextmanager

import matplotlib as mpl
import matplotlib.pyplot as plt
import numpy as np
from cycler import cycler
from matplotlib.lines import Line2D
from scipy import stats
from scipy.ndimage import gaussian_filter

from ilcourse import theory
from ilcourse.envs.shapes import Shape
from ilcourse.evaluation import mean_ci
from ilcourse.stats import distribution_distance, per_step_distance
from ilcourse.utils import check_finite_array
from ilcourse.viz.scene import normalise, pad

__all__ = [
    "COLORS",
    "style",
    "visitation_density",
    "tabular_occupancy",
    "divergence_over_time",
    "learning_curves",
    "cost_vs_bound",
    "demonstration_paths",
    "replay_page",
    "distribution_distance",
    "per_step_distance",
]

# One colour per role, used by every plot (colour-blind-safe Okabe-Ito hues).
COLORS = {
    "expert": "#000000",
    "learner": "#CC79A7",
    "bc": "#D55E00",
    "dagger": "#0072B2",
    "hg_dagger": "#009E73",
    "bound": "#7F7F7F",
}
_OTHER_COLORS = ["#E69F00", "#56B4E9", "#F0E442"]  # for methods not named above
DENSITY_CMAP = "magma_r"  # light = rarely visited, dark = visited often

# The default colour cycle, set once when this module is imported (every notebook imports it), so
# that "C0", "C1", ... and unstyled lines are Okabe & Ito's colour-blind-safe hues (Okabe & Ito
# 2008; Wong 2011, Nature Methods 8:441), each paired with its own line style, so that the
# distinction survives greyscale printing and every kind of colour vision.
OKABE_ITO = ["#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000", "#F0E442"]
LINESTYLES = ["-", "--", "-.", ":", (0, (5, 1)), (0, (3, 1, 1, 1, 1, 1)), (0, (1, 3)), (0, (8, 2, 2, 2))]
mpl.rcParams["axes.prop_cycle"] = cycler(color=OKABE_ITO) + cycler(linestyle=LINESTYLES)

_RC = {
    "figure.figsize": (6.0, 4.0),
    "figure.dpi": 100,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "axes.titlesize": 12,
    "axes.labelsize": 11,
    "legend.fontsize": 9,
    "legend.frameon": False,
    "lines.linewidth": 2.0,
}


@contextmanager
def style():
    """The course's matplotlib style, as a context: ``with plots.style(): ...``.

    Every function in this module draws inside it; wrap your own plots to match them.
    """
    with mpl.rc_context(_RC):
        yield


def color_for(name: str, index: int = 0) -> str:
    """The palette colour for a role or method name ('BC', 'DAgger', 'hg-dagger', ...)."""
    key = name.lower().replace("-", "_").replace(" ", "_")
    return COLORS.get(key, _OTHER_COLORS[index % len(_OTHER_COLORS)])


def _axes(ax, ncols: int = 1):
    """Use the caller's Axes (one, or a pair for two panels) or make a new figure."""
    if ax is None:
        width = 6.0 if ncols == 1 else 10.0
        _, ax = plt.subplots(1, ncols, figsize=(width, 4.0), layout="constrained")
        return ax
    if ncols > 1:
        ax = np.asarray(ax, dtype=object).ravel()
        if len(ax) != ncols:
            raise ValueError(f"ax must be a sequence of {ncols} Axes, got {len(ax)}")
    return ax


def _vector(name: str, value, length: int | None = None) -> np.ndarray:
    arr = check_finite_array(name, value)
    if arr.ndim != 1 or (length is not None and len(arr) != length):
        want = f"({length},)" if length is not None else "(N,)"
        raise ValueError(f"{name} must have shape {want}, got shape {arr.shape}")
    return arr


# ---------------------------------------------------------------------------------------------
# 1. Where do the expert and the learner go? (continuous states)
# ---------------------------------------------------------------------------------------------


def _points(name: str, xy) -> np.ndarray:
    arr = check_finite_array(name, xy)
    if arr.ndim != 2 or arr.shape[1] != 2 or len(arr) == 0:
        raise ValueError(f"{name} must have shape (N, 2) of x, y positions, got shape {arr.shape}")
    return arr


def _mass_levels(density: np.ndarray, masses=(0.9, 0.5)) -> np.ndarray:
    """Density levels whose super-level sets {density >= level} hold ``masses`` of the visits."""
    values = np.sort(density.ravel())[::-1]
    cumulative = np.cumsum(values) / values.sum()
    return np.array([values[np.searchsorted(cumulative, m)] for m in masses])


def visitation_density(
    expert_xy,
    learner_xy,
    *,
    bounds=None,
    mode: str = "side_by_side",
    bins: int = 40,
    ax=None,
    labels=("expert", "learner"),
    xlabel: str = "x",
    ylabel: str = "y",
    title: str | None = None,
):
    """State-visitation densities d_expert(x, y) and d_learner(x, y) from visited positions.

    Each density is a 2-D histogram normalised to sum to 1 (the fraction of visits per cell),
    so the two are on one scale: expert data only covers where the expert went, and
    covariate shift shows up as learner mass outside it.

    Args:
        expert_xy, learner_xy: (N, 2) and (M, 2) positions (box xy for PushBox, fingertip xy
            for Reacher), e.g. ``np.concatenate([traj.obs[:, :2] for traj in trajs])``.
        bounds: ``((x_min, x_max), (y_min, y_max))``; default: the range of all the points.
        mode: ``'side_by_side'``: two heatmaps with a shared colour scale (needs two Axes);
            ``'overlay'``: on one Axes, for each policy the contours of the smallest regions
            holding 50% and 90% of its visits (histograms blurred by one cell).
        bins: cells per axis.
        ax: one Axes for ``'overlay'``, a pair of Axes for ``'side_by_side'``.
        labels: the names of the two policies (their colours come from ``COLORS``).

    Returns:
        The Axes (``'overlay'``) or an array of two Axes (``'side_by_side'``).
    """
    expert_xy = _points("expert_xy", expert_xy)
    learner_xy = _points("learner_xy", learner_xy)
    if mode not in ("side_by_side", "overlay"):
        raise ValueError(f"mode must be 'side_by_side' or 'overlay', got {mode!r}")
    if not isinstance(bins, (int, np.integer)) or bins < 2:
        raise ValueError(f"bins must be an int >= 2, got {bins!r}")
    if bounds is None:
        both = np.concatenate([expert_xy, learner_xy])
        bounds = tuple(zip(both.min(axis=0), both.max(axis=0)))
    bounds = check_finite_array("bounds", bounds)
    if bounds.shape != (2, 2) or np.any(bounds[:, 0] >= bounds[:, 1]):
        raise ValueError(
            f"bounds must be ((x_min, x_max), (y_min, y_max)) with min < max, got {bounds.tolist()}"
        )

    def density(xy):  # fraction of visits in each cell, transposed so rows are y (image order)
        counts, x_edges, y_edges = np.histogram2d(xy[:, 0], xy[:, 1], bins=bins, range=bounds)
        return counts.T / len(xy), x_edges, y_edges

    (d_expert, xe, ye), (d_learner, _, _) = density(expert_xy), density(learner_xy)
    panels = ((expert_xy, d_expert, labels[0]), (learner_xy, d_learner, labels[1]))
    title = title or "State visitation: expert vs learner"

    with style():
        if mode == "side_by_side":
            axes = _axes(ax, ncols=2)
            norm = mpl.colors.Normalize(vmin=0.0, vmax=max(d_expert.max(), d_learner.max()))
            for a, (xy, d, name) in zip(axes, panels):
                # Masking empty cells leaves them white: "never visited" stands out.
                mesh = a.pcolormesh(xe, ye, np.ma.masked_equal(d, 0), cmap=DENSITY_CMAP, norm=norm)
                a.set(xlabel=xlabel, ylabel=ylabel, aspect="equal")
                a.set_title(f"{name} ({len(xy)} states)", color=color_for(name))
                a.grid(False)
            axes[0].figure.colorbar(mesh, ax=list(axes), label="fraction of visits per cell")
            axes[0].figure.suptitle(title)
            return axes

        ax = _axes(ax)
        centres_x, centres_y = (xe[:-1] + xe[1:]) / 2, (ye[:-1] + ye[1:]) / 2
        handles = []
        for i, (_, d, name) in enumerate(panels):
            # Raw histograms give ragged contours; a one-cell blur makes the shapes readable.
            smooth = gaussian_filter(d, sigma=1.0)
            ax.contour(centres_x, centres_y, smooth, levels=np.unique(_mass_levels(smooth)),
                       colors=color_for(name, i), linestyles=["--", "-"], linewidths=1.5)
            handles.append(Line2D([], [], color=color_for(name, i), label=name))
        ax.set(xlabel=xlabel, ylabel=ylabel, title=title, aspect="equal",
               xlim=bounds[0], ylim=bounds[1])
        ax.legend(handles=handles, title="regions holding 90% (--) / 50% (-) of visits")
        return ax


# ---------------------------------------------------------------------------------------------
# 2. Where do they go on a tabular MDP? (exact occupancies)
# ---------------------------------------------------------------------------------------------


def _occupancy(name: str, d) -> np.ndarray:
    d = check_finite_array(name, d)
    if d.ndim != 1:
        raise ValueError(f"{name} must have shape (S,), got shape {d.shape}")
    if np.any(d < -1e-12) or not np.isclose(d.sum(), 1.0, atol=1e-6):
        raise ValueError(
            f"{name} must be a distribution over states (entries >= 0 summing to 1), "
            f"got min {d.min():.3g} and sum {d.sum():.6g}"
        )
    return d


def tabular_occupancy(
    d_expert,
    d_learner,
    shape: tuple[int, int] | None = None,
    *,
    ax=None,
    labels=("expert", "learner"),
    title: str | None = None,
):
    """State occupancies d_expert(s) and d_learner(s) of a tabular MDP, and their TV distance.

    The title reports TV(d_expert, d_learner) = 1/2 sum_s |d_expert(s) - d_learner(s)|, the
    quantity in the T^2 epsilon * TV term of the behaviour-cloning bound.

    Args:
        d_expert, d_learner: (S,) distributions over states (entries >= 0 summing to 1).
        shape: ``None`` for a chain: bars side by side, one pair per state. ``(rows, cols)``
            for a gridworld: two heatmaps with a shared colour scale, state s drawn at
            (row, col) = divmod(s, cols) (row-major, as ``np.reshape``).
        ax: one Axes for a chain, a pair of Axes for a gridworld.

    Returns:
        The Axes (chain) or an array of two Axes (gridworld).
    """
    d_expert = _occupancy("d_expert", d_expert)
    d_learner = _occupancy("d_learner", d_learner)
    if d_learner.shape != d_expert.shape:
        raise ValueError(
            f"d_learner must have shape {d_expert.shape} like d_expert, got {d_learner.shape}"
        )
    n_states = len(d_expert)
    tv = 0.5 * np.abs(d_expert - d_learner).sum()
    title = title or f"State occupancy, TV(d_expert, d_learner) = {tv:.3f}"

    with style():
        if shape is None:
            ax = _axes(ax)
            s, width = np.arange(n_states), 0.4
            for offset, d, name in ((-0.2, d_expert, labels[0]), (0.2, d_learner, labels[1])):
                ax.bar(s + offset, d, width, color=color_for(name), label=name)
            ax.set(xlabel="state s", ylabel="occupancy d(s)", title=title)
            if n_states <= 20:  # one tick per state while they still fit
                ax.set_xticks(s)
            ax.set_xlim(-0.6, n_states - 0.4)
            ax.legend()
            return ax

        if (len(shape) != 2 or any(not isinstance(n, (int, np.integer)) or n < 1 for n in shape)
                or shape[0] * shape[1] != n_states):
            raise ValueError(
                f"shape must be (rows, cols) with rows * cols = {n_states} states, got {shape!r}"
            )
        axes = _axes(ax, ncols=2)
        vmax = max(d_expert.max(), d_learner.max())
        for a, d, name in zip(axes, (d_expert, d_learner), labels):
            image = a.imshow(d.reshape(shape), cmap=DENSITY_CMAP, vmin=0.0, vmax=vmax)
            a.set(xlabel="column", ylabel="row")
            for axis in (a.xaxis, a.yaxis):  # ticks on whole cells only
                axis.set_major_locator(mpl.ticker.MaxNLocator(integer=True))
            a.set_title(name, color=color_for(name))
            a.grid(False)
        axes[0].figure.colorbar(image, ax=list(axes), label="occupancy d(s)")
        axes[0].figure.suptitle(title)
        return axes


# ---------------------------------------------------------------------------------------------
# 3. How far apart are they at each step?
# ---------------------------------------------------------------------------------------------


def divergence_over_time(
    t,
    distance,
    *,
    ax=None,
    label: str = "learner",
    band=None,
    color: str | None = None,
    ylabel: str = r"distance($d_{expert}^t$, $d_{learner}^t$)",
    title: str = "Covariate shift: the learner drifts away from the expert's states",
):
    """Per-step distance between the state distributions at step t, e.g. the exact
    TV(d_expert^t, d_learner^t) on a tabular MDP or ``per_step_distance(...)`` on a continuous
    task. Call it once per learner on the same ``ax`` to compare (BC grows, DAgger stays low).

    Args:
        t: (T,) time steps.
        distance: (T,) distance at each step.
        label: legend entry; also picks the colour from ``COLORS`` ('BC', 'DAgger', ...).
        band: optional spread drawn around the curve: a (T,) half-width (distance +- band,
            e.g. the std over seeds) or a pair ``(lower, upper)`` of (T,) arrays.
        color: overrides the palette colour.
    """
    t = _vector("t", t)
    distance = _vector("distance", distance, len(t))
    with style():
        ax = _axes(ax)
        # a name outside the palette takes the next free colour, so repeated calls stay distinct
        color = color or color_for(label, len(ax.get_lines()))
        ax.plot(t, distance, color=color, label=label)
        if band is not None:
            if isinstance(band, tuple) and len(band) == 2:
                lower = _vector("band[0]", band[0], len(t))
                upper = _vector("band[1]", band[1], len(t))
            else:
                half = _vector("band", band, len(t))
                lower, upper = distance - half, distance + half
            ax.fill_between(t, lower, upper, color=color, alpha=0.2, linewidth=0)
        ax.set(xlabel="time step t", ylabel=ylabel, title=title)
        ax.legend()
        return ax


# ---------------------------------------------------------------------------------------------
# 4. How well does each method learn? (over seeds)
# ---------------------------------------------------------------------------------------------


def learning_curves(
    x,
    ys_by_method: dict,
    *,
    ax=None,
    expert: float | None = None,
    baseline: float | None = None,
    baseline_label: str = "baseline",
    band: str = "ci95",
    bounds: tuple[float, float] | None = None,
    xlabel: str = "iteration",
    ylabel: str = "return",
    title: str = "Learning curves",
):
    """Mean over seeds of each method's curve, with a band, and flat expert/baseline lines.

    Args:
        x: (K,) x values (iterations, number of demonstrations, ...).
        ys_by_method: ``{'BC': ys, 'DAgger': ys, ...}`` with ys of shape (n_seeds, K) (or (K,)
            for a single seed, drawn without a band).
        expert, baseline: optional values drawn as horizontal lines (e.g. J(pi_expert) and a
            random policy's return).
        band: ``'ci95'``: mean +- t_{0.975, n-1} * std / sqrt(n), a 95% confidence interval
            for the mean (Student t); ``'std'``: mean +- one standard deviation over seeds.
            The legend says which.
        bounds: ``(lo, hi)`` when the values are known to lie in that range (success rates:
            ``(0, 1)``): the ci95 band is then ``evaluation.mean_ci(..., bounds=bounds)`` at each x,
            formed on the logit scale, so it stays inside the range (a plain t band of rates near 1
            runs past 1).
    """
    x = _vector("x", x)
    if not isinstance(ys_by_method, dict) or not ys_by_method:
        raise ValueError(f"ys_by_method must be a non-empty dict {{method: ys}}, got "
                         f"{type(ys_by_method).__name__}")
    if band not in ("ci95", "std"):
        raise ValueError(f"band must be 'ci95' or 'std', got {band!r}")
    with style():
        ax = _axes(ax)
        for i, (method, ys) in enumerate(ys_by_method.items()):
            ys = check_finite_array(f"ys_by_method[{method!r}]", ys)
            ys = ys[None, :] if ys.ndim == 1 else ys
            if ys.ndim != 2 or ys.shape[1] != len(x):
                raise ValueError(f"ys_by_method[{method!r}] must have shape (n_seeds, {len(x)}), "
                                 f"got shape {ys.shape}")
            n_seeds, color = len(ys), color_for(method, i)
            mean = ys.mean(axis=0)
            if n_seeds == 1:
                ax.plot(x, mean, color=color, label=f"{method} (1 seed)")
                continue
            spread = ys.std(axis=0, ddof=1)
            low, high = mean - spread, mean + spread
            if band == "ci95":
                spread = stats.t.ppf(0.975, n_seeds - 1) * spread / np.sqrt(n_seeds)
                low, high = mean - spread, mean + spread
            if band == "ci95" and bounds is not None:
                intervals = [mean_ci(ys[:, k], bounds=bounds) for k in range(ys.shape[1])]
                low, high = np.array([c.low for c in intervals]), np.array([c.high for c in intervals])
            band_name = "95% CI" if band == "ci95" else "std"
            ax.plot(x, mean, color=color, label=f"{method} (mean ± {band_name}, {n_seeds} seeds)")
            ax.fill_between(x, low, high, color=color, alpha=0.2, linewidth=0)
        for value, name, ls in ((expert, "expert", "--"), (baseline, baseline_label, ":")):
            if value is not None:
                ax.axhline(float(value), color=COLORS["expert" if name == "expert" else "bound"],
                           linestyle=ls, linewidth=1.5, label=name)
        ax.set(xlabel=xlabel, ylabel=ylabel, title=title)
        ax.legend()
        return ax


# ---------------------------------------------------------------------------------------------
# 5. Does the cost grow like T * eps or like T^2 * eps?
# ---------------------------------------------------------------------------------------------

# The bounds themselves live in ilcourse.theory, next to the theorems they come from.
BOUNDS: dict[str, tuple[Callable[..., np.ndarray], str]] = {
    "T*eps": (theory.dagger_bound, r"$uT\epsilon$ at $u = 1$ (DAgger, linear)"),
    "T^2*eps": (theory.bc_bound, r"$T^2\epsilon$ (behaviour cloning, quadratic)"),
}


def cost_vs_bound(
    T,
    J,
    epsilon,
    bounds=("T*eps", "T^2*eps"),
    loglog: bool = True,
    *,
    ax=None,
    label: str = "measured cost",
    fit_slope: bool = True,
    color: str | None = None,
    title: str = "Cost against the horizon T",
):
    """Measured cost J(T) next to the bounds T * epsilon and T^2 * epsilon (Ross & Bagnell).

    On log-log axes a power law J = c T^p is a straight line of slope p: the bounds have
    slopes 1 and 2 (``theory.dagger_bound`` with u = 1 and ``theory.bc_bound``), and a
    least-squares fit of log J on log T (``theory.fit_exponent``, over J > 0) gives the measured
    p, drawn dotted and named in the legend.

    Args:
        T: (K,) horizons, > 0.
        J: (K,) measured cost at each horizon, e.g. J(pi_learner) - J(pi_expert) in the cost
            convention, or the expected number of mistakes.
        epsilon: the per-step error, a number or a (K,) array (one measured per horizon).
        bounds: which bounds to draw, from ``'T*eps'`` and ``'T^2*eps'``.
        loglog: log scale on both axes.
        label: legend entry of the measured curve; also picks its colour from ``COLORS``.
    """
    T = _vector("T", T)
    J = _vector("J", J, len(T))
    if np.any(T <= 0):
        raise ValueError(f"T must be > 0, got {T.tolist()}")
    eps = check_finite_array("epsilon", epsilon)
    if eps.shape not in ((), T.shape) or np.any(eps < 0):
        raise ValueError(f"epsilon must be a number >= 0 or shape {T.shape}, got {eps!r}")
    bounds = (bounds,) if isinstance(bounds, str) else tuple(bounds)
    for name in bounds:
        if name not in BOUNDS:
            raise ValueError(f"bounds must name entries of {tuple(BOUNDS)}, got {name!r}")
    color = color or color_for(label)

    with style():
        ax = _axes(ax)
        ax.plot(T, J, "o-", color=color, label=label)
        for name, linestyle in zip(bounds, ("--", "-.")):
            bound, text = BOUNDS[name]
            ax.plot(T, bound(T, eps), linestyle, color=COLORS["bound"], label=text)
        positive = J > 0  # log J needs J > 0
        if fit_slope and len(np.unique(T[positive])) >= 2:
            T_fit, J_fit = T[positive], J[positive]
            slope = theory.fit_exponent(T_fit, J_fit)
            # The least-squares line passes through the mean of (log T, log J).
            log_fit = np.log(J_fit).mean() + slope * (np.log(T) - np.log(T_fit).mean())
            ax.plot(T, np.exp(log_fit), ":", color=color, linewidth=1.5,
                    label=rf"fit: $J \propto T^{{{slope:.2f}}}$")
        if loglog:
            ax.set(xscale="log", yscale="log")
        ax.set(xlabel="horizon T", ylabel="cost J", title=title)
        ax.legend()
        return ax


# ---------------------------------------------------------------------------------------------
# 6. What the experts do: demonstration paths on PushBox and Reacher (notebook 01)
# ---------------------------------------------------------------------------------------------


def demonstration_paths(trajectories, obs_layout: dict, *, ax=None, title: str = "",
                        obstacle_radius: float | None = None):
    """Draw episodes from above, reading positions through the task's ``OBS_LAYOUT``.

    - PushBox (``box_xy`` in the layout): the agent's path dotted, the box's path solid, the goal
      a star, and the obstacle (when its flag is set) a translucent disk of ``obstacle_radius``
      (default: the task's constant ``PushBoxEnv.obstacle_radius``).
    - Reacher (``fingertip_minus_target`` in the layout): the fingertip's path, target +
      (fingertip - target), solid, the target a cross, and the arm's reach 0.21 m dashed.

    One colour per episode. Returns the Axes.
    """
    if not isinstance(obs_layout, dict):
        raise TypeError(f"obs_layout must be a dict of slices (env.unwrapped.OBS_LAYOUT), got "
                        f"{type(obs_layout).__name__}")
    if not trajectories:
        raise ValueError("trajectories must be a non-empty list of Trajectory, got an empty one")
    L = obs_layout
    with style():
        ax = _axes(ax)
        if "box_xy" in L:
            if obstacle_radius is None:
                from ilcourse.envs.pushbox import PushBoxEnv  # here: only PushBox plots need pymunk

                obstacle_radius = PushBoxEnv.obstacle_radius
            for i, traj in enumerate(trajectories):
                o, colour = traj.obs, f"C{i % 10}"
                ax.plot(*o[:, L["agent_xy"]].T, ":", color=colour, lw=1)
                ax.plot(*o[:, L["box_xy"]].T, "-", color=colour, lw=2)
                ax.plot(*o[0, L["goal_xy"]], "*", color=colour, ms=12)
                if o[0, L["obstacle_flag"]][0] > 0.5:
                    ax.add_patch(plt.Circle(o[0, L["obstacle_xy"]], obstacle_radius, color=colour,
                                            alpha=0.25))
            handles = [Line2D([], [], color="k", ls=":", lw=1, label="agent path"),
                       Line2D([], [], color="k", label="box path"),
                       Line2D([], [], color="k", marker="*", ls="none", label="goal")]
            ax.set(xlim=(-1, 1), ylim=(-1, 1), xlabel="x", ylabel="y")
        elif "fingertip_minus_target" in L:
            for i, traj in enumerate(trajectories):
                o, colour = traj.obs, f"C{i % 10}"
                fingertip = o[:, L["target"]] + o[:, L["fingertip_minus_target"]]
                ax.plot(*fingertip.T, color=colour, lw=1.5)
                ax.plot(*o[0, L["target"]], "x", color=colour, ms=10, mew=2)
            ax.add_patch(plt.Circle((0, 0), 0.21, fill=False, ls="--", color="grey"))
            handles = [Line2D([], [], color="k", label="fingertip path"),
                       Line2D([], [], color="k", marker="x", ls="none", label="target")]
            ax.set(xlim=(-0.23, 0.23), ylim=(-0.23, 0.23), xlabel="x (m)", ylabel="y (m)")
        else:
            raise ValueError(f"obs_layout must be PushBox's (with 'box_xy') or Reacher's (with "
                             f"'fingertip_minus_target'), got keys {sorted(L)}")
        ax.set(aspect="equal", title=title)
        ax.legend(handles=handles, loc="lower left")
        return ax


# ---------------------------------------------------------------------------------------------
# 7. A replay seen from above: the shapes of ilcourse.viz.scene, animated (replay's fallback)
# ---------------------------------------------------------------------------------------------


def _footprint(shape: Shape, T: np.ndarray):
    """The shape seen from above, as a matplotlib patch (top-down projection onto z = 0)."""
    from matplotlib.patches import Circle, Patch, Polygon

    kw = dict(facecolor=shape.rgba[:3], alpha=shape.rgba[3], edgecolor="none")
    p, R = T[:3, 3], T[:3, :3]
    if shape.kind == "sphere":
        return [Circle((p[0], p[1]), shape.size[0], **kw)]
    if shape.kind == "box":
        hx, hy, _ = shape.size
        corners = [
            (p + R @ [sx * hx, sy * hy, 0])[:2] for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))
        ]
        return [Polygon(corners, closed=True, **kw)]
    r, half = shape.size
    axis = R[:, 2]
    if abs(axis[2]) > 0.9:  # standing up: a disk
        return [Circle((p[0], p[1]), r, **kw)]
    a, b = (p + half * axis)[:2], (p - half * axis)[:2]
    d = (a - b) / max(np.linalg.norm(a - b), 1e-12)
    n = np.array([-d[1], d[0]]) * r
    patches: list[Patch] = [Polygon([a + n, b + n, b - n, a - n], closed=True, **kw)]
    if shape.kind == "capsule":
        patches += [Circle((a[0], a[1]), r, **kw), Circle((b[0], b[1]), r, **kw)]
    return patches


_ICONS = {
    "fa-minus": "&minus;",
    "fa-plus": "+",
    "fa-fast-backward": "|&#9664;&#9664;",
    "fa-step-backward": "|&#9664;",
    "fa-play fa-flip-horizontal": "&#9664;",
    "fa-pause": "||",
    "fa-play": "&#9654;",
    "fa-step-forward": "&#9654;|",
    "fa-fast-forward": "&#9654;&#9654;|",
}


def replay_page(shapes: list[Shape], n_frames: int, fps: float, max_frames: int = 50) -> str:
    """A replay's scene seen from above (``shapes`` named by role, ``ilcourse.viz.scene.roles``),
    animated with FuncAnimation and saved as one self-contained JS-HTML page.

    What ``ilcourse.viz.replay.replay(..., backend="matplotlib")`` shows, and its fallback when
    meshcat is missing. At most ``max_frames`` frames (every k-th), which keeps the page small.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.animation import FuncAnimation

    stride = max(1, int(np.ceil(n_frames / max_frames)))  # few frames keep the page small
    frames = list(range(0, n_frames, stride))
    order = sorted(shapes, key=lambda s: s.poses[0, 2, 3])  # low things first (the floor)
    T_view = np.linalg.inv(normalise(shapes))
    centre, radius = T_view[:2, 3], T_view[0, 0]

    fig, ax = plt.subplots(figsize=(4, 4), dpi=72)
    ax.set_xlim(centre[0] - radius, centre[0] + radius)
    ax.set_ylim(centre[1] - radius, centre[1] + radius)
    ax.set_aspect("equal")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.locator_params(nbins=4)  # few tick labels: text is most of the drawing time
    still = [s for s in order if len(s.poses) == 1]
    moving = [(i, s, pad(s.poses, n_frames)) for i, s in enumerate(order) if len(s.poses) > 1]
    for s in still:  # drawn once; z-order keeps low things below
        for patch in _footprint(s, s.poses[0]):
            patch.set_zorder(order.index(s))
            ax.add_patch(patch)
    drawn: list = []  # the moving shapes' patches of the frame on screen

    def draw(f):
        while drawn:
            drawn.pop().remove()
        for i, s, poses in moving:
            for patch in _footprint(s, poses[f]):
                patch.set_zorder(i)
                drawn.append(ax.add_patch(patch))
        ax.set_title(f"frame {f}   (learner solid, expert ghost)", fontsize=9)

    anim = FuncAnimation(fig, draw, frames=frames, interval=1000 * stride / fps)
    body = anim.to_jshtml(default_mode="loop")
    plt.close(fig)
    # to_jshtml links its button icons from a CDN: drop the link, use plain text symbols, so
    # the page fetches nothing from the network.
    body = re.sub(r"<link[^>]*font-awesome[^>]*>", "", body)
    for icon, text in _ICONS.items():
        body = body.replace(f'<i class="fa {icon}"></i>', text)
    return (
        '<!DOCTYPE html>\n<html><head><meta charset="utf-8"><title>ilcourse replay</title>'
        f"</head><body>\n{body}\n</body></html>\n"
    )
