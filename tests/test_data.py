import json
import zipfile

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from ilcourse import data
from ilcourse.data import Trajectory, Transitions, load, rollout, save


def make_traj(T=5, obs_dim=3, act_dim=2, seed=0, **kw):
    rng = np.random.default_rng(seed)
    return Trajectory(rng.normal(size=(T + 1, obs_dim)), rng.normal(size=(T, act_dim)), **kw)


# ---------------------------------------------------------------- Trajectory validation
def test_trajectory_lengths():
    t = make_traj(T=4, rews=np.ones(4), infos=[{}] * 4, terminal=True)
    assert len(t) == 4 and t.obs.shape == (5, 3) and t.ret == 4.0 and t.terminal


def test_trajectory_rejects_off_by_one():
    with pytest.raises(ValueError, match=r"obs must have one more row than acts.*5 rows.*5 rows"):
        Trajectory(np.zeros((5, 3)), np.zeros((5, 2)))


def test_trajectory_rejects_bad_rews_and_infos():
    with pytest.raises(ValueError, match=r"rews must have shape \(4,\).*got \(3,\)"):
        make_traj(T=4, rews=np.ones(3))
    with pytest.raises(ValueError, match=r"infos must have 4 entries.*got 2"):
        make_traj(T=4, infos=[{}, {}])
    with pytest.raises(TypeError, match="infos must be a list of dicts"):
        make_traj(T=2, infos=[{}, 3])
    with pytest.raises(ValueError, match="obs must have a leading time axis"):
        Trajectory(np.float64(1.0), np.zeros(0))
    with pytest.raises(TypeError, match="acts must be a numeric array"):
        Trajectory(np.zeros((3, 1)), np.array([[1], [1, 2]], dtype=object))


def test_is_success_reads_last_info():
    t = make_traj(T=2, infos=[{"is_success": False}, {"is_success": True}])
    assert t.is_success
    assert not make_traj(T=2).is_success


# ---------------------------------------------------------------- Transitions
def test_transitions_from_trajectories_drops_last_obs():
    trajs = [make_traj(T=3, seed=0), make_traj(T=4, seed=1)]
    D = Transitions.from_trajectories(trajs)
    assert len(D) == 7
    np.testing.assert_array_equal(D.obs[:3], trajs[0].obs[:3])
    np.testing.assert_array_equal(D.obs[3:], trajs[1].obs[:4])
    np.testing.assert_array_equal(D.acts[3:], trajs[1].acts)


def test_transitions_aggregation_keeps_every_pair():
    a = Transitions(np.arange(6.0).reshape(3, 2), np.arange(3.0))
    b = Transitions(np.arange(4.0).reshape(2, 2) + 100, np.arange(2.0) + 100)
    D = a + b
    assert len(D) == 5
    np.testing.assert_array_equal(D.obs, np.concatenate([a.obs, b.obs]))
    np.testing.assert_array_equal(Transitions.concatenate([a, b, b]).acts[-2:], b.acts)


def test_transitions_errors():
    with pytest.raises(ValueError, match="same number of rows.*got 3 and 2"):
        Transitions(np.zeros((3, 2)), np.zeros((2, 1)))
    with pytest.raises(ValueError, match="different shapes"):
        Transitions(np.zeros((3, 2)), np.zeros(3)) + Transitions(np.zeros((3, 4)), np.zeros(3))
    with pytest.raises(ValueError, match="at least one Trajectory"):
        Transitions.from_trajectories([])
    with pytest.raises(TypeError, match=r"trajectories\[0\] must be a Trajectory"):
        Transitions.from_trajectories([np.zeros(3)])
    D = Transitions(np.zeros((4, 2)), np.zeros(4))
    with pytest.raises(ValueError, match="batch_size must be an int >= 1, got 0"):
        next(D.minibatches(0))
    with pytest.raises(ValueError, match=r"val_fraction must be a number in \[0, 1\), got 1.5"):
        D.split(1.5)


def test_transitions_indexing_split_and_minibatches():
    D = Transitions(np.arange(20.0).reshape(10, 2), np.arange(10))
    assert len(D[2]) == 1 and D[2].acts[0] == 2
    assert len(D[2:5]) == 3
    train, val = D.split(0.3, seed=1)
    assert len(train) == 7 and len(val) == 3
    assert sorted(np.concatenate([train.acts, val.acts]).tolist()) == list(range(10))
    batches = list(D.minibatches(4, seed=3))
    assert [len(b[1]) for b in batches] == [4, 4, 2]
    seen = np.sort(np.concatenate([b[1] for b in batches]))
    np.testing.assert_array_equal(seen, np.arange(10))
    again = list(D.minibatches(4, seed=3))
    assert all(np.array_equal(x[1], y[1]) for x, y in zip(batches, again))


# ---------------------------------------------------------------- rollout
class CountingEnv(gym.Env):
    """obs = [step, seed-dependent offset]; ends after 4 steps (truncated) or when a < 0 (terminated)."""

    observation_space = gym.spaces.Box(-np.inf, np.inf, (2,))
    action_space = gym.spaces.Box(-1, 1, (1,))

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        self.t, self.offset = 0, float(self.np_random.random())
        return np.array([0.0, self.offset]), {}

    def step(self, action):
        self.t += 1
        terminated = bool(action[0] < 0)
        obs = np.array([float(self.t), self.offset])
        return obs, 1.0, terminated, self.t >= 4, {"is_success": self.t >= 4}


def test_rollout_shapes_seeds_and_flags():
    env = CountingEnv()
    trajs = rollout(env, lambda o: np.array([0.5]), n_episodes=3, seed=10)
    assert [len(t) for t in trajs] == [4, 4, 4]
    assert all(t.obs.shape == (5, 2) and t.acts.shape == (4, 1) for t in trajs)
    assert all(not t.terminal and t.is_success and t.ret == 4.0 for t in trajs)
    again = rollout(env, lambda o: np.array([0.5]), n_episodes=3, seed=10)
    assert all(np.array_equal(a.obs, b.obs) for a, b in zip(trajs, again))
    assert trajs[0].obs[0, 1] != trajs[1].obs[0, 1]  # episode i uses seed + i
    stopped = rollout(env, lambda o: np.array([-1.0]), n_episodes=1)
    assert len(stopped[0]) == 1 and stopped[0].terminal
    short = rollout(env, lambda o: np.array([0.5]), n_episodes=1, max_steps=2)
    assert len(short[0]) == 2


def test_rollout_calls_policy_reset_and_checks_args():
    class P:
        resets = 0

        def reset(self):
            P.resets += 1

        def __call__(self, obs):
            return np.array([0.1])

    rollout(CountingEnv(), P(), n_episodes=3)
    assert P.resets == 3
    with pytest.raises(ValueError, match="n_episodes must be an int >= 1, got 0"):
        rollout(CountingEnv(), P(), n_episodes=0)
    with pytest.raises(TypeError, match="policy must be callable"):
        rollout(CountingEnv(), "expert", n_episodes=1)


# ---------------------------------------------------------------- save / load
def assert_same(a: list[Trajectory], b: list[Trajectory]):
    assert len(a) == len(b)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.obs, y.obs)
        assert x.obs.dtype == y.obs.dtype and x.acts.dtype == y.acts.dtype
        np.testing.assert_array_equal(x.acts, y.acts)
        assert (x.rews is None) == (y.rews is None)
        if x.rews is not None:
            np.testing.assert_array_equal(x.rews, y.rews)
        assert x.terminal == y.terminal
        assert _infos_equal(x.infos, y.infos)


def _infos_equal(a, b):
    return json.dumps(data.to_jsonable(a, "a"), sort_keys=True) == json.dumps(
        data.to_jsonable(b, "b"), sort_keys=True
    )


def test_save_load_round_trip(tmp_path):
    trajs = [
        make_traj(T=3, rews=np.arange(3.0), infos=[{"is_success": np.bool_(i == 2), "d": 0.5}
                                                    for i in range(3)], terminal=True),
        make_traj(T=0, seed=2),
        make_traj(T=5, seed=3, infos=[{"v": np.arange(2.0)}] * 5),
    ]
    path = save(tmp_path / "demos.npz", trajs)
    assert path.name == "demos.npz"
    back = load(path)
    assert_same(trajs, back)
    assert isinstance(back[2].infos[0]["v"], np.ndarray)


@settings(max_examples=40, deadline=None)
@given(
    draw=st.data(),
    lengths=st.lists(st.integers(0, 6), min_size=1, max_size=4),
    obs_dim=st.integers(1, 3),
    act_dim=st.integers(1, 2),
    dtype=st.sampled_from([np.float32, np.float64, np.int64]),
    with_rews=st.booleans(),
    terminal=st.booleans(),
)
def test_round_trip_property(tmp_path_factory, draw, lengths, obs_dim, act_dim, dtype, with_rews,
                             terminal):
    """Whatever the episodes hold (any finite or infinite values, empty episodes, every
    dtype), save -> load gives them back bit for bit."""
    elements = hnp.from_dtype(np.dtype(dtype), allow_nan=False)
    trajs = []
    for T in lengths:
        obs = draw.draw(hnp.arrays(dtype, (T + 1, obs_dim), elements=elements))
        acts = draw.draw(hnp.arrays(dtype, (T, act_dim), elements=elements))
        rews = draw.draw(hnp.arrays(np.float64, (T,), elements=st.floats(-1e9, 1e9))) \
            if with_rews else None
        infos = [{"is_success": draw.draw(st.booleans()), "x": draw.draw(st.floats(-1, 1))}
                 for _ in range(T)]
        trajs.append(Trajectory(obs, acts, rews, infos, terminal=terminal))
    path = tmp_path_factory.mktemp("rt") / "d.npz"
    assert_same(trajs, load(save(path, trajs)))


def test_load_errors_name_the_file(tmp_path):
    good = save(tmp_path / "good.npz", [make_traj(T=50)])
    raw = good.read_bytes()

    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(raw[: len(raw) // 2])
    with pytest.raises(ValueError, match=r"truncated\.npz: truncated or corrupted"):
        load(truncated)

    corrupted = tmp_path / "corrupted.npz"
    flipped = bytearray(raw)
    # flip bytes inside the compressed obs payload (after the first local header)
    for i in range(200, 260):
        flipped[i] ^= 0xFF
    corrupted.write_bytes(bytes(flipped))
    with pytest.raises(ValueError, match=r"corrupted\.npz: .*corrupted"):
        load(corrupted)

    wrong_version = tmp_path / "v99.npz"
    with np.load(good) as npz:
        fields = {k: npz[k] for k in npz.files}
    fields["format_version"] = np.asarray(99)
    with open(wrong_version, "wb") as f:
        np.savez(f, **fields)
    with pytest.raises(ValueError, match=r"v99\.npz: format version 99 is not supported"):
        load(wrong_version)

    not_ours = tmp_path / "other.npz"
    with open(not_ours, "wb") as f:
        np.savez(f, x=np.zeros(3))
    with pytest.raises(ValueError, match=r"other\.npz: not an ilcourse dataset, missing fields"):
        load(not_ours)

    inconsistent = tmp_path / "inconsistent.npz"
    fields["format_version"] = np.asarray(data.FORMAT_VERSION)
    fields["lengths"] = np.asarray([49])
    with open(inconsistent, "wb") as f:
        np.savez(f, **fields)
    with pytest.raises(ValueError, match=r"inconsistent\.npz: corrupted dataset file \(episode"):
        load(inconsistent)

    with pytest.raises(FileNotFoundError, match="no dataset file at"):
        load(tmp_path / "missing.npz")
    assert zipfile.is_zipfile(good)


def test_save_errors(tmp_path):
    with pytest.raises(ValueError, match="at least one Trajectory"):
        save(tmp_path / "x.npz", [])
    with pytest.raises(TypeError, match=r"trajectories\[0\]\.infos\['f'\] must hold numbers.*got object"):
        save(tmp_path / "x.npz", [make_traj(T=1, infos=[{"f": object()}])])
    assert not (tmp_path / "x.npz").exists()


# ---------------------------------------------------------------- rollout_from (set_state)
@pytest.mark.parametrize("env_id", ["ilcourse/PushBox-v0", "ilcourse/Reacher-v0"])
def test_rollout_from_a_saved_state_continues_the_episode_exactly(env_id):
    from ilcourse.experts import expert_for

    env = gym.make(env_id)
    pi = expert_for(env)
    whole = rollout(env, pi, 1, seed=3)[0]
    # replay the first 10 steps by hand, save the state, continue from it in a fresh episode
    obs, _ = env.reset(seed=3)
    for t in range(10):
        obs, *_ = env.step(whole.acts[t])
    state = env.unwrapped.get_state()
    rest = data.rollout_from(env, pi, state, seed=3)
    assert np.array_equal(rest.obs[0], whole.obs[10])            # obs OF the state: no extra step
    assert len(rest) == len(whole) - 10                          # the step counter is part of the state
    assert rest.is_success == whole.is_success
    np.testing.assert_allclose(rest.obs, whole.obs[10:], atol=1e-5)


def test_rollout_from_a_perturbed_state_starts_there():
    env = gym.make("ilcourse/Reacher-v0")
    env.reset(seed=0)
    state = env.unwrapped.get_state()
    state["qpos"] = np.array([1.0, -0.5])
    traj = data.rollout_from(env, lambda o: np.zeros(2), state, seed=0, max_steps=5)
    q = np.arctan2(traj.obs[0, 2:4], traj.obs[0, 0:2])
    assert np.allclose(q, [1.0, -0.5]) and len(traj) == 5


def test_rollout_from_rejects_bad_input():
    env = gym.make("ilcourse/Reacher-v0")
    env.reset(seed=0)
    with pytest.raises(TypeError):
        data.rollout_from(env, lambda o: np.zeros(2), [0.0, 1.0])
    with pytest.raises(TypeError):
        data.rollout_from(gym.make("CartPole-v1"), lambda o: 0, {"t": 0})
    with pytest.raises(ValueError):
        data.rollout_from(env, lambda o: np.zeros(2), env.unwrapped.get_state(), max_steps=0)
