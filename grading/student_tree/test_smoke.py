"""`make test`: does the course package work on this machine? (a minute at most)

Run as `python tests/test_smoke.py` (or with pytest).

Each test runs one thing every notebook relies on: the package imports, an environment steps,
an expert acts, a small policy trains, and the grader that `grader.check` uses is installed.
"""

import importlib.util
from pathlib import Path

import numpy as np

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"


def test_the_package_imports_and_seeds():
    import ilcourse

    first = ilcourse.seed_everything(0).normal(size=3)
    again = ilcourse.seed_everything(0).normal(size=3)
    assert np.array_equal(first, again), "same seed, same numbers"


def test_an_environment_steps_and_its_expert_acts():
    from ilcourse.envs.pushbox import PushBoxEnv
    from ilcourse.experts import expert_for

    env = PushBoxEnv()
    obs, _ = env.reset(seed=0)
    expert = expert_for(env)
    action = expert(obs)
    assert env.action_space.contains(np.asarray(action, dtype=env.action_space.dtype))
    obs, reward, terminated, truncated, _ = env.step(action)
    assert np.isfinite(obs).all() and np.isfinite(reward)


def test_a_small_policy_trains():
    import torch

    from ilcourse.policies import DeterministicPolicy

    torch.manual_seed(0)
    policy = DeterministicPolicy(obs_dim=2, act_dim=1, hidden=(16,))
    obs = torch.randn(64, 2)
    acts = obs.sum(dim=1, keepdim=True)
    optimiser = torch.optim.Adam(policy.parameters(), lr=1e-2)
    first = policy.loss(obs, acts).item()
    for _ in range(200):
        optimiser.zero_grad()
        loss = policy.loss(obs, acts)
        loss.backward()
        optimiser.step()
    assert loss.item() < first / 4, f"the loss went from {first:.3f} to {loss.item():.3f}"


def test_the_grader_is_installed_and_the_notebooks_are_here():
    assert importlib.util.find_spec("otter") is not None, (
        "otter-grader is missing: run `make setup` (grader.check needs it)")
    assert sorted(NOTEBOOKS.glob("*.ipynb")), f"no notebooks in {NOTEBOOKS}"


if __name__ == "__main__":
    import sys
    import traceback

    failed = 0
    for name, test in [(n, f) for n, f in sorted(globals().items()) if n.startswith("test_")]:
        try:
            test()
            print(f"ok      {name}")
        except Exception:  # noqa: BLE001 - report every failing check, then exit 1
            failed += 1
            print(f"FAILED  {name}\n{traceback.format_exc()}")
    print(f"make test: {failed} failed" if failed else "make test: the course package works")
    sys.exit(1 if failed else 0)
