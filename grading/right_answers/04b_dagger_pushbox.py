"""Correct answers to notebook 04b's exercise, written differently from the solution (contract point 1)."""

_SIG = '''def mixture_gap_bound(beta, horizon, n_rounds):
    """(1/N) sum_{n=1}^N 2 P(the expert acts at least once in T steps of round n), a coin per step."""
'''

ANSWER_FUNCTIONS = {
    "mixture_gap_bound": ["ilcourse.algos.dagger:mixture_gap_bound"],
}

RIGHT_ANSWERS = {
    "mixture_gap_bound": {
        "numpy, vectorised over the rounds, float64": _SIG + '''\
    betas = np.array([float(beta(n)) for n in range(1, n_rounds + 1)], dtype=np.float64)
    return np.mean(2.0 * (1.0 - (1.0 - betas) ** horizon))''',
        "torch, float32, returning a 0-d tensor": _SIG + '''\
    import torch
    betas = torch.tensor([float(beta(n)) for n in range(1, n_rounds + 1)], dtype=torch.float32)
    return (2.0 * (1.0 - torch.pow(1.0 - betas, horizon))).mean()''',
        "the coupling step by step: the runs split at step t with probability beta_n if still together":
            _SIG + '''\
    total = 0.0
    for n in range(1, n_rounds + 1):
        b = float(beta(n))
        split = 0.0  # P(the two coupled runs have split by step t)
        for _ in range(horizon):
            split = split + (1.0 - split) * b
        total += 2.0 * split
    return total / n_rounds''',
    },
}
