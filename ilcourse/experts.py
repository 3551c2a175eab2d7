"""One door to every task's scripted expert: ``pi_expert = expert_for(env)``.

An expert is a plain callable ``observation -> action`` (a ``Policy``) that can be asked at ANY
state, including states the expert itself would never visit. DAgger depends on that: it labels
the learner's own states with ``pi_expert(s)``.

Each task knows its own expert: ``env.make_expert(**kwargs)`` (``PushBoxEnv`` returns a
``PushBoxExpert``, ``ReacherEnv`` a ``ReacherExpert``, ``SteerEnv`` a ``SteerExpert``, a
``TabularMDP`` the optimal policy of ``ilcourse.envs.dp``). This module only unwraps the env and
asks it, so a new task needs no line here.
"""

from __future__ import annotations

from ilcourse.data import Policy


def expert_for(env, **kwargs) -> Policy:
    """Return the scripted expert for ``env`` (a Gymnasium env, wrapped or not, or a TabularMDP).

    Keyword arguments go to the task's ``make_expert`` (for example ``side='left'`` on PushBox
    with an obstacle). The expert reads the task's parameters (goal, obstacle, horizon)
    from ``env`` once, so make it after ``env`` is built; it needs no further access to
    the simulator state beyond the observation.
    """
    base = getattr(env, "unwrapped", env)
    make_expert = getattr(base, "make_expert", None)
    if not callable(make_expert):
        raise TypeError(
            "env must be an ilcourse task (an env with a make_expert() method, such as PushBoxEnv "
            f"or a TabularMDP; wrapped or not), got {type(base).__module__}.{type(base).__name__}"
        )
    return make_expert(**kwargs)
