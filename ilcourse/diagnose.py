"""Coverage and a diagnostic for a deployment gap (the lecture's conceptual question 4).

A policy that did well on its evaluation distribution does worse at deployment. Three causes
call for three different corrections, and each leaves its own trace in data we can measure:

1. **observation shift** - deployment starts in states the dataset does not cover. Trace: the
   deployment's INITIAL observations are far from every training observation (before the
   policy has acted, so its own errors cannot be the reason). Correction: broader data or
   augmentation.
2. **action / dynamics shift** - the same action no longer does the same thing (a weaker
   motor, more friction). Trace: recorded training commands, replayed open loop on the deployment
   system from their recorded start, no longer reproduce the recorded states (no policy is
   involved, so neither its errors nor new states can be the reason). Correction: data under the
   new dynamics.
3. **missing recovery** - the states and the dynamics are the training ones, but once the
   policy drifts off the expert's path it has no data telling it how to come back. Trace: its
   rollouts start inside the data, leave the neighbourhood of the training states part way and
   are still outside it at the end (they do not come back), while its action error against the
   expert on its own states is many times its error on held-out expert states. Correction:
   recovery data (DAgger's labels on learner states, DART's noisy demonstrations).

``statistics`` computes one number per cause against a REFERENCE made only of the training data
and held-out expert episodes (``reference_run``), and ``name_cause`` names the first cause whose
number passes its threshold, in the order above: each later test is only meaningful once the
earlier causes are ruled out (rollouts from uncovered starts, or on a changed robot, also end up
stranded).

Notebook 07a runs the diagnostic BLIND (the second half of this module): the four statistics of
``PROTOCOL_TESTS`` (the three above, with initial states compared with initial states, plus a
fourth that answers "not one of these": the policy's error on the held-out expert states, which
catches a policy that never learnt the demonstrations and would otherwise strand like one without
recovery data) and their thresholds live in a file, ``protocols/q4_diagnostic.json``, written from
reference systems on seeds the notebook's cases never use (``benchmarks/bench_diagnose.py``);
``load_protocol`` reads it and returns its sha256, ``name_by_protocol`` applies it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ilcourse.collect import episode_seeds
from ilcourse.data import Trajectory
from ilcourse.evaluation import evaluate

CAUSES = ("observation shift", "action/dynamics shift", "missing recovery")


def nearest_distance(states, dataset_states, scale=None) -> np.ndarray:
    """The coverage measure: for each row s of ``states``, min_i ||(s - s_i) / scale|| over the
    rows s_i of ``dataset_states``. ``scale`` (per dimension; default the dataset's standard
    deviation) makes dimensions of different units comparable."""
    states = np.atleast_2d(np.asarray(states, dtype=np.float64))
    data = np.atleast_2d(np.asarray(dataset_states, dtype=np.float64))
    if states.shape[1] != data.shape[1]:
        raise ValueError(f"states and dataset_states must have the same width, got {states.shape[1]} "
                         f"and {data.shape[1]}")
    scale = data.std(0) if scale is None else np.asarray(scale, dtype=np.float64)
    scale = np.where(scale > 1e-9, scale, 1.0)
    distance, _ = cKDTree(data / scale).query(states / scale, k=1)
    return distance


def _executed(traj: Trajectory) -> np.ndarray:
    """The actions the env executed: ``info['executed_action']`` when recorded (noisy demos),
    else the recorded actions (a policy's own rollouts)."""
    if traj.infos and "executed_action" in traj.infos[0]:
        return np.stack([np.asarray(i["executed_action"]) for i in traj.infos])
    return np.asarray(traj.acts)


def replay_deviations(make_env, trajectories, episode_seeds, scale, n_steps: int = 20) -> np.ndarray:
    """Replay recorded demonstrations open loop on the deployment system and measure how far it
    goes elsewhere: for each episode, ``reset(seed)`` to its initial state, execute its recorded
    actions for ``n_steps`` steps, and take the mean distance (in units of ``scale``) between the
    replayed and the recorded observations (one value per episode). With the training dynamics a
    deterministic simulator replays exactly (0); a changed motor or friction makes the same
    commands go elsewhere.
    (On a real robot: replay logged commands from a logged start and compare.)"""
    env = make_env()
    deviations = []
    for traj, seed in zip(trajectories, episode_seeds):
        obs, _ = env.reset(seed=int(seed))
        replayed = [obs]
        for action in _executed(traj)[:n_steps]:
            obs, *_ = env.step(action)
            replayed.append(obs)
        n = len(replayed)
        deviations.append(np.mean(np.linalg.norm((np.asarray(replayed) - traj.obs[:n]) / scale, axis=1)))
    env.close()
    return np.asarray(deviations)


def replay_deviation(make_env, trajectories, episode_seeds, scale, n_steps: int = 20) -> float:
    """The mean of ``replay_deviations`` over the replayed episodes."""
    return float(np.mean(replay_deviations(make_env, trajectories, episode_seeds, scale, n_steps)))


@dataclass
class Thresholds:
    """Name a cause when its statistic exceeds its threshold. Set BEFORE any deployment is seen,
    from the reference runs only (``thresholds_from_reference``).

    obs_far_fraction: share of deployment INITIAL states farther from the training states than
        the 99th percentile of held-out expert states (so about 0.01 without a shift).
    replay_deviation: mean distance, in training standard deviations, between training episodes
        and their open-loop replay on the deployment system (exactly 0 without a shift in a
        deterministic simulator).
    stranded_fraction: share of deployment episodes that leave the training states' neighbourhood
        (the same 99th percentile) and are still outside it at the end: they did not come back.
    """

    obs_far_fraction: float
    replay_deviation: float
    stranded_fraction: float


def _replayed(reference: dict) -> tuple[list, list]:
    """The (trajectories, episode seeds) a reference keeps for the open-loop replay."""
    trajectories, seeds = reference["replay"]
    return trajectories, seeds


def reference_run(train_trajs, train_seeds, heldout_trajs) -> dict:
    """What the statistics are measured against, from the training data and held-out expert
    episodes of the training distribution only (no deployment data, no policy)."""
    train_obs = np.concatenate([t.obs[:-1] for t in train_trajs])
    scale = train_obs.std(0)
    heldout = np.concatenate([t.obs for t in heldout_trajs])
    return {
        "train_obs": train_obs,
        "scale": scale,
        "far": float(np.quantile(nearest_distance(heldout, train_obs, scale), 0.99)),
        "replay": (list(train_trajs[:10]), list(train_seeds[:10])),
    }


# statistic -> its per-episode values in ``episode_statistics``
STATISTICS = {"obs_far_fraction": "init_far", "replay_deviation": "replay", "stranded_fraction": "stranded"}


def episode_statistics(make_env, deploy_trajs, reference) -> dict:
    """The per-episode values whose means are the three statistics: ``init_far`` (per deployment
    episode: 1 if its initial state is uncovered), ``replay`` (per replayed training episode: its
    mean replay deviation), ``stranded`` (per deployment episode: 1 if it left the data and did not
    come back)."""
    train_obs, scale, far = reference["train_obs"], reference["scale"], reference["far"]
    init = nearest_distance(np.stack([t.obs[0] for t in deploy_trajs]), train_obs, scale)
    drift = drift_profile(deploy_trajs, train_obs, scale, far)
    return {
        "init_far": (init > far).astype(float),
        "replay": replay_deviations(make_env, *_replayed(reference), scale),
        "stranded": ((drift["first_departure"] >= 0) & ~drift["came_back"]).astype(float),
    }


def summarise(per_episode: dict) -> dict:
    """The three statistics (see ``Thresholds``): the means of ``episode_statistics``' values."""
    return {name: float(np.mean(per_episode[key])) for name, key in STATISTICS.items()}


def statistics(make_env, deploy_trajs, reference) -> dict:
    """The three statistics of a set of deployment episodes (see ``Thresholds``)."""
    return summarise(episode_statistics(make_env, deploy_trajs, reference))


def thresholds_from_reference(reference_per_episode, quantile: float = 0.99, n_boot: int = 4000,
                              seed: int = 0, rounding: float = 1e-6) -> Thresholds:
    """Thresholds from the REFERENCE runs only (the deployed system on held-out episodes of its own
    training distribution), never from a deployment.

    ``reference_per_episode`` is a list, one entry per training seed, of ``episode_statistics``
    dicts of the reference runs. Each threshold is the ``quantile`` of that statistic's sampling
    distribution on the unchanged system: draw a training seed at random, resample its episodes
    with replacement (as many as it has), take the mean; ``n_boot`` times. A test then fires by
    chance on an unchanged system about ``1 - quantile`` of the time. ``rounding`` is added to
    every threshold so that a statistic that is exactly 0 on the reference (a deterministic
    simulator's replay) does not fire on floating-point rounding.
    """
    if not 0.5 <= quantile < 1:
        raise ValueError(f"quantile must be in [0.5, 1), got {quantile!r}")
    if not reference_per_episode:
        raise ValueError("reference_per_episode must be a non-empty list (one dict per training seed), "
                         "got an empty one")
    rng = np.random.default_rng(seed)
    values = {}
    for name, key in STATISTICS.items():
        per_seed = [np.asarray(r[key], dtype=float) for r in reference_per_episode]
        members = rng.integers(len(per_seed), size=n_boot)
        means = [per_seed[m][rng.integers(len(per_seed[m]), size=len(per_seed[m]))].mean() for m in members]
        values[name] = float(np.quantile(means, quantile)) + rounding
    return Thresholds(**values)


def name_cause(stats: dict, thresholds: Thresholds) -> str:
    """The first cause whose statistic passes its threshold, in the order of CAUSES; "none"
    when no test fires."""
    if stats["obs_far_fraction"] > thresholds.obs_far_fraction:
        return CAUSES[0]
    if stats["replay_deviation"] > thresholds.replay_deviation:
        return CAUSES[1]
    if stats["stranded_fraction"] > thresholds.stranded_fraction:
        return CAUSES[2]
    return "none"


def drift_profile(deploy_trajs, train_obs, scale, far: float) -> dict:
    """Where along a rollout it leaves the data, and whether it comes back: per episode, the first
    step whose nearest-training-state distance exceeds ``far`` (-1 if never) and whether the
    episode's LAST state is back within ``far``."""
    first, returned = [], []
    lengths = [len(t.obs) for t in deploy_trajs]
    every = nearest_distance(np.concatenate([t.obs for t in deploy_trajs]), train_obs, scale)
    for d in np.split(every, np.cumsum(lengths)[:-1]):  # one tree query for all episodes
        out = np.flatnonzero(d > far)
        first.append(int(out[0]) if len(out) else -1)
        returned.append(bool(d[-1] <= far))
    return {"first_departure": np.asarray(first), "came_back": np.asarray(returned)}


# --------------------------------------------------------------------------------------
# Coverage as an experiment (notebook 07a, section 3-4): success, and failure vs r(s)
# --------------------------------------------------------------------------------------


def evaluate_members(policy, task, n_episodes: int = 100, start: int = 10**8,
                     keep_trajectories: bool = False) -> list:
    """Each member (training seed) of an ensemble ``policy`` on the SAME ``n_episodes`` held-out
    episode seeds of ``task`` (the first in its region at or after ``start``, far from every
    training seed): one ``ilcourse.evaluation.Episodes`` per member."""
    seeds = episode_seeds(task, n_episodes, start=start)
    return [evaluate(task.make_env, member, seeds, keep_trajectories=keep_trajectories)
            for member in policy.members()]


def success_matrix(episodes) -> np.ndarray:
    """Success as a float array (n_seeds, n_episodes), the input of the two-level bootstrap."""
    return np.stack([e.success for e in episodes]).astype(float)


def coverage_vs_failure(draws, episodes) -> dict:
    """The mechanism behind "more, broader data helps": how far the deployed policy strays from
    ITS OWN training set, and whether that episode failed.

    ``draws[m]`` is training seed m's dataset (``Demos``/``Transitions``), ``episodes[m]`` its
    evaluation (``Episodes`` with trajectories). For every visited state s, the coverage radius
    r(s) = ``nearest_distance(s, train_obs, train_obs.std(0))``. Returns per visited state
    ``state_distance`` and ``state_failed`` (its episode failed), and per episode ``episode_max``
    (the largest r(s) along it) and ``episode_failed``, in the order seed by seed, episode by
    episode.
    """
    state_distance, state_failed, episode_max, episode_failed = [], [], [], []
    for draw, ep in zip(draws, episodes, strict=True):
        if ep.trajectories is None:
            raise ValueError("episodes must be evaluated with keep_trajectories=True")
        train_obs = (draw.transitions() if hasattr(draw, "transitions") else draw).obs
        lengths = [len(t.obs) for t in ep.trajectories]
        visited = np.concatenate([t.obs for t in ep.trajectories])  # one tree query for all episodes
        r = nearest_distance(visited, train_obs, train_obs.std(0))
        for d, ok in zip(np.split(r, np.cumsum(lengths)[:-1]), ep.success):
            state_distance.append(d)
            state_failed.append(np.full(len(d), not ok))
            episode_max.append(d.max())
            episode_failed.append(not ok)
    return {"state_distance": np.concatenate(state_distance), "state_failed": np.concatenate(state_failed),
            "episode_max": np.asarray(episode_max), "episode_failed": np.asarray(episode_failed, dtype=bool)}


def gap_values(in_group, outcome) -> np.ndarray:
    """Values for ``ilcourse.evaluation.mean_ci`` whose mean is a WITHIN-SEED gap: over training
    seeds, the rate of ``outcome`` among a seed's episodes in the group minus its rate among that
    seed's other episodes (e.g. failure among episodes that strayed far minus among those that
    stayed near).

    ``in_group`` and ``outcome`` are (n_seeds, n_episodes), seeds crossed with the same episodes.
    Which episodes are in the group differs from seed to seed, so the two rates are not paired
    episode by episode and ``difference_ci`` does not apply; averaging each seed's gap and
    taking an interval over the seeds alone would drop the shared episode difficulty that the
    crossed design carries. Instead, cell (s, e) gets seed s's gap plus its linearised
    contribution (the influence of episode e on the ratio estimates of seed s),

        gap_s + E [g_se (y_se - p_in,s) / n_in,s - (1 - g_se) (y_se - p_out,s) / n_out,s],

    so each row averages exactly to gap_s and ``mean_ci`` of the result is the crossed-design
    interval of the mean gap (``tests/test_diagnose.py`` checks its coverage). Every seed must
    have episodes on both sides; a seed without either has no gap, and ValueError says which.
    """
    g = np.asarray(in_group, dtype=bool)
    y = np.asarray(outcome, dtype=float)
    if g.ndim != 2 or g.shape != y.shape or 0 in g.shape:
        raise ValueError(f"in_group and outcome must be (n_seeds, n_episodes) arrays of one shape, "
                         f"got {g.shape} and {y.shape}")
    n_in = g.sum(1, keepdims=True)
    n_out = g.shape[1] - n_in
    empty = np.flatnonzero((n_in == 0) | (n_out == 0))
    if len(empty):
        raise ValueError(f"seeds {empty.tolist()} have episodes on one side of the split only: no gap")
    p_in = (g * y).sum(1, keepdims=True) / n_in
    p_out = (~g * y).sum(1, keepdims=True) / n_out
    return (p_in - p_out) + g.shape[1] * (g * (y - p_in) / n_in - ~g * (y - p_out) / n_out)


def failure_by_distance(state_distance, state_failed, n_bins: int = 10):
    """P(episode fails | visited s) in ``n_bins`` equal-count bins of r(s) (deciles by default):
    returns ``(centres, rates)``, each bin's median r(s) and its states' failure fraction."""
    state_distance, state_failed = np.asarray(state_distance), np.asarray(state_failed, dtype=float)
    if isinstance(n_bins, bool) or not isinstance(n_bins, (int, np.integer)) or n_bins < 1:
        raise ValueError(f"n_bins must be an int >= 1, got {n_bins!r}")
    if state_distance.shape != state_failed.shape or state_distance.ndim != 1 or len(state_distance) < n_bins:
        raise ValueError(f"state_distance and state_failed must be 1-D of the same length >= n_bins, "
                         f"got shapes {state_distance.shape} and {state_failed.shape}")
    edges = np.quantile(state_distance, np.linspace(0, 1, n_bins + 1))
    bin_of = np.clip(np.searchsorted(edges, state_distance, side="right") - 1, 0, n_bins - 1)
    rates = np.array([state_failed[bin_of == b].mean() for b in range(n_bins)])
    centres = np.array([np.median(state_distance[bin_of == b]) for b in range(n_bins)])
    return centres, rates


# --------------------------------------------------------------------------------------
# The blind protocol (notebook 07a, section 5): statistics and thresholds fixed in a file
# --------------------------------------------------------------------------------------
#
# The procedure above cannot say "none of these three": a policy trained on too little data
# strands like one without recovery data. The protocol below adds a test that answers "not one
# of these" (the policy has not learnt the demonstrations where they were demonstrated), and
# lives in a file (``PROTOCOL_PATH``) written from reference runs
# (``benchmarks/bench_diagnose.py --write-protocol``) before any test case is generated.

NOT_ONE = "none / not one of these"
LABELS = (*CAUSES, NOT_ONE)

# The tests in the order they are read: (statistic, its per-episode key, the label it names).
PROTOCOL_TESTS = (
    ("obs_far_fraction", "init_far", CAUSES[0]),
    ("replay_deviation", "replay", CAUSES[1]),
    ("onpath_error", "onpath_error", NOT_ONE),
    ("stranded_fraction", "stranded", CAUSES[2]),
)

PROTOCOL_PATH = "protocols/q4_diagnostic.json"   # inside the package (``importlib.resources``)


def onpath_errors(policy, trajectories) -> np.ndarray:
    """Per held-out expert episode, the policy's mean squared action error against the expert's
    recorded labels on the expert's own states (both clipped to [-1, 1]): how well the policy has
    learnt the demonstrated behaviour where it was demonstrated."""
    out = []
    for t in trajectories:
        ours = np.clip(np.asarray(policy(np.asarray(t.obs[:-1]))), -1.0, 1.0)
        theirs = np.clip(np.asarray(t.acts), -1.0, 1.0)
        out.append(float(np.mean(((ours - theirs) ** 2).sum(-1))))
    return np.asarray(out)


def system_reference(policy, train_trajs, train_seeds, heldout_trajs, n_replays: int = 10) -> dict:
    """What one deployed system's statistics are measured against, from its own training data
    and held-out expert episodes of its own training distribution (no deployment data): the
    coverage scale; the coverage radius of INITIAL states (``far_init``: the 99th percentile of
    held-out initial states' distance to the training initial states) and of all states
    (``far``, as ``reference_run``); ``n_replays`` training episodes to replay; the policy's
    on-path error on the held-out episodes."""
    train_obs = np.concatenate([t.obs[:-1] for t in train_trajs])
    scale = train_obs.std(0)
    heldout_obs = np.concatenate([t.obs for t in heldout_trajs])
    train_init = np.stack([t.obs[0] for t in train_trajs])
    heldout_init = np.stack([t.obs[0] for t in heldout_trajs])
    return {
        "train_obs": train_obs,
        "scale": scale,
        "train_init": train_init,
        "far_init": float(np.quantile(nearest_distance(heldout_init, train_init, scale), 0.99)),
        "far": float(np.quantile(nearest_distance(heldout_obs, train_obs, scale), 0.99)),
        "replay": (list(train_trajs[:n_replays]), list(train_seeds[:n_replays])),
        "onpath_error": onpath_errors(policy, heldout_trajs),
    }


def deployment_statistics(make_env, deploy_trajs, reference) -> dict:
    """The per-episode values behind the protocol's four statistics (``PROTOCOL_TESTS``):

    - ``init_far`` (per deployment episode): 1 if its initial state is farther from the training
      initial states than ``reference['far_init']``; before the policy acts, so its own errors
      cannot be the reason;
    - ``replay`` (per replayed training episode): its open-loop replay's deviation on the
      deployment system ``make_env`` (``replay_deviations``); no policy is involved;
    - ``onpath_error`` (per held-out expert episode, from the reference; no deployment involved):
      the policy's action error on the demonstrated states;
    - ``stranded`` (per deployment episode): 1 if it left the training states' neighbourhood
      (``reference['far']``) and was still outside it at the end.
    """
    train_obs, scale, far = reference["train_obs"], reference["scale"], reference["far"]
    init = nearest_distance(np.stack([t.obs[0] for t in deploy_trajs]), reference["train_init"], scale)
    drift = drift_profile(deploy_trajs, train_obs, scale, far)
    return {
        "init_far": (init > reference["far_init"]).astype(float),
        "replay": replay_deviations(make_env, *_replayed(reference), scale),
        "onpath_error": np.asarray(reference["onpath_error"], dtype=float),
        "stranded": ((drift["first_departure"] >= 0) & ~drift["came_back"]).astype(float),
    }


def protocol_summary(per_episode: dict) -> dict:
    """The four statistics: the means of ``deployment_statistics``' per-episode values."""
    return {name: float(np.mean(per_episode[key])) for name, key, _ in PROTOCOL_TESTS}


def protocol_thresholds(reference_per_episode, quantile: float = 0.99, n_boot: int = 4000,
                        seed: int = 0, rounding: float = 1e-6) -> dict:
    """Each statistic's threshold: the ``quantile`` of its sampling distribution over REFERENCE
    runs (``deployment_statistics`` of systems on their own training distribution, one dict per
    system): draw a system at random, resample its episodes with replacement, take the mean;
    ``n_boot`` times. A test then fires on an unchanged system about ``1 - quantile`` of the time.
    ``rounding`` is added to every threshold, so that a statistic that is exactly 0 on the
    reference (a deterministic simulator's replay) does not fire on floating-point rounding."""
    if not 0.5 <= quantile < 1:
        raise ValueError(f"quantile must be in [0.5, 1), got {quantile!r}")
    if not reference_per_episode:
        raise ValueError("reference_per_episode must be a non-empty list (one dict per system), "
                         "got an empty one")
    rng = np.random.default_rng(seed)
    out = {}
    for name, key, _ in PROTOCOL_TESTS:
        per_system = [np.asarray(r[key], dtype=float) for r in reference_per_episode]
        members = rng.integers(len(per_system), size=n_boot)
        means = [per_system[m][rng.integers(len(per_system[m]), size=len(per_system[m]))].mean()
                 for m in members]
        out[name] = float(np.quantile(means, quantile)) + rounding
    return out


def fired_tests(stats: dict, thresholds: dict) -> list:
    """The labels of every test whose statistic exceeds its threshold, in the protocol's order."""
    return [label for name, _, label in PROTOCOL_TESTS if stats[name] > thresholds[name]]


def name_by_protocol(stats: dict, thresholds: dict) -> str:
    """The protocol's answer: the label of the first test that fires (``NOT_ONE`` if none does).
    Reading in order matters: rollouts from uncovered starts or on a changed robot also strand,
    and a policy that never learnt the demonstrations strands without lacking recovery data."""
    fired = fired_tests(stats, thresholds)
    return fired[0] if fired else NOT_ONE


def load_protocol(path=None) -> tuple[dict, str]:
    """The committed protocol (``PROTOCOL_PATH`` in the package unless ``path`` is given) and the
    sha256 of its bytes, so a reader can check it is the file that was fixed in advance."""
    import hashlib
    import json
    from importlib import resources

    raw = (resources.files("ilcourse").joinpath(PROTOCOL_PATH).read_bytes() if path is None
           else open(path, "rb").read())
    protocol = json.loads(raw)
    missing = {name for name, _, _ in PROTOCOL_TESTS} - set(protocol.get("thresholds", {}))
    if missing:
        raise ValueError(f"protocol file {path or PROTOCOL_PATH}: thresholds missing for {sorted(missing)}")
    return protocol, hashlib.sha256(raw).hexdigest()
