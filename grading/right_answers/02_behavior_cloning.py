"""Correct answers to notebook 02's exercise, written differently from the solution (contract point 1)."""

_HEAD = '''def mixture_nll(logits, mu, log_std, acts):
    """-(1/N) sum_i log sum_k softmax(logits_i)_k N(a_i; mu_ik, diag(exp(log_std_ik))^2)."""
'''

ANSWER_FUNCTIONS = {
    # the package's mixture NLL is GaussianMixturePolicy.loss, through torch's MixtureSameFamily
    "mixture_nll": ["ilcourse.policies:GaussianMixturePolicy.loss",
                    "torch.distributions.mixture_same_family:MixtureSameFamily.log_prob"],
}

RIGHT_ANSWERS = {
    "mixture_nll": {
        "float64 throughout, log-sum-exp written out with a per-row max": _HEAD + '''\
    logits, mu, log_std, acts = (x.double() for x in (logits, mu, log_std, acts))
    d = acts.shape[-1]
    sq = (((acts.unsqueeze(1) - mu) * torch.exp(-log_std)) ** 2).sum(-1)            # (N, K)
    log_component = -0.5 * sq - log_std.sum(-1) - 0.5 * d * math.log(2 * math.pi)
    log_w = logits - torch.logsumexp(logits, dim=1, keepdim=True)
    x = log_w + log_component
    top = x.max(dim=1, keepdim=True).values.detach()                               # one shift per row
    return -(top.squeeze(1) + torch.log(torch.exp(x - top).sum(1))).mean()''',
        "a loop over the components, log-density via the variance, logaddexp to combine": _HEAD + '''\
    K = logits.shape[1]
    log_w = torch.log_softmax(logits.float(), dim=1)
    total = None
    for k in range(K):
        var = torch.exp(2 * log_std[:, k].float())
        diff = acts.float() - mu[:, k].float()
        log_pdf = -0.5 * (diff**2 / var + torch.log(2 * math.pi * var)).sum(-1)
        term = log_w[:, k] + log_pdf
        total = term if total is None else torch.logaddexp(total, term)
    return -total.mean()''',
    },
}
