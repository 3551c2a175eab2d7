"""ilcourse.viz.plots and ilcourse.stats: what each plot draws, and the shift estimators."""

import matplotlib

matplotlib.use("Agg")  # no display: every plot must work headless

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
import scipy.stats  # noqa: E402
from matplotlib.collections import PolyCollection, QuadMesh  # noqa: E402
from matplotlib.contour import ContourSet  # noqa: E402

from ilcourse.data import Trajectory  # noqa: E402
from ilcourse.evaluation import mean_ci  # noqa: E402
from ilcourse.stats import distribution_distance, median_bandwidth, per_step_distance  # noqa: E402,E501
from ilcourse.viz import plots  # noqa: E402


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def gaussian(n, mean, seed, d=2):
    return np.random.default_rng(seed).normal(size=(n, d)) + mean


def legend_texts(ax):
    return [t.get_text() for t in ax.get_legend().get_texts()]


# ---------------------------------------------------------------- palette and style
def test_palette_names_every_role():
    assert set(plots.COLORS) == {"expert", "learner", "bc", "dagger", "hg_dagger", "bound"}
    assert len(set(plots.COLORS.values())) == len(plots.COLORS)  # roles are told apart
    assert plots.color_for("HG-DAgger") == plots.COLORS["hg_dagger"]
    assert plots.color_for("BC") == plots.COLORS["bc"]


def test_style_is_a_context_that_restores_rcparams():
    before = matplotlib.rcParams["axes.spines.top"]
    with plots.style():
        assert matplotlib.rcParams["axes.spines.top"] is False
    assert matplotlib.rcParams["axes.spines.top"] == before


# ---------------------------------------------------------------- 1. visitation_density
def test_visitation_side_by_side_shares_one_colour_scale():
    expert, learner = gaussian(500, 0.0, seed=0), gaussian(300, 1.0, seed=1)
    axes = plots.visitation_density(expert, learner, bounds=((-4, 5), (-4, 5)), bins=30)
    assert len(axes) == 2
    meshes = [a.collections[0] for a in axes]
    assert all(isinstance(m, QuadMesh) and len(a.collections) == 1 for m, a in zip(meshes, axes))
    # Each panel is a distribution over cells (all points fall inside bounds) ...
    assert [m.get_array().sum() for m in meshes] == pytest.approx([1.0, 1.0])
    # ... drawn with one shared norm, whose top is the densest cell of either panel.
    assert meshes[0].norm is meshes[1].norm
    assert meshes[0].norm.vmax == max(m.get_array().max() for m in meshes)
    assert [a.get_xlabel() for a in axes] == ["x", "x"] and axes[0].get_ylabel() == "y"
    assert axes[0].get_title() == "expert (500 states)"
    assert axes[1].get_title() == "learner (300 states)"
    assert len(axes[0].figure.axes) == 3  # the two panels and one shared colour bar


def test_visitation_overlay_draws_two_contour_sets_on_one_axes(tmp_path):
    fig, ax = plt.subplots()
    out = plots.visitation_density(gaussian(400, 0.0, 0), gaussian(400, 2.0, 1), ax=ax,
                                   mode="overlay", xlabel="box x [m]", ylabel="box y [m]")
    assert out is ax
    contours = [c for c in ax.collections if isinstance(c, ContourSet)]
    assert len(contours) == 2 and len(ax.lines) == 0
    assert legend_texts(ax) == ["expert", "learner"]
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("box x [m]", "box y [m]")
    fig.savefig(tmp_path / "overlay.png")  # renders under Agg


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"expert_xy": np.zeros((5, 3))}, r"expert_xy must have shape \(N, 2\).*\(5, 3\)"),
        ({"learner_xy": np.zeros(4)}, r"learner_xy must have shape \(N, 2\).*\(4,\)"),
        ({"learner_xy": np.array([[0.0, np.nan]])}, r"learner_xy must be finite"),
        ({"bounds": ((1, 0), (0, 1))}, r"bounds must be .*min < max"),
        ({"mode": "stacked"}, r"mode must be 'side_by_side' or 'overlay', got 'stacked'"),
    ],
)
def test_visitation_rejects_bad_inputs(kwargs, match):
    args = {"expert_xy": np.zeros((5, 2)), "learner_xy": np.ones((5, 2))} | kwargs
    with pytest.raises(ValueError, match=match):
        plots.visitation_density(args.pop("expert_xy"), args.pop("learner_xy"), **args)


# ---------------------------------------------------------------- 2. tabular_occupancy
D_EXPERT = np.array([0.5, 0.3, 0.1, 0.05, 0.05, 0.0])
D_LEARNER = np.array([0.3, 0.2, 0.2, 0.1, 0.1, 0.1])  # TV = 0.3


def test_tabular_chain_bars_side_by_side_with_exact_tv():
    ax = plots.tabular_occupancy(D_EXPERT, D_LEARNER)
    assert len(ax.containers) == 2 and len(ax.patches) == 2 * 6
    assert [p.get_height() for p in ax.containers[0]] == pytest.approx(D_EXPERT)
    assert [p.get_height() for p in ax.containers[1]] == pytest.approx(D_LEARNER)
    assert ax.get_title() == "State occupancy, TV(d_expert, d_learner) = 0.300"
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("state s", "occupancy d(s)")
    assert legend_texts(ax) == ["expert", "learner"]


def test_tabular_grid_heatmaps_are_row_major_and_share_a_scale():
    axes = plots.tabular_occupancy(D_EXPERT, D_LEARNER, shape=(2, 3), labels=("expert", "BC"))
    images = [a.images[0] for a in axes]
    np.testing.assert_array_equal(images[0].get_array(), D_EXPERT.reshape(2, 3))
    assert all(im.get_clim() == (0.0, 0.5) for im in images)
    assert axes[1].get_title() == "BC" and axes[0].get_xlabel() == "column"
    assert "TV(d_expert, d_learner) = 0.300" in axes[0].figure.get_suptitle()


@pytest.mark.parametrize(
    ("d_learner", "shape", "match"),
    [
        (D_LEARNER[:5] / D_LEARNER[:5].sum(), None, r"d_learner must have shape \(6,\).*\(5,\)"),
        (D_LEARNER * 2, None, r"d_learner must be a distribution .*sum 2"),
        (np.where(D_LEARNER == 0.3, np.nan, D_LEARNER), None, r"d_learner must be finite"),
        (D_LEARNER, (2, 2), r"shape must be \(rows, cols\) with rows \* cols = 6 states"),
    ],
)
def test_tabular_rejects_bad_inputs(d_learner, shape, match):
    with pytest.raises(ValueError, match=match):
        plots.tabular_occupancy(D_EXPERT, d_learner, shape=shape)


# ---------------------------------------------------------------- 3. divergence_over_time
def test_divergence_curves_share_an_axes_with_palette_colours_and_bands():
    t = np.arange(20)
    ax = plots.divergence_over_time(t, 0.01 * t, label="BC", band=0.001 * t)
    out = plots.divergence_over_time(t, 0.002 * t, label="DAgger", ax=ax,
                                     band=(0.001 * t, 0.003 * t))
    assert out is ax and len(ax.lines) == 2
    assert len([c for c in ax.collections if isinstance(c, PolyCollection)]) == 2
    assert [line.get_color() for line in ax.lines] == [plots.COLORS["bc"], plots.COLORS["dagger"]]
    band_top = ax.collections[0].get_paths()[0].vertices[:, 1].max()
    assert band_top == pytest.approx(0.011 * 19)
    assert legend_texts(ax) == ["BC", "DAgger"] and ax.get_xlabel() == "time step t"
    assert ax.get_ylabel() and ax.get_title()


def test_divergence_rejects_mismatched_or_nan_inputs():
    with pytest.raises(ValueError, match=r"distance must have shape \(5,\), got shape \(4,\)"):
        plots.divergence_over_time(np.arange(5), np.zeros(4))
    with pytest.raises(ValueError, match=r"band must have shape \(5,\)"):
        plots.divergence_over_time(np.arange(5), np.zeros(5), band=np.zeros(3))
    with pytest.raises(ValueError, match=r"t must be finite"):
        plots.divergence_over_time([0, np.nan], [0, 1])


# ---------------------------------------------------------------- 4. learning_curves
def test_learning_curves_mean_band_and_reference_lines():
    x = np.arange(4)
    ys = {"BC": np.array([[0, 1, 2, 3], [2, 3, 4, 5.0]]), "DAgger": np.ones((3, 4))}
    ax = plots.learning_curves(x, ys, expert=5.0, baseline=0.0, band="std")
    assert len(ax.lines) == 4 and len(ax.collections) == 2
    np.testing.assert_allclose(ax.lines[0].get_ydata(), [1, 2, 3, 4])
    std = np.std([0, 2], ddof=1)  # sample std over the 2 seeds, the same at every x
    assert ax.collections[0].get_paths()[0].vertices[:, 1].max() == pytest.approx(4 + std)
    assert legend_texts(ax) == ["BC (mean ± std, 2 seeds)", "DAgger (mean ± std, 3 seeds)",
                                "expert", "baseline"]
    assert ax.lines[2].get_ydata()[0] == 5.0
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("iteration", "return")


def test_learning_curves_ci95_uses_student_t_and_one_seed_has_no_band():
    x = np.arange(3)
    ys = np.array([[0.0, 0, 0], [1, 1, 1], [2, 2, 2]])
    ax = plots.learning_curves(x, {"BC": ys, "HG-DAgger": np.zeros(3)})
    half = scipy.stats.t.ppf(0.975, 2) * 1.0 / np.sqrt(3)  # std over seeds is 1
    assert ax.collections[0].get_paths()[0].vertices[:, 1].max() == pytest.approx(1 + half)
    assert len(ax.collections) == 1  # the single seed is drawn without a band
    assert legend_texts(ax) == ["BC (mean ± 95% CI, 3 seeds)", "HG-DAgger (1 seed)"]
    assert ax.lines[1].get_color() == plots.COLORS["hg_dagger"]


def test_learning_curves_bounded_band_stays_inside_the_rates_range():
    x = np.arange(2)
    rates = np.array([[0.90, 0.5], [1.0, 0.6], [0.96, 0.7]])  # success rates near 1 at x = 0
    plain = plots.learning_curves(x, {"BC": rates}).collections[0].get_paths()[0].vertices[:, 1]
    assert plain.max() > 1.0  # the t band runs past a rate's range
    plt.close("all")
    ax = plots.learning_curves(x, {"BC": rates}, bounds=(0, 1))
    top = ax.collections[0].get_paths()[0].vertices[:, 1]
    assert 0.0 <= top.min() and top.max() < 1.0
    expected = mean_ci(rates[:, 0], bounds=(0, 1))  # the band is the interval at each x
    assert top.max() == pytest.approx(expected.high)
    plt.close("all")
    # rates all at 0 (no seed succeeds yet): no width, not the exact bound of 3 single episodes
    ax = plots.learning_curves(x, {"BC": np.array([[0.0, 0.5], [0.0, 0.6], [0.0, 0.7]])}, bounds=(0, 1))
    band = ax.collections[0].get_paths()[0].vertices
    assert np.allclose(band[np.isclose(band[:, 0], 0.0), 1], 0.0)


def test_learning_curves_rejects_bad_inputs():
    with pytest.raises(ValueError, match=r"ys_by_method\['BC'\] must have shape \(n_seeds, 3\)"):
        plots.learning_curves(np.arange(3), {"BC": np.zeros((2, 4))})
    with pytest.raises(ValueError, match=r"band must be 'ci95' or 'std', got 'sem'"):
        plots.learning_curves(np.arange(3), {"BC": np.zeros(3)}, band="sem")
    with pytest.raises(ValueError, match=r"ys_by_method must be a non-empty dict"):
        plots.learning_curves(np.arange(3), [np.zeros(3)])


# ---------------------------------------------------------------- 5. cost_vs_bound
def test_cost_vs_bound_draws_both_bounds_and_the_fitted_slope():
    T = np.array([10.0, 20, 40, 80])
    ax = plots.cost_vs_bound(T, 0.3 * T**2, epsilon=0.1, label="BC")
    assert len(ax.lines) == 4  # measured, T*eps, T^2*eps, fit
    np.testing.assert_allclose(ax.lines[1].get_ydata(), 0.1 * T)
    np.testing.assert_allclose(ax.lines[2].get_ydata(), 0.1 * T**2)
    assert legend_texts(ax)[-1] == r"fit: $J \propto T^{2.00}$"
    np.testing.assert_allclose(ax.lines[3].get_ydata(), 0.3 * T**2)  # the fitted line itself
    assert (ax.get_xscale(), ax.get_yscale()) == ("log", "log")
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("horizon T", "cost J")


def test_cost_vs_bound_one_bound_linear_axes_no_fit():
    T = np.array([1.0, 2, 3])
    ax = plots.cost_vs_bound(T, [0.1, 0.2, 0.3], [0.1, 0.1, 0.2], bounds="T*eps", loglog=False,
                             fit_slope=False)
    assert len(ax.lines) == 2 and ax.get_xscale() == "linear"
    np.testing.assert_allclose(ax.lines[1].get_ydata(), [0.1, 0.2, 0.6])


def test_cost_vs_bound_rejects_bad_inputs():
    with pytest.raises(ValueError, match=r"J must have shape \(3,\), got shape \(2,\)"):
        plots.cost_vs_bound([1, 2, 3], [1, 2], 0.1)
    with pytest.raises(ValueError, match=r"bounds must name entries of .*got 'T\^3\*eps'"):
        plots.cost_vs_bound([1, 2], [1, 2], 0.1, bounds=("T^3*eps",))
    with pytest.raises(ValueError, match=r"T must be > 0"):
        plots.cost_vs_bound([0, 2], [1, 2], 0.1)
    with pytest.raises(ValueError, match=r"epsilon must be a number >= 0 or shape \(2,\)"):
        plots.cost_vs_bound([1, 2], [1, 2], [0.1, 0.1, 0.1])


# ---------------------------------------------------------------- distance estimators
def test_energy_distance_matches_scipy_in_1d():
    x, y = gaussian(300, 0.0, 0, d=1), gaussian(200, 0.3, 1, d=1)
    assert distribution_distance(x, y) == pytest.approx(
        scipy.stats.energy_distance(x[:, 0], y[:, 0]), rel=1e-12)


@pytest.mark.parametrize(("method", "same_max"), [("energy", 0.2), ("mmd", 0.02), ("nn_tv", 0.1)])
def test_distance_is_near_zero_on_one_distribution_and_grows_with_a_mean_shift(method, same_max):
    n = 300
    shifts = [0.0, 1.0, 2.0, 4.0]
    values = [distribution_distance(gaussian(n, 0.0, seed=10), gaussian(n, [s, 0], seed=11),
                                    method) for s in shifts]
    assert abs(values[0]) < same_max
    assert np.all(np.diff(values) > 2 * same_max), values
    # same seed, same number (subsampling is seeded)
    assert distribution_distance(gaussian(n, 0, 10), gaussian(n, 1, 11), method,
                                 max_samples=100, seed=3) == distribution_distance(
        gaussian(n, 0, 10), gaussian(n, 1, 11), method, max_samples=100, seed=3)


def test_nn_tv_estimates_a_lower_bound_on_the_exact_tv():
    # TV(N(0, 1), N(2, 1)) = 2 * Phi(1) - 1 = 0.683
    exact = 2 * scipy.stats.norm.cdf(1.0) - 1
    estimate = distribution_distance(gaussian(1000, 0, 0, d=1), gaussian(1000, 2, 1, d=1), "nn_tv")
    assert exact - 0.15 < estimate < exact + 0.03


def test_identical_point_masses_are_at_distance_zero():
    same = np.ones((10, 2))
    assert distribution_distance(same, same) == 0.0
    assert distribution_distance(same, same, "nn_tv") == 0.0
    assert distribution_distance(same, same, "mmd", bandwidth=1.0) == pytest.approx(0.0)
    with pytest.raises(ValueError, match=r"bandwidth: the median pairwise distance is 0"):
        distribution_distance(same, same, "mmd")


def test_median_bandwidth_is_the_median_pairwise_distance():
    assert median_bandwidth([[0.0], [1.0], [3.0]]) == 2.0  # distances 1, 2, 3


@pytest.mark.parametrize(
    ("x", "y", "kwargs", "match"),
    [
        (np.zeros((5, 2, 2)), np.zeros((5, 2)), {}, r"expert_states must have shape \(N, d\)"),
        (np.zeros((1, 2)), np.zeros((5, 2)), {}, r"expert_states .*N >= 2, got shape \(1, 2\)"),
        (np.zeros((5, 2)), np.zeros((5, 3)), {}, r"learner_states must have d=2 columns"),
        (np.zeros((5, 2)), np.full((5, 2), np.nan), {}, r"learner_states must be finite"),
        (np.zeros((5, 2)), np.ones((5, 2)), {"method": "kl"}, r"method must be one of"),
        (np.zeros((5, 2)), np.ones((5, 2)), {"method": "mmd", "bandwidth": -1.0},
         r"bandwidth must be a finite number > 0, got -1.0"),
        (np.zeros((5, 2)), np.ones((5, 2)), {"method": "nn_tv", "k": 10}, r"k must be an int"),
    ],
)
def test_distribution_distance_rejects_bad_inputs(x, y, kwargs, match):
    with pytest.raises(ValueError, match=match):
        distribution_distance(x, y, **kwargs)


# ---------------------------------------------------------------- per_step_distance
def drifting_episodes(n_episodes, horizon, drift, seed):
    """(n, T+1, 3) observations: xy noise around a point moving by drift * t along x, plus an
    unrelated third column."""
    rng = np.random.default_rng(seed)
    obs = rng.normal(scale=0.1, size=(n_episodes, horizon + 1, 3))
    obs[:, :, 0] += drift * np.arange(horizon + 1)
    obs[:, :, 2] = rng.normal(scale=5.0, size=(n_episodes, horizon + 1))
    return obs


def test_per_step_distance_grows_as_the_learner_drifts():
    expert = drifting_episodes(20, 10, drift=0.0, seed=0)
    learner = drifting_episodes(20, 10, drift=0.05, seed=1)
    for method in ("energy", "mmd", "nn_tv"):
        distance = per_step_distance(expert, learner, key=slice(0, 2), method=method)
        assert distance.shape == (11,)
        assert distance[-1] > distance[0] + 0.2, (method, distance)
        assert np.corrcoef(np.arange(11), distance)[0, 1] > 0.8, (method, distance)


def test_per_step_distance_accepts_arrays_lists_and_trajectories_alike():
    expert = drifting_episodes(6, 4, drift=0.0, seed=0)
    learner = drifting_episodes(5, 4, drift=0.2, seed=1)
    from_array = per_step_distance(expert, learner, key=[0, 1])
    from_lists = per_step_distance(list(expert), list(learner), key=lambda obs: obs[:, :2])
    trajs = [Trajectory(obs, np.zeros((4, 1))) for obs in learner]
    from_trajs = per_step_distance(list(expert), trajs, key=slice(0, 2))
    np.testing.assert_array_equal(from_array, from_lists)
    np.testing.assert_array_equal(from_array, from_trajs)
    # key picks the columns: the noisy third column changes the answer
    assert not np.allclose(per_step_distance(expert, learner), from_array)


def test_per_step_distance_pads_ended_episodes_with_their_last_state():
    expert = [np.zeros((3, 1)), np.zeros((3, 1))]
    learner = [np.array([[0.0], [1.0]]), np.array([[0.0], [1.0], [1.0]])]
    # the short episode stays at 1.0, so at t = 1 and t = 2 all learner states are 1.0, and the
    # energy distance between point masses at 0 and 1 is sqrt(2 * 1 - 0 - 0)
    np.testing.assert_allclose(per_step_distance(expert, learner), [0.0, np.sqrt(2), np.sqrt(2)])


@pytest.mark.parametrize(
    ("expert", "learner", "match"),
    [
        (np.zeros((4, 3)), np.zeros((4, 3, 2)), r"expert_trajs_obs must be an array of shape"),
        (np.zeros((1, 3, 2)), np.zeros((4, 3, 2)), r"expert_trajs_obs must hold at least 2"),
        (np.zeros((4, 3, 2)), np.zeros((4, 3, 1)), r"learner_trajs_obs must have d=2"),
        (np.zeros((4, 3, 2)), [np.zeros((3, 2)), np.full((3, 2), np.nan)],
         r"learner_trajs_obs\[1\] must be finite"),
    ],
)
def test_per_step_distance_rejects_bad_inputs(expert, learner, match):
    with pytest.raises(ValueError, match=match):
        per_step_distance(expert, learner)


def test_divergence_over_time_gives_unknown_labels_distinct_colours():
    t = np.arange(5.0)
    ax = plots.divergence_over_time(t, t, label="noisy expert")
    plots.divergence_over_time(t, 2 * t, label="tiny BC", ax=ax)
    colours = [line.get_color() for line in ax.get_lines()]
    assert colours[0] != colours[1]


# ---------------------------------------------------------------------------------------------
# ilcourse.stats: the action error on the learner's own states vs on the expert's
# ---------------------------------------------------------------------------------------------


def test_action_errors_metrics_and_batching():
    from ilcourse import stats

    states = np.array([[0.0, 1.0], [2.0, 0.0], [1.0, 1.0]])
    expert = lambda s: np.asarray(s)[..., :1] * 0.0  # noqa: E731  (always 0)

    class Batched:
        accepts_batch = True
        calls = 0

        def __call__(self, s):
            Batched.calls += 1
            return np.asarray(s)[:, :1] + np.asarray(s)[:, 1:]  # a = x + y

    np.testing.assert_allclose(stats.action_errors(Batched(), expert, states), [1.0, 4.0, 4.0])
    np.testing.assert_allclose(stats.action_errors(Batched(), expert, states, "l2"), [1.0, 2.0, 2.0])
    assert Batched.calls == 2  # one batched call per evaluation, not one per state
    table = np.array([0, 1, 1])
    mismatch = stats.action_errors(lambda s: int(s == 2), lambda s: int(table[s]), np.arange(3),
                                   "mismatch")
    np.testing.assert_array_equal(mismatch, [0.0, 1.0, 0.0])
    with pytest.raises(ValueError, match="metric must be one of"):
        stats.action_errors(Batched(), expert, states, "l1")
    with pytest.raises(ValueError, match="same shape"):
        stats.action_errors(lambda s: np.zeros(2), expert, states)


def test_on_policy_vs_expert_error_measures_the_shift_through_the_actions():
    """A learner exact near the expert's path (|x| < 1) and wrong by 1 elsewhere: its error is 0
    on the expert's states and large on its own drifting states, and the ratio says so."""
    from ilcourse import stats

    expert = lambda s: -np.asarray(s, dtype=float)  # noqa: E731
    learner = lambda s: expert(s) + (np.abs(s) >= 1.0)  # noqa: E731
    expert_trajs = [Trajectory(np.full((6, 1), 0.1 * i), np.zeros((5, 1)), np.zeros(5)) for i in range(5)]
    learner_trajs = [Trajectory(np.linspace(0, 2 + i, 6)[:, None], np.zeros((5, 1)), np.zeros(5))
                     for i in range(4)]
    out = stats.on_policy_vs_expert_error(learner, expert, learner_trajs, expert_trajs)
    assert out["on_expert"].shape == (5,) and out["on_learner"].shape == (4,)
    np.testing.assert_array_equal(out["on_expert"], 0.0)
    # episode i visits x = 0, (2+i)/5, ..., the final state not counted: 5 states per episode
    expected = [np.mean(np.linspace(0, 2 + i, 6)[:5] >= 1.0) for i in range(4)]
    np.testing.assert_allclose(out["on_learner"], expected)
    assert out["ratio"] == float("inf")
    biased = lambda s: learner(s) + 0.1  # noqa: E731  (also wrong by 0.1 on the expert's states)
    out = stats.on_policy_vs_expert_error(biased, expert, learner_trajs, expert_trajs)
    assert out["ratio"] == pytest.approx(np.mean(out["on_learner"]) / 0.01)
    with pytest.raises(ValueError, match="trajectories must be a non-empty list"):
        stats.on_policy_vs_expert_error(learner, expert, [], expert_trajs)


def test_dataset_shift_is_zero_for_the_same_states_and_grows_with_drift():
    from ilcourse import stats

    rng = np.random.default_rng(0)
    data = rng.normal(size=(300, 2))
    near = [Trajectory(rng.normal(size=(31, 2)), np.zeros((30, 1)), np.zeros(30)) for _ in range(10)]
    far = [Trajectory(rng.normal(size=(31, 2)) + 2.0, np.zeros((30, 1)), np.zeros(30)) for _ in range(10)]
    assert stats.dataset_shift(near, data) < 0.2 < 1.0 < stats.dataset_shift(far, data)
    tabular = [Trajectory(np.arange(4), np.zeros(3, int), np.zeros(3))]
    assert np.isnan(stats.dataset_shift(tabular, np.arange(3)))


def test_demonstration_paths_read_positions_through_the_layout():
    import gymnasium as gym

    from ilcourse.data import rollout
    from ilcourse.experts import expert_for

    for env_id, n_lines in (("ilcourse/PushBox-v0", 3), ("ilcourse/Reacher-v0", 2)):
        env = gym.make(env_id)
        trajs = rollout(env, expert_for(env), 2, seed=0, max_steps=20)
        ax = plots.demonstration_paths(trajs, env.unwrapped.OBS_LAYOUT, title=env_id)
        assert len(ax.get_lines()) == 2 * n_lines          # one set of lines per episode
        if n_lines == 2:                                    # Reacher: the fingertip, from the layout
            o = trajs[0].obs
            np.testing.assert_allclose(ax.get_lines()[0].get_xydata(), o[:, 4:6] + o[:, 8:10])
        else:                                               # PushBox: the box path is obs[:, 4:6]
            np.testing.assert_allclose(ax.get_lines()[1].get_xydata(), trajs[0].obs[:, 4:6])
    obstacle_env = gym.make("ilcourse/PushBox-v0", obstacle=True)
    ax = plots.demonstration_paths(rollout(obstacle_env, expert_for(obstacle_env), 1, seed=0, max_steps=5),
                                   obstacle_env.unwrapped.OBS_LAYOUT)
    assert [p.get_radius() for p in ax.patches] == [obstacle_env.unwrapped.obstacle_radius]  # the default
    with pytest.raises(ValueError):
        plots.demonstration_paths(trajs, {"x": slice(0, 2)})
    with pytest.raises(TypeError):
        plots.demonstration_paths(trajs, [slice(0, 2)])


def test_the_default_cycle_is_colour_blind_safe_with_a_line_style_each():
    import matplotlib as mpl

    cycle = mpl.rcParams["axes.prop_cycle"].by_key()
    assert [c.upper() for c in cycle["color"]] == [c.upper() for c in plots.OKABE_ITO]
    assert len(set(map(str, cycle["linestyle"]))) == len(cycle["color"])  # each colour its own style


def test_replay_page_draws_the_moving_shapes_top_down_in_at_most_max_frames():
    from ilcourse.envs.shapes import Shape, pose

    still = Shape("scene/floor", "box", (1.0, 1.0, 0.01), (0.9, 0.9, 0.9, 1.0), pose((0, 0, -0.01))[None],
                  shared=True)
    moving = Shape("learner/dot", "sphere", (0.1,), (1.0, 0.0, 0.0, 1.0),
                   np.array([pose((x, 0.0, 0.1)) for x in np.linspace(-0.5, 0.5, 30)]))
    page = plots.replay_page([still, moving], n_frames=30, fps=10.0, max_frames=10)
    assert page.startswith("<!DOCTYPE html>") and page.count("data:image/png") == 10  # every 3rd frame
    assert "https://" not in page and "fa fa-" not in page  # no CDN icon font: it plays offline
