"""Correct answers to notebook 04's exercise, written differently from the solution (contract point 1)."""

_HEAD = '''class Mixture:
    """pi_mix = beta * pi_expert + (1 - beta) * pi_learner, the policy DAgger runs in a round."""

    def __init__(self, pi_expert, pi_learner, beta, seed=0):
        self.pi_expert, self.pi_learner, self.beta = pi_expert, pi_learner, beta
        self.rng = np.random.default_rng(seed)  # draw every random number from this generator
        self.memory = {}                        # anything you want to keep within an episode

    def reset(self):
        """A new episode begins."""
        self.memory = {}

    def __call__(self, obs):
        """The action pi_mix takes at obs."""
'''

ANSWER_FUNCTIONS = {
    "mixture_policy": ["ilcourse.algos.dagger:MixturePolicy", "ilcourse.algos.dagger:MixturePolicy.__call__"],
}

RIGHT_ANSWERS = {
    "mixture_policy": {
        "a Bernoulli draw with rng.binomial": _HEAD + '''\
        if self.rng.binomial(1, self.beta) == 1:  # the component: expert with probability beta
            return self.pi_expert(obs)
        return self.pi_learner(obs)''',
        "pick the policy itself with rng.choice, then evaluate it": _HEAD + '''\
        policies = [self.pi_expert, self.pi_learner]
        chosen = policies[self.rng.choice(2, p=[self.beta, 1.0 - self.beta])]
        return chosen(obs)''',
        "inverse-CDF form U >= 1 - beta, counting the steps in memory": _HEAD + '''\
        self.memory["t"] = self.memory.get("t", 0) + 1
        u = self.rng.uniform(0.0, 1.0)
        return self.pi_expert(obs) if u >= 1.0 - self.beta else self.pi_learner(obs)''',
    },
}
