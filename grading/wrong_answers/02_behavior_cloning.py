"""Plausible wrong answers to notebook 02's exercise (format: grading/README.md Part 1).

Each is the complete solution cell as a student might write it; each description starts with its
class of mistake (the exercise contract, point 6).
"""

_HEAD = '''def mixture_nll(logits, mu, log_std, acts):
    """-(1/N) sum_i log sum_k softmax(logits_i)_k N(a_i; mu_ik, diag(exp(log_std_ik))^2)."""
'''
# the per-component log-density, written correctly, for the answers whose mistake is elsewhere
_LOG_COMPONENT = '''\
    z = (acts[:, None, :] - mu) / log_std.exp()
    log_component = (-0.5 * z**2 - log_std - 0.5 * math.log(2 * math.pi)).sum(-1)
'''

WRONG_ANSWERS = {
    "mixture_nll": {
        "[package-call] torch's MixtureSameFamily, as GaussianMixturePolicy.forward builds it": _HEAD + '''\
    components = torch.distributions.Independent(torch.distributions.Normal(mu, log_std.exp()), 1)
    weights = torch.distributions.Categorical(logits=logits)
    mixture = torch.distributions.MixtureSameFamily(weights, components)
    return -mixture.log_prob(acts).mean()''',
        "[heterogeneous-batch] one log-sum-exp shift for the whole batch instead of one per row":
            _HEAD + _LOG_COMPONENT + '''\
    x = torch.log_softmax(logits, dim=-1) + log_component
    m = x.max()                                   # the largest over ALL rows and components
    return -(m + torch.log(torch.exp(x - m).sum(-1))).mean()''',
        "[stability] log of a sum of densities: underflows to log 0 = -inf far from every component":
            _HEAD + _LOG_COMPONENT + '''\
    weights = torch.softmax(logits, dim=-1)
    return -torch.log((weights * torch.exp(log_component)).sum(-1)).mean()''',
        "[mean-vs-sum] sums the batch's negative log-likelihoods instead of averaging them":
            _HEAD + _LOG_COMPONENT + '''\
    return -torch.logsumexp(torch.log_softmax(logits, dim=-1) + log_component, dim=-1).sum()''',
        "[axis] normalises the weights over the batch (dim 0) instead of over the components":
            _HEAD + _LOG_COMPONENT + '''\
    return -torch.logsumexp(torch.log_softmax(logits, dim=0) + log_component, dim=-1).mean()''',
        "[convention] the logits read as log-weights, never normalised by a softmax":
            _HEAD + _LOG_COMPONENT + '''\
    return -torch.logsumexp(logits + log_component, dim=-1).mean()''',
        "[formula] a mixture per action dimension: log-sum-exp over K before summing over d": _HEAD + '''\
    z = (acts[:, None, :] - mu) / log_std.exp()
    log_per_dim = -0.5 * z**2 - log_std - 0.5 * math.log(2 * math.pi)          # (N, K, d)
    log_w = torch.log_softmax(logits, dim=-1)[:, :, None]
    return -torch.logsumexp(log_w + log_per_dim, dim=1).sum(-1).mean()''',
        "[sign] returns the mean log-likelihood, not its negative": _HEAD + _LOG_COMPONENT + '''\
    return torch.logsumexp(torch.log_softmax(logits, dim=-1) + log_component, dim=-1).mean()''',
        "[shape] returns one NLL per sample instead of their mean": _HEAD + _LOG_COMPONENT + '''\
    return -torch.logsumexp(torch.log_softmax(logits, dim=-1) + log_component, dim=-1)''',
        "[dtype] computed in numpy and handed back as a new tensor: no gradient reaches the network":
            _HEAD + '''\
    lg, m, ls, a = (np.asarray(x.detach(), dtype=np.float64) for x in (logits, mu, log_std, acts))
    z = (a[:, None, :] - m) / np.exp(ls)
    x = (-0.5 * z**2 - ls - 0.5 * np.log(2 * np.pi)).sum(-1)
    shifted = lg - lg.max(-1, keepdims=True)
    x = x + shifted - np.log(np.exp(shifted).sum(-1, keepdims=True))
    top = x.max(-1, keepdims=True)
    return torch.tensor(-(top[:, 0] + np.log(np.exp(x - top).sum(-1))).mean())''',
        "[missing-term] drops the -log sigma_k of the Gaussian's normaliser": _HEAD + '''\
    z = (acts[:, None, :] - mu) / log_std.exp()
    log_component = (-0.5 * z**2 - 0.5 * math.log(2 * math.pi)).sum(-1)
    return -torch.logsumexp(torch.log_softmax(logits, dim=-1) + log_component, dim=-1).mean()''',
    },
}
