"""How long do notebook 08's models take to train?

Prints, measured in one run with one torch thread, the CPU and wall seconds of each training the
notebook runs per seed: the SFT model of the running-sum dialogue (teacher forcing, 480 steps of 32
conversations; 240 steps of 128 beside it for comparison), the under-trained
SFT model whose own mistakes are studied without typos (50 conversations, 40 steps), DAgger (3
rounds at equal labels and steps), the reward models (Bradley-Terry, one at 100 / 10000 comparisons,
and the 24 of one SFT model fitted together), the closed-form over-optimisation path, and the GRU's
exact KL-regularised policy optimisation (50 steps over all 4096 replies) and its REINFORCE
counterpart, the noisy-SFT control, DPO on the GRU and iterated preference collection; and the ratio
free-running / teacher-forcing cost of one evaluation on 200 prompts.

Half the steps on minibatches of 128 (the lines marked "not used") halve the cost of the running-sum
trainings, but they do not keep notebook 08's claims: measured over 5 seeds x the notebook's 200 prompts,
noisy SFT - DAgger (uniform typos) moved from -0.181 [-0.373, 0.011] to 0.069 [-0.320, 0.458], so "being
on-policy adds less than 0.2 wrong replies per conversation" no longer
held; the notebook keeps 480 steps of 32.

    .venv/bin/python benchmarks/bench_sequence.py
"""

from __future__ import annotations

import copy
import time

import numpy as np
import torch

from ilcourse.algos import rlhf
from ilcourse.algos import sequence as sq
from ilcourse.envs.language import PreferenceTask, RunningSum


def timed(label: str, fn):
    cpu, wall = time.process_time(), time.perf_counter()
    out = fn()
    print(f"{label:<58} {time.process_time() - cpu:6.2f} s cpu {time.perf_counter() - wall:6.2f} s wall")
    return out


def main() -> None:
    torch.set_num_threads(1)
    task = RunningSum()
    model, _ = timed("SFT: teacher forcing, 400 conversations, 480 steps of 32",
                     lambda: sq.train_bc(task, seed=0))
    timed("  (half the steps, minibatches of 128: not used, see below)",
          lambda: sq.train_bc(task, n_steps=240, batch_size=128, seed=0))
    timed("under-trained SFT (no typos): 50 conversations, 40 steps",
          lambda: sq.train_bc(task, n_conversations=50, n_steps=40, seed=0))
    timed("DAgger: 100 expert + 3 x 100 own conversations, 4 x 120 steps",
          lambda: sq.train_dagger(task, typo_rate=0.01, seed=0))
    timed("  (4 x 60 steps, minibatches of 128: not used, see below)",
          lambda: sq.train_dagger(task, steps_per_round=60, batch_size=128, typo_rate=0.01, seed=0))
    timed("noisy SFT (1 % typos, oracle labels): 400 conv., 480 steps",
          lambda: sq.train_bc(task, typo_rate=0.01, seed=0))
    prompts = task.sample_prompts(200, seed=1)
    c0 = time.process_time()
    for _ in range(5):
        sq.teacher_forced_error(model, task, prompts)
    c1 = time.process_time()
    for _ in range(5):
        sq.free_running_errors(model, task, prompts, typo_rate=0.01)
    c2 = time.process_time()
    ratio = (c2 - c1) / max(c1 - c0, 1e-9)
    print(f"{'evaluation on 200 prompts: free running / teacher forced':<58} {ratio:6.1f} x")

    pref = PreferenceTask()
    tokens, targets = pref.encode(pref.demonstrations(500, seed=0))
    sft, _ = timed("SFT language model on 500 demonstrations, 100 steps of 128",
                   lambda: sq.train(tokens, targets, vocab_size=pref.vocab_size, n_actions=pref.n_actions,
                                    n_steps=100, batch_size=128, seed=0))
    log_ref = rlhf.policy_log_probs(sft, pref)
    seqs = pref.all_sequences()
    for n in (100, 10000):
        pairs = rlhf.sample_preferences(pref, log_ref, n, seed=0)
        rm, _ = timed(f"reward model, {n} comparisons, 200 Adam steps",
                      lambda pairs=pairs, n=n: rlhf.train_reward_model(
                          pref, pairs["a"], pairs["b"], pairs["a_preferred"], weight_decay=1.0 / n))
    streams = [rlhf.sample_preferences(pref, log_ref, 10000, seed=s) for s in range(8)]
    data = [(st["a"][:m], st["b"][:m], st["a_preferred"][:m]) for st in streams for m in (100, 1000, 10000)]
    timed("24 reward models of one SFT model, fitted together",
          lambda: rlhf.train_reward_models(pref, data, weight_decay=[1.0 / len(d[2]) for d in data]))
    proxy = rm(seqs)
    timed("closed-form pi_beta path, 60 betas (exact, 4096 replies)",
          lambda: rlhf.overoptimisation_curve(log_ref, proxy, pref.gold_reward(seqs),
                                              np.geomspace(10, 0.01, 60)))
    timed("GRU policy optimisation, exact gradient, 50 steps",
          lambda: rlhf.optimise_policy(copy.deepcopy(sft), pref, proxy, beta=0.3, n_steps=50, lr=0.03))
    timed("GRU policy optimisation, REINFORCE (64 replies), 50 steps",
          lambda: rlhf.optimise_policy(copy.deepcopy(sft), pref, proxy, beta=0.3, n_steps=50, lr=0.03,
                                       method="reinforce", n_samples=64))
    timed("DPO on the GRU, 10000 comparisons, 100 full-batch steps",
          lambda: rlhf.train_dpo(copy.deepcopy(sft), pref, pairs["a"], pairs["b"], pairs["a_preferred"],
                                 beta=1.0, n_steps=100))
    timed("iterated RLHF, 4 rounds of 250 comparisons (closed form)",
          lambda: rlhf.iterated_rlhf(pref, log_ref, n_rounds=4, per_round=250, beta=0.1))
    timed("iterated RLHF, the same for 8 seeds in lockstep",
          lambda: rlhf.iterated_rlhf(pref, log_ref, n_rounds=4, per_round=250, beta=0.1, seed=list(range(8))))


if __name__ == "__main__":
    main()
