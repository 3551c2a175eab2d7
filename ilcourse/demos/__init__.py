"""``ilcourse demo``: the course's key effects, one command each, for a live lecture.

One module a demo; importing this package registers them all in ``DEMOS`` (see
``ilcourse.demos.registry``). Adding a demo: a new module with ``def my_demo(args, progress) ->
Result`` registered by ``@demo("name", help=..., notebook=..., knobs=[...])``, imported below.
"""

# Importing a demo module registers it; the order here is the order of `ilcourse demo --list`.
from ilcourse.demos import (  # noqa: F401  (imported for their registration)
    bc_drift,
    coverage,
    dagger_reacher,
    exposure_bias,
    gail_steer,
    irl_reward,
    multimodal,
    t2_vs_t,
)
from ilcourse.demos.registry import DEMOS, Demo, Result, demo

__all__ = ["DEMOS", "Demo", "Result", "demo"]
