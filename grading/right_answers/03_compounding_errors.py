"""Correct answers to notebook 03's exercise, written differently from the solution (contract point 1)."""

_HEAD = '''def recoverability_u(P, C, T, expert):
    # u = max_{t, s, a} Q^{pi*}_t(s, a) - Q^{pi*}_t(s, pi*(s)) of the finite-horizon MDP
    # (P[s, a, s'], C[s, a], T actions) and the expert pi*(s) = expert[s]
'''

ANSWER_FUNCTIONS = {
    "recoverability_u": ["ilcourse.theory:recoverability", "ilcourse.theory:policy_q"],
}

RIGHT_ANSWERS = {
    "recoverability_u": {
        "explicit loops over states and actions, float32": _HEAD + '''\
    P, C = np.asarray(P, dtype=np.float32), np.asarray(C, dtype=np.float32)
    S, A = C.shape
    V_next = np.zeros(S, dtype=np.float32)          # nothing is paid after the last action
    u = np.float32(0.0)
    for t in range(T - 1, -1, -1):
        Q = np.zeros((S, A), dtype=np.float32)
        for s in range(S):
            for a in range(A):
                Q[s, a] = C[s, a] + sum(P[s, a, s2] * V_next[s2] for s2 in range(S))
        V_next = np.array([Q[s, expert[s]] for s in range(S)], dtype=np.float32)
        for s in range(S):
            u = max(u, max(Q[s, a] - V_next[s] for a in range(A)))
    return float(u)''',
        "whole (T, S, A) table with einsum and one max at the end, in torch": _HEAD + '''\
    import torch
    P, C = torch.as_tensor(P, dtype=torch.float64), torch.as_tensor(C, dtype=torch.float64)
    expert = torch.as_tensor(np.asarray(expert), dtype=torch.long)
    S, A = C.shape
    Q = torch.zeros(T, S, A, dtype=torch.float64)
    V = torch.zeros(T + 1, S, dtype=torch.float64)   # V[T] = 0
    for t in reversed(range(T)):
        Q[t] = C + torch.einsum("sab,b->sa", P, V[t + 1])
        V[t] = Q[t].gather(1, expert[:, None]).squeeze(1)
    return (Q - V[:T, :, None]).max().item()''',
        "one-hot expert, V through a policy-weighted sum, regret as an advantage": _HEAD + '''\
    S, A = np.shape(C)
    onehot = np.eye(A)[np.asarray(expert)]         # pi*(a | s)
    V = np.zeros(S)
    advantages = []
    for _ in range(T):
        Q = np.asarray(C, dtype=float) + np.tensordot(P, V, axes=([2], [0]))
        V = (onehot * Q).sum(axis=1)
        advantages.append(Q - V[:, None])          # A_t(s, a) = Q_t(s, a) - V_t(s)
    return float(np.max(advantages))''',
    },
}
