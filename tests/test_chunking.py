"""Action chunking: chunk targets, open-loop and temporally ensembled execution, bad chunk sizes;
the ensemble's fallback gate."""

import numpy as np
import pytest

from ilcourse.algos import chunking, ensemble
from ilcourse.data import Trajectory


def _traj(T=4):
    acts = np.arange(2 * T, dtype=float).reshape(T, 2)
    return Trajectory(np.arange(T + 1, dtype=float)[:, None].repeat(3, 1), acts)


def test_chunk_targets_are_the_next_k_actions_padded_with_the_last():
    data = chunking.chunk_targets([_traj()], 3)
    assert data.obs.shape == (4, 3) and data.acts.shape == (4, 6)
    np.testing.assert_array_equal(data.acts[0], [0, 1, 2, 3, 4, 5])
    np.testing.assert_array_equal(data.acts[3], [6, 7, 6, 7, 6, 7])  # padded at the episode's end
    np.testing.assert_array_equal(chunking.chunk_targets([_traj()], 1).acts, _traj().acts)  # k=1 is BC


@pytest.mark.parametrize("k", [0, -2, 1.5, True])
def test_chunk_size_must_be_at_least_one(k):
    with pytest.raises(ValueError, match="chunk size"):
        chunking.chunk_targets([_traj()], k)
    with pytest.raises(ValueError, match="chunk size"):
        chunking.ChunkedPolicy(lambda o: np.zeros(2), k, 2)


def test_open_loop_queries_every_k_steps():
    calls = []

    def net(obs):
        calls.append(obs)
        return np.arange(6, dtype=float) + 10 * len(calls)  # chunk of 3 actions of 2

    policy = chunking.ChunkedPolicy(net, 3, 2, mode="open")
    actions = [policy(np.zeros(1)) for _ in range(4)]
    assert len(calls) == 2  # steps 0 and 3
    np.testing.assert_array_equal(actions[1], [12, 13])
    np.testing.assert_array_equal(actions[3], [20, 21])
    policy.reset()
    assert policy.t == 0 and not policy.plan


def test_temporal_ensembling_weights_the_oldest_chunk_most_as_act_does():
    # ACT (Zhao et al. 2023, imitate_episodes.py): weights exp(-k i), i = 0 for the OLDEST prediction
    chunks = iter([np.array([0.0, 0.0, 1.0, 1.0]), np.array([4.0, 4.0, 9.0, 9.0])])
    policy = chunking.ChunkedPolicy(lambda obs: next(chunks), 2, 2, mode="ensemble", ensemble_decay=np.log(2))
    np.testing.assert_allclose(policy(None), [0.0, 0.0])
    # step 1: chunk 0 (the oldest, i = 0, weight 1) says 1, chunk 1 (i = 1, weight 1/2) says 4
    np.testing.assert_allclose(policy(None), [(1 + 0.5 * 4) / 1.5] * 2)


def test_temporal_ensembling_default_is_acts_constant():
    policy = chunking.ChunkedPolicy(lambda obs: np.zeros(4), 2, 2, mode="ensemble")
    assert policy.decay == pytest.approx(0.01)


def test_bad_mode():
    with pytest.raises(ValueError, match="mode"):
        chunking.ChunkedPolicy(lambda o: o, 2, 2, mode="closed")


def test_train_outputs_k_actions_and_fallback_hands_over():
    trajs = [Trajectory(np.random.default_rng(i).normal(size=(6, 3)), np.zeros((5, 2))) for i in range(3)]
    policy, _ = chunking.train(trajs, 4, n_members=2, n_steps=20)
    assert policy.out_dim == 8
    gated = ensemble.FallbackPolicy(policy, lambda obs: np.ones(2), threshold=0.0)  # always uncertain
    gated.reset()
    inner = ensemble.FallbackPolicy(policy.subset([0, 1]), lambda obs: np.ones(2), threshold=1e9)
    inner.reset()
    assert inner(trajs[0].obs[0]).shape == (8,) and inner.handovers == [None]
    np.testing.assert_array_equal(gated(trajs[0].obs[0]), [1.0, 1.0])
    assert gated.handovers == [0]
    with pytest.raises(ValueError, match="threshold"):
        ensemble.FallbackPolicy(policy, lambda o: o, threshold=-1.0)
