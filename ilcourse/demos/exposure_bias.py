"""``ilcourse demo exposure-bias``: SFT's exposure bias and DAgger for sequences (notebook 08)."""

from __future__ import annotations

from ilcourse.demos.registry import Result, demo, knob, positive_int


@demo(
    "exposure-bias",
    notebook="08_sft_and_rlhf (sections 2 and 4: exposure bias, DAgger for sequences)",
    help="BC is SFT: a small GRU trained by teacher forcing on a dialogue task is rarely wrong on the "
    "expert's prefixes but compounds its mistakes on its own; DAgger for sequences (labels on the "
    "model's own prefixes) removes most of it. Lecture settings: one seed (the notebook: 5), the "
    "notebook's training budgets (480 teacher-forcing steps; DAgger 100 expert conversations, then 3 "
    "rounds of 100 with 120 steps each), 200 evaluation conversations, typo rate 0.01.",
    knobs=[knob("--conversations", type=positive_int, default=200,
                help="evaluation conversations (default %(default)s)")],
)
def exposure_bias(args, progress) -> Result:
    import matplotlib.pyplot as plt
    import numpy as np

    from ilcourse.algos import sequence as sq
    from ilcourse.envs.language import RunningSum

    typo = 0.01
    task = RunningSum()
    prompts = task.sample_prompts(args.conversations, seed=10_000)
    progress("SFT (teacher forcing)")
    sft, _ = sq.train_bc(task, n_conversations=400, n_steps=480, seed=args.seed)
    progress("DAgger for sequences")
    dagger, _ = sq.train_dagger(task, n_expert=100, n_rounds=3, per_round=100, steps_per_round=120,
                                typo_rate=typo, seed=args.seed)
    progress("measure")
    turns = np.arange(1, task.length + 1)
    fig, ax = plt.subplots(figsize=(7, 4), layout="constrained")
    lines = []
    for name, model, color in (("SFT", sft, "C0"), ("DAgger", dagger, "C2")):
        eps = sq.teacher_forced_error(model, task, prompts, typo_rate=typo)  # on the expert's prefixes
        wrong = sq.free_running_errors(model, task, prompts, typo_rate=typo, seed=args.seed)  # on its own
        ax.plot(turns, np.mean(eps, axis=0), "o--", color=color,
                label=f"{name}: teacher forced (expert's prefix)")
        ax.plot(turns, np.mean(wrong, axis=0), "s-", color=color, label=f"{name}: free running (own prefix)")
        lines.append(f"{name:>6}: wrong replies per {task.length}-turn conversation: teacher forced "
                     f"{np.sum(eps, axis=1).mean():.2f}, free running {np.sum(wrong, axis=1).mean():.2f}")
    ax.set(xlabel="turn t", ylabel="P(reply t is wrong)", title="Exposure bias: SFT against DAgger")
    ax.legend(fontsize=8)
    return Result(fig, None, lines)
