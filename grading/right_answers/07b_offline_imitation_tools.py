"""Correct answers to notebook 07b's exercise, each written differently from the solution
(format: /work/exercise_spec.md point 1). Every one must pass every test of the exercise."""

ANSWER_FUNCTIONS = {
    # dart.train uses this estimate inside its loop but takes a Task, not the two action arrays:
    # it cannot answer the exercise, so only the estimate itself is declared.
    "dart_noise": ["ilcourse.algos.dart:noise_covariance"],
}

RIGHT_ANSWERS = {
    "dart_noise": {
        "numpy float64, a loop over the states adding outer products":
            '''def dart_noise(learner_actions, expert_actions, alpha=1.0):
    learner_actions = np.asarray(learner_actions, dtype=np.float64)
    expert_actions = np.asarray(expert_actions, dtype=np.float64)
    n, d = learner_actions.shape
    sigma = np.zeros((d, d))
    for a, a_star in zip(learner_actions, expert_actions):
        e = a - a_star
        sigma += np.outer(e, e)
    return alpha * sigma / n''',
        "torch float32, einsum, returns a tensor":
            '''def dart_noise(learner_actions, expert_actions, alpha=1.0):
    learner = torch.as_tensor(learner_actions, dtype=torch.float32)
    expert = torch.as_tensor(expert_actions, dtype=torch.float32)
    e = learner - expert
    return alpha * torch.einsum("ni,nj->ij", e, e) / e.shape[0]''',
        "torch float64, the mean of the per-state outer products by broadcasting":
            '''def dart_noise(learner_actions, expert_actions, alpha=1.0):
    learner = torch.as_tensor(learner_actions, dtype=torch.float64)
    expert = torch.as_tensor(expert_actions, dtype=torch.float64)
    e = learner - expert
    return (alpha * (e[:, :, None] * e[:, None, :]).mean(dim=0)).numpy()''',
        "numpy, E[e e^T] = Cov(e) + E[e] E[e]^T (the centred covariance plus the bias)":
            '''def dart_noise(learner_actions, expert_actions, alpha=1.0):
    e = np.asarray(learner_actions, dtype=np.float64) - np.asarray(expert_actions, dtype=np.float64)
    bias = e.mean(axis=0)
    spread = np.atleast_2d(np.cov(e, rowvar=False, bias=True))
    return alpha * (spread + np.outer(bias, bias))''',
    },
}
