"""Correct answers to notebook 07a's exercise, each written differently from the solution
(format: /work/exercise_spec.md point 1). Every one must pass every test of the exercise."""

ANSWER_FUNCTIONS = {
    "nearest_distance": ["ilcourse.diagnose:nearest_distance"],
}

RIGHT_ANSWERS = {
    "nearest_distance": {
        "torch float32, torch.cdist on the rescaled coordinates":
            '''def coverage_radius(states, dataset, scale):
    \'\'\'Distance from each row of states (M, d) to its nearest row of dataset (N, d).\'\'\'
    import torch
    scale = torch.as_tensor(np.asarray(scale), dtype=torch.float32)
    s = torch.as_tensor(np.asarray(states), dtype=torch.float32) / scale
    x = torch.as_tensor(np.asarray(dataset), dtype=torch.float32) / scale
    return torch.cdist(s, x, compute_mode="donot_use_mm_for_euclid_dist").min(dim=1).values''',
        "a loop over the states, numpy float64": '''def coverage_radius(states, dataset, scale):
    \'\'\'Distance from each row of states (M, d) to its nearest row of dataset (N, d).\'\'\'
    states = np.asarray(states, dtype=np.float64)
    dataset = np.asarray(dataset, dtype=np.float64)
    scale = np.asarray(scale, dtype=np.float64)
    out = np.empty(len(states))
    for i, s in enumerate(states):
        out[i] = np.linalg.norm((dataset - s) / scale, axis=1).min()
    return out''',
        "scipy's cdist with the standardised Euclidean metric":
            '''def coverage_radius(states, dataset, scale):
    \'\'\'Distance from each row of states (M, d) to its nearest row of dataset (N, d).\'\'\'
    from scipy.spatial.distance import cdist
    variances = np.asarray(scale, dtype=np.float64) ** 2
    return cdist(np.asarray(states, dtype=np.float64), np.asarray(dataset, dtype=np.float64),
                 metric="seuclidean", V=variances).min(axis=1)''',
    },
}
