"""Correct answers to notebook 05's exercise, each written differently from the solution
(format: /work/exercise_spec.md point 1). Every one must pass every test of the exercise."""

ANSWER_FUNCTIONS = {
    "maxent_gradient": [
        # the backward pass (soft value iteration, finite horizon)
        "ilcourse.algos.maxent_irl:soft_backward_pass",
        "ilcourse.envs.dp:soft_optimal_policy",
        # the forward pass and the feature expectations it gives
        "ilcourse.algos.maxent_irl:forward_pass",
        "ilcourse.theory:occupancy_features",
        "ilcourse.theory:state_distributions",
        "ilcourse.theory:feature_expectations",
        "ilcourse.theory:policy_occupancy",
        # the gradient itself
        "ilcourse.algos.maxent_irl:gradient",
    ],
}

RIGHT_ANSWERS = {
    "maxent_gradient": {
        "scipy's logsumexp, P flattened to (S A, S), the occupancy rho[t] stored":
            '''def maxent_gradient(P, mu0, phi, theta, mu_expert, horizon):
    """grad_theta L = mu_expert - E_theta[sum_{t<T} phi(s_t)], with r(s) = phi(s) . theta."""
    from scipy.special import logsumexp
    S, A, _ = P.shape
    P_flat = P.reshape(S * A, S)
    r = np.repeat((phi @ theta)[:, None], A, axis=1)       # r(s, a)
    V_next = np.zeros(S)
    policies = []
    for _ in range(horizon):                                # t = T-1, ..., 0
        Q = r + (P_flat @ V_next).reshape(S, A)
        V_next = logsumexp(Q, axis=1)
        policies.append(np.exp(Q - V_next[:, None]))
    policies.reverse()                                      # policies[t] = pi_t
    rho = np.zeros((horizon, S, A))
    d = np.array(mu0, dtype=np.float64)
    for t in range(horizon):
        rho[t] = d[:, None] * policies[t]
        d = rho[t].reshape(S * A) @ P_flat
    return np.asarray(mu_expert, dtype=np.float64) - np.einsum("tsa,sk->k", rho, phi)''',
        "plain loops over s, a, s' with a max-shifted log-sum-exp":
            '''def maxent_gradient(P, mu0, phi, theta, mu_expert, horizon):
    """grad_theta L = mu_expert - E_theta[sum_{t<T} phi(s_t)], with r(s) = phi(s) . theta."""
    import math
    S, A, _ = P.shape
    k = phi.shape[1]
    r = [sum(phi[s, j] * theta[j] for j in range(k)) for s in range(S)]
    V = [0.0] * S                                           # V_T
    pi = [None] * horizon
    for t in range(horizon - 1, -1, -1):
        Q = [[r[s] + sum(P[s, a, s2] * V[s2] for s2 in range(S)) for a in range(A)] for s in range(S)]
        V = [max(q) + math.log(sum(math.exp(x - max(q)) for x in q)) for q in Q]
        pi[t] = [[math.exp(Q[s][a] - V[s]) for a in range(A)] for s in range(S)]
    d = [float(x) for x in mu0]
    counts = [0.0] * k
    for t in range(horizon):
        for j in range(k):
            counts[j] += sum(d[s] * phi[s, j] for s in range(S))
        d = [sum(d[s] * pi[t][s][a] * P[s, a, s2] for s in range(S) for a in range(A)) for s2 in range(S)]
    return np.array([mu_expert[j] - counts[j] for j in range(k)])''',
        "the policy as a shifted softmax, the state distributions as a (T, S) table":
            '''def maxent_gradient(P, mu0, phi, theta, mu_expert, horizon):
    """grad_theta L = mu_expert - E_theta[sum_{t<T} phi(s_t)], with r(s) = phi(s) . theta."""
    S, A, _ = P.shape
    r = phi @ theta
    V = np.zeros((horizon + 1, S))
    pi = np.zeros((horizon, S, A))
    for t in range(horizon - 1, -1, -1):
        Q = r[:, None] + np.tensordot(P, V[t + 1], axes=([2], [0]))
        m = Q.max(axis=1, keepdims=True)
        w = np.exp(Q - m)
        pi[t] = w / w.sum(axis=1, keepdims=True)             # softmax: the same as exp(Q - V_t)
        V[t] = (m[:, 0] + np.log(w.sum(axis=1)))
    d = np.zeros((horizon, S))
    d[0] = mu0
    for t in range(horizon - 1):
        d[t + 1] = np.einsum("s,sa,sap->p", d[t], pi[t], P)
    return mu_expert - d.sum(axis=0) @ phi''',
    },
}
