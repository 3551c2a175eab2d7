"""Plausible wrong answers to notebook 01's exercise (format: grading/README.md Part 1).

Each is the complete solution cell as a student might write it; each description starts with its
class of mistake (the exercise contract, point 6).
"""

_HEAD = '''def forward_state_distributions(P, mu0, pi, T):
    # d[t, s] = Pr(s_t = s) under pi, for t = 0 .. T-1
'''

WRONG_ANSWERS = {
    "forward_recursion": {
        "[package-call] builds a TabularMDP and asks ilcourse.theory": _HEAD + '''\
    from ilcourse import theory
    from ilcourse.envs.tabular import TabularMDP
    return theory.state_distributions(TabularMDP(P, np.zeros(P.shape[:2]), mu0, T), pi)''',
        "[off-by-one] row 0 is already the distribution after the first action": _HEAD + '''\
    d = np.zeros((T, len(mu0)))
    current = np.asarray(mu0, dtype=float)
    for t in range(T):
        current = np.einsum("s,sa,sap->p", current, pi, P)
        d[t] = current
    return d''',
        "[axis] the state-to-state matrix applied from the wrong side (sums over the next state)":
            _HEAD + '''\
    M = np.einsum("sa,sap->sp", pi, P)          # M[s, s'] = Pr(s' | s)
    d = np.zeros((T, len(mu0)))
    d[0] = mu0
    for t in range(T - 1):
        d[t + 1] = M @ d[t]
    return d''',
        "[mean-vs-sum] averages over states and actions instead of summing the joint probability":
            _HEAD + '''\
    S, A = pi.shape
    d = np.zeros((T, S))
    d[0] = mu0
    for t in range(T - 1):
        joint = d[t][:, None, None] * pi[:, :, None] * P       # Pr(s_t = s, a_t = a, s_{t+1} = s')
        d[t + 1] = joint.mean(axis=(0, 1))
    return d''',
        "[missing-term] the policy left out: every action taken with equal probability": _HEAD + '''\
    d = np.zeros((T, len(mu0)))
    d[0] = mu0
    for t in range(T - 1):
        d[t + 1] = d[t] @ P.mean(axis=1)
    return d''',
        "[convention] pi read as deterministic: only its most probable action is followed": _HEAD + '''\
    S = len(mu0)
    greedy = pi.argmax(axis=1)
    d = np.zeros((T, S))
    d[0] = mu0
    for t in range(T - 1):
        d[t + 1] = d[t] @ P[np.arange(S), greedy]
    return d''',
        "[formula] the action weighted by the policy at the NEXT state": _HEAD + '''\
    d = np.zeros((T, len(mu0)))
    d[0] = mu0
    for t in range(T - 1):
        d[t + 1] = np.einsum("s,sap,pa->p", d[t], P, pi)
    return d''',
        "[shape] returns the (S, T) transpose, one column per step": _HEAD + '''\
    rows = [np.asarray(mu0, dtype=float)]
    for t in range(T - 1):
        rows.append(np.einsum("s,sa,sap->p", rows[-1], pi, P))
    return np.stack(rows, axis=1)''',
        "[dtype] the table takes mu0's dtype: an integer start distribution truncates every row": _HEAD + '''\
    d = np.zeros((T, len(mu0)), dtype=np.asarray(mu0).dtype)
    d[0] = mu0
    for t in range(T - 1):
        d[t + 1] = np.einsum("s,sa,sap->p", d[t], pi, P)
    return d''',
    },
}
