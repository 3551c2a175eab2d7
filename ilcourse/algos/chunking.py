"""Action chunking (ACT's idea, Zhao, Kumar, Levine & Finn 2023): predict the next k actions at once.

A behaviour-cloning policy decides at every step, and every decision can add a small error that
the next state inherits: over a horizon of T decisions the errors compound (notebook 03). A
chunked policy pi_theta(s_t) = (a_t, a_{t+1}, ..., a_{t+k-1}) is trained on the expert's next k
actions and run in one of two ways:

- **open-loop chunks**: query the policy every k steps and execute the whole chunk; the episode
  has T / k decisions instead of T, so the effective horizon of compounding shrinks by k, at the
  price of k - 1 steps without feedback;
- **temporal ensembling** (ACT, Zhao et al. 2023, arXiv 2304.13705, Sec. 3.3): query every step;
  the action executed at time t is the weighted average of every chunk that predicted a_t, with
  weights w_i = exp(-m i) where i = 0 is the OLDEST of those chunks, i = 1 the next, and so on
  (``m`` = ``ensemble_decay``, default 0.01). This follows ACT's code (``imitate_episodes.py``:
  ``exp_weights = np.exp(-k * np.arange(len(actions_for_curr_step)))`` with ``k = 0.01``, the rows
  in the order they were queried): the oldest prediction weighs most, and with m = 0.01 the
  weights are nearly equal, so the ensemble is close to a plain average of the last k chunks. It
  keeps feedback at every step and smooths out the errors of single predictions.

Training is plain BC (MSE) on chunk targets; with k = 1 it is exactly behaviour cloning. Near the
end of an episode, where fewer than k expert actions remain, the chunk is padded by repeating the
last action (what the expert would keep doing at rest).

What chunking does NOT do with an MSE loss: commit to one of several modes. The MSE's minimiser is
the conditional mean of the target, here of the whole chunk, so with demonstrations that go round
an obstacle on either side an MSE chunk predicts the average sequence, just as a one-step regressor
predicts the average action (notebook 02b). Committing to a mode needs a generative head over
chunks: ACT's conditional VAE, a diffusion policy (Chi et al. 2023) or a flow-matching policy
(``ilcourse.algos.flow_matching``), or a mixture (``ilcourse.policies.MixtureChunkPolicy``).
"""

from __future__ import annotations

from collections import deque

import numpy as np

from ilcourse.algos import ensemble
from ilcourse.data import Trajectory, Transitions, check_trajectories

MODES = ("open", "ensemble")


def _check_k(k) -> int:
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
        raise ValueError(f"k (the chunk size) must be an int >= 1, got {k!r}")
    return int(k)


def chunk_targets(trajectories: list[Trajectory], k: int) -> Transitions:
    """Pairs (s_t, [a_t, ..., a_{t+k-1}]) of every step of every episode: obs (N, obs_dim) and acts
    (N, k * act_dim), the chunk flattened in time order (pad: repeat the episode's last action)."""
    k = _check_k(k)
    trajectories = check_trajectories(trajectories)
    obs, chunks = [], []
    for t in trajectories:
        acts = np.asarray(t.acts).reshape(len(t), -1)
        padded = np.concatenate([acts, np.repeat(acts[-1:], k - 1, axis=0)])
        chunks.append(np.stack([padded[i:i + k].reshape(-1) for i in range(len(t))]))
        obs.append(t.obs[:-1])
    return Transitions(np.concatenate(obs), np.concatenate(chunks))


class ChunkedPolicy:
    """Run a chunk predictor ``net(obs) -> (k * act_dim,)`` as a policy obs -> action.

    ``mode="open"``: a new chunk every k steps, executed in full. ``mode="ensemble"``: a new chunk
    every step; the action is the weighted mean of all chunks' predictions for this step, weight
    exp(-ensemble_decay * i) with i = 0 for the oldest chunk (ACT's convention and constant 0.01).
    Call ``reset()`` at the start of each episode (``ilcourse.evaluation`` does).
    """

    def __init__(self, net, k: int, act_dim: int, mode: str = "open", ensemble_decay: float = 0.01):
        self.net, self.k, self.act_dim = net, _check_k(k), int(act_dim)
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        if not (isinstance(ensemble_decay, (int, float)) and ensemble_decay >= 0):
            raise ValueError(f"ensemble_decay must be a number >= 0, got {ensemble_decay!r}")
        self.mode, self.decay = mode, float(ensemble_decay)
        self.reset()

    def reset(self) -> None:
        self.t = 0
        self.plan: list[np.ndarray] = []        # open loop: the actions left of the current chunk
        self.chunks: deque[tuple[int, np.ndarray]] = deque(maxlen=self.k)  # ensembling: (time queried, chunk)

    def __call__(self, obs) -> np.ndarray:
        if self.mode == "open":
            if not self.plan:  # a decision: the next k actions at once
                self.plan = list(np.asarray(self.net(obs)).reshape(self.k, self.act_dim))
            action = self.plan.pop(0)
        else:
            self.chunks.append((self.t, np.asarray(self.net(obs)).reshape(self.k, self.act_dim)))
            # every chunk queried at time q predicts step t as its row t - q. The deque holds them
            # oldest first, and i = 0, 1, ... counts from the oldest: weight exp(-m * i), as in ACT
            preds = np.stack([chunk[self.t - q] for q, chunk in self.chunks])
            weights = np.exp(-self.decay * np.arange(len(preds)))
            action = weights @ preds / weights.sum()
        self.t += 1
        return np.asarray(action, dtype=np.float32)


def train(datasets, k: int, **ensemble_kwargs):
    """Fit chunk predictors: ``datasets`` is a list of trajectory lists (one per member, for
    independent seeds) or one trajectory list; the remaining keyword arguments go to
    ``ensemble.train`` (n_members, n_steps, batch_size, lr, seed, ...).

    Returns ``(policy, history)``: an ``EnsemblePolicy`` whose members output k * act_dim numbers
    (wrap one with ``ChunkedPolicy(policy.member(m), k, act_dim)``) and the training history.
    """
    k = _check_k(k)
    if datasets and isinstance(datasets[0], Trajectory):
        return ensemble.train(chunk_targets(datasets, k), **ensemble_kwargs)
    return ensemble.train([chunk_targets(d, k) for d in datasets], **ensemble_kwargs)
