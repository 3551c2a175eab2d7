"""What does inverse RL's double loop cost?

1. MaxEnt IRL on a 10 x 10 gridworld (``sized_gridworld(10)``), from the exact occupancy of a
   soft-optimal expert: CPU seconds to converge (max |mu_E - mu(theta)| < 1e-6) on one core.
   The course's budget is 5 s.
2. The double loop as the grid grows (S = n^2 states, horizon 3n): outer iterations, inner
   solves (one backward + one forward pass each), their work (non-zeros of P touched, counted,
   not timed) and the CPU seconds, with the fitted exponents of "work ~ S^k". Features are one-hot
   (one reward per state, k = S), the setting where IRL has to learn a whole reward table; Adam's
   step is 0.1 here (the default 0.5 oscillates on the larger one-hot grids and needs ~10x more
   solves: the outer loop's count depends on the optimiser, the inner solve's work does not).

    .venv/bin/python benchmarks/bench_irl.py

Measured (2026-12-15, shared 2-core machine, CPU seconds of this process):

    MaxEnt IRL, 10x10 gridworld, 2 features: 145 iterations, converged, feature gap 5.9e-07, 0.21 s CPU

      grid     S    T  nnz(P)  solves         work  conv   CPU s
       5^2    25   15     324     192     1.87e+06  True    0.05
       8^2    64   24     912     171     7.49e+06  True    0.14
      12^2   144   36    2144     162      2.5e+07  True    0.58
      16^2   256   48    3888     166      6.2e+07  True    1.20
      20^2   400   60    6144     173     1.28e+08  True    3.63
      24^2   576   72    8912     174     2.23e+08  True    9.12
      solves ~ S^-0.03,  work ~ S^1.53,  seconds ~ S^1.62

So with Adam (step 0.1) the number of outer iterations hardly depends on S here, and the cost
is the inner solve's, 2 T nnz(P) ~ S^1.5 on these grids; on a continuous robot that inner solve
is a whole RL run.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core: before numpy is imported
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import time  # noqa: E402

import numpy as np  # noqa: E402

from ilcourse import theory  # noqa: E402
from ilcourse.algos import maxent_irl  # noqa: E402
from ilcourse.envs.dp import soft_optimal_policy  # noqa: E402
from ilcourse.envs.gridworlds import sized_gridworld  # noqa: E402

EXPERT_SCALE = 3.0  # the soft expert is soft-optimal for 3 * theta_true


def converge_10x10() -> dict:
    mdp = sized_gridworld(10)
    pi_E, _ = soft_optimal_policy(mdp, EXPERT_SCALE * mdp.features @ mdp.theta_true)
    t0 = time.process_time()
    _, pi, history = maxent_irl.train(mdp, expert_policy=pi_E)
    seconds = time.process_time() - t0
    gap = np.max(np.abs(theory.feature_expectations(mdp, pi) - theory.feature_expectations(mdp, pi_E)))
    return {"seconds": seconds, "iterations": len(history["theta"]), "converged": history["converged"],
            "feature_gap": gap}


def double_loop(sizes=(5, 8, 12, 16, 20, 24), tol: float = 1e-4, n_iters: int = 5000,
                lr: float = 0.1) -> list[dict]:
    rows = []
    for n in sizes:
        mdp = sized_gridworld(n)
        pi_E, _ = soft_optimal_policy(mdp, EXPERT_SCALE * mdp.features @ mdp.theta_true)
        t0 = time.process_time()
        _, _, history = maxent_irl.train(mdp, expert_policy=pi_E, features=np.eye(mdp.n_states),
                                         tol=tol, n_iters=n_iters, lr=lr)
        rows.append({"size": n, "S": mdp.n_states, "T": mdp.horizon, "nnz": int(np.count_nonzero(mdp.P)),
                     "solves": history["n_backward"][-1], "work": history["work"][-1],
                     "converged": history["converged"], "seconds": time.process_time() - t0})
    return rows


def main() -> None:
    r = converge_10x10()
    verdict = "within" if r["seconds"] <= 5 else "OVER"
    print(f"MaxEnt IRL, 10x10 gridworld, 2 features: {r['iterations']} iterations, "
          f"converged={r['converged']}, "
          f"feature gap {r['feature_gap']:.1e}, {r['seconds']:.2f} s CPU ({verdict} the 5 s budget)")

    rows = double_loop()
    print(f"\n{'grid':>6} {'S':>5} {'T':>4} {'nnz(P)':>7} {'solves':>7} {'work':>12} {'conv':>5} "
          f"{'CPU s':>7}")
    for row in rows:
        print(f"{row['size']:>4}^2 {row['S']:>5} {row['T']:>4} {row['nnz']:>7} {row['solves']:>7} "
              f"{row['work']:>12.3g} {row['converged']!s:>5} {row['seconds']:>7.2f}")
    S = np.array([row["S"] for row in rows])
    for key in ("solves", "work", "seconds"):
        k = theory.fit_exponent(S, np.array([row[key] for row in rows], dtype=float))
        print(f"{key:>8} ~ S^{k:.2f}")
    print("work per solve = 2 T nnz(P) ~ S^1.5 on these grids (T ~ sqrt(S), nnz ~ S); total work = that "
          "times the number of solves (its exponent is printed above).")


if __name__ == "__main__":
    main()
