"""ilcourse: small, readable imitation-learning code that goes with the course notebooks.

Importing the package registers the course's Gymnasium environments
(``ilcourse/PushBox-v0``, ``ilcourse/Reacher-v0``, ...).

The package is layered: a module imports only modules of its own layer or the layers below it,
never one above (``make lint`` checks it with import-linter; the contract is in pyproject.toml)::

    cli, __main__          the command line (``ilcourse demo ...``)
      ^
    viz                    plots (matplotlib), 3D replays (scene, replay), the live viewer (live)
      ^
    algos                  one algorithm a file; an algorithm imports only the one it extends
      ^                    (pyproject.toml's second contract lists every such edge: dagger, dart
                           and hg_dagger build on bc, hg_dagger on dagger, gail on ppo, rlhf on
                           sequence, chunking on ensemble, the two IRLs on irl_common)
    theory, stats,         exact analyses of tabular MDPs; statistics of covariate shift;
      diagnose             diagnosing a deployment gap
      ^
    policies               MLP policies (the tabular one, TabularPolicy, is in envs.tabular)
      ^
    evaluation             closed-loop success and return, intervals for seeds x episodes
      ^
    data, formats,         trajectories, transitions, rollout, files, dataset export; expert_for
      collect, experts
      ^
    envs                   the tasks (each with its expert and replay shapes), their exact DP (envs.dp)
      ^
    utils                  seeding, argument validators, beta schedules (imports nothing of ours)
"""

from ilcourse.utils import choose_mujoco_gl, seed_everything

choose_mujoco_gl()  # before anything imports mujoco: it reads MUJOCO_GL once

from ilcourse import envs as _envs  # noqa: E402, F401  (registers the Gymnasium ids)

__version__ = "0.1.0"
__all__ = ["seed_everything", "__version__"]
