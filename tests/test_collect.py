"""ilcourse.collect: regions by seed, DART-style noisy collection, parallel = serial."""

import math

import numpy as np
import pytest

from ilcourse import collect
from ilcourse.collect import REACHER, TargetSector, Task
from ilcourse.envs.reacher import ReacherEnv


def _reacher(region=None, gain=1.0):
    return Task("r", REACHER, {"horizon": 20}, region=region, actuator_gain=gain)


def test_episode_seeds_respect_the_region():
    task = _reacher(TargetSector(0.0, math.pi / 2))
    seeds = collect.episode_seeds(task, 10)
    env = task.make_env()
    for s in seeds:
        obs, _ = env.reset(seed=int(s))
        x, y = obs[ReacherEnv.OBS_LAYOUT["target"]]
        assert x >= 0 and y >= 0, f"seed {s}: target {(x, y)} outside the first quadrant"
    assert len(set(seeds.tolist())) == 10


def test_empty_region_is_an_error():
    with pytest.raises(ValueError, match="region"):
        collect.episode_seeds(_reacher(TargetSector(0.0, 1.0, r_min=5.0)), 1, max_scan=50)


def test_noise_goes_into_execution_not_labels():
    task = _reacher()
    clean = collect.rollout_expert(task, [3])[0]
    noisy = collect.rollout_expert(task, [3], noise_cov=0.1)[0]
    executed = np.stack([i["executed_action"] for i in noisy.infos])
    assert not np.allclose(executed, noisy.acts, atol=1e-3)  # executed = label + noise
    assert not np.allclose(noisy.obs, clean.obs)  # the noise moved the arm off the clean path
    from ilcourse.experts import expert_for
    pi_expert = expert_for(task.make_env())
    relabel = np.stack([pi_expert(o) for o in noisy.obs[:-1]])
    np.testing.assert_allclose(noisy.acts, relabel, atol=1e-6)  # labels are the expert's


@pytest.mark.parametrize("bad", [-0.1, np.array([[1.0, 2.0], [2.0, 1.0]]), np.eye(3), np.nan])
def test_noise_cov_must_be_psd(bad):
    with pytest.raises(ValueError, match="noise_cov"):
        collect.check_noise_cov(bad, 2)


def test_parallel_equals_serial_and_tasks_are_labelled():
    tasks = collect.reacher_tasks(n_sectors=2, horizon=10) + collect.pushbox_tasks(horizon=10)[:1]
    one = collect.collect(tasks, 3, n_workers=1, chunk_episodes=2)
    two = collect.collect(tasks, 3, n_workers=2, chunk_episodes=2)
    assert len(one) == 9 and list(one.tasks[:3]) == ["reacher/sector0"] * 3
    np.testing.assert_array_equal(one.episode_seeds, two.episode_seeds)
    for a, b in zip(one.trajectories, two.trajectories):
        np.testing.assert_array_equal(a.obs, b.obs)
        np.testing.assert_array_equal(a.acts, b.acts)
    assert len(one.select("pushbox/open")) == 3


def test_actuator_gain_changes_dynamics_only():
    weak = collect.rollout_expert(_reacher(gain=0.5), [1])[0]
    normal = collect.rollout_expert(_reacher(), [1])[0]
    np.testing.assert_array_equal(weak.obs[0], normal.obs[0])
    assert not np.allclose(weak.obs[5], normal.obs[5])


@pytest.mark.parametrize("kwargs", [{"episodes_per_task": 0}, {"n_workers": 0}])
def test_bad_counts(kwargs):
    args = {"episodes_per_task": 1, **kwargs}
    with pytest.raises(ValueError):
        collect.collect([_reacher()], args.pop("episodes_per_task"), **args)


TASK_R = Task("r", REACHER, {"horizon": 10}, region=TargetSector(-math.pi / 2, math.pi / 2))


def test_independent_draws_one_dataset_per_training_seed():
    draws = collect.independent_draws([TASK_R], 3, [0, 1])
    assert [len(d) for d in draws] == [3, 3]
    # training seed s is collect(..., seed=1000 (s + 1)): reproducible, and its own episodes
    again = collect.collect([TASK_R], 3, seed=2000)
    assert np.array_equal(draws[1].episode_seeds, again.episode_seeds)
    assert np.array_equal(draws[1].transitions().acts, again.transitions().acts)
    assert not set(draws[0].episode_seeds.tolist()) & set(draws[1].episode_seeds.tolist())


def test_independent_draws_split_evenly_over_tasks_and_refuse_too_few():
    other = Task("o", REACHER, {"horizon": 10})
    (draw,) = collect.independent_draws([TASK_R, other], 4, [0])
    assert draw.tasks.tolist() == ["r", "r", "o", "o"]
    with pytest.raises(ValueError, match="n_episodes"):
        collect.independent_draws([TASK_R, other], 1, [0])
