"""Plausible wrong answers to notebook 08's exercise (format: grading/README.md Part 1).

Each description starts with the class of mistake it stands for (grading/README.md)."""

WRONG_ANSWERS = {
    "bradley_terry_loss": {
        "[package-call] calls the package's loss instead of deriving it":
            '''def bt_loss(reward_a, reward_b, a_preferred):
    from ilcourse.algos import rlhf
    return rlhf.bradley_terry_loss(reward_a, reward_b, a_preferred)''',
        "[convention] labels swapped: z = 1 read as b preferred":
            '''def bt_loss(reward_a, reward_b, a_preferred):
    d = reward_a - reward_b
    z = a_preferred.to(d.dtype)
    log_lik = z * torch.nn.functional.logsigmoid(-d) + (1 - z) * torch.nn.functional.logsigmoid(d)
    return -log_lik.mean()''',
        "[mean-vs-sum] sum over pairs instead of the mean": '''def bt_loss(reward_a, reward_b, a_preferred):
    d = reward_a - reward_b
    z = a_preferred.to(d.dtype)
    log_lik = z * torch.nn.functional.logsigmoid(d) + (1 - z) * torch.nn.functional.logsigmoid(-d)
    return -log_lik.sum()''',
        "[missing-term] the z = 0 pairs contribute nothing": '''def bt_loss(reward_a, reward_b, a_preferred):
    d = reward_a - reward_b
    z = a_preferred.to(d.dtype)
    return -(z * torch.nn.functional.logsigmoid(d)).mean()''',
        "[stability] P(z = 0) as 1 - sigmoid(d): log 0 = -inf once sigmoid(d) rounds to 1":
            '''def bt_loss(reward_a, reward_b, a_preferred):
    d = reward_a - reward_b
    z = a_preferred.to(d.dtype)
    log_lik = z * torch.nn.functional.logsigmoid(d) + (1 - z) * torch.log(1 - torch.sigmoid(d))
    return -log_lik.mean()''',
        "[formula] the probability of the label instead of its log":
            '''def bt_loss(reward_a, reward_b, a_preferred):
    d = reward_a - reward_b
    z = a_preferred.to(d.dtype)
    return -(z * torch.sigmoid(d) + (1 - z) * torch.sigmoid(-d)).mean()''',
        "[sign] the log-likelihood itself, not its negative": '''def bt_loss(reward_a, reward_b, a_preferred):
    d = reward_a - reward_b
    z = a_preferred.to(d.dtype)
    return (z * torch.nn.functional.logsigmoid(d) + (1 - z) * torch.nn.functional.logsigmoid(-d)).mean()''',
        "[heterogeneous-batch] a hand-made stable softplus with one max over the whole batch":
            '''def bt_loss(reward_a, reward_b, a_preferred):
    # -log sigmoid(s d) = log(1 + exp(-s d)), s = +1 if a preferred else -1; shift by the largest exponent
    d = reward_a - reward_b
    s = 2 * a_preferred.to(d.dtype) - 1
    x = -s * d
    m = torch.clamp(x.max(), min=0.0)
    return (m + torch.log(torch.exp(-m) + torch.exp(x - m))).mean()''',
        "[dtype] returns a Python float: nothing to back-propagate into the reward model":
            '''def bt_loss(reward_a, reward_b, a_preferred):
    d = reward_a - reward_b
    z = a_preferred.to(d.dtype)
    log_lik = z * torch.nn.functional.logsigmoid(d) + (1 - z) * torch.nn.functional.logsigmoid(-d)
    return -log_lik.mean().item()''',
        "[shape] one loss per pair, never averaged": '''def bt_loss(reward_a, reward_b, a_preferred):
    d = reward_a - reward_b
    z = a_preferred.to(d.dtype)
    return -(z * torch.nn.functional.logsigmoid(d) + (1 - z) * torch.nn.functional.logsigmoid(-d))''',
    },
}
