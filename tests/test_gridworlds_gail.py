"""The two-corridor grid of question 3 and its left-biased expert."""

import numpy as np
import pytest

from ilcourse import theory
from ilcourse.envs.dp import optimal_policy
from ilcourse.envs.gridworlds_gail import (
    GOAL,
    START,
    cell,
    corridor_masks,
    left_biased_expert,
    two_corridor_grid,
)
from ilcourse.envs.tabular import ACTIONS


def success(mdp, pi):
    return float(theory.state_distributions(mdp, pi)[-1] @ mdp.success)


def test_both_corridors_are_equally_good_and_the_expert_goes_left():
    grid = two_corridor_grid(slip=0.0)
    expert = left_biased_expert(grid)
    assert ACTIONS[expert.actions[cell(START)]] == "left"
    mirrored = left_biased_expert(grid, preference=(1, 2, 0, 3))  # right first
    assert ACTIONS[mirrored.actions[cell(START)]] == "right"
    # same return either way: the bias costs nothing in the open grid
    assert abs(theory.expected_cost(grid, expert) - theory.expected_cost(grid, mirrored)) < 1e-12
    assert success(grid, expert) == 1.0 and grid.success[cell(GOAL)]


def test_blocking_the_left_breaks_the_habit_not_the_task():
    grid_open, grid_blocked = two_corridor_grid(), two_corridor_grid("left")
    expert = left_biased_expert(grid_open)
    assert success(grid_open, expert) > 0.99 and success(grid_blocked, expert) < 0.05
    pi_rl = optimal_policy(grid_blocked)[0]
    assert success(grid_blocked, pi_rl) > 0.99
    rho = theory.state_distributions(grid_blocked, pi_rl).sum(0)
    masks = corridor_masks()
    assert rho[masks["right"]].sum() > 10 * rho[masks["left"]].sum()
    # only the dynamics differ
    assert np.array_equal(grid_open.cost, grid_blocked.cost)
    assert not np.array_equal(grid_open.P, grid_blocked.P)


def test_bad_side():
    with pytest.raises(ValueError, match="blocked_side"):
        two_corridor_grid("up")
