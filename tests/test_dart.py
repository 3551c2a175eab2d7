"""DART (ilcourse.algos.dart), the BC ensemble it is compared with, and the deployment-gap diagnostic."""

import math

import numpy as np
import pytest

from ilcourse import collect, diagnose
from ilcourse.algos import dart, ensemble
from ilcourse.data import Transitions

TASK = collect.Task("r", collect.REACHER, {"horizon": 20, "tolerance": 0.02},
                    region=collect.TargetSector(-math.pi / 2, math.pi / 2))


def test_noise_covariance_is_the_uncentred_second_moment():
    learner = np.array([[1.0, 0.0], [1.0, 2.0]])
    expert = np.zeros((2, 2))
    cov = dart.noise_covariance(learner, expert, alpha=2.0)
    np.testing.assert_allclose(cov, 2.0 * np.array([[1.0, 1.0], [1.0, 2.0]]))  # not centred, mean over N
    assert np.all(np.linalg.eigvalsh(cov) >= -1e-12)


@pytest.mark.parametrize("kwargs", [{"alpha": -1.0}, {"expert_actions": np.zeros((3, 2))}])
def test_noise_covariance_bad_input(kwargs):
    args = {"learner_actions": np.zeros((2, 2)), "expert_actions": np.zeros((2, 2)), **kwargs}
    with pytest.raises(ValueError):
        dart.noise_covariance(**args)


def test_dart_rounds_labels_and_noise():
    def fit(data, seed):
        policy, _ = ensemble.train(data, n_members=1, n_steps=50, seed=seed)
        return policy.member(0)

    _, history = dart.train(TASK, n_rounds=2, episodes_per_round=5, fit=fit, seed=0)
    assert history["round"] == [1, 2]
    assert history["n_labels"] == [5 * 20, 10 * 20]  # every step of every episode is one label
    assert history["noise_trace"][0] == 0.0 and history["noise_trace"][1] > 0  # estimated from the learner
    assert len(history["trajectories"]) == 2 * 4  # one episode a round held out for the estimate


def test_dart_refuses_a_non_psd_initial_noise():
    with pytest.raises(ValueError, match="noise_cov"):
        dart.train(TASK, initial_noise=-np.eye(2))


def test_ensemble_members_are_independent_fits():
    g = np.random.default_rng(0)
    obs = g.normal(size=(200, 3))
    data = Transitions(obs, np.tanh(obs[:, :2]))
    policy, history = ensemble.train(data, n_members=3, n_steps=300, seed=0)
    assert history["train_loss"][-1] < 0.5 * history["train_loss"][0]
    preds = policy.predict_all(obs)
    assert preds.shape == (3, 200, 2)
    np.testing.assert_allclose(policy.member(1)(obs), preds[1], atol=1e-6)
    np.testing.assert_allclose(policy(obs), preds.mean(0), atol=1e-6)
    assert not np.allclose(preds[0], preds[1])  # different initial weights and minibatches
    far = policy.disagreement(obs * 10).mean()
    assert far > policy.disagreement(obs).mean()  # members disagree away from the data
    assert policy.subset([2]).member(0)(obs[:5]).shape == (5, 2)


def test_nearest_distance_and_drift():
    data = np.array([[0.0, 0.0], [1.0, 0.0]])
    np.testing.assert_allclose(diagnose.nearest_distance([[0.0, 2.0], [0.9, 0.0]], data, [1.0, 1.0]),
                               [2.0, 0.1])
    with pytest.raises(ValueError):
        diagnose.nearest_distance(np.zeros((1, 3)), data)


def test_replay_is_exact_on_the_same_dynamics_and_not_on_weaker_motors():
    demos = collect.collect([TASK], 3, noise_cov=0.01)
    scale = demos.transitions().obs.std(0)
    same = diagnose.replay_deviation(TASK.make_env, demos.trajectories, demos.episode_seeds, scale)
    weak = collect.Task("weak", TASK.env_id, TASK.env_kwargs, region=TASK.region, actuator_gain=0.5)
    changed = diagnose.replay_deviation(weak.make_env, demos.trajectories, demos.episode_seeds, scale)
    assert same == 0.0 and changed > 0.1


def test_name_cause_follows_the_order_of_the_tests():
    th = diagnose.Thresholds(obs_far_fraction=0.25, replay_deviation=0.05, stranded_fraction=0.25)
    assert diagnose.name_cause({"obs_far_fraction": 0.9, "replay_deviation": 1, "stranded_fraction": 1}, th) \
        == "observation shift"
    assert diagnose.name_cause({"obs_far_fraction": 0, "replay_deviation": 1, "stranded_fraction": 1}, th) \
        == "action/dynamics shift"
    assert diagnose.name_cause({"obs_far_fraction": 0, "replay_deviation": 0, "stranded_fraction": 1}, th) \
        == "missing recovery"
    assert diagnose.name_cause({"obs_far_fraction": 0, "replay_deviation": 0, "stranded_fraction": 0}, th) \
        == "none"


def test_thresholds_are_a_high_quantile_of_the_reference_statistics():
    # two training seeds' reference runs: 100 episodes each, 5 and 15 of them uncovered/stranded
    ref = [{"init_far": np.r_[np.ones(5), np.zeros(95)], "replay": np.zeros(10),
            "stranded": np.r_[np.ones(15), np.zeros(85)]},
           {"init_far": np.r_[np.ones(5), np.zeros(95)], "replay": np.zeros(10),
            "stranded": np.r_[np.ones(15), np.zeros(85)]}]
    th = diagnose.thresholds_from_reference(ref, quantile=0.99)
    # binomial(100, p) / 100: its 99th percentile is about p + 2.33 sqrt(p (1 - p) / 100)
    assert 0.05 + 0.02 < th.obs_far_fraction < 0.05 + 0.08
    assert 0.15 + 0.04 < th.stranded_fraction < 0.15 + 0.12
    assert 0 < th.replay_deviation <= 1e-6          # an exact replay: only the rounding floor
    assert diagnose.thresholds_from_reference(ref, quantile=0.6).stranded_fraction < th.stranded_fraction
    with pytest.raises(ValueError):
        diagnose.thresholds_from_reference(ref, quantile=1.0)


def test_dart_noise_is_the_learner_error_on_held_out_noisy_demonstration_states():
    # Laskey et al.'s update: the learner's error pi_theta(s) - pi_expert(s) on states of the (noisy)
    # demonstrations, here the held-out episodes of the round, not the ones it was trained on.
    def zero_learner(data, seed):
        return lambda obs: np.zeros((len(np.atleast_2d(obs)), 2))   # its error is -pi_expert(s)

    _, history = dart.train(TASK, n_rounds=3, episodes_per_round=5, initial_noise=0.01, fit=zero_learner,
                            seed=0)
    for k in (1, 2):   # round k's demonstrations (noise Sigma_k) give Sigma_{k+1}
        demos = collect.collect([TASK], 5, seed=10_000 * k, noise_cov=history["noise_cov"][k - 1])
        held = Transitions.from_trajectories(demos.trajectories[:1]).acts
        kept = Transitions.from_trajectories(demos.trajectories[1:]).acts
        np.testing.assert_allclose(history["noise_cov"][k], held.T @ held / len(held), rtol=1e-6)  # float32
        assert not np.allclose(history["noise_cov"][k], kept.T @ kept / len(kept))


def test_ensemble_snapshots_are_the_shorter_runs():
    g = np.random.default_rng(0)
    obs = g.normal(size=(100, 3))
    data = Transitions(obs, np.tanh(obs[:, :2]))
    long, history = ensemble.train(data, n_members=2, n_steps=60, seed=3, snapshots=(20, 60))
    short, _ = ensemble.train(data, n_members=2, n_steps=20, seed=3)
    assert sorted(history["snapshots"]) == [20, 60]
    np.testing.assert_allclose(history["snapshots"][20].predict_all(obs), short.predict_all(obs), atol=1e-6)
    np.testing.assert_allclose(history["snapshots"][60].predict_all(obs), long.predict_all(obs), atol=1e-6)
    with pytest.raises(ValueError, match="snapshots"):
        ensemble.train(data, n_members=1, n_steps=10, snapshots=(11,))
