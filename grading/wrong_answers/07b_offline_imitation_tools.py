"""Plausible wrong answers to notebook 07b's exercise (format: grading/README.md Part 1).

Each description starts with the class of mistake it stands for (grading/README.md)."""

WRONG_ANSWERS = {
    "dart_noise": {
        "[package-call] calls the package's estimate instead of deriving it":
            '''def dart_noise(learner_actions, expert_actions, alpha=1.0):
    from ilcourse.algos import dart
    return dart.noise_covariance(learner_actions, expert_actions, alpha)
''',
        "[convention] centred (np.cov with bias=True): forgets a learner wrong the same way at every state":
            '''def dart_noise(learner_actions, expert_actions, alpha=1.0):
    error = learner_actions - expert_actions
    return alpha * np.cov(error.T, bias=True)
''',
        "[off-by-one] not centred, but divided by N - 1 as for a sample covariance":
            '''def dart_noise(learner_actions, expert_actions, alpha=1.0):
    error = learner_actions - expert_actions
    return alpha * error.T @ error / (len(error) - 1)
''',
        "[mean-vs-sum] sum over the states instead of the mean":
            '''def dart_noise(learner_actions, expert_actions, alpha=1.0):
    error = learner_actions - expert_actions
    return alpha * error.T @ error
''',
        "[missing-term] alpha left out":
            '''def dart_noise(learner_actions, expert_actions, alpha=1.0):
    error = learner_actions - expert_actions
    return error.T @ error / len(error)
''',
        "[axis] the (N, N) Gram matrix of the states instead of the (d, d) outer product over dimensions":
            '''def dart_noise(learner_actions, expert_actions, alpha=1.0):
    error = learner_actions - expert_actions
    return alpha * error @ error.T / len(error)
''',
        "[formula] the outer product of the mean error: the bias only, the spread forgotten":
            '''def dart_noise(learner_actions, expert_actions, alpha=1.0):
    mean_error = (learner_actions - expert_actions).mean(axis=0)
    return alpha * np.outer(mean_error, mean_error)
''',
        "[shape] the per-dimension mean squared errors as a vector (d,), no cross terms":
            '''def dart_noise(learner_actions, expert_actions, alpha=1.0):
    error = learner_actions - expert_actions
    return alpha * (error ** 2).mean(axis=0)
''',
        "[heterogeneous-batch] errors clipped to the action range [-1, 1]: right until one state is far off":
            '''def dart_noise(learner_actions, expert_actions, alpha=1.0):
    error = np.clip(learner_actions - expert_actions, -1.0, 1.0)
    return alpha * error.T @ error / len(error)
''',
        "[dtype] computed in float16 to save memory: three significant digits":
            '''def dart_noise(learner_actions, expert_actions, alpha=1.0):
    error = (learner_actions - expert_actions).astype(np.float16)
    return (np.float16(alpha) * (error.T @ error) / np.float16(len(error)))
''',
    },
}
