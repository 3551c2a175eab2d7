"""``ilcourse demo gail-steer``: GAIL against BC from the same few demonstrations on Steer (notebook 06)."""

from __future__ import annotations

from ilcourse.demos.registry import DEMOS_KNOB, EPISODES_KNOB, Result, demo, knob, positive_int, with_default


@demo(
    "gail-steer",
    notebook="06_gail (section 8: GAIL on a continuous task, with the course's PPO)",
    help="GAIL against BC from the same 4 demonstrations on Steer (a point mass steered to a goal "
    "past an obstacle): GAIL's policy learns from its own rollouts, BC only from the expert's states. "
    "Lecture settings = the notebook's: 40,000 env steps of GAIL (PPO inside), 100 evaluation episodes.",
    knobs=[with_default(DEMOS_KNOB, 4),
           knob("--steps", type=positive_int, default=40_000, help="GAIL's env steps (default %(default)s)"),
           with_default(EPISODES_KNOB, 100)],
)
def gail_steer(args, progress) -> Result:
    import matplotlib.pyplot as plt
    import numpy as np

    from ilcourse.algos import bc, gail
    from ilcourse.data import Transitions, rollout
    from ilcourse.envs.steer import SteerEnv, SteerExpert
    from ilcourse.evaluation import evaluate

    def make_steer():
        return SteerEnv(absorbing_goal=True)

    steer = make_steer()
    progress("record expert demonstrations")
    demos = rollout(steer, SteerExpert(steer), args.demos, seed=10_000)
    expert_pairs = Transitions.from_trajectories(demos)
    features = SteerEnv.controlled_features()  # what the notebook's discriminator sees
    progress(f"GAIL: {args.steps} env steps")
    # GAIL trains on every demonstration, as BC does (heldout_fraction=0: no held-out accuracy here).
    pi_gail, history = gail.train(make_steer, demos, heldout_fraction=0.0, total_steps=args.steps,
                                  disc_features=features, ppo_kwargs={"n_epochs": 10, "n_minibatches": 4},
                                  seed=args.seed)
    progress("BC on the same demonstrations")
    pi_bc, _ = bc.train(expert_pairs, seed=args.seed)
    progress("evaluate")
    episodes = range(args.episodes)
    success = {name: evaluate(make_steer, pi, episodes).success_rate
               for name, pi in (("expert", SteerExpert(steer)), ("GAIL", pi_gail), ("BC", pi_bc))}

    fig, ax = plt.subplots(figsize=(7, 4), layout="constrained")
    ax.plot(np.array(history["env_steps"]) / 1000, history["success_rate"], label="GAIL (training episodes)")
    ax.axhline(success["BC"], color="C1", ls="--", label=f"BC (same {args.demos} demonstrations)")
    ax.axhline(success["expert"], color="k", ls=":", label="expert")
    ax.set(xlabel="env steps (thousands)", ylabel="success rate", ylim=(-0.05, 1.05),
           title=f"GAIL on Steer, {args.demos} demonstrations")
    ax.legend()
    rates = ", ".join(f"{name} {rate:.2f}" for name, rate in success.items())
    lines = [f"success over {args.episodes} episodes: {rates}",
             f"{len(expert_pairs)} expert pairs; GAIL used {history['env_steps'][-1]} env steps"]
    return Result(fig, None, lines)
