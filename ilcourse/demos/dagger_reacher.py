"""``ilcourse demo dagger-reacher``: DAgger against BC at equal expert labels on the Reacher (notebook 04)."""

from __future__ import annotations

from ilcourse.demos.registry import (
    DEMOS_KNOB,
    EPISODES_KNOB,
    HORIZON_KNOB,
    Result,
    demo,
    knob,
    positive_int,
    with_default,
)


@demo(
    "dagger-reacher",
    notebook="04_dagger (section 5: a continuous task, the MuJoCo Reacher at its default settings)",
    help="DAgger rounds on the default Reacher (T = 100, one target, 1 cm tolerance) against BC given "
    "the same number of expert labels (the expert drives the collection episodes). Lecture settings: "
    "the notebook's protocol (20 demonstrations, 7 rounds of 20 episodes, warm start, 300 gradient "
    "steps a round, 50 evaluation episodes) for one training seed (the notebook: 5), and BC trained "
    "for 4,000 steps of 1,024 (the notebook's BC at its best: 10,000, --bc-steps 10000, ~15 s more).",
    knobs=[with_default(DEMOS_KNOB, 20), with_default(HORIZON_KNOB, 100),
           knob("--rounds", type=positive_int, default=7, help="DAgger rounds (default %(default)s)"),
           with_default(EPISODES_KNOB, 50),
           knob("--bc-steps", type=positive_int, default=4000,
                help="BC's Adam steps of 1,024 pairs (default %(default)s)")],
)
def dagger_reacher(args, progress) -> Result:
    import gymnasium as gym
    import matplotlib.pyplot as plt
    import numpy as np

    from ilcourse.algos import dagger as dg
    from ilcourse.algos import ensemble
    from ilcourse.data import Transitions, rollout
    from ilcourse.evaluation import evaluate
    from ilcourse.experts import expert_for
    from ilcourse.viz import plots

    env = gym.make("ilcourse/Reacher-v0", horizon=args.horizon)
    pi_expert = expert_for(env)
    progress("record expert demonstrations")
    demos = rollout(env, pi_expert, args.demos, seed=50_000 + args.seed)
    protocol = dict(n_rounds=args.rounds, episodes_per_round=20, warm_start=True, eval_episodes=args.episodes,
                    eval_seed=10_000, bc_kwargs=dict(n_steps=300, val_fraction=0.0, lr=3e-3), seed=args.seed)
    progress(f"DAgger: {args.rounds} rounds")
    initial_data = Transitions.from_trajectories(demos)
    pi_dagger, history = dg.train(env, pi_expert, beta="pure", initial_data=initial_data, **protocol)
    labels = np.array(history["labels"])
    # BC at its best with as many labels: the same demonstrations plus the expert driving the episodes
    # DAgger collected (seeds seed + 1000 n, as dg.train uses), trained as the notebook trains it.
    progress(f"BC on as many expert labels ({args.bc_steps:,} steps)")
    by_expert = [t for n in range(1, args.rounds + 1)
                 for t in rollout(env, pi_expert, protocol["episodes_per_round"], seed=args.seed + 1000 * n)]
    bc_data = Transitions.from_trajectories(demos + by_expert)
    bc_ensemble, _ = ensemble.train([bc_data], n_steps=args.bc_steps, batch_size=1024, lr=3e-3,
                                    seed=args.seed)
    pi_bc = bc_ensemble.members()[0]
    bc_success = evaluate(env, pi_bc, range(10_000, 10_000 + args.episodes)).success_rate

    fig, ax = plt.subplots(figsize=(7, 4), layout="constrained")
    plots.learning_curves(labels, {"DAgger": np.array(history["success"])}, ax=ax,
                          xlabel="expert labels in D", ylabel=f"success rate ({args.episodes} episodes)",
                          title=f"Reacher, T = {args.horizon}: DAgger, and BC at equal labels")
    ax.plot([len(bc_data)], [bc_success], "s", color="C3",
            label=f"BC, {len(bc_data):,} labels, {args.bc_steps:,} steps")
    ax.legend(fontsize=8)
    progress("roll out the final DAgger policy and the expert")
    episode_seed = 10_000 + args.seed
    learner = rollout(env, pi_dagger, 1, seed=episode_seed)[0]
    expert = rollout(env, pi_expert, 1, seed=episode_seed)[0]
    lines = [f"expert labels after each round: {labels.tolist()}"]
    lines.append(f"DAgger success by round: {np.round(history['success'], 2).tolist()}")
    lines.append(f"BC on {len(bc_data):,} expert labels ({args.bc_steps:,} steps of 1,024): "
                 f"success {bc_success:.2f}")
    return Result(fig, (learner, env, expert), lines)
