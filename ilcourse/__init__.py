"""ilcourse: small, readable imitation-learning code that goes with the course notebooks.

Importing the package registers the course's Gymnasium environments
(``ilcourse/PushBox-v0`` and ``ilcourse/Reacher-v0``).
"""

from ilcourse import envs as _envs  # noqa: F401  (registers the Gymnasium ids)
from ilcourse.utils import seed_everything

__version__ = "0.1.0"
__all__ = ["seed_everything", "__version__"]
