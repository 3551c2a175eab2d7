"""Plausible wrong answers to notebook 03's exercise (format: grading/README.md Part 1).

Each is the complete solution cell as a student might write it; each description starts with its
class of mistake (the exercise contract, point 6).
"""

_HEAD = '''def recoverability_u(P, C, T, expert):
    # u = max_{t, s, a} Q^{pi*}_t(s, a) - Q^{pi*}_t(s, pi*(s)) of the finite-horizon MDP
    # (P[s, a, s'], C[s, a], T actions) and the expert pi*(s) = expert[s]
'''

WRONG_ANSWERS = {
    "recoverability_u": {
        "[package-call] builds a TabularMDP and asks ilcourse.theory": _HEAD + '''\
    from ilcourse import theory
    from ilcourse.envs.tabular import TabularMDP
    S, A = C.shape
    mdp = TabularMDP(P, C, np.eye(S)[0], T)
    return theory.recoverability(mdp, pi_expert=np.eye(A)[expert])''',
        "[convention] acts optimally after the deviation (Q*, V* = min_a Q) instead of as the expert":
            _HEAD + '''\
    V = np.zeros(C.shape[0])
    u = 0.0
    for _t in range(T):
        Q = C + P @ V
        V = Q.min(axis=1)               # the best continuation, not the expert's
        u = max(u, float((Q - V[:, None]).max()))
    return u''',
        "[formula] regret against the stationary argmin_a Q_0(s, a), not the expert's action at each t":
            _HEAD + '''\
    S = C.shape[0]
    V = np.zeros(S)
    Qs = []
    for _t in range(T):
        Q = C + P @ V
        V = Q[np.arange(S), expert]
        Qs.insert(0, Q)                 # Qs[t] = Q_t
    best = Qs[0].argmin(axis=1)         # "the expert's action": the best one from the start
    return float(max((Q - Q[np.arange(S), best][:, None]).max() for Q in Qs))''',
        "[missing-term] no maximum over time: only the first step, Q_0 - V_0": _HEAD + '''\
    S = C.shape[0]
    V = np.zeros(S)
    for _t in range(T):
        Q = C + P @ V
        V = Q[np.arange(S), expert]
    return float((Q - V[:, None]).max())''',
        "[axis] the next-state expectation sums over the current state instead of the next": _HEAD + '''\
    S = C.shape[0]
    V = np.zeros(S)
    u = 0.0
    for _t in range(T):
        Q = C + np.einsum("sab,s->ba", P, V)    # should contract b (the next state) with V
        V = Q[np.arange(S), expert]
        u = max(u, float((Q - V[:, None]).max()))
    return u''',
        "[heterogeneous-batch] subtracts the largest value over all states, not each state's own":
            _HEAD + '''\
    S = C.shape[0]
    V = np.zeros(S)
    u = 0.0
    for _t in range(T):
        Q = C + P @ V
        V = Q[np.arange(S), expert]
        u = max(u, float(Q.max() - V.max()))
    return u''',
        "[off-by-one] one backup too many: T + 1 steps of cost-to-go": _HEAD + '''\
    S = C.shape[0]
    V = np.zeros(S)
    u = 0.0
    for _t in range(T + 1):
        Q = C + P @ V
        V = Q[np.arange(S), expert]
        u = max(u, float((Q - V[:, None]).max()))
    return u''',
        "[boundary] the loop stops before t = 0 (range(T - 1, 0, -1)): T = 1 gives 0": _HEAD + '''\
    S = C.shape[0]
    V = np.zeros(S)
    u = 0.0
    for _t in range(T - 1, 0, -1):
        Q = C + P @ V
        V = Q[np.arange(S), expert]
        u = max(u, float((Q - V[:, None]).max()))
    return u''',
        "[sign] the most a deviation can SAVE: V - Q instead of Q - V": _HEAD + '''\
    S = C.shape[0]
    V = np.zeros(S)
    u = 0.0
    for _t in range(T):
        Q = C + P @ V
        V = Q[np.arange(S), expert]
        u = max(u, float((V[:, None] - Q).max()))
    return u''',
        "[mean-vs-sum] averages V over next states instead of weighting by P": _HEAD + '''\
    S = C.shape[0]
    V = np.zeros(S)
    u = 0.0
    for _t in range(T):
        Q = C + (P * V).mean(axis=-1)
        V = Q[np.arange(S), expert]
        u = max(u, float((Q - V[:, None]).max()))
    return u''',
        "[shape] returns the largest gap of every step, an array of T values": _HEAD + '''\
    S = C.shape[0]
    V = np.zeros(S)
    gaps = []
    for _t in range(T):
        Q = C + P @ V
        V = Q[np.arange(S), expert]
        gaps.insert(0, (Q - V[:, None]).max())
    return np.array(gaps)''',
    },
}
