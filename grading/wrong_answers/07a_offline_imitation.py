"""Plausible wrong answers to notebook 07a's exercise (format: grading/README.md Part 1), each of
another class of mistake (/work/exercise_spec.md point 6), written as a student would err."""
WRONG_ANSWERS = {
    "nearest_distance": {
        "[package-call] only calls ilcourse's own version":
            '''def coverage_radius(states, dataset, scale):
    from ilcourse.diagnose import nearest_distance
    return nearest_distance(states, dataset, scale)
''',
        "[missing-term] no per-coordinate scale":
            '''def coverage_radius(states, dataset, scale):
    diff = states[:, None, :] - dataset[None, :, :]
    return np.sqrt((diff**2).sum(-1)).min(axis=1)
''',
        "[formula] squared distance (no square root)":
            '''def coverage_radius(states, dataset, scale):
    diff = (states[:, None, :] - dataset[None, :, :]) / scale
    return (diff**2).sum(-1).min(axis=1)
''',
        "[convention] divided by the variance instead of the scale":
            '''def coverage_radius(states, dataset, scale):
    diff = (states[:, None, :] - dataset[None, :, :]) / scale**2
    return np.sqrt((diff**2).sum(-1)).min(axis=1)
''',
        "[axis] min over the data before the norm, coordinate by coordinate":
            '''def coverage_radius(states, dataset, scale):
    diff = np.abs(states[:, None, :] - dataset[None, :, :]) / scale
    return np.sqrt((diff.min(axis=1) ** 2).sum(-1))
''',
        "[mean-vs-sum] mean of the squared coordinates instead of their sum":
            '''def coverage_radius(states, dataset, scale):
    diff = (states[:, None, :] - dataset[None, :, :]) / scale
    return np.sqrt((diff**2).mean(-1)).min(axis=1)
''',
        "[heterogeneous-batch] one nearest distance for the whole batch":
            '''def coverage_radius(states, dataset, scale):
    diff = (states[:, None, :] - dataset[None, :, :]) / scale
    d = np.sqrt((diff**2).sum(-1))
    return np.full(len(states), d.min())
''',
        "[dtype] the result buffer takes the inputs' dtype (integers truncate)":
            '''def coverage_radius(states, dataset, scale):
    out = np.zeros_like(states[:, 0])
    for i in range(len(states)):
        out[i] = np.sqrt((((dataset - states[i]) / scale) ** 2).sum(1)).min()
    return out
''',
        "[off-by-one] the loop over the data skips its last row":
            '''def coverage_radius(states, dataset, scale):
    out = []
    for s in states:
        best = np.inf
        for j in range(len(dataset) - 1):
            best = min(best, np.sqrt(np.sum(((s - dataset[j]) / scale) ** 2)))
        out.append(best)
    return np.array(out)
''',
        "[shape] keeps a column: (M, 1) instead of (M,)":
            '''def coverage_radius(states, dataset, scale):
    diff = (states[:, None, :] - dataset[None, :, :]) / scale
    return np.sqrt((diff**2).sum(-1)).min(axis=1, keepdims=True)
''',
    },
}
