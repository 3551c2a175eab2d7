"""Behaviour cloning: imitation as supervised learning.

Given demonstrations D = {(s_i, a_i)}_{i=1..N} from pi_expert, find

    theta* = argmin_theta  L_BC(theta) = E_{(s,a) ~ D} [ loss(pi_theta, s, a) ]

with the loss that fits the action space:

- ``"mse"``  (continuous):  ||a - pi_theta(s)||^2             -> DeterministicPolicy
- ``"nll"``  (continuous):  -log N(a; mu_theta(s), sigma^2)   -> GaussianPolicy
- ``"ce"``   (discrete):    -log pi_theta(a | s)              -> CategoricalPolicy
- ``"gmm"``  (continuous, multimodal): mixture NLL         -> GaussianMixturePolicy

Pseudocode (the function below follows it line by line)::

    split D into D_train and D_val
    for epoch = 1, 2, ...:
        for each minibatch B of D_train:
            theta <- Adam step on L_BC(theta; B) (+ weight decay)
        if L_BC(theta; D_val) did not improve for `patience` epochs: stop
    return the theta with the lowest validation loss
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from tqdm.auto import tqdm

from ilcourse.data import Transitions
from ilcourse.policies import (
    CategoricalPolicy,
    DeterministicPolicy,
    GaussianMixturePolicy,
    GaussianPolicy,
)
from ilcourse.utils import (
    check_choice,
    check_fraction,
    check_hidden,
    check_number,
    check_positive,
    check_positive_int,
    make_config,
)

LOSSES = ("mse", "nll", "ce", "gmm")


def make_policy(transitions: Transitions, loss: str, hidden=(64, 64), seed: int = 0,
                n_actions: int | None = None, n_states: int | None = None, n_components: int = 2):
    """The policy class that each loss trains, sized from the data."""
    obs, acts = transitions.obs, transitions.acts
    if loss == "ce":
        if n_actions is None:
            n_actions = int(acts.max()) + 1
        if obs.ndim == 1:  # integer states of a tabular MDP
            if n_states is None:
                raise ValueError("n_states must be given when obs are integer states (obs.ndim 1)")
            return CategoricalPolicy(None, n_actions, hidden, seed, n_states=n_states)
        return CategoricalPolicy(obs.shape[1], n_actions, hidden, seed)
    if obs.ndim != 2 or acts.ndim != 2:
        raise ValueError(
            f"loss={loss!r} needs obs of shape (N, obs_dim) and acts of shape (N, act_dim), "
            f"got obs {obs.shape} and acts {acts.shape}"
        )
    if loss == "gmm":
        return GaussianMixturePolicy(obs.shape[1], acts.shape[1], n_components, hidden, seed)
    cls = DeterministicPolicy if loss == "mse" else GaussianPolicy
    return cls(obs.shape[1], acts.shape[1], hidden, seed)


@dataclass(frozen=True)
class BCConfig:
    """BC's hyperparameters; ``__post_init__`` checks them once, so ``train`` below reads as the
    pseudocode. ``train(data, n_epochs=50)`` builds one for you."""

    loss: str = "mse"
    """One of ``LOSSES`` (module docstring): the loss, and with it the policy class."""
    hidden: tuple = (64, 64)
    """Hidden layer sizes of a new policy."""
    n_epochs: int = 200
    """Passes over D_train at most (early stopping may end sooner)."""
    batch_size: int = 256
    """Pairs per minibatch."""
    lr: float = 1e-3
    """Adam's step size, > 0."""
    weight_decay: float = 0.0
    """L2 regularisation, AdamW-style decoupled, >= 0."""
    val_fraction: float = 0.1
    """Share of D held out to choose when to stop, in [0, 1) (0 disables early stopping and keeps
    the last epoch)."""
    patience: int = 20
    """Stop after this many epochs without a better validation loss."""
    n_components: int = 2
    """Mixture components of the ``"gmm"`` loss. A mixture's validation loss is noisy and it
    separates its modes late: on multimodal data give it more epochs, ``val_fraction=0`` and a few
    more components than the modes you expect (notebook 02b uses 5 components and 1,000 gradient
    steps on PushBox)."""
    n_steps: int | None = None
    """A fixed budget of gradient steps (minibatches) instead of ``n_epochs``: training runs whole
    epochs and stops after exactly ``n_steps`` steps (early stopping still applies if
    ``val_fraction > 0``). Use it to compare datasets of different sizes at equal optimisation
    effort, and to give each DAgger round the same cost."""

    def __post_init__(self):
        check_choice("loss", self.loss, LOSSES)
        object.__setattr__(self, "hidden", check_hidden("hidden", self.hidden))
        for name in ("n_epochs", "batch_size", "patience", "n_components"):
            check_positive_int(name, getattr(self, name))
        if self.n_steps is not None:
            check_positive_int("n_steps", self.n_steps)
        check_positive("lr", self.lr)
        check_number("weight_decay", self.weight_decay, 0.0)
        check_fraction("val_fraction", self.val_fraction)


def _check_data(transitions, loss: str) -> None:
    """The checks that need the data: D is non-empty ``Transitions``, finite, of the loss's kind."""
    if not isinstance(transitions, Transitions):
        raise TypeError(f"transitions must be ilcourse.data.Transitions, got "
                        f"{type(transitions).__name__}")
    if len(transitions) == 0:
        raise ValueError("transitions must hold at least one (s, a) pair, got 0")
    for name, arr in [("transitions.obs", transitions.obs), ("transitions.acts", transitions.acts)]:
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} must be finite: found NaN or inf in the demonstrations")
    acts = transitions.acts
    if loss == "ce" and not (acts.ndim == 1 and np.issubdtype(acts.dtype, np.integer)):
        # Cross-entropy is over discrete actions: one class index per row.
        raise ValueError(
            "transitions.acts must be int action indices of shape (N,) for loss='ce', "
            f"got dtype {acts.dtype} with shape {acts.shape}"
        )


def _tensors(policy, data: Transitions):
    obs = torch.as_tensor(np.asarray(data.obs, dtype=np.int64 if data.obs.ndim == 1 else np.float32))
    acts_dtype = np.int64 if isinstance(policy, CategoricalPolicy) else np.float32
    return obs, torch.as_tensor(np.asarray(data.acts, dtype=acts_dtype))


def train(
    transitions: Transitions,
    config: BCConfig | None = None,
    *,
    policy=None,
    n_actions: int | None = None,
    n_states: int | None = None,
    fit_normalizer: bool | None = None,
    seed: int = 0,
    verbose: bool = False,
    **settings,
):
    """Fit pi_theta to the demonstrations by minimising L_BC with minibatch Adam.

    Args:
        transitions: D, the (s, a) pairs (obs (N, obs_dim) or integer states (N,); acts
            (N, act_dim) for ``mse``/``nll``/``gmm``, integer actions (N,) for ``ce``).
        config, settings: the hyperparameters, a ``BCConfig``, with any of its fields given as
            keywords replacing the config's (``train(data, loss="nll", n_epochs=50)``).
        policy: a policy to keep training (DAgger's warm start); by default a new one of
            the class the loss trains, with ``hidden`` layer sizes.
        n_actions, n_states: the sizes of a new ``"ce"`` policy (default: from the data; integer
            states need ``n_states``).
        fit_normalizer: fit the policy's observation normaliser (mean and std) on the training
            data. ``None`` (default): only for a new policy, so a warm start keeps the scaling
            its weights were fitted to (refitting it would silently change the inputs under the
            weights). ``True`` refits it anyway, ``False`` never fits it.
        seed: the split, the minibatch order and the initial weights.

    Returns:
        ``(policy, history)``: the policy with the lowest validation loss, and a dict of
        per-epoch lists ``epoch``, ``train_loss``, ``val_loss`` plus ``best_epoch`` and
        ``n_steps`` (the gradient steps taken).
    """
    cfg = make_config(BCConfig, config, settings, what="BC")
    _check_data(transitions, cfg.loss)
    batch_size, n_steps = cfg.batch_size, cfg.n_steps  # the loop's most used settings
    torch.manual_seed(seed)
    new_policy = policy is None
    if new_policy:
        policy = make_policy(transitions, cfg.loss, cfg.hidden, seed, n_actions, n_states, cfg.n_components)
    train_set, val_set = transitions.split(cfg.val_fraction, seed=seed)
    if len(train_set) == 0:
        train_set, val_set = transitions, transitions[[]]
    if new_policy if fit_normalizer is None else fit_normalizer:
        policy.fit_normalizer(train_set.obs)
    obs_train, acts_train = _tensors(policy, train_set)
    obs_val, acts_val = _tensors(policy, val_set)

    optimizer = torch.optim.AdamW(policy.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    rng = torch.Generator().manual_seed(seed)
    history: dict[str, Any] = {"epoch": [], "train_loss": [], "val_loss": [], "best_epoch": 0, "n_steps": 0}
    best_val, best_state, bad_epochs = float("inf"), None, 0
    steps_per_epoch = -(-len(obs_train) // batch_size)
    n_epochs = cfg.n_epochs
    if n_steps is not None:  # a budget of gradient steps: enough epochs, the last one cut short
        n_epochs = -(-n_steps // steps_per_epoch)

    for epoch in tqdm(range(1, n_epochs + 1), desc="bc", disable=not verbose):
        # ALGO LOGIC: one pass of minibatch gradient descent on L_BC over D_train
        perm = torch.randperm(len(obs_train), generator=rng)
        total, seen = 0.0, 0
        for start in range(0, len(perm), batch_size):
            if n_steps is not None and history["n_steps"] >= n_steps:
                break
            idx = perm[start : start + batch_size]
            batch_loss = policy.loss(obs_train[idx], acts_train[idx])
            optimizer.zero_grad()
            batch_loss.backward()
            optimizer.step()
            history["n_steps"] += 1
            total, seen = total + batch_loss.item() * len(idx), seen + len(idx)
        history["epoch"].append(epoch)
        history["train_loss"].append(total / seen)

        # Early stopping on held-out demonstrations: the validation loss estimates the
        # per-step error epsilon under the expert's distribution, the quantity BC controls.
        if len(obs_val) == 0:
            history["val_loss"].append(float("nan"))
            continue
        with torch.no_grad():
            val = policy.loss(obs_val, acts_val).item()
        history["val_loss"].append(val)
        if val < best_val - 1e-7:
            best_val, bad_epochs, history["best_epoch"] = val, 0, epoch
            best_state = [p.detach().clone() for p in policy.parameters()]
        else:
            bad_epochs += 1
            if bad_epochs >= cfg.patience:
                break

    if best_state is not None:  # restore the best validation epoch's weights
        with torch.no_grad():
            for p, best in zip(policy.parameters(), best_state):
                p.copy_(best)
    else:
        history["best_epoch"] = history["epoch"][-1]
    return policy, history
