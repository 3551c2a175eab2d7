"""ilcourse's LeRobot export, read by LeRobot's own code rather than by ilcourse.

``formats.check_lerobot`` and ``from_lerobot`` test ilcourse against itself. Here the reader is
independent: the standalone ``LeRobotDataset`` (package ``lerobot-dataset``) loads an export and
must return our frames, our task strings and our episode boundaries; ``lerobot-doctor``
(LeRobot v2/v3 dataset diagnostics) must report no failure; and, the other way round, a dataset
written by LeRobot's own writer must pass ``check_lerobot``.

Their pins clash with requirements/lock.txt, so they live in a venv of their own, built from
``requirements/lerobot-check.txt`` (every package pinned, installed with ``--no-deps``) under
``artifacts/lerobot-check-<hash of that file>/``: once per clean clone, reused until the list
changes. The build prints its duration. The reader runs in that venv as a subprocess, offline,
with its Hugging Face caches in the test's temporary directory.

Marked ``integration`` (it starts other programs); a missing registry or a failed build skips with
the reason, except in CI (``ILCOURSE_CI=1``), where it fails.
"""

import hashlib
import json
import os
import shutil
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import psutil
import pytest
from conftest import skip_or_fail

from ilcourse import formats
from ilcourse.data import Trajectory

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[1]
REQUIREMENTS = ROOT / "requirements" / "lerobot-check.txt"
FPS = 10
TASKS = ["push the box to the left goal", "reach the red target", "steer around the obstacle"]


def _run(cmd, **kwargs):
    return subprocess.run([str(c) for c in cmd], capture_output=True, text=True, **kwargs)


def _reader_venv() -> Path:
    """The venv's directory, built on first use (in a staging directory renamed when complete)."""
    digest = hashlib.sha256(REQUIREMENTS.read_bytes()).hexdigest()[:16]
    home = ROOT / "artifacts" / f"lerobot-check-{digest}"
    if (home / "bin" / "python").exists():
        return home
    for stale in home.parent.glob(f"{home.name}.partial-*"):  # left by a build that was killed
        if not psutil.pid_exists(int(stale.name.rsplit("-", 1)[1])):
            shutil.rmtree(stale, ignore_errors=True)
    staging = home.with_name(f"{home.name}.partial-{os.getpid()}")
    shutil.rmtree(staging, ignore_errors=True)
    start = time.perf_counter()
    try:
        made = _run([sys.executable, "-m", "venv", staging])
        if made.returncode:
            skip_or_fail(f"python -m venv failed: {made.stderr[-2000:]}")
        pip = [staging / "bin" / "python", "-m", "pip", "--disable-pip-version-check", "--no-cache-dir"]
        # torch==2.13.0 must be the CPU build (a local wheel here): the index's is the CUDA build,
        # several GB. Ask pip where it would take it from before installing anything.
        where = _run([*pip, "install", "--dry-run", "--no-deps", "--quiet", "--report", "-", "torch==2.13.0"])
        if where.returncode:
            skip_or_fail(f"pip cannot find torch==2.13.0: {where.stderr[-2000:]}")
        torch = json.loads(where.stdout)["install"][0]
        if "+cpu" not in torch["metadata"]["version"]:
            skip_or_fail(f"torch==2.13.0 would be {torch['metadata']['version']} from "
                         f"{torch['download_info']['url']}, not the CPU build: install that wheel first")
        installed = _run([*pip, "install", "--no-deps", "--quiet", "-r", REQUIREMENTS])
        if installed.returncode:
            skip_or_fail(f"installing {REQUIREMENTS.name} failed (is the package index reachable?): "
                         f"{installed.stderr[-3000:]}")
        consistent = _run([*pip, "check"])
        if consistent.returncode:
            pytest.fail(f"{REQUIREMENTS.name} is not a complete, consistent list: {consistent.stdout}")
        seconds = time.perf_counter() - start
        (staging / "build-seconds.txt").write_text(f"{seconds:.1f}\n")
        print(f"built the LeRobot reader venv in {seconds:.1f} s (wall)")
        try:
            os.replace(staging, home)
        except OSError:  # another session finished first: use its venv
            pass
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return home


def _torchvision_stub(where: Path) -> Path:
    """A package named torchvision whose attributes raise: ``ledataset`` imports torchvision (and
    ``torchvision.transforms``) at module level but calls it only for images and videos, and no
    torchvision wheel works with the CPU torch. A dataset with images would fail loudly here."""
    package = where / "torchvision"
    (package / "transforms").mkdir(parents=True)
    body = textwrap.dedent('''
        def __getattr__(name):
            if name.startswith("__"):
                raise AttributeError(name)
            raise RuntimeError(f"{__name__}.{name}: a stub (the LeRobot check reads vectors, not images)")
        ''')
    (package / "__init__.py").write_text("from torchvision import transforms  # noqa: F401\n" + body)
    (package / "transforms" / "__init__.py").write_text(body)
    return where


READER = textwrap.dedent('''
    """Load a dataset with the standalone LeRobotDataset; dump what it returns."""
    import json, sys
    import numpy as np
    from ledataset.datasets.lerobot_dataset import LeRobotDataset

    root, out, one_episode = sys.argv[1], sys.argv[2], int(sys.argv[3])
    ds = LeRobotDataset("ilcourse/reader-check", root=root)
    items = [ds[i] for i in range(len(ds))]
    columns = {k: np.stack([item[k].numpy() for item in items])
               for k in ("observation.state", "action", "timestamp", "frame_index", "episode_index",
                         "next.reward", "next.done")}
    subset = LeRobotDataset("ilcourse/reader-check", root=root, episodes=[one_episode])
    columns["subset.observation.state"] = np.stack(
        [subset[i]["observation.state"].numpy() for i in range(len(subset))])
    np.savez(out + ".npz", **columns)
    json.dump({
        "len": len(ds), "num_episodes": ds.num_episodes, "fps": ds.fps,
        "task": [item["task"] for item in items],
        "episodes_from": list(ds.meta.episodes["dataset_from_index"]),
        "episodes_to": list(ds.meta.episodes["dataset_to_index"]),
        "episodes_tasks": list(ds.meta.episodes["tasks"]),
        "subset_episode_index": [int(subset[i]["episode_index"]) for i in range(len(subset))],
    }, open(out + ".json", "w"))
    ''')


def _demonstrations():
    """Four episodes of three tasks, of different lengths: Reacher-like float64 states and float32
    torques, rewards, a terminal flag and step infos."""
    rng = np.random.default_rng(7)
    trajectories = []
    for i, T in enumerate((12, 17, 14, 20)):
        trajectories.append(Trajectory(
            obs=rng.normal(size=(T + 1, 10)), acts=rng.uniform(-1, 1, size=(T, 2)).astype(np.float32),
            rews=-rng.uniform(0, 1, size=T), infos=[{"distance": float(d)} for d in rng.uniform(0, 1, T)],
            terminal=i % 2 == 0))
    return trajectories, [TASKS[0], TASKS[1], TASKS[2], TASKS[0]]


@pytest.fixture(scope="module")
def reader_venv():
    return _reader_venv()


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    trajectories, tasks = _demonstrations()
    root = formats.to_lerobot(tmp_path_factory.mktemp("lerobot") / "ds", trajectories, fps=FPS, tasks=tasks,
                              robot_type="ilcourse-reacher")
    return root, trajectories, tasks


def _offline_env(tmp_path: Path, **extra) -> dict:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("HF_", "PYTHON"))}
    env.update(HF_HOME=str(tmp_path / "hf"), HF_HUB_OFFLINE="1", HF_DATASETS_OFFLINE="1",
               OMP_NUM_THREADS="1", **extra)
    return env


def test_lerobot_dataset_reads_our_frames_tasks_and_episodes(reader_venv, exported, tmp_path):
    root, trajectories, tasks = exported
    script = tmp_path / "read.py"
    script.write_text(READER)
    one_episode = 2
    done = _run([reader_venv / "bin" / "python", script, root, tmp_path / "read", one_episode],
                env=_offline_env(tmp_path, PYTHONPATH=str(_torchvision_stub(tmp_path / "stubs"))),
                timeout=600)
    assert done.returncode == 0, f"LeRobotDataset could not load the export:\n{done.stderr[-4000:]}"
    theirs = np.load(tmp_path / "read.npz")
    meta = json.loads((tmp_path / "read.json").read_text())

    lengths = [len(t) for t in trajectories]
    ends = np.cumsum(lengths)
    assert meta["len"] == sum(lengths) and meta["num_episodes"] == len(trajectories) and meta["fps"] == FPS
    # Episode boundaries: LeRobot's episode table, its frames' episode_index and frame_index, and
    # what it returns when asked for one episode only.
    assert meta["episodes_from"] == [0, *ends[:-1].tolist()] and meta["episodes_to"] == ends.tolist()
    episode_of_frame = np.repeat(np.arange(len(trajectories)), lengths)
    np.testing.assert_array_equal(theirs["episode_index"], episode_of_frame)
    np.testing.assert_array_equal(theirs["frame_index"], np.concatenate([np.arange(n) for n in lengths]))
    np.testing.assert_allclose(theirs["timestamp"], theirs["frame_index"] / FPS, atol=1e-6)
    assert meta["subset_episode_index"] == [one_episode] * lengths[one_episode]
    # Frames: s_t, a_t, r_t and the done flag of every step, in LeRobot's dtypes (its torch
    # transform turns float64 lists into float32 tensors), equal to ours in those dtypes.
    for name, ours in (("observation.state", np.concatenate([t.obs[:-1] for t in trajectories])),
                       ("action", np.concatenate([t.acts for t in trajectories])),
                       ("next.reward", np.concatenate([t.rews for t in trajectories]))):
        np.testing.assert_array_equal(theirs[name], ours.astype(theirs[name].dtype), err_msg=name)
    np.testing.assert_array_equal(theirs["subset.observation.state"],
                                  trajectories[one_episode].obs[:-1].astype(theirs["observation.state"].dtype))
    np.testing.assert_array_equal(theirs["next.done"].astype(bool),
                                  np.isin(np.arange(sum(lengths)), ends - 1))
    # Tasks: every frame's task is the string of its episode, and each episode lists it.
    assert meta["task"] == [tasks[e] for e in episode_of_frame]
    assert meta["episodes_tasks"] == [[t] for t in tasks]


def test_lerobot_doctor_finds_no_failure(reader_venv, exported, tmp_path):
    root, _, _ = exported
    doctor = _run([reader_venv / "bin" / "python", "-c", "from lerobot_doctor.cli import main; main()",
                   "check", root, "--ci"], env=_offline_env(tmp_path), timeout=600)
    assert doctor.stdout.strip(), f"lerobot-doctor printed no report:\n{doctor.stderr[-4000:]}"
    report = json.loads(doctor.stdout)
    findings = [(check["name"], m["severity"], m["message"])
                for check in report["checks"] for m in check.get("messages", [])]
    for finding in findings:
        if finding[1] != "PASS":
            print("lerobot-doctor:", *finding)
    failures = [f for f in findings if f[1] == "FAIL"]
    assert not failures and doctor.returncode == 0, failures
    assert report["codebase_version"] == "v3.0" and report["total_frames"] == sum(
        len(t) for t in _demonstrations()[0])
    # The layout checks pass outright (warnings elsewhere are about the data: no camera, ...).
    severities = {check["name"]: check["severity"] for check in report["checks"]}
    for name in ("Metadata & Format Compliance", "Temporal Consistency", "Feature Consistency",
                 "Data Distribution"):
        assert severities[name] == "PASS", (name, [f for f in findings if f[0] == name])


WRITER = textwrap.dedent('''
    """Write a small dataset with LeRobot's own writer (LeRobotDataset.create / add_frame)."""
    import sys
    import numpy as np
    from ledataset.datasets.lerobot_dataset import LeRobotDataset

    features = {"observation.state": {"dtype": "float32", "shape": (3,), "names": None},
                "action": {"dtype": "float32", "shape": (2,), "names": None}}
    ds = LeRobotDataset.create("ilcourse/written-by-lerobot", fps=10, features=features,
                               root=sys.argv[1], use_videos=False)
    rng = np.random.default_rng(0)
    for T, task in [(5, "reach"), (7, "push"), (4, "reach")]:
        for _ in range(T):
            ds.add_frame({"observation.state": rng.normal(size=3).astype(np.float32),
                          "action": rng.normal(size=2).astype(np.float32), "task": task})
        ds.save_episode()
    ds.finalize()
    ''')


def test_check_lerobot_accepts_what_lerobot_writes(reader_venv, tmp_path):
    """The other direction: ilcourse's schema check is not stricter than LeRobot's own writer."""
    script = tmp_path / "write.py"
    script.write_text(WRITER)
    done = _run([reader_venv / "bin" / "python", script, tmp_path / "ds"],
                env=_offline_env(tmp_path, PYTHONPATH=str(_torchvision_stub(tmp_path / "stubs"))),
                timeout=600)
    assert done.returncode == 0, f"LeRobot's writer failed:\n{done.stderr[-4000:]}"
    info = formats.check_lerobot(tmp_path / "ds")
    assert info["total_episodes"] == 3 and info["total_frames"] == 16 and info["total_tasks"] == 2
    frames = list(formats.stream_lerobot(tmp_path / "ds", cache_dir=tmp_path / "hf-cache"))
    assert [f["episode_index"] for f in frames] == [0] * 5 + [1] * 7 + [2] * 4
