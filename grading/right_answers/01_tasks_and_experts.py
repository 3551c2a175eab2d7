"""Correct answers to notebook 01's exercise, written differently from the solution (contract point 1)."""

_HEAD = '''def forward_state_distributions(P, mu0, pi, T):
    # d[t, s] = Pr(s_t = s) under pi, for t = 0 .. T-1
'''

ANSWER_FUNCTIONS = {"forward_recursion": ["ilcourse.theory:state_distributions"]}

RIGHT_ANSWERS = {
    "forward_recursion": {
        "explicit triple loop over s, a, s' (law of total probability term by term)": _HEAD + '''\
    S, A = len(mu0), len(pi[0])
    d = [[float(x) for x in mu0]]
    for t in range(1, T):
        nxt = [0.0] * S
        for s in range(S):
            for a in range(A):
                for s2 in range(S):
                    nxt[s2] += d[-1][s] * pi[s][a] * P[s][a][s2]
        d.append(nxt)
    return np.array(d)''',
        "the state-to-state matrix M = sum_a pi P, rows as d_t @ M, in float32 torch": _HEAD + '''\
    import torch
    P_t = torch.as_tensor(np.asarray(P), dtype=torch.float32)
    pi_t = torch.as_tensor(np.asarray(pi), dtype=torch.float32)
    M = (pi_t[:, :, None] * P_t).sum(dim=1)          # M[s, s'] = Pr(s_{t+1} = s' | s_t = s)
    rows = [torch.as_tensor(np.asarray(mu0), dtype=torch.float32)]
    while len(rows) < T:
        rows.append(rows[-1] @ M)
    return torch.stack(rows)''',
    },
}
