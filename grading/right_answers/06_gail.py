"""Correct answers to notebook 06's exercise, each written differently from the solution
(format: /work/exercise_spec.md point 1). Every one must pass every test of the exercise."""

ANSWER_FUNCTIONS = {
    "discriminator_loss": [
        "ilcourse.algos.gail:discriminator_loss",
        # V(D) = E_{rho_E}[log D] + E_{rho_pi}[log(1 - D)]: minus the loss, on occupancies
        "ilcourse.algos.tabular_gail:gail_objective",
    ],
}

RIGHT_ANSWERS = {
    "discriminator_loss": {
        "float64, through logsigmoid": '''def discriminator_loss(logits_expert, logits_policy):
    """-E_expert[log D] - E_policy[log(1 - D)] with D = sigmoid(logit); expert label 1, policy label 0."""
    log_d_expert = torch.nn.functional.logsigmoid(logits_expert.double())          # log D on expert pairs
    log_not_d_policy = torch.nn.functional.logsigmoid(-logits_policy.double())     # log(1 - D)
    return -log_d_expert.mean() - log_not_d_policy.mean()''',
        "float32 throughout, whatever the inputs' dtype":
            '''def discriminator_loss(logits_expert, logits_policy):
    """-E_expert[log D] - E_policy[log(1 - D)] with D = sigmoid(logit); expert label 1, policy label 0."""
    z_expert, z_policy = logits_expert.float(), logits_policy.float()
    return torch.nn.functional.softplus(-z_expert).mean() + torch.nn.functional.softplus(z_policy).mean()''',
        "binary cross-entropy with logits, labels 1 and 0":
            '''def discriminator_loss(logits_expert, logits_policy):
    """-E_expert[log D] - E_policy[log(1 - D)] with D = sigmoid(logit); expert label 1, policy label 0."""
    bce = torch.nn.functional.binary_cross_entropy_with_logits
    return (bce(logits_expert, torch.ones_like(logits_expert))
            + bce(logits_policy, torch.zeros_like(logits_policy)))''',
        "by hand: softplus(x) = max(x, 0) + log(1 + e^-|x|), sums divided by the counts":
            '''def discriminator_loss(logits_expert, logits_policy):
    """-E_expert[log D] - E_policy[log(1 - D)] with D = sigmoid(logit); expert label 1, policy label 0."""
    def softplus(x):
        return torch.clamp(x, min=0) + torch.log1p(torch.exp(-torch.abs(x)))
    n_expert, n_policy = len(logits_expert), len(logits_policy)
    return softplus(-logits_expert).sum() / n_expert + softplus(logits_policy).sum() / n_policy''',
    },
}
