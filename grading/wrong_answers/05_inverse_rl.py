"""Plausible wrong answers to notebook 05's exercise (format: grading/README.md Part 1).

Each description starts with the class of mistake it stands for."""

_HEAD = '''def maxent_gradient(P, mu0, phi, theta, mu_expert, horizon):
    S, A, _ = P.shape
    r = phi @ theta
'''


def _answer(backup="np.logaddexp.reduce(Q, axis=1)", q="r[:, None] + P @ V", v_init="np.zeros(S)",
            policy="pi[t]", steps="range(horizon)", step_d='np.einsum("s,sa,sap->p", d, pi[t], P)',
            ret="mu_expert - mu_model", mu_model_scale="", d_init="np.asarray(mu0, dtype=float)"):
    """A complete answer built from the solution's lines, with one of them changed."""
    return (_HEAD + f'''    V = {v_init}
    pi = np.zeros((horizon, S, A))
    for t in reversed(range(horizon)):
        Q = {q}
        V = {backup}
        pi[t] = np.exp(Q - V[..., None])
    d, mu_model = {d_init}, np.zeros(phi.shape[1])
    for t in {steps}:
        mu_model = mu_model + d @ phi
        d = {step_d.replace("pi[t]", policy)}
    mu_model = mu_model{mu_model_scale}
    return {ret}''')


WRONG_ANSWERS = {
    "maxent_gradient": {
        "[package-call] the package's two passes":
            '''def maxent_gradient(P, mu0, phi, theta, mu_expert, horizon):
    from ilcourse.algos import maxent_irl
    S, A, _ = P.shape
    P_flat = P.reshape(S * A, S)
    pi, _ = maxent_irl.soft_backward_pass(P_flat, phi @ theta, horizon)
    rho = maxent_irl.forward_pass(P_flat, mu0, pi)
    return mu_expert - np.einsum("tsa,sk->k", rho, phi)''',
        "[sign] the model's feature counts minus the expert's": _answer(ret="mu_model - mu_expert"),
        "[off-by-one] counts T + 1 states, the one after the last action too": _answer(
            steps="range(horizon + 1)", policy="pi[min(t, horizon - 1)]"),
        "[formula] a hard max in the backward pass (plain value iteration), soft-max policy":
            _answer(backup="Q.max(axis=1)").replace(
                "pi[t] = np.exp(Q - V[..., None])",
                "pi[t] = np.exp(Q - np.logaddexp.reduce(Q, axis=1)[:, None])"),
        "[stability] logsumexp as log(sum(exp(Q))): overflows for large rewards": _answer(
            backup="np.log(np.exp(Q).sum(axis=1))"),
        "[axis] the forward pass sums over the next state instead of the current one": _answer(
            step_d='np.einsum("s,sa,sap->s", d, pi[t], P)'),
        "[time-order] the policies used in the order the backward pass produced them": _answer(
            policy="pi[horizon - 1 - t]"),
        "[missing-term] the backward pass forgets the value of what comes next (myopic policy)": _answer(
            q="r[:, None] + 0 * (P @ V)"),
        "[convention] V_T = r: the state after the last action is rewarded too": _answer(v_init="r.copy()"),
        "[mean-vs-sum] the model's counts averaged over the T steps, the expert's summed": _answer(
            mu_model_scale=" / horizon"),
        "[shape] the start distribution as a row vector: a (1, k) gradient": _answer(
            d_init="np.asarray(mu0, dtype=float)[None, :]",
            step_d='np.einsum("ns,sa,sap->np", d, pi[t], P)'),
    },
}
