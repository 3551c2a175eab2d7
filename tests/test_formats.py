"""ilcourse.formats: Minari and LeRobot v3 round trips lose nothing; the v3 schema check and the
readers fail clearly on missing columns, inconsistent timestamps, truncation and other versions."""

import json

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ilcourse import formats
from ilcourse.data import Trajectory

finite = st.floats(-1e6, 1e6, allow_nan=False, width=64)


@st.composite
def trajectories(draw):
    obs_dim, act_dim = draw(st.integers(1, 3)), draw(st.integers(1, 2))
    with_rews, with_infos = draw(st.booleans()), draw(st.booleans())
    out = []
    for _ in range(draw(st.integers(1, 3))):
        T = draw(st.integers(1, 5))
        obs = np.array(draw(st.lists(finite, min_size=(T + 1) * obs_dim, max_size=(T + 1) * obs_dim)))
        acts = np.array(draw(st.lists(finite, min_size=T * act_dim, max_size=T * act_dim)))
        rews = np.array(draw(st.lists(finite, min_size=T, max_size=T))) if with_rews else None
        infos = None
        if with_infos:
            infos = [{"distance": draw(finite), "is_success": draw(st.booleans())} for _ in range(T)]
        out.append(Trajectory(obs.reshape(T + 1, obs_dim), acts.reshape(T, act_dim), rews, infos,
                              terminal=draw(st.booleans())))
    return out


def assert_same(a: list, b: list):
    assert len(a) == len(b)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.obs, y.obs)
        np.testing.assert_array_equal(x.acts, y.acts)
        assert x.obs.dtype == y.obs.dtype and x.acts.dtype == y.acts.dtype
        assert (x.rews is None) == (y.rews is None)
        if x.rews is not None:
            np.testing.assert_array_equal(x.rews, y.rews)
        assert x.terminal == y.terminal
        assert (x.infos is None) == (y.infos is None)
        for u, v in zip(x.infos or [], y.infos or []):  # values may be numbers or arrays
            assert sorted(u) == sorted(v)  # HDF5 keeps keys in alphabetical order
            for k in u:
                assert type(u[k]) is type(v[k]), (k, type(u[k]), type(v[k]))
                np.testing.assert_array_equal(u[k], v[k])


_settings = settings(max_examples=15, deadline=None,
                     suppress_health_check=[HealthCheck.function_scoped_fixture])


@_settings
@given(trajs=trajectories())
def test_lerobot_round_trip_loses_nothing(tmp_path_factory, trajs):
    root = tmp_path_factory.mktemp("lr") / "ds"
    tasks = [f"task{i % 2}" for i in range(len(trajs))]
    formats.to_lerobot(root, trajs, fps=10, tasks=tasks)
    back, back_tasks = formats.from_lerobot(root)
    assert_same(trajs, back)
    assert back_tasks == tasks


@_settings
@given(trajs=trajectories())
def test_minari_round_trip_loses_nothing(tmp_path_factory, trajs):
    root = tmp_path_factory.mktemp("minari")
    tasks = [f"task{i % 2}" for i in range(len(trajs))]
    formats.to_minari(root, "toy-v0", trajs, tasks=tasks)
    back, back_tasks = formats.from_minari(root, "toy-v0", return_tasks=True)
    assert_same(trajs, back)
    assert back_tasks == tasks
    assert [p.name for p in root.iterdir()] == ["toy-v0"]  # nothing else left behind


def _toy(n=2, T=4):
    rng = np.random.default_rng(0)
    return [Trajectory(rng.normal(size=(T + 1, 3)), rng.normal(size=(T, 2)), rng.normal(size=T))
            for _ in range(n)]


@pytest.fixture
def lerobot_dir(tmp_path):
    return formats.to_lerobot(tmp_path / "ds", _toy(), fps=50)


def _rewrite_data(root, change):
    path = root / formats.DATA_PATH.format(chunk_index=0, file_index=0)
    pq.write_table(change(pq.read_table(path)), path)


def test_layout_and_info(lerobot_dir):
    info = formats.check_lerobot(lerobot_dir)
    assert info["codebase_version"] == "v3.0" and info["total_frames"] == 8
    assert (lerobot_dir / "meta/episodes/chunk-000/file-000.parquet").exists()
    assert (lerobot_dir / "meta/tasks.parquet").exists() and (lerobot_dir / "meta/stats.json").exists()
    assert not list(lerobot_dir.parent.glob(".*partial*"))  # the staging directory was renamed


@pytest.mark.parametrize("column", ["timestamp", "frame_index", "action", "observation.state"])
def test_schema_check_fails_on_a_missing_column(lerobot_dir, column):
    _rewrite_data(lerobot_dir, lambda t: t.drop_columns([column]))
    with pytest.raises(ValueError, match=column):
        formats.check_lerobot(lerobot_dir)


def test_schema_check_fails_on_an_inconsistent_timestamp(lerobot_dir):
    def shift(table):
        ts = table["timestamp"].to_numpy().copy()
        ts[5] += 0.01  # half a frame late at 50 fps
        return table.set_column(table.column_names.index("timestamp"), "timestamp", pa.array(ts))
    _rewrite_data(lerobot_dir, shift)
    with pytest.raises(ValueError, match="timestamp"):
        formats.check_lerobot(lerobot_dir)


def test_wrong_version_and_truncated_files(lerobot_dir):
    info_path = lerobot_dir / "meta/info.json"
    info = json.loads(info_path.read_text())
    info_path.write_text(json.dumps({**info, "codebase_version": "v2.1"}))
    with pytest.raises(ValueError, match="v2.1"):
        formats.check_lerobot(lerobot_dir)
    info_path.write_text(json.dumps(info))
    data = lerobot_dir / formats.DATA_PATH.format(chunk_index=0, file_index=0)
    data.write_bytes(data.read_bytes()[: len(data.read_bytes()) // 2])
    with pytest.raises(ValueError, match="truncated"):
        formats.from_lerobot(lerobot_dir)


def test_episodes_that_disagree_in_shape_are_refused(tmp_path):
    bad = _toy(1) + [Trajectory(np.zeros((3, 4)), np.zeros((2, 2)))]
    with pytest.raises(ValueError, match=r"trajectories\[1\]"):
        formats.to_lerobot(tmp_path / "ds", bad)
    with pytest.raises(ValueError, match=r"trajectories\[1\]"):
        formats.to_minari(tmp_path, "bad-v0", bad)
    assert not any(tmp_path.iterdir())  # nothing half-written


def test_existing_dataset_is_not_overwritten_silently(lerobot_dir):
    with pytest.raises(FileExistsError):
        formats.to_lerobot(lerobot_dir, _toy())
    formats.to_lerobot(lerobot_dir, _toy(3), overwrite=True)
    assert formats.check_lerobot(lerobot_dir)["total_episodes"] == 3


def test_truncated_minari_file(tmp_path):
    path = formats.to_minari(tmp_path, "toy-v0", _toy()) / "data" / "main_data.hdf5"
    path.write_bytes(path.read_bytes()[:200])
    with pytest.raises(ValueError, match="toy-v0"):
        formats.from_minari(tmp_path, "toy-v0")


def test_streaming_reader_yields_the_frames(lerobot_dir, tmp_path):
    stream = formats.stream_lerobot(lerobot_dir, cache_dir=tmp_path / "hf")
    import datasets
    assert isinstance(stream, datasets.IterableDataset)  # lazily read, not loaded into memory
    rows = list(stream)
    assert len(rows) == 8 and [r["frame_index"] for r in rows] == [0, 1, 2, 3] * 2
    np.testing.assert_allclose(rows[5]["action"], _toy()[1].acts[1])


# ----------------------------------------------------------------------------------------------
# LeRobot's tasks file: the strings are the pandas index, read as LeRobot reads them
# ----------------------------------------------------------------------------------------------


def test_tasks_are_the_pandas_index_as_lerobot_reads_them(tmp_path):
    import pandas as pd

    tasks = ["reach", "push left", "reach", "steer"]
    root = formats.to_lerobot(tmp_path / "ds", _toy(4), tasks=tasks)
    table = pd.read_parquet(root / formats.TASKS_PATH)  # LeRobot's load_tasks
    assert table.index.name == "task" and list(table.columns) == ["task_index"]
    frames = pq.read_table(root / formats.DATA_PATH.format(chunk_index=0, file_index=0))
    episode = frames["episode_index"].to_numpy()
    # LeRobotDataset.__getitem__: item["task"] = meta.tasks.iloc[task_index].name
    read = [table.iloc[i].name for i in frames["task_index"].to_numpy()]
    assert read == [tasks[e] for e in episode]


def test_schema_check_refuses_tasks_as_a_plain_column(lerobot_dir):
    # The layout a LeRobot reader misreads: it would hand the policy task = 0 instead of "task".
    pq.write_table(pa.table({"task_index": [0], "task": ["task"]}), lerobot_dir / formats.TASKS_PATH)
    with pytest.raises(ValueError, match="pandas index"):
        formats.check_lerobot(lerobot_dir)


def test_schema_check_refuses_tasks_out_of_task_index_order(tmp_path):
    import pandas as pd

    root = formats.to_lerobot(tmp_path / "ds", _toy(2), tasks=["a", "b"])
    pd.DataFrame({"task_index": [1, 0]}, index=pd.Index(["b", "a"], name="task")).to_parquet(
        root / formats.TASKS_PATH)  # iloc[0] would now be "b", the task of task_index 1
    with pytest.raises(ValueError, match="position"):
        formats.check_lerobot(root)


def test_schema_check_refuses_episode_tasks_that_disagree_with_the_frames(tmp_path):
    root = formats.to_lerobot(tmp_path / "ds", _toy(2), tasks=["a", "b"])
    path = root / formats.EPISODES_PATH.format(chunk_index=0, file_index=0)
    table = pq.read_table(path)
    swapped = pa.array([["b"], ["a"]], type=pa.list_(pa.string()))
    pq.write_table(table.set_column(table.column_names.index("tasks"), "tasks", swapped), path)
    with pytest.raises(ValueError, match="episode 0 lists tasks"):
        formats.check_lerobot(root)


def test_without_rewards_no_reward_column_and_no_nan(tmp_path):
    trajs = [Trajectory(t.obs, t.acts) for t in _toy()]
    root = formats.to_lerobot(tmp_path / "ds", trajs, fps=10)
    info = formats.check_lerobot(root)
    assert "next.reward" not in info["features"] and info["fps"] == 10
    frames = pq.read_table(root / formats.DATA_PATH.format(chunk_index=0, file_index=0))
    assert "next.reward" not in frames.column_names
    stats = json.loads((root / "meta/stats.json").read_text())
    assert set(stats) == set(info["features"])  # every feature has its statistics
    assert all(t.rews is None for t in formats.from_lerobot(root)[0])


# ----------------------------------------------------------------------------------------------
# Minari: the env that made the data, task labels, reset infos, Minari's dataset ids
# ----------------------------------------------------------------------------------------------


def _load_minari(root, dataset_id, monkeypatch):
    import minari

    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    return minari.load_dataset(dataset_id)


@pytest.mark.parametrize("env_id", ["ilcourse/PushBox-v0", "ilcourse/Reacher-v0", "ilcourse/Steer-v0"])
def test_recover_environment_rebuilds_the_env_that_made_the_data(tmp_path, monkeypatch, env_id):
    import gymnasium as gym

    from ilcourse.data import rollout

    env = gym.make(env_id)
    env.action_space.seed(0)
    trajs = rollout(env, lambda obs: env.action_space.sample(), n_episodes=2, seed=3, max_steps=6)
    formats.to_minari(tmp_path, "ilcourse/random-v0", trajs, env=env_id)
    dataset = _load_minari(tmp_path, "ilcourse/random-v0", monkeypatch)
    assert dataset.env_spec is not None and dataset.env_spec.id == env_id
    recovered = dataset.recover_environment()
    # The recovered env is the one that made the data: same reset from the same seed, and the
    # recorded actions replayed give the recorded observations.
    obs, _ = recovered.reset(seed=3)
    np.testing.assert_array_equal(obs, trajs[0].obs[0])
    for t, action in enumerate(trajs[0].acts):
        obs, *_ = recovered.step(action)
        np.testing.assert_array_equal(obs, trajs[0].obs[t + 1])
    assert dataset.observation_space.contains(obs)
    assert dataset.action_space == env.action_space  # random actions lie in the env's box
    recovered.close()


def test_env_kwargs_are_recorded(tmp_path, monkeypatch):
    import gymnasium as gym

    env = gym.make("ilcourse/Steer-v0", horizon=7)
    trajs = [Trajectory(np.zeros((3, 14), np.float32), np.zeros((2, 2), np.float32))]
    formats.to_minari(tmp_path, "steer-short-v0", trajs, env=env)
    recovered = _load_minari(tmp_path, "steer-short-v0", monkeypatch).recover_environment()
    assert recovered.unwrapped.horizon == 7
    recovered.close()


def test_env_without_a_spec_is_refused(tmp_path):
    from ilcourse.envs.steer import SteerEnv

    trajs = [Trajectory(np.zeros((3, 14), np.float32), np.zeros((2, 2), np.float32))]
    with pytest.raises(ValueError, match="gym.make"):
        formats.to_minari(tmp_path, "steer-v0", trajs, env=SteerEnv())
    with pytest.raises(ValueError, match="registered"):
        formats.to_minari(tmp_path, "steer-v0", trajs, env="ilcourse/NoSuchEnv-v0")
    assert not any(tmp_path.iterdir())


def test_tasks_round_trip_as_minari_episode_metadata(tmp_path, monkeypatch):
    tasks = ["reach", "push left", "reach"]
    formats.to_minari(tmp_path, "toy-v0", _toy(3), tasks=tasks)
    back, back_tasks = formats.from_minari(tmp_path, "toy-v0", return_tasks=True)
    assert back_tasks == tasks
    assert_same(_toy(3), back)
    dataset = _load_minari(tmp_path, "toy-v0", monkeypatch)  # Minari's own API sees them
    assert [m["task"] for m in dataset.storage.get_episode_metadata(dataset.episode_indices)] == tasks
    formats.to_minari(tmp_path, "plain-v0", _toy(2))
    assert formats.from_minari(tmp_path, "plain-v0", return_tasks=True)[1] == [None, None]
    with pytest.raises(ValueError, match="tasks"):
        formats.to_minari(tmp_path, "bad-v0", _toy(2), tasks=["only one"])


def _with_infos(n=2, T=3):
    rng = np.random.default_rng(1)
    return [Trajectory(rng.normal(size=(T + 1, 3)), rng.normal(size=(T, 2)), rng.normal(size=T),
                       [{"distance": float(rng.uniform()), "n_reached": t, "is_success": t == T - 1,
                         "executed_action": rng.normal(size=2)} for t in range(T)])
            for _ in range(n)]


def test_reset_info_is_never_a_copy_of_step_0(tmp_path, monkeypatch):
    trajs = _with_infos()
    formats.to_minari(tmp_path, "toy-v0", trajs)
    dataset = _load_minari(tmp_path, "toy-v0", monkeypatch)
    episode = dataset[0]
    assert len(episode.infos["distance"]) == len(trajs[0]) + 1  # Minari's layout: reset + T steps
    # No reset info was recorded: float entries are NaN (not step 0's action), and the episode says so.
    assert np.all(np.isnan(episode.infos["executed_action"][0]))
    assert np.isnan(episode.infos["distance"][0])
    np.testing.assert_array_equal(episode.infos["executed_action"][1:],
                                  [i["executed_action"] for i in trajs[0].infos])
    metadata = list(dataset.storage.get_episode_metadata([0, 1]))
    assert [bool(m["reset_info_recorded"]) for m in metadata] == [False, False]
    assert_same(trajs, formats.from_minari(tmp_path, "toy-v0"))


def test_reset_infos_given_are_stored_as_minari_entry_0(tmp_path, monkeypatch):
    trajs = _with_infos()
    resets = [{"distance": 0.5 + i, "n_reached": 0, "is_success": False, "executed_action": np.zeros(2)}
              for i in range(2)]
    formats.to_minari(tmp_path, "toy-v0", trajs, reset_infos=resets)
    dataset = _load_minari(tmp_path, "toy-v0", monkeypatch)
    assert [dataset[i].infos["distance"][0] for i in range(2)] == [0.5, 1.5]
    assert bool(next(iter(dataset.storage.get_episode_metadata([1])))["reset_info_recorded"])
    assert_same(trajs, formats.from_minari(tmp_path, "toy-v0"))
    with pytest.raises(ValueError, match="keys"):
        formats.to_minari(tmp_path, "bad-v0", trajs, reset_infos=[{"distance": 0.0}] * 2)


def test_minari_namespaced_ids(tmp_path, monkeypatch):
    import minari
    from minari.namespace import list_local_namespaces

    formats.to_minari(tmp_path, "ilcourse/reacher/expert-v1", _toy())
    assert_same(_toy(), formats.from_minari(tmp_path, "ilcourse/reacher/expert-v1"))
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    assert "ilcourse/reacher/expert-v1" in minari.list_local_datasets()
    assert "ilcourse/reacher" in list_local_namespaces()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ilcourse"]  # no staging left behind


@pytest.mark.parametrize("bad", ["toy", "toy-v", "a b-v0", "../toy-v0", "/toy-v0", "ns//toy-v0",
                                 "ns/-v0", "toy-v0/", ""])
def test_minari_ids_outside_minaris_grammar_are_refused(tmp_path, bad):
    with pytest.raises(ValueError, match="dataset_id"):
        formats.to_minari(tmp_path, bad, _toy())
    assert not any(tmp_path.iterdir())
