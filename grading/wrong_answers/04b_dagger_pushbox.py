"""Plausible wrong answers to notebook 04b's exercise (format: grading/README.md Part 1), each of a
different class, written as a student would err before the tests existed."""

_SIG = '''def mixture_gap_bound(beta, horizon, n_rounds):
'''

WRONG_ANSWERS = {
    "mixture_gap_bound": {
        "[package-call] only calls the package's version": _SIG + '''\
    from ilcourse.algos.dagger import mixture_gap_bound as package_version
    return package_version(beta, horizon, n_rounds)''',
        "[formula] the union bound 2 T beta_n (not exact, and above 2)": _SIG + '''\
    return sum(2.0 * horizon * beta(n) for n in range(1, n_rounds + 1)) / n_rounds''',
        "[convention] the probability that the LEARNER acts at every step, not its complement": _SIG + '''\
    return sum(2.0 * (1.0 - beta(n)) ** horizon for n in range(1, n_rounds + 1)) / n_rounds''',
        "[off-by-one] rounds counted from 0, so beta_0 replaces beta_N": _SIG + '''\
    return sum(2.0 * (1.0 - (1.0 - beta(n)) ** horizon) for n in range(n_rounds)) / n_rounds''',
        "[missing-term] the factor 2 of an L1 distance left out": _SIG + '''\
    return sum(1.0 - (1.0 - beta(n)) ** horizon for n in range(1, n_rounds + 1)) / n_rounds''',
        "[mean-vs-sum] the sum over rounds, not the average": _SIG + '''\
    return sum(2.0 * (1.0 - (1.0 - beta(n)) ** horizon) for n in range(1, n_rounds + 1))''',
        "[boundary] guards the exponent with max(T, 1), so T = 0 counts one coin": _SIG + '''\
    T = max(horizon, 1)
    return sum(2.0 * (1.0 - (1.0 - beta(n)) ** T) for n in range(1, n_rounds + 1)) / n_rounds''',
        "[stability] through math.log(1 - beta), which fails at beta = 1": _SIG + '''\
    import math
    total = 0.0
    for n in range(1, n_rounds + 1):
        total += 2.0 * (1.0 - math.exp(horizon * math.log(1.0 - beta(n))))
    return total / n_rounds''',
        "[randomness] a Monte-Carlo estimate from numpy's global generator, not the exact probability":
            _SIG + '''\
    hits = [np.mean((np.random.random((2000, max(horizon, 1))) < beta(n))[:, :horizon].any(axis=1))
            for n in range(1, n_rounds + 1)]
    return 2.0 * float(np.mean(hits))''',
        "[shape] returns the per-round bounds instead of their average": _SIG + '''\
    return np.array([2.0 * (1.0 - (1.0 - beta(n)) ** horizon) for n in range(1, n_rounds + 1)])''',
        "[sign] the probability written the wrong way round, (1 - beta)^T - 1": _SIG + '''\
    return sum(2.0 * ((1.0 - beta(n)) ** horizon - 1.0) for n in range(1, n_rounds + 1)) / n_rounds''',
    },
}
