"""Plausible wrong answers to notebook 06's exercise (format: grading/README.md Part 1); each must
fail a test. Each description starts with the class of mistake it stands for."""

DOC = ('    """-E_expert[log D] - E_policy[log(1 - D)] with D = sigmoid(logit); '
       'expert label 1, policy label 0."""\n')
HEAD = "def discriminator_loss(logits_expert, logits_policy):\n" + DOC + "    F = torch.nn.functional\n"

WRONG_ANSWERS = {
    "discriminator_loss": {
        "[package-call] calls the package's loss":
            HEAD + "    from ilcourse.algos import gail\n"
                   "    return gail.discriminator_loss(logits_expert, logits_policy)",
        "[convention] swapped labels (policy = 1, Ho & Ermon's convention)":
            HEAD + "    return F.softplus(logits_expert).mean() + F.softplus(-logits_policy).mean()",
        "[formula] log D instead of log(1 - D) for the policy pairs":
            HEAD + "    return F.softplus(-logits_expert).mean() + F.softplus(-logits_policy).mean()",
        "[axis] one mean over both batches together":
            HEAD + "    per_pair = torch.cat([F.softplus(-logits_expert), F.softplus(logits_policy)])\n"
                   "    return 2 * per_pair.mean()",
        "[mean-vs-sum] sums over each batch instead of averaging":
            HEAD + "    return F.softplus(-logits_expert).sum() + F.softplus(logits_policy).sum()",
        "[stability] through probabilities (log 0 for large logits)":
            HEAD + "    D_expert, D_policy = torch.sigmoid(logits_expert), torch.sigmoid(logits_policy)\n"
                   "    return -torch.log(D_expert).mean() - torch.log(1 - D_policy).mean()",
        "[sign] maximises instead of minimises":
            HEAD + "    return F.logsigmoid(logits_expert).mean() + F.logsigmoid(-logits_policy).mean()",
        "[heterogeneous-batch] the loss of the mean logit, not the mean of the losses":
            HEAD + "    return F.softplus(-logits_expert.mean()) + F.softplus(logits_policy.mean())",
        "[missing-term] only the expert pairs are scored":
            HEAD + "    return F.softplus(-logits_expert).mean()",
        "[dtype] computed in numpy: a float comes back, nothing to back-propagate":
            HEAD + "    import numpy as np\n"
                   "    ze = logits_expert.detach().numpy().astype(np.float64)\n"
                   "    zp = logits_policy.detach().numpy().astype(np.float64)\n"
                   "    return float(np.logaddexp(0, -ze).mean() + np.logaddexp(0, zp).mean())",
        "[shape] adds the two batches pair by pair (broadcasts only when they have the same size)":
            HEAD + "    return (F.softplus(-logits_expert) + F.softplus(logits_policy)).mean()",
    },
}
