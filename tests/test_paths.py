"""ilcourse.viz.paths: Steer episodes drawn from above, checked on hand-made trajectories."""

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.colors import to_rgba
from matplotlib.patches import Circle

from ilcourse.data import Trajectory
from ilcourse.envs.steer import SteerEnv
from ilcourse.viz.paths import draw_paths

L = SteerEnv.OBS_LAYOUT


def episode(agent_xy, goal_xy, obstacle_xy, crashed: bool | None = None) -> Trajectory:
    """A Steer trajectory whose agent visits ``agent_xy`` (T + 1, 2), with the given goal and
    obstacle in every observation; ``crashed`` (if given) is the last step's info."""
    agent_xy = np.asarray(agent_xy, dtype=np.float32)
    obs = np.zeros((len(agent_xy), SteerEnv.OBS_DIM), dtype=np.float32)
    obs[:, L["agent_xy"]] = agent_xy
    obs[:, L["goal_xy"]] = goal_xy
    obs[:, L["obstacle_xy"]] = obstacle_xy
    acts = np.zeros((len(agent_xy) - 1, 2), dtype=np.float32)
    infos = None if crashed is None else [{} for _ in acts[:-1]] + [{"crashed": crashed}]
    return Trajectory(obs, acts, infos=infos)


LEFT = episode([[-0.8, 0.0], [-0.4, 0.3], [0.0, 0.4], [0.6, 0.1]], (0.7, 0.0), (0.0, 0.0), crashed=False)
CRASH = episode([[-0.8, -0.2], [-0.3, -0.1], [-0.1, 0.0]], (0.7, -0.2), (0.05, 0.0), crashed=True)


@pytest.fixture
def ax():
    fig, ax = plt.subplots()
    yield ax
    plt.close(fig)


def markers(ax, marker: str):
    return [line for line in ax.lines if line.get_marker() == marker]


def test_each_episode_is_its_path_its_goal_and_its_obstacle_in_its_own_colour(ax):
    assert draw_paths(ax, [LEFT, CRASH], SteerEnv(), title="two layouts") is ax
    paths = markers(ax, "None")
    assert len(paths) == 2
    np.testing.assert_allclose(np.column_stack(paths[0].get_data()), LEFT.obs[:, L["agent_xy"]])
    np.testing.assert_allclose(np.column_stack(paths[1].get_data()), CRASH.obs[:, L["agent_xy"]])
    goals = markers(ax, "*")
    assert [tuple(np.ravel(g.get_data())) for g in goals] == [pytest.approx((0.7, 0.0)),
                                                              pytest.approx((0.7, -0.2))]
    circles = [p for p in ax.patches if isinstance(p, Circle)]
    assert [c.center for c in circles] == [pytest.approx((0.0, 0.0)), pytest.approx((0.05, 0.0))]
    assert all(c.radius == SteerEnv.obstacle_radius for c in circles)
    # one colour a layout: its path, its goal and its obstacle
    for i, (path, goal, circle) in enumerate(zip(paths, goals, circles)):
        colour = to_rgba(f"C{i}")
        assert to_rgba(path.get_color()) == to_rgba(goal.get_color()) == colour
        assert circle.get_facecolor()[:3] == pytest.approx(colour[:3])


def test_a_cross_marks_only_the_episode_that_crashed(ax):
    draw_paths(ax, [LEFT, CRASH, episode([[0.0, 0.0], [0.1, 0.0]], (0.5, 0.5), (0.3, 0.3))], SteerEnv())
    (cross,) = markers(ax, "x")
    assert tuple(np.ravel(cross.get_data())) == pytest.approx((-0.1, 0.0))  # where the crash ended


def test_the_axes_are_the_arena_seen_from_above(ax):
    draw_paths(ax, [LEFT], SteerEnv(), title="from above")
    assert ax.get_xlim() == (-1, 1) and ax.get_ylim() == (-1, 1)
    assert ax.get_aspect() == 1.0
    assert (ax.get_xlabel(), ax.get_ylabel(), ax.get_title()) == ("x", "y", "from above")


def test_same_trajectories_same_drawing():
    drawn = []
    for _ in range(2):
        fig, ax = plt.subplots()
        draw_paths(ax, [LEFT, CRASH], SteerEnv())
        drawn.append([np.column_stack(line.get_data()) for line in ax.lines])
        plt.close(fig)
    assert len(drawn[0]) == len(drawn[1])
    for a, b in zip(*drawn):
        np.testing.assert_array_equal(a, b)


def test_no_trajectories_draw_an_empty_arena(ax):
    draw_paths(ax, [], SteerEnv())
    assert not ax.lines and not ax.patches and ax.get_xlim() == (-1, 1)


def test_something_that_is_not_an_axes_is_refused_naming_ax():
    with pytest.raises(TypeError, match="ax"):
        draw_paths(None, [LEFT], SteerEnv())
