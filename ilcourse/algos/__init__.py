"""One algorithm a file, each a function with keyword arguments returning ``(policy, history)``.

- ``bc``: behaviour cloning (MSE, Gaussian NLL, cross-entropy, mixture); ``ensemble``: many BC
  networks trained in one batched pass; ``chunking``: BC on action chunks (ACT-style);
  ``mixture_chunks``: a mixture density network over action chunks (02b); ``flow_matching``: a
  conditional flow-matching policy over action chunks (02b's going further).
- ``dagger``: DAgger with its beta schedules; ``hg_dagger``: human-gated DAgger; ``dart``:
  noise injection during demonstration (DART).
- ``maxent_irl``, ``bayesian_irl`` (tabular, exact) and their shared ``irl_common``; ``airl``.
- ``ppo``: the RL step of ``gail`` (adversarial imitation, continuous and tabular).
- ``sequence``: the SFT sequence model; ``rlhf``: reward models and KL-regularised optimisation.
"""
