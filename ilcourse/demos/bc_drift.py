"""``ilcourse demo bc-drift``: the box of BC on PushBox drifts from the expert's (notebook 03)."""

from __future__ import annotations

from ilcourse.demos.registry import DEMOS_KNOB, EPISODES_KNOB, HORIZON_KNOB, Result, demo, with_default


@demo(
    "bc-drift",
    notebook="03_compounding_errors (section 5)",
    help="BC on PushBox: the cloned policy's box drifts away from the expert's. Lecture settings: "
    "20 demonstrations, T = 150, 10 evaluation episodes, 60 epochs (the notebook: 20 episodes).",
    knobs=[with_default(DEMOS_KNOB, 20), with_default(HORIZON_KNOB, 150),
           with_default(EPISODES_KNOB, 10)],
)
def bc_drift(args, progress) -> Result:
    import gymnasium as gym
    import matplotlib.pyplot as plt
    import numpy as np

    from ilcourse.algos import bc
    from ilcourse.data import Transitions, rollout
    from ilcourse.envs.pushbox import PushBoxEnv
    from ilcourse.experts import expert_for
    from ilcourse.stats import per_step_distance
    from ilcourse.viz import plots

    env = gym.make("ilcourse/PushBox-v0", horizon=args.horizon)
    pi_expert = expert_for(env)
    progress("record expert demonstrations")
    demos = rollout(env, pi_expert, n_episodes=args.demos, seed=args.seed)
    progress("train BC")
    pi_bc, _ = bc.train(Transitions.from_trajectories(demos), n_epochs=60, hidden=(64, 64), seed=args.seed)
    progress("roll out expert and BC from the same start states")
    eval_seed = 10_000 + args.seed
    expert_runs = rollout(env, pi_expert, n_episodes=args.episodes, seed=eval_seed)
    bc_runs = rollout(env, pi_bc, n_episodes=args.episodes, seed=eval_seed)
    base = env.unwrapped
    assert isinstance(base, PushBoxEnv)
    box_xy = base.OBS_LAYOUT["box_xy"]
    drift = per_step_distance(expert_runs, bc_runs, key=box_xy)

    fig, ax = plt.subplots(figsize=(7, 4), layout="constrained")
    plots.divergence_over_time(np.arange(len(drift)), drift, ax=ax, label="BC",
                               ylabel="energy distance of box positions",
                               title="PushBox: BC's box drifts away from the expert's")
    success = {name: np.mean([t.is_success for t in runs])
               for name, runs in (("expert", expert_runs), ("BC", bc_runs))}
    early, late = drift[1:11].mean(), drift[-50:].mean()
    lines = [f"success over {args.episodes} episodes: expert {success['expert']:.0%}, BC {success['BC']:.0%}",
             f"box distance to the expert's: steps 1-10 {early:.3f}, last 50 steps {late:.3f}"]
    return Result(fig, (bc_runs[0], env, expert_runs[0]), lines)
