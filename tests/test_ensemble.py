"""ilcourse.algos.ensemble: several conditions trained in one batched pass, split back in order."""

import numpy as np
import pytest

from ilcourse.algos import ensemble
from ilcourse.data import Transitions


def _pairs(shift, n=40, seed=0):
    g = np.random.default_rng(seed)
    obs = g.normal(size=(n, 3)) + shift
    return Transitions(obs, np.tanh(obs[:, :2]))


def test_train_conditions_equals_one_batched_pass_split_in_order():
    conditions = [[_pairs(0.0, seed=0), _pairs(0.0, seed=1)], [_pairs(2.0, seed=2)]]
    policies, history = ensemble.train_conditions(conditions, n_steps=30, lr=1e-2, seed=3)
    whole, _ = ensemble.train([d for c in conditions for d in c], n_steps=30, lr=1e-2, seed=3)
    assert [p.n_members for p in policies] == [2, 1] and history["step"][-1] == 30
    obs = np.random.default_rng(9).normal(size=(5, 3))
    everyone = whole.predict_all(obs)
    assert np.allclose(policies[0].predict_all(obs), everyone[:2])
    assert np.allclose(policies[1].predict_all(obs), everyone[2:])


def test_train_conditions_refuses_an_empty_condition():
    with pytest.raises(ValueError, match="conditions"):
        ensemble.train_conditions([[_pairs(0.0)], []], n_steps=5)
