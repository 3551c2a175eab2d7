"""Correct answers to notebook 00's exercise, written differently from the solution (contract point 1)."""

_HEAD = '''def train_linear_bc(obs, acts, n_steps=500, lr=0.1):
    # gradient descent on L_BC(W, b) = (1/N) sum_i ||a_i - (s_i W + b)||^2, from W = 0, b = 0
'''

ANSWER_FUNCTIONS = {"train_linear_bc": ["ilcourse.algos.bc:train"]}

RIGHT_ANSWERS = {
    "train_linear_bc": {
        "W and b stacked into one matrix on [s, 1], float32": _HEAD + '''\
    X = np.column_stack([obs, np.ones(len(obs))]).astype(np.float32)
    A = np.asarray(acts, dtype=np.float32)
    theta = np.zeros((X.shape[1], A.shape[1]), dtype=np.float32)       # rows: W, then b
    for _ in range(n_steps):
        theta = theta - np.float32(lr) * (2.0 / len(X)) * X.T @ (X @ theta - A)
    return theta[:-1], theta[-1]''',
        "gradients accumulated sample by sample in a loop": _HEAD + '''\
    N, n_in = np.shape(obs)
    n_out = np.shape(acts)[1]
    W, b = np.zeros((n_in, n_out)), np.zeros(n_out)
    for _ in range(n_steps):
        grad_W, grad_b = np.zeros_like(W), np.zeros_like(b)
        for s, a in zip(np.asarray(obs, dtype=float), np.asarray(acts, dtype=float)):
            err = s @ W + b - a                     # d||a - pi(s)||^2 / d pi(s) = 2 err
            grad_W += 2.0 * np.outer(s, err) / N
            grad_b += 2.0 * err / N
        W, b = W - lr * grad_W, b - lr * grad_b
    return W, b''',
        "torch tensors, gradients written by hand (no autograd)": _HEAD + '''\
    import torch
    S = torch.as_tensor(np.asarray(obs), dtype=torch.float64)
    A = torch.as_tensor(np.asarray(acts), dtype=torch.float64)
    W = torch.zeros(S.shape[1], A.shape[1], dtype=torch.float64)
    b = torch.zeros(A.shape[1], dtype=torch.float64)
    for _ in range(n_steps):
        r = S @ W + b - A
        W, b = W - lr * 2 * S.T @ r / len(S), b - lr * 2 * r.mean(dim=0)
    return W.numpy(), b.numpy()''',
    },
}
