"""Our PPO (and GAIL on it) measured side by side: env step rates, seconds to 0.9 of the expert's
normalised return on the fast task, and Stable-Baselines3's PPO against ours on the Reacher.

    .venv/bin/python benchmarks/bench_ppo.py [steer|vector|reacher|all]
        [--reacher-steps 300000] [--reacher-seeds 5]

- ``vector``: Steer env steps per second: one env alone; 8 copies stepped by a plain loop (what
  ``ppo.train`` does); Gymnasium's ``SyncVectorEnv``; ``AsyncVectorEnv`` (one process per copy).
- ``steer``: PPO with the true reward and GAIL from 4 demonstrations on ``SteerEnv``: training env
  steps per second and seconds (CPU, training only) until the deterministic policy's normalised
  return (random policy = 0, expert = 1, on 20 fixed episode seeds, checked every 1024 env steps)
  first reaches 0.9.
- ``reacher``: the raw env step rate; then SB3 2.9 PPO at its defaults and ours, at SB3's default
  discount 0.99 and at 0.9 (the only change), ``--reacher-steps`` env steps each: learning curves,
  training env steps per CPU second, the CPU seconds ours needs to reach SB3's final return, and
  the final policies on 100 held-out episodes (ours over ``--reacher-seeds`` seeds). One thread
  (torch.set_num_threads(1)). About 8 minutes.

Measured (CPU seconds of one thread; the ``vector`` figures on a machine shared by ~20 processes,
where wall clock was 10-40x the CPU time; the others on the idle machine):

    vector (wall clock, loaded machine; the ORDER is the finding): one env 2401 steps/s, 8 envs by a
      plain loop 2068, SyncVectorEnv 1497, AsyncVectorEnv 854 -> ppo.train uses the plain loop.
      (Idle: one Steer env ~30k random-action steps/s.)
    steer (2026-12-15, idle machine), PPO with the true reward, seeds 0/1/2: 0.9 normalised return
      after 2.2 / 1.3 / 1.1 CPU s (13312 / 14336 / 11264 env steps), 6.1k (the first run pays
      torch's warm-up) / 10.9k / 10.1k training env steps per CPU second.
    steer, GAIL from 4 demonstrations, seeds 0/1/2: after 6.1 / 6.4 / 4.9 CPU s (30720 / 31744 /
      24576 env steps), ~5.0k training env steps per CPU second.
    reacher (2026-12-15, idle machine, 300k env steps per run, one thread; `reacher` section):
      raw env 97k random-torque steps per CPU s; our training loop 16-17.7k env steps per CPU s (the
      batched forward pass and the update cost the rest); SB3 1.8k (9.5x slower per step).
      Expert -1.89 (success 1.00), random torques -25.09, zero torque -23.37 (100 held-out episodes).
      gamma 0.99 (SB3's default): NEITHER learns to reach in 300k steps. SB3 -25.9 at 26k -> -16.4 at
        301k (169 CPU s); ours stalls near -15 (-15.4 at 299k, 18 s); held-out success 0.00 and 0.01.
        (Not GAE's lambda: ours at gamma 0.99, lambda 0.8 also stalls, -15.5 at 300k.)
      gamma 0.9 (the one change): SB3 -4.17 at 301k (166 CPU s), held-out return -4.88 [-5.72, -4.16],
        normalised 0.871 [0.835, 0.902], success 0.36 [0.27, 0.45] (1 seed: SB3 is 10x slower).
        Ours, 5 seeds: SB3's final -4.17 first reached after 10.1-14.2 CPU s (175-251k steps) =
        0.061-0.086 of SB3's seconds (the target: <= 1/5); held-out return -2.98 [-3.21, -2.80],
        normalised 0.953 [0.943, 0.961], success 0.756 [0.702, 0.814] (two-level bootstrap, 5 seeds x
        100 episodes). Curves (deterministic return on 20 episodes every 25k steps) printed per run.
    reacher again (2026-12-23, `reacher --ours-only`, after observation clipping and PPOConfig; machine
      shared with ~9 other jobs, so 43-48 CPU s a run instead of ~18): held-out return -3.05
      [-3.44, -2.66], normalised 0.950 [0.933, 0.967], success 0.688 [0.525, 0.815], now with the
      crossed-design intervals (ilcourse.evaluation.mean_ci; the same 100 episodes for every seed).
      Final returns per seed -3.3, -3.8, -3.0, -2.8, -4.0 (20-episode curve at 299k).
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np
import torch

import ilcourse  # noqa: F401  (registers the ids)
from ilcourse.algos import gail, ppo
from ilcourse.data import rollout
from ilcourse.envs.steer import SteerEnv, SteerExpert
from ilcourse.evaluation import evaluate, mean_ci

torch.set_num_threads(1)
EVAL_EPISODES = range(20)
FINAL_EPISODES = range(1000, 1100)  # the Reacher's final policies: episodes no curve point saw


class RandomPolicy:
    def __init__(self, space, seed=0):
        self.space, self.rng = space, np.random.default_rng(seed)

    def __call__(self, obs):
        return self.rng.uniform(self.space.low, self.space.high).astype(np.float32)


def steps_per_second(step_fn, n: int) -> float:
    t0 = time.perf_counter()
    step_fn(n)
    return n / (time.perf_counter() - t0)


def section_vector(n: int = 4000):
    print("Steer env steps per second (random actions)")
    rng = np.random.default_rng(0)

    def single(k):
        env = SteerEnv()
        env.reset(seed=0)
        for _ in range(k):
            _, _, te, tr, _ = env.step(rng.uniform(-1, 1, 2))
            if te or tr:
                env.reset()

    def loop8(k):
        envs = [SteerEnv() for _ in range(8)]
        for i, e in enumerate(envs):
            e.reset(seed=i)
        for _ in range(k // 8):
            a = rng.uniform(-1, 1, (8, 2))
            for i, e in enumerate(envs):
                _, _, te, tr, _ = e.step(a[i])
                if te or tr:
                    e.reset()

    def vec(cls):
        def f(k):
            venv = cls([SteerEnv for _ in range(8)])
            venv.reset(seed=0)
            for _ in range(k // 8):
                venv.step(rng.uniform(-1, 1, (8, 2)).astype(np.float32))
            venv.close()
        return f

    for name, fn in [("one env", single), ("8 envs, plain loop (ppo.train)", loop8),
                     ("8 envs, SyncVectorEnv", vec(gym.vector.SyncVectorEnv)),
                     ("8 envs, AsyncVectorEnv", vec(gym.vector.AsyncVectorEnv))]:
        print(f"  {name:34s} {steps_per_second(fn, n):8.0f} steps/s", flush=True)


class LearningCurve:
    """A learning curve: every ``every`` env steps, the deterministic policy's mean return on
    ``EVAL_EPISODES`` of ``make``'s env, with the CPU seconds of training only (the evaluations'
    own seconds are subtracted: on a shared machine wall clock would lie). As a ``ppo.train``
    callback it stops training once the return reaches ``stop_at``."""

    def __init__(self, make, every: int, stop_at: float | None = None):
        self.make, self.every, self.stop_at = make, every, stop_at
        self.next_at, self.eval_cpu = every, 0.0
        self.points = []  # (env steps, training CPU s, return)
        self.start_cpu = time.process_time()

    def record(self, env_steps: int, policy, final: bool = False) -> None:
        if env_steps < self.next_at and not final:
            return
        self.next_at += self.every
        t0 = time.process_time()
        training_cpu = t0 - self.start_cpu - self.eval_cpu  # before this evaluation
        r = evaluate(self.make, policy, EVAL_EPISODES).mean_return
        self.eval_cpu += time.process_time() - t0
        self.points.append((env_steps, training_cpu, r))

    def callback(self, iteration, policy, history) -> bool:
        self.record(history["env_steps"][-1], policy)
        return self.stop_at is not None and bool(self.points) and self.points[-1][2] >= self.stop_at

    def seconds_to(self, target: float):
        """(training CPU s, env steps) of the first evaluation at or above ``target``, or None."""
        return next(((s, n) for n, s, r in self.points if r >= target), None)

    def training_cpu(self) -> float:
        return time.process_time() - self.start_cpu - self.eval_cpu


def section_steer(seeds=(0, 1, 2)):
    print("Steer: CPU seconds (training only, one thread) to 0.9 normalised return "
          "(random policy 0, expert 1; checked every 1024 env steps)")
    make_abs = lambda: SteerEnv(absorbing_goal=True)  # noqa: E731
    for label, make in (("PPO, true reward", SteerEnv), ("GAIL, 4 demonstrations", make_abs)):
        env = make()
        ret_random = evaluate(make, RandomPolicy(env.action_space), EVAL_EPISODES).mean_return
        ret_expert = evaluate(make, SteerExpert(env), EVAL_EPISODES).mean_return
        target = ret_random + 0.9 * (ret_expert - ret_random)
        print(f"  {label}: random return {ret_random:.2f}, expert return {ret_expert:.2f}")
        for seed in seeds:
            curve = LearningCurve(make, every=1024, stop_at=target)
            if label.startswith("PPO"):
                _, h = ppo.train(make, total_steps=100_000, seed=seed, callback=curve.callback)
            else:
                demos = rollout(env, SteerExpert(env), 4, seed=10_000 + 100 * seed)
                _, h = gail.train(make, demos, heldout_fraction=0.0, total_steps=100_000, seed=seed,
                                  disc_features=SteerEnv.controlled_features(),
                                  ppo_kwargs={"n_epochs": 10, "n_minibatches": 4, "callback": curve.callback})
            hit = curve.seconds_to(target)
            rate = h["env_steps"][-1] / curve.training_cpu()
            print(f"    seed {seed}: {rate:6.0f} training env steps per CPU second; 0.9 reached after "
                  + (f"{hit[0]:.1f} CPU s ({hit[1]} env steps)" if hit else "never (100k steps)"), flush=True)


def make_reacher():
    return gym.make("ilcourse/Reacher-v0")


def sb3_run(total_steps: int, gamma: float, every: int):
    """SB3 2.9 PPO at its defaults (``gamma`` aside), one thread: (curve, training CPU s, policy)."""
    from stable_baselines3 import PPO as SB3PPO
    from stable_baselines3.common.callbacks import BaseCallback

    curve = LearningCurve(make_reacher, every)

    class Record(BaseCallback):
        def _on_step(self) -> bool:
            return True

        def _on_rollout_start(self) -> None:  # after each update: trained on num_timesteps steps
            curve.record(self.num_timesteps, lambda obs: self.model.predict(obs, deterministic=True)[0])

    kwargs = {} if gamma == 0.99 else {"gamma": gamma}  # 0.99 is SB3's default
    model = SB3PPO("MlpPolicy", make_reacher(), seed=0, device="cpu", verbose=0, **kwargs)
    model.learn(total_timesteps=total_steps, callback=Record())
    def policy(obs):
        return model.predict(obs, deterministic=True)[0]

    curve.record(model.num_timesteps, policy, final=True)
    return curve, curve.training_cpu(), policy


def ours_run(total_steps: int, gamma: float, every: int, seed: int):
    """ilcourse's PPO (its defaults, 8 copies x 128 steps per batch): (curve, training CPU s, policy)."""
    curve = LearningCurve(make_reacher, every)
    policy, history = ppo.train(make_reacher, total_steps=total_steps, n_envs=8, n_steps=128, gamma=gamma,
                                seed=seed, callback=curve.callback)
    curve.record(history["env_steps"][-1], policy, final=True)
    return curve, curve.training_cpu(), policy


def section_reacher(total_steps: int, seeds: int, ours_only: bool = False):
    """SB3 and ours on the Reacher, at SB3's default discount 0.99 and at 0.9, side by side
    (``ours_only``: ours at 0.9 alone, its ``seeds`` runs; no SB3 needed)."""
    from ilcourse.envs.reacher import ReacherEnv, ReacherExpert

    env = ReacherEnv()
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    t0 = time.process_time()
    for _ in range(20_000):  # the raw env step rate: random torques, unwrapped env
        if env.step(rng.uniform(-1, 1, 2))[3]:
            env.reset()
    raw_rate = 20_000 / (time.process_time() - t0)
    expert = evaluate(make_reacher, ReacherExpert(env), FINAL_EPISODES)
    ret_expert = expert.mean_return
    ret_random = evaluate(make_reacher, RandomPolicy(env.action_space), FINAL_EPISODES).mean_return
    ret_zero = evaluate(make_reacher, lambda obs: np.zeros(2, np.float32), FINAL_EPISODES).mean_return
    print(f"Reacher ({total_steps} env steps per run; returns of the deterministic policy on "
          f"{len(EVAL_EPISODES)} fixed episodes; CPU seconds of training, one thread)")
    print(f"  raw env: {raw_rate:.0f} random-torque steps per CPU s | on {len(FINAL_EPISODES)} other "
          f"episodes: expert return {ret_expert:.2f} (success {expert.success_rate:.2f}), random torques "
          f"{ret_random:.2f}, zero torque {ret_zero:.2f}")
    every = 25_000
    runs = {}
    for gamma in ((0.9,) if ours_only else (0.99, 0.9)):
        if not ours_only:
            runs["SB3", gamma] = [sb3_run(total_steps, gamma, every)]
        runs["ours", gamma] = [ours_run(total_steps, gamma, every, seed)
                               for seed in range(seeds if gamma == 0.9 else 1)]
        for who in ("ours",) if ours_only else ("SB3", "ours"):
            for i, (curve, cpu, _) in enumerate(runs[who, gamma]):
                label = f"{who}, gamma {gamma}" + (f", seed {i}" if len(runs[who, gamma]) > 1 else "")
                print(f"  {label:22s} {total_steps / cpu:6.0f} env steps per CPU s, {cpu:5.0f} CPU s; "
                      + "return at " + " ".join(f"{n // 1000}k:{r:.1f}" for n, _, r in curve.points),
                      flush=True)
        if ours_only:
            continue
        target = runs["SB3", gamma][0][0].points[-1][2]
        sb3_cpu = runs["SB3", gamma][0][1]
        for i, (curve, _, _) in enumerate(runs["ours", gamma]):
            hit = curve.seconds_to(target)
            print(f"  gamma {gamma}: ours (seed {i}) reaches SB3's final {target:.2f} "
                  + (f"after {hit[0]:.1f} CPU s ({hit[1]} steps) = {hit[0] / sb3_cpu:.3f} of SB3's "
                     f"{sb3_cpu:.0f} s" if hit else "never"), flush=True)
    print(f"  final policies on {len(FINAL_EPISODES)} other episodes (95% intervals for seeds x the same "
          f"episodes, ilcourse.evaluation.mean_ci; normalised return: random torques = 0, expert = 1):")
    for (who, gamma), group in runs.items():
        results = [evaluate(make_reacher, policy, FINAL_EPISODES) for _, _, policy in group]
        returns = np.stack([r.returns for r in results])
        success = np.stack([r.success.astype(float) for r in results])
        normalised = mean_ci((returns - ret_random) / (ret_expert - ret_random))
        print(f"    {who:4s} gamma {gamma:<4} ({len(group)} seed{'s' * (len(group) > 1)}): return "
              f"{mean_ci(returns)}, normalised {normalised}, success {mean_ci(success)}",
              flush=True)


if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument("section", nargs="?", default="all", choices=["all", "vector", "steer", "reacher"])
    parser.add_argument("--reacher-steps", type=int, default=300_000)
    parser.add_argument("--reacher-seeds", type=int, default=5)
    parser.add_argument("--ours-only", action="store_true", help="reacher: ours at gamma 0.9 only (no SB3)")
    args = parser.parse_args()
    if args.section in ("all", "vector"):
        section_vector()
    if args.section in ("all", "steer"):
        section_steer()
    if args.section in ("all", "reacher"):
        section_reacher(args.reacher_steps, args.reacher_seeds, args.ours_only)
