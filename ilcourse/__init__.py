"""ilcourse: small, readable imitation-learning code that goes with the course notebooks.

Importing the package registers the course's Gymnasium environments
(``ilcourse/PushBox-v0`` and ``ilcourse/Reacher-v0``).
"""

from ilcourse.utils import choose_mujoco_gl, seed_everything

choose_mujoco_gl()  # before anything imports mujoco: it reads MUJOCO_GL once

from ilcourse import envs as _envs  # noqa: E402, F401  (registers the Gymnasium ids)

__version__ = "0.1.0"
__all__ = ["seed_everything", "__version__"]
