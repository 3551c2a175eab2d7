"""Correct answers to notebook 08's exercise, each written differently from the solution
(format: /work/exercise_spec.md point 1). Every one must pass every test of the exercise."""

ANSWER_FUNCTIONS = {
    "bradley_terry_loss": [
        "ilcourse.algos.rlhf:bradley_terry_loss",
        # the DPO loss is the Bradley-Terry loss of beta (log pi - log pi_ref): with beta = 1 and
        # pi_ref = 1 it is the exercise's answer
        "ilcourse.algos.rlhf:dpo_loss",
    ],
}

RIGHT_ANSWERS = {
    "bradley_terry_loss": {
        "float64 throughout, through softplus: -log sigmoid(x) = softplus(-x)":
            '''def bt_loss(reward_a, reward_b, a_preferred):
    d = reward_a.double() - reward_b.double()
    z = a_preferred.double()
    return (z * torch.nn.functional.softplus(-d) + (1 - z) * torch.nn.functional.softplus(d)).mean()''',
        "float32 throughout, labels as booleans, torch.where":
            '''def bt_loss(reward_a, reward_b, a_preferred):
    d = (reward_a - reward_b).float()
    log_p_label = torch.where(a_preferred.bool(), torch.nn.functional.logsigmoid(d),
                              torch.nn.functional.logsigmoid(-d))
    return -log_p_label.mean()''',
        "one signed margin: the chosen reply's advantage s d, s = 2 z - 1":
            '''def bt_loss(reward_a, reward_b, a_preferred):
    sign = torch.where(a_preferred.bool(), 1.0, -1.0).to(reward_a.dtype)
    return -torch.nn.functional.logsigmoid(sign * (reward_a - reward_b)).mean()''',
        "a loop over pairs with log(1 + e^-|x|) + max(-x, 0)":
            '''def bt_loss(reward_a, reward_b, a_preferred):
    terms = []
    for ra, rb, z in zip(reward_a, reward_b, a_preferred):
        x = (ra - rb) if int(z) == 1 else (rb - ra)   # the preferred reply's reward minus the other's
        # -log sigmoid(x) = log(1 + exp(-x)), written so that no exp overflows
        terms.append(torch.log1p(torch.exp(-torch.abs(x))) + torch.clamp(-x, min=0))
    return torch.stack(terms).sum() / len(terms)''',
    },
}
