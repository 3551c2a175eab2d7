"""Flow matching over action chunks: a 1-D bimodal target's two modes recovered, same seed same
samples, bad inputs."""

import numpy as np
import pytest

from ilcourse.algos import flow_matching
from ilcourse.data import Transitions


def bimodal(n=600, seed=0):
    g = np.random.default_rng(seed)
    acts = np.where(g.random(n) < 0.5, -1.0, 1.0) + 0.05 * g.normal(size=n)
    return Transitions(np.zeros((n, 1), np.float32), acts[:, None].astype(np.float32))


@pytest.fixture(scope="module")
def flow():
    return flow_matching.train(bimodal(), n_steps=1500, hidden=(64, 64), seed=0)[0]


def test_samples_recover_both_modes_not_their_mean(flow):
    x = flow.sample(np.zeros((1000, 1)), seed=1)[:, 0]
    near_left, near_right = np.mean(np.abs(x + 1) < 0.3), np.mean(np.abs(x - 1) < 0.3)
    assert 0.3 < near_left < 0.7 and 0.3 < near_right < 0.7, (near_left, near_right)
    assert np.mean(np.abs(x) < 0.5) < 0.1  # the average of the modes, where MSE would sit, is rare


def test_same_seed_same_samples(flow):
    a, b = flow.sample(np.zeros((20, 1)), seed=3), flow.sample(np.zeros((20, 1)), seed=3)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, flow.sample(np.zeros((20, 1)), seed=4))
    again = flow_matching.train(bimodal(), n_steps=20, hidden=(8,), seed=0)[0]
    twice = flow_matching.train(bimodal(), n_steps=20, hidden=(8,), seed=0)[0]
    np.testing.assert_array_equal(again.sample(np.zeros((5, 1)), seed=0),
                                  twice.sample(np.zeros((5, 1)), seed=0))


def test_chunk_policy_plays_a_sampled_chunk_open_loop(flow):
    two = flow_matching.train(Transitions(np.zeros((50, 1), np.float32), np.ones((50, 4), np.float32)),
                              n_steps=5, hidden=(8,), seed=0)[0]
    policy = flow_matching.FlowChunkPolicy(two, chunk=2, act_dim=2, execute=2)
    assert policy(np.zeros(1)).shape == (2,) and len(policy.plan) == 1
    policy.reset()
    assert policy.plan == []
    with pytest.raises(ValueError, match="chunk"):
        flow_matching.FlowChunkPolicy(two, chunk=3, act_dim=2)


def test_bad_inputs_raise_naming_the_argument(flow):
    with pytest.raises(ValueError, match="n_steps"):
        flow_matching.train(bimodal(), n_steps=0)
    with pytest.raises(ValueError, match="lr"):
        flow_matching.train(bimodal(), lr=-1.0)
    with pytest.raises(TypeError, match="transitions"):
        flow_matching.train({"obs": np.zeros((3, 1))})
    with pytest.raises(ValueError, match="acts"):
        flow_matching.train(Transitions(np.zeros((3, 1), np.float32), np.zeros(3, np.float32)))
    with pytest.raises(ValueError, match="obs"):
        flow.sample(np.zeros((4, 3)))
