"""One algorithm a file, each a function with keyword arguments returning ``(policy, history)``.

The naming rule: every algorithm module's entry point is ``train``, and a variant of it is
``train_<what>`` (``bayesian_irl.train_chains``, ``ensemble.train_conditions``,
``rlhf.train_reward_model``, ``sequence.train_dagger``). The module names the algorithm, so a
caller writes ``dagger.train(env, pi_expert)``, ``maxent_irl.train(mdp, demos)``; each name has
one import path (no aliases, no re-exports).

- ``bc``: behaviour cloning (MSE, Gaussian NLL, cross-entropy, mixture); ``ensemble``: many BC
  networks trained in one batched pass; ``chunking``: BC on action chunks (ACT-style);
  ``mixture_chunks``: a mixture density network over action chunks (02b); ``flow_matching``: a
  conditional flow-matching policy over action chunks (02b's going further).
- ``dagger``: DAgger (its beta schedules are ``ilcourse.utils``'); ``hg_dagger``: human-gated
  DAgger; ``dart``: noise injection during demonstration (DART).
- ``maxent_irl``, ``bayesian_irl`` (tabular, exact) and their shared ``irl_common``; ``airl``
  (tabular, exact).
- ``ppo``: the RL step of ``gail`` (adversarial imitation, continuous); ``tabular_gail``: GAIL's
  game solved exactly on a tabular MDP.
- ``sequence``: the SFT sequence model (``train`` by teacher forcing, ``train_bc`` and
  ``train_dagger`` on the running-sum task); ``rlhf``: reward models and KL-regularised
  optimisation.
"""
