"""The blind question-4 protocol of ilcourse.diagnose (notebook 07a, section 5)."""

import hashlib
import json
import math

import numpy as np
import pytest

from ilcourse import collect, diagnose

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
