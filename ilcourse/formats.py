"""Demonstrations in the formats the robot-learning ecosystem uses: Minari and LeRobot v3.

Large offline datasets are shared in a few standard layouts; a course dataset that can be
written to (and read back from) them can be opened by the tools built around them.

- **Minari** (Farama Foundation), HDF5 backend: ``to_minari`` / ``from_minari``. Minari keeps its
  datasets under ``MINARI_DATASETS_PATH`` (``~/.minari`` by default); these functions always
  set it to the ``root`` you pass (a temporary directory, or one under ``artifacts/``) and
  restore it afterwards, so nothing is written to your home directory. Ids follow Minari's
  naming, ``(namespace/)name-vN``. Given the env that made the data (``env="ilcourse/Reacher-v0"``),
  the dataset records its spec, so ``minari.load_dataset(id).recover_environment()`` rebuilds it;
  per-episode task labels are Minari episode metadata (``task``). Minari stores T + 1 infos per
  episode, the first from ``reset``: a Trajectory does not keep that one, so it is written only
  when given (``reset_infos=``), otherwise as a placeholder the episode's metadata flags.
- **LeRobot dataset v3.0** (Hugging Face), written with pyarrow: ``to_lerobot`` /
  ``from_lerobot``, ``check_lerobot`` (the documented layout below, which fails loudly on a
  missing column or inconsistent timestamps) and ``stream_lerobot`` (frames one at a time
  through the ``datasets`` library's parquet reader, without loading the files in memory)::

      meta/info.json                                   codebase_version "v3.0", fps, features,
                                                       path templates, totals
      meta/stats.json                                  per-feature min / max / mean / std / count
      meta/tasks.parquet                               one row per task: the task string is the
                                                       pandas index (named "task"), task_index
                                                       the column; row i holds task_index i
      meta/episodes/chunk-000/file-000.parquet         one row per episode: episode_index, tasks,
                                                       length, data/chunk_index, data/file_index,
                                                       dataset_from_index, dataset_to_index, ...
      data/chunk-000/file-000.parquet                  one row per frame: observation.state,
                                                       action, timestamp, frame_index,
                                                       episode_index, index, task_index,
                                                       next.reward (when there are rewards),
                                                       next.done

  LeRobot looks a frame's task up by position and takes the string from the pandas index
  (``tasks.iloc[task_index].name``), so the tasks file is written the way LeRobot's own writer
  writes it (``pd.DataFrame({"task_index": ...}, index=pd.Index(tasks, name="task"))``); a file
  with the strings in an ordinary column would hand a language-conditioned policy ``task = 0, 1, ...``
  instead of its instruction, and ``check_lerobot`` refuses it.

  A LeRobot frame is a pair (s_t, a_t); our ``Trajectory`` also keeps the final observation s_T
  and whether the episode terminated. Those go into extra per-episode columns
  (``ilcourse/final_observation``, ``ilcourse/terminal``, ``ilcourse/infos_json``), which
  LeRobot readers ignore, so the round trip loses nothing.

Every writer builds the dataset under a temporary name beside the destination and renames it
when complete: an interrupted export leaves no half-written dataset. Every reader raises
``ValueError`` naming the file and the problem for a truncated file, another format version, or
episodes that disagree in shapes.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ilcourse.data import Trajectory, check_trajectories, from_jsonable, to_jsonable

LEROBOT_VERSION = "v3.0"
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
TASKS_PATH = "meta/tasks.parquet"
# The columns every v3 frame file and episode file carries (LeRobot's DEFAULT_FEATURES and the
# episode metadata written by its save_episode).
FRAME_COLUMNS = ("timestamp", "frame_index", "episode_index", "index", "task_index")
EPISODE_COLUMNS = ("episode_index", "tasks", "length", "data/chunk_index", "data/file_index",
                   "dataset_from_index", "dataset_to_index", "meta/episodes/chunk_index",
                   "meta/episodes/file_index")
INFO_KEYS = ("codebase_version", "fps", "features", "data_path", "total_episodes",
             "total_frames", "total_tasks", "chunks_size", "splits")


def _check_shapes(trajectories: list[Trajectory]) -> tuple[tuple, tuple]:
    """The common (obs shape, action shape) of all episodes, or ValueError naming the first odd one."""
    obs_shape, act_shape = trajectories[0].obs.shape[1:], trajectories[0].acts.shape[1:]
    for i, t in enumerate(trajectories):
        if t.obs.shape[1:] != obs_shape or t.acts.shape[1:] != act_shape:
            raise ValueError(
                f"trajectories[{i}] has obs {t.obs.shape[1:]} and acts {t.acts.shape[1:]} per step, "
                f"but trajectories[0] has {obs_shape} and {act_shape}: episodes must agree in shapes")
    return obs_shape, act_shape


@contextlib.contextmanager
def _staging(dest: Path, overwrite: bool):
    """Yield a fresh temporary directory beside ``dest``; rename it to ``dest`` on success."""
    dest = Path(dest)
    if dest.exists() and not overwrite:
        raise FileExistsError(f"{dest} already exists (pass overwrite=True to replace it)")
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{dest.name}.partial-", dir=dest.parent))
    try:
        yield tmp
        if dest.exists():
            old = dest.with_name(f".{dest.name}.old-{os.getpid()}")
            os.replace(dest, old)
            os.replace(tmp, dest)
            shutil.rmtree(old)
        else:
            os.replace(tmp, dest)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)


# =====================================================================================
# LeRobot v3
# =====================================================================================


def _feature(arr: np.ndarray, names=None) -> dict:
    return {"dtype": str(arr.dtype), "shape": list(arr.shape[1:]) or [1], "names": names}


def _write_tasks(path: Path, task_names: list[str]) -> None:
    """``meta/tasks.parquet`` as LeRobot writes it: the task strings are the pandas index (named
    "task") and ``task_index`` the one column, so ``tasks.iloc[i].name`` is the string of task i."""
    import pandas as pd

    pd.DataFrame({"task_index": np.arange(len(task_names), dtype=np.int64)},
                 index=pd.Index(task_names, name="task")).to_parquet(path)


def _read_tasks(path: Path) -> list[str]:
    """The task strings of ``meta/tasks.parquet`` in task_index order, read as LeRobot reads them
    (``pd.read_parquet``, then the string of task i is ``tasks.iloc[i].name``); ValueError naming
    the file when a LeRobot reader would not get the strings back."""
    import pandas as pd

    if not path.exists():
        raise ValueError(f"{path}: missing (the LeRobot v3 layout needs it)")
    try:
        tasks = pd.read_parquet(path)
    except Exception as err:  # pyarrow raises ArrowInvalid / OSError for a truncated file
        raise ValueError(f"{path}: truncated or corrupted parquet file ({err})") from err
    if "task_index" not in tasks.columns:
        raise ValueError(f"{path}: missing column 'task_index'")
    names = list(tasks.index)
    if isinstance(tasks.index, pd.RangeIndex) or not all(isinstance(t, str) for t in names):
        raise ValueError(
            f"{path}: the task strings must be the pandas index (LeRobot reads task i as "
            f"tasks.iloc[i].name), got an index of {tasks.index.dtype} values {names[:3]} and the "
            f"columns {list(tasks.columns)}: a LeRobot reader would hand the policy task = "
            f"{names[:3]} instead of the task strings")
    if not np.array_equal(tasks["task_index"].to_numpy(), np.arange(len(tasks))):
        raise ValueError(f"{path}: row i must hold task_index i (LeRobot looks a task up by its position), "
                         f"got task_index {tasks['task_index'].tolist()}")
    if len(set(names)) != len(names):
        raise ValueError(f"{path}: task strings must be unique, got {names}")
    return names


def to_lerobot(root, trajectories: Sequence[Trajectory], *, fps: float = 50.0,
               tasks: Sequence[str] | None = None, robot_type: str | None = None,
               overwrite: bool = False) -> Path:
    """Write ``trajectories`` as a LeRobot v3.0 dataset in the directory ``root``.

    Args:
        root: the dataset directory (created; must not exist unless ``overwrite``).
        trajectories: episodes with flat observations (T+1, obs_dim) and actions (T, act_dim).
        fps: frames per second (``timestamp = frame_index / fps``); Reacher is 50, PushBox 10.
        tasks: one task string per episode (default ``"task"`` for all).
        robot_type: stored in ``info.json``.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    trajectories = check_trajectories(trajectories)
    obs_shape, act_shape = _check_shapes(trajectories)
    if len(obs_shape) != 1 or len(act_shape) != 1:
        raise ValueError(f"LeRobot export needs flat vectors, got obs {obs_shape} and acts {act_shape} "
                         "per step")
    if isinstance(fps, bool) or not (isinstance(fps, (int, float)) and np.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be a finite number > 0, got {fps!r}")
    fps = int(fps) if float(fps).is_integer() else float(fps)  # LeRobot's info.json holds an int
    tasks = ["task"] * len(trajectories) if tasks is None else [str(t) for t in tasks]
    if len(tasks) != len(trajectories):
        raise ValueError(f"tasks must have one entry per episode ({len(trajectories)}), got {len(tasks)}")
    task_names = list(dict.fromkeys(tasks))
    task_index = {name: i for i, name in enumerate(task_names)}
    lengths = np.array([len(t) for t in trajectories])
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]])

    obs = np.concatenate([t.obs[:-1] for t in trajectories])
    acts = np.concatenate([t.acts for t in trajectories])
    frame_index = np.concatenate([np.arange(n) for n in lengths]).astype(np.int64)

    def vectors(arr):
        return pa.FixedSizeListArray.from_arrays(pa.array(arr.reshape(-1)), arr.shape[1])

    # One column per frame feature; the index columns are LeRobot's DEFAULT_FEATURES.
    columns = {
        "observation.state": obs,
        "action": acts,
        "timestamp": (frame_index / fps).astype(np.float32),
        "frame_index": frame_index,
        "episode_index": np.repeat(np.arange(len(lengths)), lengths).astype(np.int64),
        "index": np.arange(len(obs), dtype=np.int64),
        "task_index": np.repeat([task_index[t] for t in tasks], lengths).astype(np.int64),
    }
    if any(t.rews is not None for t in trajectories):
        # An episode without rewards among episodes with them gets NaN (lerobot-doctor flags NaN).
        columns["next.reward"] = np.concatenate([
            t.rews.astype(np.float64) if t.rews is not None else np.full(len(t), np.nan)
            for t in trajectories])
    columns["next.done"] = np.concatenate([np.arange(n) == n - 1 for n in lengths])
    frames = pa.table({name: vectors(arr) if arr.ndim == 2 else pa.array(arr)
                       for name, arr in columns.items()})
    episodes = pa.table({
        "episode_index": pa.array(np.arange(len(lengths), dtype=np.int64)),
        "tasks": pa.array([[t] for t in tasks], type=pa.list_(pa.string())),
        "length": pa.array(lengths.astype(np.int64)),
        "data/chunk_index": pa.array(np.zeros(len(lengths), dtype=np.int64)),
        "data/file_index": pa.array(np.zeros(len(lengths), dtype=np.int64)),
        "dataset_from_index": pa.array(starts.astype(np.int64)),
        "dataset_to_index": pa.array((starts + lengths).astype(np.int64)),
        "meta/episodes/chunk_index": pa.array(np.zeros(len(lengths), dtype=np.int64)),
        "meta/episodes/file_index": pa.array(np.zeros(len(lengths), dtype=np.int64)),
        # ilcourse's extras (ignored by LeRobot): what a frame table cannot hold.
        "ilcourse/final_observation": vectors(np.stack([t.obs[-1] for t in trajectories])),
        "ilcourse/terminal": pa.array([t.terminal for t in trajectories]),
        "ilcourse/has_rewards": pa.array([t.rews is not None for t in trajectories]),
        "ilcourse/infos_json": pa.array([
            json.dumps(to_jsonable(t.infos, f"trajectories[{i}].infos")) if t.infos is not None else None
            for i, t in enumerate(trajectories)], type=pa.string()),
    })
    features = {name: _feature(arr) for name, arr in columns.items()}
    info = {
        "codebase_version": LEROBOT_VERSION, "robot_type": robot_type,
        "total_episodes": len(lengths), "total_frames": int(lengths.sum()),
        "total_tasks": len(task_names), "chunks_size": 1000, "data_files_size_in_mb": 100,
        "video_files_size_in_mb": 200, "fps": fps, "splits": {"train": f"0:{len(lengths)}"},
        "data_path": DATA_PATH, "video_path": None, "features": features,
    }
    # Per-feature statistics as LeRobot's compute_stats writes them (a list per dimension; scalar
    # features have one dimension), for every feature whose values are all finite.
    stats = {}
    for name, arr in columns.items():
        values = arr.reshape(len(arr), -1).astype(np.float64)
        if len(values) and np.all(np.isfinite(values)):
            stats[name] = {"min": values.min(0).tolist(), "max": values.max(0).tolist(),
                           "mean": values.mean(0).tolist(), "std": values.std(0).tolist(),
                           "count": [len(values)]}

    with _staging(Path(root), overwrite) as tmp:
        for rel in (DATA_PATH, EPISODES_PATH):
            (tmp / rel.format(chunk_index=0, file_index=0)).parent.mkdir(parents=True)
        pq.write_table(frames, tmp / DATA_PATH.format(chunk_index=0, file_index=0))
        pq.write_table(episodes, tmp / EPISODES_PATH.format(chunk_index=0, file_index=0))
        _write_tasks(tmp / TASKS_PATH, task_names)
        (tmp / "meta" / "info.json").write_text(json.dumps(info, indent=2))
        (tmp / "meta" / "stats.json").write_text(json.dumps(stats, indent=2))
    return Path(root)


def _read_parquet(path: Path):
    import pyarrow.parquet as pq

    if not path.exists():
        raise ValueError(f"{path}: missing (the LeRobot v3 layout needs it)")
    try:
        return pq.read_table(path)
    except Exception as err:  # pyarrow raises ArrowInvalid / OSError for a truncated file
        raise ValueError(f"{path}: truncated or corrupted parquet file ({err})") from err


def _read_info(root: Path) -> dict:
    path = root / "meta" / "info.json"
    if not path.exists():
        raise ValueError(f"{path}: missing; {root} is not a LeRobot v3 dataset")
    try:
        info = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise ValueError(f"{path}: truncated or corrupted JSON ({err})") from err
    missing = [k for k in INFO_KEYS if k not in info]
    if missing:
        raise ValueError(f"{path}: missing keys {missing}")
    if not str(info["codebase_version"]).startswith("v3."):
        raise ValueError(f"{path}: codebase_version {info['codebase_version']!r} is not supported "
                         f"(this reader reads LeRobot {LEROBOT_VERSION})")
    return info


def check_lerobot(root) -> dict:
    """Check a directory against the LeRobot v3.0 layout; return its ``info.json``.

    Fails (ValueError naming the file) on: a missing ``info.json`` key or a version other than
    v3.x; a missing or truncated parquet file; a frame column missing (the five index columns,
    and every feature ``info.json`` declares); an episode column missing; episode rows that do
    not tile the frame table; frame indices that do not count 0, 1, ... within an episode;
    timestamps that are not ``frame_index / fps`` (to 1e-4 s, LeRobot's tolerance); and a tasks
    file that a LeRobot reader would misread (task strings not in the pandas index, rows out of
    task_index order) or that disagrees with the frames' ``task_index`` and the episodes' ``tasks``.
    """
    root = Path(root)
    info = _read_info(root)
    fps = float(info["fps"])
    data = _read_parquet(root / info["data_path"].format(chunk_index=0, file_index=0))
    episodes = _read_parquet(root / EPISODES_PATH.format(chunk_index=0, file_index=0))
    data_file = root / info["data_path"].format(chunk_index=0, file_index=0)
    episodes_file = root / EPISODES_PATH.format(chunk_index=0, file_index=0)
    for name in (*FRAME_COLUMNS, *info["features"]):
        if name not in data.column_names:
            raise ValueError(f"{data_file}: missing column {name!r} (declared by info.json or "
                             "required by the v3 layout)")
    for name in EPISODE_COLUMNS:
        if name not in episodes.column_names:
            raise ValueError(f"{episodes_file}: missing column {name!r}")
    task_names = _read_tasks(root / TASKS_PATH)
    if len(task_names) != info["total_tasks"]:
        raise ValueError(f"{root / TASKS_PATH}: info.json says {info['total_tasks']} tasks, the file holds "
                         f"{len(task_names)}")
    task_index = data["task_index"].to_numpy()
    if len(task_index) and (task_index.min() < 0 or task_index.max() >= len(task_names)):
        raise ValueError(f"{data_file}: task_index must be in 0 .. {len(task_names) - 1} "
                         f"({TASKS_PATH} holds {len(task_names)} tasks), got {task_index.min()} .. "
                         f"{task_index.max()}")

    frame_index = data["frame_index"].to_numpy()
    episode_index = data["episode_index"].to_numpy()
    timestamp = data["timestamp"].to_numpy().astype(np.float64)
    if not np.array_equal(data["index"].to_numpy(), np.arange(len(data))):
        raise ValueError(f"{data_file}: column 'index' must count 0 .. {len(data) - 1}")
    starts, stops = episodes["dataset_from_index"].to_numpy(), episodes["dataset_to_index"].to_numpy()
    lengths = episodes["length"].to_numpy()
    if len(data) != info["total_frames"] or len(episodes) != info["total_episodes"]:
        raise ValueError(f"{root}: info.json says {info['total_episodes']} episodes and "
                         f"{info['total_frames']} frames, the files hold {len(episodes)} and {len(data)}")
    for e, (a, b, n) in enumerate(zip(starts, stops, lengths)):
        if b - a != n or (e == 0 and a != 0) or (e > 0 and a != stops[e - 1]):
            raise ValueError(f"{episodes_file}: episode {e} covers frames [{a}, {b}) with length {n}; "
                             "episodes must tile the frame table in order")
        if not np.all(episode_index[a:b] == episodes["episode_index"][e].as_py()):
            raise ValueError(f"{data_file}: frames [{a}, {b}) must belong to episode {e}")
        if not np.array_equal(frame_index[a:b], np.arange(n)):
            raise ValueError(f"{data_file}: frame_index of episode {e} must count 0 .. {n - 1}")
        listed = set(episodes["tasks"][e].as_py())
        carried = {task_names[i] for i in np.unique(task_index[a:b])}
        if listed != carried:
            raise ValueError(f"{episodes_file}: episode {e} lists tasks {sorted(listed)}, its frames' "
                             f"task_index names {sorted(carried)}")
        error = np.abs(timestamp[a:b] - frame_index[a:b] / fps)
        if error.size and error.max() > 1e-4:
            t = int(np.argmax(error))
            raise ValueError(
                f"{data_file}: inconsistent timestamp in episode {e} at frame {t}: "
                f"{timestamp[a + t]:.6f} s, expected frame_index / fps = {frame_index[a + t] / fps:.6f} s")
    return info


def from_lerobot(root) -> tuple[list[Trajectory], list[str]]:
    """Read a dataset written by ``to_lerobot`` (checked by ``check_lerobot`` first): the
    trajectories and each episode's task string."""
    root = Path(root)
    info = check_lerobot(root)
    data = _read_parquet(root / info["data_path"].format(chunk_index=0, file_index=0))
    episodes = _read_parquet(root / EPISODES_PATH.format(chunk_index=0, file_index=0))
    extras = ("ilcourse/final_observation", "ilcourse/terminal", "ilcourse/has_rewards",
              "ilcourse/infos_json")
    if not all(c in episodes.column_names for c in extras):
        raise ValueError(f"{root}: a LeRobot dataset not written by ilcourse (no final observations); "
                         "it holds frames, not whole trajectories")
    obs_dtype = np.dtype(info["features"]["observation.state"]["dtype"])
    act_dtype = np.dtype(info["features"]["action"]["dtype"])
    obs = np.asarray(data["observation.state"].to_pylist(), dtype=obs_dtype)
    acts = np.asarray(data["action"].to_pylist(), dtype=act_dtype)
    rews = data["next.reward"].to_numpy() if "next.reward" in data.column_names else None
    final = np.asarray(episodes["ilcourse/final_observation"].to_pylist(), dtype=obs_dtype)
    trajectories, tasks = [], []
    for e in range(len(episodes)):
        a, b = episodes["dataset_from_index"][e].as_py(), episodes["dataset_to_index"][e].as_py()
        infos_json = episodes["ilcourse/infos_json"][e].as_py()
        trajectories.append(Trajectory(
            obs=np.concatenate([obs[a:b], final[e:e + 1]]), acts=acts[a:b],
            rews=(rews[a:b].copy() if rews is not None and episodes["ilcourse/has_rewards"][e].as_py()
                  else None),
            infos=from_jsonable(json.loads(infos_json)) if infos_json is not None else None,
            terminal=episodes["ilcourse/terminal"][e].as_py()))
        tasks.append(episodes["tasks"][e].as_py()[0])
    return trajectories, tasks


def stream_lerobot(root, cache_dir=None):
    """The frames of a LeRobot dataset as a ``datasets.IterableDataset``: ``datasets``' parquet
    reader in streaming mode, which reads record batches from disk as iteration advances instead
    of loading (or converting) the files first. Nothing is downloaded (``HF_DATASETS_OFFLINE=1``)
    and the cache goes to ``cache_dir`` or a new temporary directory, never to ``~/.cache``."""
    root = Path(root)
    check_lerobot(root)
    os.environ["HF_DATASETS_OFFLINE"] = "1"
    import datasets

    files = sorted(str(p) for p in (root / "data").glob("chunk-*/file-*.parquet"))
    cache_dir = cache_dir or tempfile.mkdtemp(prefix="ilcourse-hf-cache-")
    return datasets.load_dataset("parquet", data_files={"train": files}, split="train",
                                 streaming=True, cache_dir=str(cache_dir))


# =====================================================================================
# Minari (HDF5)
# =====================================================================================


def _check_minari_id(dataset_id) -> str:
    """``dataset_id`` if it follows Minari's naming ``(namespace/)name-vN``, checked by Minari's own
    parser (``minari.dataset.minari_dataset.parse_dataset_id``); a namespace may nest."""
    from minari.dataset.minari_dataset import parse_dataset_id

    if not isinstance(dataset_id, str):
        raise TypeError(f"dataset_id must be a string like 'reacher-expert-v0', "
                        f"got {type(dataset_id).__name__}")
    try:
        parse_dataset_id(dataset_id)
        ok = "//" not in dataset_id
    except (ValueError, TypeError):  # TypeError: no "-vN" (Minari's parser then calls int(None))
        ok = False
    if not ok:
        raise ValueError(
            "dataset_id must follow Minari's naming (namespace/)name-vN: letters, digits, '-' and '_', "
            "a version, and an optional namespace that may nest with '/' (e.g. 'reacher-expert-v0' or "
            f"'ilcourse/reacher-expert-v0'), got {dataset_id!r}")
    return dataset_id


@contextlib.contextmanager
def _minari_root(root: Path):
    """Point MINARI_DATASETS_PATH at ``root`` for the duration, then restore it."""
    old = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(root)
    try:
        yield
    finally:
        if old is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = old


def _env_spec(env):
    """The ``EnvSpec`` Minari records for ``env``: a registered id (``"ilcourse/Reacher-v0"``), an
    ``EnvSpec``, or an env made by ``gym.make`` (its spec keeps the keyword arguments it was made with)."""
    import gymnasium as gym
    from gymnasium.envs.registration import EnvSpec

    import ilcourse.envs  # noqa: F401  (registers the course's ids)

    if isinstance(env, str):
        try:
            spec = gym.spec(env)
        except gym.error.Error as err:
            raise ValueError(f"env {env!r} is not a registered Gymnasium id ({err})") from err
    elif isinstance(env, EnvSpec):
        spec = env
    elif isinstance(env, gym.Env):
        if env.spec is None:
            raise ValueError(
                f"env ({type(env.unwrapped).__name__}) has no spec: it was built by calling its class. "
                "Make it with gym.make(id, **kwargs), or pass its id, so that the dataset records which "
                "env (with which arguments) made the data and recover_environment() can rebuild it")
        spec = env.spec
    else:
        raise TypeError(f"env must be a Gymnasium id, an EnvSpec or an env, got {type(env).__name__}")
    try:
        spec.to_json()  # what Minari stores; fails for kwargs JSON cannot hold
    except ValueError as err:
        raise ValueError(f"env {spec.id!r}: its spec cannot be stored ({err})") from err
    return spec


def _space_for(space, data: np.ndarray, what: str):
    """The space to record for ``data`` (rows = steps): the env's Box, in the data's dtype, when every
    row lies in its bounds; otherwise an unbounded Box of the data's dtype (the space describes the
    data stored, not a promise the data breaks)."""
    import gymnasium as gym

    shape, dtype = data.shape[1:], data.dtype
    if not isinstance(space, gym.spaces.Box):
        return space
    if space.shape != shape:
        raise ValueError(f"env's {what}_space has shape {space.shape}, the trajectories' {what}s have "
                         f"shape {shape} per step: is this the env that made the data?")
    if np.all(data >= space.low) and np.all(data <= space.high):
        return space if space.dtype == dtype else gym.spaces.Box(space.low, space.high, shape, dtype=dtype)
    return gym.spaces.Box(-np.inf, np.inf, shape, dtype=dtype)


def _info_columns(step_infos: list[dict], reset_info: dict | None, where: str) -> dict:
    """Minari's infos, ``{key: array of T + 1}``: entry 0 is the info ``reset`` returned and entry
    t + 1 the info of step t. A Trajectory keeps only the T step infos, so without ``reset_info``
    entry 0 is a placeholder (NaN for float keys, 0 / False otherwise) and the episode's metadata
    says ``reset_info_recorded = False``; it never repeats step 0's info (an action or a success
    flag at reset that did not happen)."""
    keys = list(step_infos[0]) if step_infos else []
    for t, info in enumerate(step_infos):
        if list(info) != keys:
            raise ValueError(f"{where}[{t}] has keys {sorted(info)}, step 0 has {sorted(keys)}: Minari "
                             "needs the same info keys at every step")
    if reset_info is not None and sorted(reset_info) != sorted(keys):
        raise ValueError(f"reset info of {where} has keys {sorted(reset_info)}, its steps have "
                         f"{sorted(keys)}: Minari needs the same info keys at reset and at every step")
    out = {}
    for k in keys:
        steps = np.stack([np.asarray(info[k]) for info in step_infos])
        if steps.dtype.kind not in "biuf":
            raise TypeError(f"{where}: info {k!r} must be numbers, bools or numeric arrays for Minari, "
                            f"got {steps.dtype}")
        if reset_info is None:
            first = np.full(steps.shape[1:], np.nan if steps.dtype.kind == "f" else 0, dtype=steps.dtype)
        else:
            first = np.asarray(reset_info[k])
            if first.shape != steps.shape[1:] or np.result_type(first, steps) != steps.dtype:
                raise ValueError(f"reset info {k!r} of {where} is {first.dtype} of shape {first.shape}, "
                                 f"its steps' are {steps.dtype} of shape {steps.shape[1:]}")
        out[k] = np.concatenate([first[None].astype(steps.dtype), steps])
    return out


def to_minari(root, dataset_id: str, trajectories: Sequence[Trajectory], *, env=None,
              tasks: Sequence[str] | None = None, reset_infos: Sequence[dict] | None = None,
              algorithm_name: str = "scripted expert", description: str = "ilcourse demonstrations",
              overwrite: bool = False):
    """Write ``trajectories`` as the Minari dataset ``dataset_id`` (HDF5) under ``root``.

    Args:
        root: plays the part of ``MINARI_DATASETS_PATH``; the dataset lands in ``root/dataset_id``.
        dataset_id: Minari's naming, ``(namespace/)name-vN`` (``"reacher-expert-v0"``,
            ``"ilcourse/reacher-expert-v0"``).
        env: the env that made the data: a registered id (``"ilcourse/Reacher-v0"``), an
            ``EnvSpec``, or an env made by ``gym.make``. Its spec is recorded, so
            ``minari.load_dataset(dataset_id).recover_environment()`` rebuilds it, and its spaces
            are recorded (in the data's dtype; unbounded if the data leaves their bounds). Without
            it, the spaces are unbounded boxes of the data's shapes and dtypes and no env is recorded.
        tasks: one task string per episode, kept as the episode's Minari metadata ``task``
            (``from_minari(..., return_tasks=True)`` reads them back).
        reset_infos: the info ``env.reset`` returned, one dict per episode (a Trajectory does not
            keep it); without it Minari's reset entry is a placeholder, flagged in the episode's
            metadata (``reset_info_recorded``), see ``_info_columns``.
        overwrite: replace an existing dataset of that id.

    Trajectories without rewards are stored with NaN rewards (read back as None). Returns the path
    of the dataset directory.
    """
    import gymnasium as gym
    import minari
    from minari.data_collector import EpisodeBuffer
    from minari.namespace import NAMESPACE_METADATA_FILENAME

    trajectories = check_trajectories(trajectories)
    obs_shape, act_shape = _check_shapes(trajectories)
    dataset_id = _check_minari_id(dataset_id)
    n = len(trajectories)
    if tasks is not None:
        tasks = list(tasks)
        if len(tasks) != n or not all(isinstance(t, str) for t in tasks):
            raise ValueError(f"tasks must be {n} strings (one per episode), got {tasks!r}")
    if reset_infos is not None:
        reset_infos = list(reset_infos)
        if len(reset_infos) != n or not all(isinstance(i, dict) for i in reset_infos):
            raise ValueError(f"reset_infos must be {n} dicts (one per episode), got {reset_infos!r}")
        missing = [i for i, t in enumerate(trajectories) if t.infos is None]
        if missing:
            raise ValueError(f"reset_infos given, but trajectories{missing} have no step infos to go "
                             "with them")
    obs = np.concatenate([t.obs for t in trajectories])
    acts = np.concatenate([t.acts for t in trajectories])
    env_spec = None
    if env is not None:
        env_spec = _env_spec(env)
        made = gym.make(env_spec)
        observation_space = _space_for(made.observation_space, obs, "observation")
        action_space = _space_for(made.action_space, acts, "action")
        made.close()
    else:
        observation_space = gym.spaces.Box(-np.inf, np.inf, obs_shape, dtype=obs.dtype)
        action_space = gym.spaces.Box(-np.inf, np.inf, act_shape, dtype=acts.dtype)
    buffers, episode_metadata = [], []
    for i, t in enumerate(trajectories):
        T = len(t)
        reset_info = reset_infos[i] if reset_infos is not None else None
        infos = {} if t.infos is None else _info_columns(t.infos, reset_info, f"trajectories[{i}].infos")
        buffers.append(EpisodeBuffer(
            id=i, observations=t.obs, actions=t.acts,
            rewards=list(t.rews) if t.rews is not None else [float("nan")] * T,
            terminations=[False] * (T - 1) + [t.terminal], truncations=[False] * (T - 1) + [not t.terminal],
            infos=infos))
        meta: dict[str, object] = {}
        if t.infos is not None:
            meta["reset_info_recorded"] = reset_info is not None
        if tasks is not None:
            meta["task"] = tasks[i]
        episode_metadata.append(meta)
    root = Path(root)
    with _staging(root / dataset_id, overwrite) as tmp, _minari_root(tmp.parent / (tmp.name + "-root")):
        staging_root = tmp.parent / (tmp.name + "-root")
        try:
            with warnings.catch_warnings():  # Minari's reminders to add e-mail, permalink, eval env
                warnings.simplefilter("ignore", UserWarning)
                dataset = minari.create_dataset_from_buffers(
                    dataset_id, buffers, env=env_spec, observation_space=observation_space,
                    action_space=action_space, algorithm_name=algorithm_name, author="ilcourse",
                    description=description, data_format="hdf5")
            dataset.storage.update_episode_metadata(episode_metadata, episode_indices=range(n))
            shutil.rmtree(tmp)
            os.replace(staging_root / dataset_id, tmp)
            # A namespaced id: Minari marks each namespace directory with a metadata file.
            for marker in staging_root.rglob(NAMESPACE_METADATA_FILENAME):
                dest = root / marker.relative_to(staging_root)
                if not dest.exists():
                    dest.parent.mkdir(parents=True, exist_ok=True)
                    shutil.copyfile(marker, dest)
        finally:
            shutil.rmtree(staging_root, ignore_errors=True)
    return root / dataset_id


def from_minari(root, dataset_id: str, *, return_tasks: bool = False):
    """Read the Minari dataset ``dataset_id`` under ``root`` (as ``MINARI_DATASETS_PATH``).

    Returns the trajectories, or ``(trajectories, tasks)`` with ``return_tasks=True``: each
    episode's ``task`` metadata (None where the dataset has none). Minari's reset info (entry 0 of
    each info key) is not part of a Trajectory and is dropped."""
    import minari

    dataset_id = _check_minari_id(dataset_id)
    root = Path(root)
    path = root / dataset_id
    if not (path / "data").is_dir():
        raise ValueError(f"{path}: no Minari dataset here (no data/ directory)")
    try:
        with _minari_root(root):
            dataset = minari.load_dataset(dataset_id)
            episodes = list(dataset.iterate_episodes())
            metadata = list(dataset.storage.get_episode_metadata(dataset.episode_indices))
    except ValueError as err:
        raise ValueError(f"{path}: not a readable Minari dataset ({err})") from err
    except Exception as err:  # h5py raises OSError / KeyError for truncated or foreign files
        raise ValueError(f"{path}: truncated or corrupted Minari dataset ({type(err).__name__}: {err})") \
            from err
    trajectories = []
    for ep in episodes:
        rews = np.asarray(ep.rewards, dtype=np.float64)
        T = len(ep.actions)
        infos = None
        if ep.infos:
            infos = [{k: (v[t + 1].item() if np.ndim(v[t + 1]) == 0 else np.asarray(v[t + 1]))
                      for k, v in ep.infos.items()} for t in range(T)]
        trajectories.append(Trajectory(
            np.asarray(ep.observations), np.asarray(ep.actions),
            None if np.all(np.isnan(rews)) else rews, infos,
            terminal=bool(ep.terminations[-1]) if T else False))
    if not return_tasks:
        return trajectories
    tasks = [str(m["task"]) if "task" in m else None for m in metadata]
    return trajectories, tasks
