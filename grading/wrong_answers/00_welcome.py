"""Plausible wrong answers to notebook 00's exercise (format: grading/README.md Part 1).

Each is the complete solution cell as a student might write it; each description starts with its
class of mistake (the exercise contract, point 6).
"""

_HEAD = '''def train_linear_bc(obs, acts, n_steps=500, lr=0.1):
    # gradient descent on L_BC(W, b) = (1/N) sum_i ||a_i - (s_i W + b)||^2, from W = 0, b = 0
'''

WRONG_ANSWERS = {
    "train_linear_bc": {
        "[package-call] lets ilcourse's bc.train fit a network without hidden layers": _HEAD + '''\
    from ilcourse.algos import bc
    from ilcourse.data import Transitions
    policy, _ = bc.train(Transitions(obs, acts), hidden=(), n_epochs=n_steps, lr=lr, val_fraction=0.0)
    layer = policy.net[-1]
    return layer.weight.detach().numpy().T, layer.bias.detach().numpy()''',
        "[mean-vs-sum] the gradient of the summed loss (no 1/N)": _HEAD + '''\
    W, b = np.zeros((obs.shape[1], acts.shape[1])), np.zeros(acts.shape[1])
    for _ in range(n_steps):
        residual = obs @ W + b - acts
        W, b = W - lr * 2.0 * obs.T @ residual, b - lr * 2.0 * residual.sum(axis=0)
    return W, b''',
        "[convention] the gradient of (1/2N) sum ||.||^2: the factor 2 of L_BC dropped": _HEAD + '''\
    N = len(obs)
    W, b = np.zeros((obs.shape[1], acts.shape[1])), np.zeros(acts.shape[1])
    for _ in range(n_steps):
        residual = obs @ W + b - acts
        W, b = W - lr / N * obs.T @ residual, b - lr / N * residual.sum(axis=0)
    return W, b''',
        "[sign] residual a - pi(s) with a minus step: gradient ascent": _HEAD + '''\
    N = len(obs)
    W, b = np.zeros((obs.shape[1], acts.shape[1])), np.zeros(acts.shape[1])
    for _ in range(n_steps):
        residual = acts - (obs @ W + b)
        W, b = W - lr * 2.0 / N * obs.T @ residual, b - lr * 2.0 / N * residual.sum(axis=0)
    return W, b''',
        "[axis] the bias gradient sums over every axis, mixing the action dimensions": _HEAD + '''\
    N = len(obs)
    W, b = np.zeros((obs.shape[1], acts.shape[1])), np.zeros(acts.shape[1])
    for _ in range(n_steps):
        residual = obs @ W + b - acts
        W, b = W - lr * 2.0 / N * obs.T @ residual, b - lr * 2.0 / N * residual.sum()
    return W, b''',
        "[missing-term] the bias is never updated": _HEAD + '''\
    N = len(obs)
    W, b = np.zeros((obs.shape[1], acts.shape[1])), np.zeros(acts.shape[1])
    for _ in range(n_steps):
        residual = obs @ W + b - acts
        W = W - lr * 2.0 / N * obs.T @ residual
    return W, b''',
        "[off-by-one] one step fewer than n_steps (range(1, n_steps))": _HEAD + '''\
    N = len(obs)
    W, b = np.zeros((obs.shape[1], acts.shape[1])), np.zeros(acts.shape[1])
    for _ in range(1, n_steps):
        residual = obs @ W + b - acts
        W, b = W - lr * 2.0 / N * obs.T @ residual, b - lr * 2.0 / N * residual.sum(axis=0)
    return W, b''',
        "[formula] the bias left out of the prediction inside the gradient": _HEAD + '''\
    N = len(obs)
    W, b = np.zeros((obs.shape[1], acts.shape[1])), np.zeros(acts.shape[1])
    for _ in range(n_steps):
        residual = obs @ W - acts
        W, b = W - lr * 2.0 / N * obs.T @ residual, b - lr * 2.0 / N * residual.sum(axis=0)
    return W, b''',
        "[shape] W stored as (act_dim, obs_dim), pi(s) = W s, returned so": _HEAD + '''\
    N = len(obs)
    W, b = np.zeros((acts.shape[1], obs.shape[1])), np.zeros(acts.shape[1])
    for _ in range(n_steps):
        residual = obs @ W.T + b - acts
        W, b = W - lr * 2.0 / N * residual.T @ obs, b - lr * 2.0 / N * residual.sum(axis=0)
    return W, b''',
        "[dtype] parameters created with the data's dtype and updated in place: integer data breaks it":
            _HEAD + '''\
    N = len(obs)
    W = np.zeros((obs.shape[1], acts.shape[1]), dtype=obs.dtype)
    b = np.zeros(acts.shape[1], dtype=acts.dtype)
    for _ in range(n_steps):
        residual = obs @ W + b - acts
        W -= (lr * 2.0 / N * obs.T @ residual).astype(W.dtype)
        b -= (lr * 2.0 / N * residual.sum(axis=0)).astype(b.dtype)
    return W, b''',
    },
}
