"""Plausible wrong answers to notebook 04's exercises (format: grading/README.md Part 1).

Each description starts with its class of mistake (the exercise contract, point 6).
"""

_HEAD = '''class Mixture:
    """pi_mix = beta * pi_expert + (1 - beta) * pi_learner, the policy DAgger runs in a round."""

    def __init__(self, pi_expert, pi_learner, beta, seed=0):
        self.pi_expert, self.pi_learner, self.beta = pi_expert, pi_learner, beta
        self.rng = np.random.default_rng(seed)  # draw every coin from this generator
        self.memory = {}                        # anything you want to keep within an episode

    def reset(self):
        """A new episode begins."""
        self.memory = {}

    def __call__(self, obs):
        """The action pi_mix takes at obs."""
'''

WRONG_ANSWERS = {
    "mixture_policy": {
        "[package-call] hands the step to the package's MixturePolicy": _HEAD + '''\
        from ilcourse.algos.dagger import MixturePolicy
        return MixturePolicy.__call__(self, obs)''',
        "[formula] blends the two actions instead of picking a policy": _HEAD + '''\
        a_expert, a_learner = np.asarray(self.pi_expert(obs)), np.asarray(self.pi_learner(obs))
        return self.beta * a_expert + (1 - self.beta) * a_learner''',
        "[sign] coin the wrong way round (expert with probability 1 - beta)": _HEAD + '''\
        expert_acts = self.rng.random() > self.beta
        return self.pi_expert(obs) if expert_acts else self.pi_learner(obs)''',
        "[convention] one coin per episode (Ross et al.'s footnote-3 policy, not pi_i)": _HEAD + '''\
        if "expert" not in self.memory:
            self.memory["expert"] = self.rng.random() < self.beta
        return self.pi_expert(obs) if self.memory["expert"] else self.pi_learner(obs)''',
        "[randomness] coins from numpy's global generator instead of self.rng": _HEAD + '''\
        expert_acts = np.random.random() < self.beta
        return self.pi_expert(obs) if expert_acts else self.pi_learner(obs)''',
        "[off-by-one] the coin tossed at step t is used at step t + 1 (learner first)": _HEAD + '''\
        expert_acts = self.memory.get("coin", False)
        self.memory["coin"] = self.rng.random() < self.beta
        return self.pi_expert(obs) if expert_acts else self.pi_learner(obs)''',
        "[boundary] a percentage drawn with <=: the expert acts 1% of the steps at beta = 0": _HEAD + '''\
        expert_acts = self.rng.integers(0, 100) <= 100 * self.beta
        return self.pi_expert(obs) if expert_acts else self.pi_learner(obs)''',
        "[shape] one coin per coordinate of the observation, mixing actions coordinate-wise": _HEAD + '''\
        coins = self.rng.random(np.shape(obs)) < self.beta
        return np.where(coins, self.pi_expert(obs), self.pi_learner(obs))''',
    },
}
