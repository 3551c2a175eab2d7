"""Same seed, same numbers: every learning algorithm, run twice with the same
seed in two fresh processes at a tiny budget, gives bit-for-bit the same weights and history; a
different seed gives different ones.

Three child processes (seed 0, seed 0 again, seed 1) each run every algorithm of ``RUNS`` once and
print a SHA-256 digest of each result (the policy's parameters, the history's numbers; wall-clock
entries such as ``seconds`` left out). The data each algorithm learns from is the same in every
run (made with seed 0); only the algorithm's own ``seed=`` changes. Add a line to ``RUNS`` when an
algorithm lands.
"""

import hashlib
import json
import os
import struct
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

# Starts fresh interpreters (conftest.py: integration tests run in make test, not test-fast).
pytestmark = pytest.mark.integration

TESTS = Path(__file__).resolve().parent
CLOCK_KEYS = ("second", "time", "wall", "elapsed")


# --- the runs (children import this module and call them) ------------------------------------------


def _steer_demos():
    from ilcourse.data import Transitions, rollout
    from ilcourse.envs.steer import SteerEnv, SteerExpert

    env = SteerEnv()
    return Transitions.from_trajectories(rollout(env, SteerExpert(env), 2, seed=0))


FAST_BC = {"n_epochs": 5, "hidden": (8,), "lr": 1e-2, "val_fraction": 0.0}


def run_bc(seed, loss):
    from ilcourse.algos import bc
    from ilcourse.data import Transitions

    g = np.random.default_rng(0)
    obs = g.normal(size=(64, 3)).astype(np.float32)
    if loss == "ce":
        acts = (obs[:, 0] > 0).astype(np.int64)
    else:
        acts = np.tanh(obs[:, :2] + 0.1 * g.normal(size=(64, 2))).astype(np.float32)
    return bc.train(Transitions(obs, acts), loss=loss, n_epochs=5, hidden=(8,), seed=seed)


def _bc_losses():
    from ilcourse.algos import bc

    return bc.LOSSES


def run_dagger(seed):
    from line_env import Line, line_expert

    from ilcourse.algos import dagger as dg

    return dg.train(Line(), line_expert, n_rounds=2, episodes_per_round=2,
                    bc_kwargs=FAST_BC, eval_episodes=2, seed=seed)


def run_hg_dagger(seed):
    from line_env import Line, line_expert

    from ilcourse.algos import hg_dagger as hg
    from ilcourse.data import Transitions, rollout

    demos = Transitions.from_trajectories(rollout(Line(), line_expert, 2, seed=0))
    human = hg.SimulatedHuman(line_expert, threshold=0.3, noise=0.1, seed=seed)
    return hg.train(Line(), human, demos, n_rounds=2, episodes_per_round=2, bc_kwargs=FAST_BC,
                    eval_episodes=2, seed=seed)


def _gridworld_demos():
    from ilcourse.algos import irl_common
    from ilcourse.envs.dp import soft_optimal_policy
    from ilcourse.envs.tabular import gridworld

    mdp = gridworld()
    pi_expert, _ = soft_optimal_policy(mdp, 3 * mdp.features @ mdp.theta_true)
    return mdp, irl_common.sample_demonstrations(mdp, pi_expert, 10, seed=0)


def run_maxent_irl(seed):
    from ilcourse.algos import maxent_irl

    mdp, demos = _gridworld_demos()
    # deterministic given the data: the seed picks the initial reward
    theta = np.random.default_rng(seed).normal(size=mdp.n_states)
    return maxent_irl.train(mdp, demos, features=np.eye(mdp.n_states), n_iters=20,
                            theta_init=theta)


def run_bayesian_irl(seed):
    from ilcourse.algos import bayesian_irl

    mdp, demos = _gridworld_demos()
    return bayesian_irl.train(mdp, demos, n_samples=60, burn_in=20, seed=seed)


def run_airl(seed):
    from ilcourse.algos import airl
    from ilcourse.envs.gridworlds import transfer_pairs

    mdp, _ = transfer_pairs()["new wall"]
    pi_expert = airl.soft_value_iteration(mdp, -10 * mdp.cost[:, 0], gamma=0.9)[0]
    return airl.train(mdp, pi_expert, n_iterations=3, disc_steps=5, seed=seed)


def run_ppo(seed):
    from ilcourse.algos import ppo
    from ilcourse.envs.steer import SteerEnv

    return ppo.train(SteerEnv, total_steps=128, n_envs=2, n_steps=32, hidden=(8,), seed=seed)


def run_gail(seed):
    from ilcourse.algos import gail
    from ilcourse.data import rollout
    from ilcourse.envs.steer import SteerEnv, SteerExpert

    def make():  # GAIL refuses an env that terminates before its horizon
        return SteerEnv(absorbing_goal=True)

    demos = rollout(make(), SteerExpert(make()), 3, seed=0)
    return gail.train(make, demos, total_steps=128, disc_hidden=(8,),
                      ppo_kwargs={"n_envs": 2, "n_steps": 32, "hidden": (8,)}, seed=seed)


def run_dart(seed):
    from ilcourse.algos import dart
    from ilcourse.collect import Task

    return dart.train(Task("reach"), n_rounds=2, episodes_per_round=3, seed=seed)


def run_ensemble(seed):
    from ilcourse.algos import ensemble
    from ilcourse.data import Transitions

    g = np.random.default_rng(0)
    obs = g.normal(size=(64, 3)).astype(np.float32)
    data = Transitions(obs, np.tanh(obs[:, :2]).astype(np.float32))
    return ensemble.train(data, n_members=3, hidden=(8,), n_steps=20, seed=seed)


def run_sequence(seed):
    from ilcourse.algos import sequence as sq
    from ilcourse.envs.language import RunningSum

    return sq.train_bc(RunningSum(length=8, modulus=3), n_conversations=20, n_steps=20,
                       hidden=8, seed=seed)


def run_sequence_dagger(seed):
    from ilcourse.algos import sequence as sq
    from ilcourse.envs.language import RunningSum

    return sq.train_dagger(RunningSum(length=8, modulus=3), n_expert=10, n_rounds=2, per_round=10,
                           steps_per_round=10, hidden=8, seed=seed)


def run_reward_model(seed):
    from ilcourse.algos import rlhf
    from ilcourse.envs.language import PreferenceTask

    task = PreferenceTask(length=4, n_words=3, word_value=(1.0, 0.3, 0.0))
    n = len(task.all_sequences())
    pairs = rlhf.sample_preferences(task, np.full(n, -np.log(n)), 50, seed=seed)
    return rlhf.train_reward_model(task, pairs["a"], pairs["b"], pairs["a_preferred"], n_steps=20,
                                   seed=seed)


RUNS = {
    **{f"bc[{loss}]": (lambda seed, loss=loss: run_bc(seed, loss)) for loss in _bc_losses()},
    "dagger": run_dagger,
    "hg_dagger": run_hg_dagger,
    "maxent_irl": run_maxent_irl,
    "bayesian_irl": run_bayesian_irl,
    "airl": run_airl,
    "ppo": run_ppo,
    "gail": run_gail,
    "dart": run_dart,
    "ensemble": run_ensemble,
    "sequence_bc": run_sequence,
    "sequence_dagger": run_sequence_dagger,
    "rlhf_reward_model": run_reward_model,
}


# --- digests ---------------------------------------------------------------------------------------


def _feed(h, value, seen) -> None:
    """Hash a result: arrays and tensors by their bytes, containers recursively, objects by their
    parameters (``state_dict``) or their attributes; wall-clock entries are left out."""
    import torch

    if isinstance(value, (str, bool, int, type(None))):
        h.update(repr(value).encode())
    elif isinstance(value, float):
        h.update(struct.pack("<d", value))
    elif isinstance(value, torch.Tensor):
        h.update(value.detach().cpu().contiguous().numpy().tobytes())
    elif isinstance(value, (np.ndarray, np.generic)):
        h.update(str(value.dtype).encode() + repr(np.shape(value)).encode())
        h.update(np.ascontiguousarray(value).tobytes())
    elif isinstance(value, dict):
        for key in sorted(value, key=str):
            if isinstance(key, str) and any(word in key.lower() for word in CLOCK_KEYS):
                continue
            h.update(str(key).encode())
            _feed(h, value[key], seen)
    elif isinstance(value, (list, tuple)):
        for item in value:
            _feed(h, item, seen)
    elif id(value) in seen or callable(value) and not hasattr(value, "__dict__"):
        return
    else:
        seen.add(id(value))
        h.update(type(value).__name__.encode())
        if hasattr(value, "state_dict"):
            _feed(h, dict(value.state_dict()), seen)
        elif hasattr(value, "__dict__"):
            _feed(h, {k: v for k, v in vars(value).items() if not k.startswith("_")}, seen)


def digest(result) -> str:
    h = hashlib.sha256()
    _feed(h, result, set())
    return h.hexdigest()


def child(seed: int) -> None:
    import torch

    torch.set_num_threads(1)
    digests = {}
    for name, run in RUNS.items():
        try:
            digests[name] = digest(run(seed))
        except Exception as err:  # reported by the parent test with the algorithm's name
            digests[name] = f"error: {type(err).__name__}: {err}"
    print(json.dumps(digests))


# --- the test --------------------------------------------------------------------------------------


def _run_child(seed: int) -> dict:
    env = os.environ | {"PYTHONHASHSEED": "0", "MPLBACKEND": "Agg", "OMP_NUM_THREADS": "1"}
    code = f"import sys; sys.path.insert(0, {str(TESTS)!r}); import test_reproducible as t; t.child({seed})"
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         timeout=600)
    assert run.returncode == 0, run.stderr[-3000:]
    return json.loads(run.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def digests():
    with ThreadPoolExecutor(max_workers=3) as pool:
        first, again, other = pool.map(_run_child, [0, 0, 1])
    return first, again, other


@pytest.mark.parametrize("name", list(RUNS))
def test_same_seed_same_numbers_other_seed_other_numbers(digests, name):
    first, again, other = (d[name] for d in digests)
    assert not first.startswith("error"), f"{name}: {first}"
    assert first == again, f"{name}: two runs with seed 0 in fresh processes differ"
    assert first != other, f"{name}: seeds 0 and 1 give identical results (is the seed used?)"


def test_the_digest_sees_one_weight_change():
    import torch

    policy, history = run_bc(0, "mse")
    before = digest((policy, history))
    with torch.no_grad():
        weight = next(policy.net.parameters())
        weight.view(-1)[0] = torch.nextafter(weight.view(-1)[0], torch.tensor(np.inf))
    assert digest((policy, history)) != before
    assert digest({"seconds": 1.0, "loss": [1.0]}) == digest({"seconds": 2.0, "loss": [1.0]})
