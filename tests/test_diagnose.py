"""ilcourse.diagnose (notebook 07a): the blind question-4 protocol (section 5), then the coverage
experiment (per-seed evaluation, r(s) against failure, the interval of the within-seed failure gap)."""

import hashlib
import json
import math
from types import SimpleNamespace

import numpy as np
import pytest
import torch
from scipy import special

from ilcourse import collect, diagnose
from ilcourse.algos import ensemble
from ilcourse.data import Trajectory, Transitions
from ilcourse.evaluation import Episodes, mean_ci

TASK = collect.Task("right half", collect.REACHER, {"horizon": 20, "tolerance": 0.02},
                    region=collect.TargetSector(-math.pi / 2, math.pi / 2))


def test_the_committed_protocol_has_a_threshold_for_every_test_and_its_hash():
    protocol, digest = diagnose.load_protocol()
    assert [t["statistic"] for t in protocol["tests_in_order"]] == [n for n, _, _ in diagnose.PROTOCOL_TESTS]
    assert set(protocol["thresholds"]) == {n for n, _, _ in diagnose.PROTOCOL_TESTS}
    assert len(digest) == 64 and all(c in "0123456789abcdef" for c in digest)
    # the reference systems' own statistics sit at or below the thresholds computed from them
    for name, value in protocol["thresholds"].items():
        assert max(r[name] for r in protocol["reference_statistics_per_system"]) <= value + 1e-9


def test_load_protocol_hashes_the_bytes_and_rejects_a_file_without_a_threshold(tmp_path):
    good = {"thresholds": {n: 0.5 for n, _, _ in diagnose.PROTOCOL_TESTS}}
    path = tmp_path / "p.json"
    path.write_text(json.dumps(good))
    _, digest = diagnose.load_protocol(path)
    assert digest == hashlib.sha256(path.read_bytes()).hexdigest()
    del good["thresholds"]["stranded_fraction"]
    path.write_text(json.dumps(good))
    with pytest.raises(ValueError, match="stranded_fraction"):
        diagnose.load_protocol(path)


def test_the_protocol_names_the_first_test_that_fires_and_reports_all():
    th = {"obs_far_fraction": 0.1, "replay_deviation": 1e-6, "onpath_error": 0.03, "stranded_fraction": 0.25}
    calm = {"obs_far_fraction": 0.0, "replay_deviation": 0.0, "onpath_error": 0.01, "stranded_fraction": 0.1}
    assert diagnose.name_by_protocol(calm, th) == diagnose.NOT_ONE and diagnose.fired_tests(calm, th) == []
    assert diagnose.name_by_protocol({**calm, "stranded_fraction": 0.5}, th) == "missing recovery"
    # a policy that never learnt the demonstrations strands too: test 3 answers first, "not one of these"
    weak_policy = {**calm, "onpath_error": 0.3, "stranded_fraction": 0.5}
    assert diagnose.fired_tests(weak_policy, th) == [diagnose.NOT_ONE, "missing recovery"]
    assert diagnose.name_by_protocol(weak_policy, th) == diagnose.NOT_ONE
    both = {**calm, "obs_far_fraction": 0.8, "replay_deviation": 0.4}
    assert diagnose.fired_tests(both, th) == ["observation shift", "action/dynamics shift"]
    assert diagnose.name_by_protocol(both, th) == "observation shift"
    # a statistic exactly at its threshold does not fire
    assert diagnose.fired_tests({**calm, "stranded_fraction": 0.25}, th) == []


def test_protocol_thresholds_are_a_high_quantile_over_reference_systems_with_a_rounding_floor():
    ref = [{"init_far": np.r_[np.ones(5), np.zeros(95)], "replay": np.zeros(10),
            "onpath_error": np.full(50, 0.01), "stranded": np.r_[np.ones(15), np.zeros(85)]}
           for _ in range(2)]
    th = diagnose.protocol_thresholds(ref, quantile=0.99)
    assert 0.05 + 0.02 < th["obs_far_fraction"] < 0.05 + 0.08      # binomial(100, 0.05)'s upper tail
    assert 0.15 + 0.04 < th["stranded_fraction"] < 0.15 + 0.12
    assert 0 < th["replay_deviation"] <= 1e-6                     # an exact replay: only the rounding floor
    assert th["onpath_error"] == pytest.approx(0.01, abs=2e-6)
    # a worse reference system raises the threshold: systems are drawn at random, not pooled away
    worse = ref + [{**ref[0], "stranded": np.r_[np.ones(40), np.zeros(60)]}]
    assert diagnose.protocol_thresholds(worse)["stranded_fraction"] > 0.4
    with pytest.raises(ValueError):
        diagnose.protocol_thresholds(ref, quantile=1.0)
    with pytest.raises(ValueError):
        diagnose.protocol_thresholds([])


def test_statistics_of_the_training_data_itself_are_calm_and_a_weaker_motor_shows_in_the_replay():
    demos = collect.collect([TASK], 6, noise_cov=0.01)
    heldout = collect.rollout_expert(TASK, collect.episode_seeds(TASK, 4, start=10**6), noise_cov=0.01)
    expert_labels = {id(t): t.acts for t in heldout}

    def perfect(obs):  # answers the held-out labels exactly on the held-out states, zeros elsewhere
        obs = np.atleast_2d(obs)
        for t in heldout:
            if len(t.obs) - 1 == len(obs) and np.array_equal(t.obs[:-1], obs):
                return expert_labels[id(t)]
        return np.zeros((len(obs), 2))

    ref = diagnose.system_reference(perfect, demos.trajectories, demos.episode_seeds, heldout, n_replays=3)
    assert np.allclose(ref["onpath_error"], 0.0)
    same = diagnose.deployment_statistics(TASK.make_env, demos.trajectories, ref)
    assert same["init_far"].sum() == 0                       # the training starts are covered
    assert np.all(same["replay"] == 0.0) and same["replay"].shape == (3,)
    assert same["stranded"].sum() == 0                       # training episodes stay on the training states
    weak = collect.Task("weak", TASK.env_id, TASK.env_kwargs, region=TASK.region, actuator_gain=0.5)
    changed = diagnose.deployment_statistics(weak.make_env, demos.trajectories, ref)
    assert np.all(changed["replay"] > 0.05)
    summary = diagnose.protocol_summary(changed)
    assert set(summary) == {n for n, _, _ in diagnose.PROTOCOL_TESTS}


def test_onpath_error_is_the_policy_error_on_the_expert_states():
    heldout = collect.rollout_expert(TASK, collect.episode_seeds(TASK, 2, start=10**6))

    def off_by_half(obs):
        return np.clip(heldout[0].acts, -1, 1) + 0.5

    errors = diagnose.onpath_errors(off_by_half, heldout[:1])
    theirs = np.clip(heldout[0].acts, -1, 1)
    expected = np.mean(((np.clip(theirs + 0.5, -1, 1) - theirs) ** 2).sum(-1))
    assert errors.shape == (1,) and errors[0] == pytest.approx(expected, rel=1e-6)


# ---------------------------------------------------------------------------------------------
# Notebook 07a's coverage experiment: per-seed evaluation, r(s) against failure, and the interval
# of the within-seed failure gap between episodes that strayed far and those that stayed near
# ---------------------------------------------------------------------------------------------

COVERAGE_TASK = collect.Task("r", collect.REACHER, {"horizon": 10},
                             region=collect.TargetSector(-math.pi / 2, math.pi / 2))


def test_evaluate_members_uses_the_same_episode_seeds_for_every_seed():
    torch.manual_seed(0)
    draws = collect.independent_draws([COVERAGE_TASK], 2, [0, 1])
    (policy,), _ = ensemble.train_conditions([draws], n_steps=5)
    episodes = diagnose.evaluate_members(policy, COVERAGE_TASK, 4, keep_trajectories=True)
    assert len(episodes) == 2
    assert np.array_equal(episodes[0].episode_seeds, episodes[1].episode_seeds)
    assert np.array_equal(episodes[0].episode_seeds, collect.episode_seeds(COVERAGE_TASK, 4, start=10**8))
    assert diagnose.success_matrix(episodes).shape == (2, 4)


def _episodes(paths, success):
    trajs = [Trajectory(np.asarray(p, dtype=float), np.zeros((len(p) - 1, 1)), np.zeros(len(p) - 1), [{}] *
                        (len(p) - 1)) for p in paths]
    n = len(paths)
    return Episodes(np.asarray(success), np.zeros(n), np.full(n, 1), np.arange(n), trajs)


def test_coverage_vs_failure_measures_r_against_each_seeds_own_data():
    data = Transitions(np.array([[0.0, 0.0], [2.0, 0.0], [0.0, 2.0]]), np.zeros((3, 1)))  # std (0.94, 0.94)
    scale = data.obs.std(0)
    # episode 1 stays on the data (r = 0), episode 2 leaves it to (4, 0): r = 2 / 0.943 = 2.12
    ep = _episodes([[[0, 0], [2, 0]], [[0, 0], [4, 0]]], [True, False])
    out = diagnose.coverage_vs_failure([data], [ep])
    assert np.allclose(out["state_distance"], [0, 0, 0, 2 / scale[0]])
    assert out["state_failed"].tolist() == [False, False, True, True]
    assert np.allclose(out["episode_max"], [0, 2 / scale[0]])
    assert out["episode_failed"].tolist() == [False, True]
    # a Demos-like object (with .transitions()) works as well; evaluations without trajectories do not
    wrapped = SimpleNamespace(transitions=lambda: data)
    assert np.allclose(diagnose.coverage_vs_failure([wrapped], [ep])["state_distance"], out["state_distance"])
    bare = Episodes(ep.success, ep.returns, ep.lengths, ep.episode_seeds, None)
    with pytest.raises(ValueError, match="keep_trajectories"):
        diagnose.coverage_vs_failure([data], [bare])


def test_failure_by_distance_bins_by_quantile():
    distance = np.arange(100.0)
    centres, rates = diagnose.failure_by_distance(distance, distance >= 50, n_bins=10)
    assert np.allclose(rates, [0] * 5 + [1] * 5)
    assert np.allclose(centres, np.arange(10) * 10 + 4.5)
    with pytest.raises(ValueError, match="n_bins"):
        diagnose.failure_by_distance(distance, distance > 1, n_bins=0)
    with pytest.raises(ValueError, match="same length"):
        diagnose.failure_by_distance(distance, distance[:5] > 1)


def test_gap_values_average_to_each_seeds_gap_and_refuse_a_one_sided_seed():
    far = np.array([[1, 1, 0, 0], [1, 0, 0, 0]], dtype=bool)
    failed = np.array([[1, 0, 0, 0], [1, 1, 0, 1]], dtype=float)
    # seed 0: 1/2 of the far episodes fail, 0/2 of the near ones; seed 1: 1/1 against 2/3
    v = diagnose.gap_values(far, failed)
    assert v.shape == (2, 4)
    assert np.allclose(v.mean(1), [0.5, 1 - 2 / 3])
    assert mean_ci(v).estimate == pytest.approx(np.mean([0.5, 1 / 3]))
    with pytest.raises(ValueError, match=r"seeds \[1\]"):
        diagnose.gap_values(np.array([[1, 0], [1, 1]], dtype=bool), np.zeros((2, 2)))
    with pytest.raises(ValueError, match="shape"):
        diagnose.gap_values(far, failed[:, :3])


def _stray_and_fail(rng, n_seeds, n_episodes, sigma_seed, sigma_episode, link_sd):
    # episode difficulty b_e, shared by every seed, makes an episode both likelier to stray and to
    # fail; each seed has its own level a_s and its own strength of the link
    a = rng.normal(0, sigma_seed, (n_seeds, 1))
    link = 1.5 + rng.normal(0, link_sd, (n_seeds, 1))
    b = rng.normal(0, sigma_episode, (1, n_episodes))
    shape = (n_seeds, n_episodes)
    far = rng.random(shape) < special.expit(-0.5 + b + rng.normal(0, 0.5, shape))
    failed = rng.random(shape) < special.expit(-1.5 + a + b + link * far)
    return far, failed.astype(float)


@pytest.mark.parametrize("n_seeds", [5, 3])
def test_gap_interval_keeps_its_95_percent_under_the_crossed_design(n_seeds):
    rng = np.random.default_rng(7)
    grid = {"no effects": (0.0, 0.0, 0.0), "seed-dominated": (1.0, 0.3, 0.8),
            "episode-dominated": (0.1, 3.0, 0.1), "both": (0.5, 1.5, 0.5)}
    coverage = {}
    for name, setting in grid.items():
        far, failed = _stray_and_fail(rng, 2000, 2000, *setting)   # the population gap
        truth = np.mean((far * failed).sum(1) / far.sum(1) - (~far * failed).sum(1) / (~far).sum(1))
        hits = []
        for _ in range(400):
            far, failed = _stray_and_fail(rng, n_seeds, 100, *setting)
            ci = mean_ci(diagnose.gap_values(far, failed))
            hits.append(ci.low <= truth <= ci.high)
        coverage[name] = np.mean(hits)
    print(f"\n{n_seeds} seeds x 100 episodes, failure gap far - near:", coverage)
    assert min(coverage.values()) >= 0.93, coverage
