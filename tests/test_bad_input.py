"""A catalogue of wrong calls across the public API.

Each row: a wrong call, the documented exception type (TypeError for a wrong type, ValueError for
a wrong value, shape or range), and the pieces its message must hold: the argument's name and the
value given (and, where the message shape is "name must be <expected>, got <given>", the
expected). Every row must pass: there are no known gaps left.
"""

import numpy as np
import pytest

from ilcourse import data as ildata
from ilcourse import evaluation, seed_everything, theory, utils
from ilcourse.algos import airl, bayesian_irl, bc, dart, ensemble, gail, maxent_irl, ppo
from ilcourse.algos import dagger as dg
from ilcourse.algos import hg_dagger as hg
from ilcourse.data import Trajectory, Transitions, rollout
from ilcourse.envs.steer import SteerEnv
from ilcourse.envs.tabular import cliff_chain, gridworld


def _data():
    return Transitions(np.zeros((8, 3), np.float32), np.zeros((8, 2), np.float32))


def _uniform(mdp):
    return np.ones((mdp.horizon, mdp.n_states, mdp.n_actions)) / mdp.n_actions


def _demos(mdp):
    return np.zeros((2, mdp.horizon), int), np.zeros((2, mdp.horizon), int)


def _zero_policy(obs):
    return np.zeros(1)


def _pushbox_state(**change):
    from ilcourse.envs.pushbox import PushBoxEnv

    env = PushBoxEnv()
    _ = env.reset(seed=0)
    return env, env.get_state() | change


def _reacher_state(**change):
    import gymnasium as gym

    env = gym.make("ilcourse/Reacher-v0").unwrapped
    _ = env.reset(seed=0)
    return env, env.get_state() | change


def _write(path, content: bytes):
    path.write_bytes(content)
    return path


def _truncated_dataset(tmp_path):
    path = tmp_path / "d.npz"
    ildata.save(path, [Trajectory(np.zeros((4, 2)), np.zeros((3, 1)))])
    return _write(path, path.read_bytes()[: path.stat().st_size // 2])


def _foreign_npz(tmp_path):
    path = tmp_path / "foreign.npz"
    with open(path, "wb") as f:
        np.savez(f, x=np.zeros(3))
    return path


def _pickled_npz(tmp_path):
    path = tmp_path / "pickled.npz"
    with open(path, "wb") as f:
        np.savez(f, obs=np.array([object()], dtype=object))
    return path


mdp = gridworld()

# (id, call(tmp_path), exception type, substrings of the message)
CASES = [
    # utils and seeding
    ("seed_everything: a string", lambda p: seed_everything("a"), TypeError, ["seed", "got str"]),
    ("seed_everything: negative", lambda p: seed_everything(-1), ValueError, ["seed", ">= 0", "got -1"]),
    ("check_horizon: 0", lambda p: utils.check_horizon(0), ValueError, ["horizon", ">= 1", "got 0"]),
    ("exponential_beta: p = 2", lambda p: utils.exponential_beta(2.0), ValueError,
     ["p must be", "[0, 1]", "got 2.0"]),
    ("linear_beta: 0 rounds", lambda p: utils.linear_beta(0), ValueError, ["n_decay", ">= 1", "got 0"]),
    ("constant_beta: 'half'", lambda p: utils.constant_beta("half"), TypeError, ["beta", "got str"]),
    # data
    ("Transitions: rows differ", lambda p: Transitions(np.zeros((4, 2)), np.zeros((3, 1))), ValueError,
     ["obs", "acts", "got 4 and 3"]),
    ("Trajectory: obs not one longer", lambda p: Trajectory(np.zeros((5, 2)), np.zeros((3, 1))),
     ValueError, ["obs", "acts", "5 rows", "3 rows"]),
    ("rollout: 0 episodes", lambda p: rollout(SteerEnv(), _zero_policy, 0), ValueError,
     ["n_episodes", ">= 1", "got 0"]),
    ("rollout: 1.5 episodes", lambda p: rollout(SteerEnv(), _zero_policy, 1.5), TypeError,
     ["n_episodes", "got float"]),
    ("save: no trajectories", lambda p: ildata.save(p / "e.npz", []), ValueError,
     ["trajectories", "got an empty list"]),
    ("load: missing file", lambda p: ildata.load(p / "nope.npz"), FileNotFoundError, ["nope.npz"]),
    ("load: not a zip", lambda p: ildata.load(_write(p / "g.npz", b"xx" * 100)), ValueError,
     ["g.npz", "corrupted"]),
    ("load: truncated", lambda p: ildata.load(_truncated_dataset(p)), ValueError, ["d.npz"]),
    ("load: a foreign npz", lambda p: ildata.load(_foreign_npz(p)), ValueError,
     ["foreign.npz", "missing fields"]),
    ("load: pickled objects are never unpickled", lambda p: ildata.load(_pickled_npz(p)), ValueError,
     ["pickled.npz"]),
    # BC
    ("bc: unknown loss", lambda p: bc.train(_data(), loss="l1"), ValueError,
     ["loss must be one of", "got 'l1'"]),
    ("bc: n_epochs 0", lambda p: bc.train(_data(), n_epochs=0), ValueError, ["n_epochs", ">= 1", "got 0"]),
    ("bc: n_epochs 2.5", lambda p: bc.train(_data(), n_epochs=2.5), TypeError, ["n_epochs", "got float"]),
    ("bc: negative lr", lambda p: bc.train(_data(), lr=-1.0), ValueError, ["lr", "> 0", "got -1.0"]),
    ("bc: NaN lr", lambda p: bc.train(_data(), lr=float("nan")), ValueError, ["lr", "got nan"]),
    ("bc: batch_size 0", lambda p: bc.train(_data(), batch_size=0), ValueError, ["batch_size", "got 0"]),
    ("bc: val_fraction 1.5", lambda p: bc.train(_data(), val_fraction=1.5), ValueError,
     ["val_fraction", "[0, 1)", "got 1.5"]),
    ("bc: negative weight decay", lambda p: bc.train(_data(), weight_decay=-0.1), ValueError,
     ["weight_decay", ">= 0", "got -0.1"]),
    ("bc: a tuple, not Transitions", lambda p: bc.train((np.zeros((3, 2)), np.zeros((3, 1)))),
     TypeError, ["transitions", "Transitions", "got tuple"]),
    ("bc: empty dataset", lambda p: bc.train(Transitions(np.zeros((0, 2)), np.zeros((0, 1)))),
     ValueError, ["transitions", "got 0"]),
    # DAgger, HG-DAgger
    ("dagger: 0 rounds", lambda p: dg.train(SteerEnv(), _zero_policy, n_rounds=0), ValueError,
     ["n_rounds", ">= 1", "got 0"]),
    ("dagger: unknown beta", lambda p: dg.train(SteerEnv(), _zero_policy, beta="cosine"), ValueError,
     ["beta must be one of", "got 'cosine'"]),
    ("dagger: beta 1.5", lambda p: dg.train(SteerEnv(), _zero_policy, beta=1.5), ValueError,
     ["beta", "[0, 1]", "got 1.5"]),
    ("dagger: -1 episodes", lambda p: dg.train(SteerEnv(), _zero_policy, episodes_per_round=-1),
     ValueError, ["episodes_per_round", "got -1"]),
    ("SimulatedHuman: threshold -1", lambda p: hg.SimulatedHuman(_zero_policy, threshold=-1.0),
     ValueError, ["threshold", "> 0", "got -1.0"]),
    ("SimulatedHuman: NaN noise", lambda p: hg.SimulatedHuman(_zero_policy, noise=float("nan")),
     ValueError, ["noise", "got nan"]),
    # IRL
    ("maxent: lr 0", lambda p: maxent_irl.train(mdp, expert_policy=_uniform(mdp), lr=0),
     ValueError, ["lr", "> 0", "got 0"]),
    ("maxent: no data", lambda p: maxent_irl.train(mdp), ValueError,
     ["demonstrations", "expert_policy", "got neither"]),
    ("maxent: horizon 0", lambda p: maxent_irl.train(mdp, expert_policy=_uniform(mdp), horizon=0),
     ValueError, ["horizon", ">= 1", "got 0"]),
    ("bayesian: temperature 0", lambda p: bayesian_irl.train(mdp, _demos(mdp), temperature=0.0),
     ValueError, ["temperature", "> 0", "got 0.0"]),
    ("bayesian: unknown prior", lambda p: bayesian_irl.train(mdp, _demos(mdp), prior="laplace"),
     ValueError, ["prior must be one of", "got 'laplace'"]),
    # PPO, GAIL, DART, ensembles
    ("ppo: total_steps 0", lambda p: ppo.train(SteerEnv, total_steps=0), ValueError,
     ["total_steps", ">= 1", "got 0"]),
    ("ppo: gamma 2", lambda p: ppo.train(SteerEnv, gamma=2.0), ValueError, ["gamma", "[0, 1]", "got 2.0"]),
    ("ppo: n_envs 0", lambda p: ppo.train(SteerEnv, n_envs=0), ValueError, ["n_envs", ">= 1", "got 0"]),
    # One convention everywhere (the shared checks of ilcourse.utils): a wrong TYPE is a TypeError.
    ("PPOConfig: n_epochs 0", lambda p: ppo.PPOConfig(n_epochs=0), ValueError, ["n_epochs", ">= 1", "got 0"]),
    ("PPOConfig: lr 'fast'", lambda p: ppo.PPOConfig(lr="fast"), TypeError, ["lr", "> 0", "str ('fast')"]),
    ("ppo: an unknown setting", lambda p: ppo.train(SteerEnv, n_env=4), TypeError,
     ["unknown PPO setting", "'n_env'", "n_envs"]),
    ("GAILConfig: disc_epochs 0", lambda p: gail.GAILConfig(disc_epochs=0), ValueError,
     ["disc_epochs", ">= 1", "got 0"]),
    ("gail: an unknown setting (a PPO one)", lambda p: gail.train(SteerEnv, _data(), n_envs=4), TypeError,
     ["unknown GAIL setting", "'n_envs'", "ppo_kwargs"]),
    ("ppo: config not a PPOConfig", lambda p: ppo.train(SteerEnv, {"n_envs": 4}), TypeError,
     ["config", "PPOConfig", "got dict"]),
    ("ppo: n_envs 2.5", lambda p: ppo.train(SteerEnv, n_envs=2.5), TypeError,
     ["n_envs", ">= 1", "float (2.5)"]),
    ("bc: n_epochs 2.5", lambda p: bc.train(_data(), n_epochs=2.5), TypeError, ["n_epochs", "float (2.5)"]),
    ("gail: heldout_fraction 'a'", lambda p: gail.train(SteerEnv, _data(), heldout_fraction="a"), TypeError,
     ["heldout_fraction", "[0, 1)", "str ('a')"]),
    ("gail: heldout_fraction 1", lambda p: gail.split_demonstrations(5, 1.0), ValueError,
     ["heldout_fraction", "[0, 1)", "got 1.0"]),
    ("evaluation: level 1", lambda p: evaluation.mean_ci(np.ones((2, 3)), level=1.0), ValueError,
     ["level", "(0, 1)", "got 1.0"]),
    ("gail: unknown reward form", lambda p: gail.train(SteerEnv, _data(), reward_form="D"), ValueError,
     ["reward_form must be one of", "got 'D'"]),
    ("gail: expert data of another env", lambda p: gail.train(SteerEnv, _data()), ValueError,
     ["expert", "obs dim", "got obs (8, 3)"]),
    ("dart: no task", lambda p: dart.train(None), TypeError, ["task", "Task", "got NoneType"]),
    ("ensemble: 0 members", lambda p: ensemble.train(_data(), n_members=0), ValueError,
     ["n_members", ">= 1", "got 0"]),
    # evaluation
    ("evaluate: no episode seeds", lambda p: evaluation.evaluate(SteerEnv, _zero_policy, []), ValueError,
     ["episode_seeds", "non-empty", "got shape (0,)"]),
    ("evaluate: n_envs 0", lambda p: evaluation.evaluate(SteerEnv, _zero_policy, [0], n_envs=0),
     ValueError, ["n_envs", ">= 1", "got 0"]),
    ("bootstrap_ci: NaN", lambda p: evaluation.bootstrap_ci(np.array([1.0, np.nan])), ValueError,
     ["values", "finite"]),
    ("bootstrap_ci: level 1.5", lambda p: evaluation.bootstrap_ci(np.ones(5), level=1.5), ValueError,
     ["level", "(0, 1)", "got 1.5"]),
    ("bootstrap_ci: empty", lambda p: evaluation.bootstrap_ci(np.array([])), ValueError,
     ["values", "non-empty", "got shape (0,)"]),
    ("paired_bootstrap_ci: shapes differ", lambda p: evaluation.paired_bootstrap_ci(np.ones(5), np.ones(4)),
     ValueError, ["a and b", "same shape", "a (5,)", "b (4,)"]),
    # envs and exact theory
    ("gridworld: slip 2", lambda p: gridworld(slip=2.0), ValueError, ["slip", "[0, 1]", "got 2.0"]),
    ("cliff_chain: horizon 0", lambda p: cliff_chain(0), ValueError, ["horizon", ">= 1", "got 0"]),
    ("theory.expected_cost: policy of the wrong shape", lambda p: theory.expected_cost(mdp, np.ones((2, 2))),
     ValueError, ["pi", "shape", "got shape (2, 2)"]),
    ("PushBox.set_state: NaN time step",
     lambda p: (lambda env, s: env.set_state(s))(*_pushbox_state(t=np.nan)), ValueError,
     ["state['t']", "got"]),
    ("PushBox.set_state: unknown field",
     lambda p: (lambda env, s: env.set_state(s))(*_pushbox_state(box_pos=np.zeros(2))), ValueError,
     ["box_pos", "expected exactly the fields"]),
    ("Reacher.set_state: qpos of the wrong shape",
     lambda p: (lambda env, s: env.set_state(s))(*_reacher_state(qpos=np.zeros(3))), ValueError,
     ["state['qpos']", "shape (2,)", "got shape (3,)"]),
    # data: non-finite demonstrations are refused where they enter (1-D obs stay legal: a tabular
    # MDP's states are integers, one per row)
    ("Transitions: NaN observations", lambda p: Transitions(np.full((4, 2), np.nan), np.zeros((4, 1))),
     ValueError, ["obs", "finite", "nan", "row 0"]),
    ("Transitions: inf actions", lambda p: Transitions(np.zeros((4, 2)), np.full((4, 1), np.inf)),
     ValueError, ["acts", "finite", "inf"]),
    ("bc: ce loss with float actions", lambda p: bc.train(_data(), loss="ce"), ValueError,
     ["acts", "int", "loss='ce'", "float"]),
    # The configs of BC, DAgger, DART, the ensemble and the IRLs: a wrong value, a wrong type, a
    # setting that is not theirs (named, with where it goes), a config of another algorithm.
    ("BCConfig: patience 0", lambda p: bc.BCConfig(patience=0), ValueError, ["patience", ">= 1", "got 0"]),
    ("BCConfig: hidden 64", lambda p: bc.BCConfig(hidden=64), TypeError, ["hidden", "tuple", "int (64)"]),
    ("bc: an unknown setting", lambda p: bc.train(_data(), n_epoch=3), TypeError,
     ["unknown BC setting", "'n_epoch'", "n_epochs"]),
    ("DAggerConfig: eval_episodes -1", lambda p: dg.DAggerConfig(eval_episodes=-1), ValueError,
     ["eval_episodes", ">= 0", "got -1"]),
    ("DAggerConfig: bc_kwargs a list", lambda p: dg.DAggerConfig(bc_kwargs=[("n_epochs", 5)]), TypeError,
     ["bc_kwargs", "dict", "got list"]),
    ("dagger: a BC setting", lambda p: dg.train(SteerEnv(), _zero_policy, n_epochs=5), TypeError,
     ["unknown DAgger setting", "'n_epochs'", "bc_kwargs"]),
    ("DARTConfig: 2.5 rounds", lambda p: dart.DARTConfig(n_rounds=2.5), TypeError,
     ["n_rounds", ">= 1", "float (2.5)"]),
    ("DARTConfig: alpha -1", lambda p: dart.DARTConfig(alpha=-1.0), ValueError,
     ["alpha", ">= 0", "got -1.0"]),
    ("dart: an unknown setting", lambda p: dart.train(None, n_round=2), TypeError,
     ["unknown DART setting", "'n_round'", "n_rounds"]),
    ("EnsembleConfig: a snapshot after the last step",
     lambda p: ensemble.EnsembleConfig(n_steps=10, snapshots=(20,)), ValueError,
     ["snapshots", "n_steps=10", "got (20,)"]),
    ("ensemble: 2.5 steps", lambda p: ensemble.train(_data(), n_members=2, n_steps=2.5), TypeError,
     ["n_steps", ">= 1", "float (2.5)"]),
    ("MaxEntConfig: tol 0", lambda p: maxent_irl.MaxEntConfig(tol=0.0), ValueError,
     ["tol", "> 0", "got 0.0"]),
    ("maxent: an unknown setting",
     lambda p: maxent_irl.train(mdp, expert_policy=_uniform(mdp), n_iter=5), TypeError,
     ["unknown MaxEnt IRL setting", "'n_iter'", "n_iters"]),
    ("BayesianIRLConfig: burn_in -1", lambda p: bayesian_irl.BayesianIRLConfig(burn_in=-1), ValueError,
     ["burn_in", ">= 0", "got -1"]),
    ("BayesianIRLConfig: shift_prob 'a'", lambda p: bayesian_irl.BayesianIRLConfig(shift_prob="a"), TypeError,
     ["shift_prob", "[0, 1]", "str ('a')"]),
    ("bayesian: another algorithm's config",
     lambda p: bayesian_irl.train(mdp, _demos(mdp), maxent_irl.MaxEntConfig()), TypeError,
     ["config", "BayesianIRLConfig", "MaxEntConfig"]),
    ("AIRLConfig: gamma 1", lambda p: airl.AIRLConfig(gamma=1.0), ValueError, ["gamma", "< 1", "got 1.0"]),
    ("airl: an unknown setting", lambda p: airl.train(mdp, _uniform(mdp)[0], n_iteration=3), TypeError,
     ["unknown AIRL setting", "'n_iteration'", "n_iterations"]),
    ("ppo: negative clip_coef", lambda p: ppo.train(SteerEnv, clip_coef=-0.1, total_steps=64, n_envs=2,
                                                         n_steps=32), ValueError,
     ["clip_coef", "got -0.1"]),
]



@pytest.mark.parametrize("call, error, pieces", [pytest.param(*c[1:], id=c[0]) for c in CASES])
def test_a_wrong_call_raises_the_documented_error_naming_the_argument(tmp_path, call, error, pieces):
    with pytest.raises(error) as info:
        call(tmp_path)
    message = str(info.value)
    missing = [piece for piece in pieces if piece not in message]
    assert not missing, f"the message {message!r} lacks {missing}"


def test_the_catalogue_is_long_enough():
    assert len(CASES) >= 40
