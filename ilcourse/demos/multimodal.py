"""``ilcourse demo multimodal``: two ways round an obstacle; MSE averages them, a mixture commits (02b).

Steer with an obstacle that ends the episode on contact. The demonstrations go round on the left
and on the right from the same layouts. MSE behaviour cloning predicts their average, straight at
the obstacle; a mixture over action chunks, drawn once per ``execute`` steps, follows one side.
"""

from __future__ import annotations

import numpy as np

from ilcourse.demos.registry import DEMOS_KNOB, EPISODES_KNOB, Result, demo, knob, positive_int, with_default

SPLIT_DISTANCE = 0.35  # where the expert turns: 0.35 in front of the obstacle's centre
CHUNK, EXECUTE = 6, 4  # the mixture predicts 6 actions and plays 4 of them per draw


def make_env():
    from ilcourse.envs.steer import SteerEnv

    return SteerEnv(obstacle=True, crash_on_contact=True)


def bimodal_demos(env, n_layouts: int, seed: int):
    """Each of ``n_layouts`` layouts demonstrated twice: once round the left, once round the right."""
    from ilcourse.data import rollout
    from ilcourse.envs.steer import SteerExpert

    return [t for side in ("left", "right")
            for t in rollout(env, SteerExpert(env, side=side, split_distance=SPLIT_DISTANCE), n_layouts,
                             seed=seed)]


@demo(
    "multimodal",
    notebook="02b_multimodal_bc (sections 2-4)",
    help="Multimodal demonstrations on Steer: the expert goes round an obstacle on the left or on the right; "
    "MSE behaviour cloning averages the two and drives into the obstacle, a mixture over action chunks "
    "commits to one side. Lecture settings: 50 layouts demonstrated on both sides, 3,000 mixture steps, "
    "100 evaluation episodes.",
    knobs=[with_default(DEMOS_KNOB, 50),
           knob("--steps", type=positive_int, default=3000,
                help="the mixture's Adam steps (default %(default)s)"),
           with_default(EPISODES_KNOB, 100)],
)
def multimodal(args, progress) -> Result:
    import matplotlib.pyplot as plt

    from ilcourse.algos import bc, mixture_chunks
    from ilcourse.data import Transitions
    from ilcourse.envs.steer import passed_side
    from ilcourse.evaluation import evaluate
    from ilcourse.policies import MixtureChunkPolicy
    from ilcourse.viz.paths import draw_paths

    env = make_env()
    progress("record demonstrations (each layout left and right)")
    demos = bimodal_demos(env, args.demos, seed=args.seed)
    progress("MSE behaviour cloning")
    mse, _ = bc.train(Transitions.from_trajectories(demos), loss="mse", val_fraction=0.1, seed=args.seed)
    progress("mixture over action chunks")
    # 02b's mixture: 2 components over chunks of CHUNK actions
    mixture = mixture_chunks.train(demos, seed=args.seed, n_steps=args.steps, chunk=CHUNK, n_components=2,
                                   min_std=0.1)
    policies = {"MSE": mse,
                "mixture, drawn every step": MixtureChunkPolicy(mixture, CHUNK, 2, execute=1, seed=args.seed),
                f"mixture, committed for {EXECUTE} steps":
                    MixtureChunkPolicy(mixture, CHUNK, 2, execute=EXECUTE, seed=args.seed)}
    progress("evaluate")
    episodes = range(10_000, 10_000 + args.episodes)
    runs = {name: evaluate(env, p, episodes, keep_trajectories=True) for name, p in policies.items()}
    fig, axes = plt.subplots(1, len(runs), figsize=(4.2 * len(runs), 4.4), layout="constrained")
    lines = []
    for ax, (name, run) in zip(axes, runs.items()):
        trajs = run.trajectories
        assert trajs is not None  # keep_trajectories=True
        crashed = np.mean([bool(t.infos and t.infos[-1].get("crashed", False)) for t in trajs])
        left = np.mean([passed_side(t) == "left" for t in trajs])
        draw_paths(ax, trajs[:6], env, title=f"{name}\nsuccess {run.success_rate:.2f}")
        lines.append(f"{name:32s} success {run.success_rate:.2f} | crashed into the obstacle {crashed:.2f} | "
                     f"went left {left:.2f}")
    committed = runs[f"mixture, committed for {EXECUTE} steps"].trajectories
    assert committed is not None
    return Result(fig, (committed[0], env, None), lines)
