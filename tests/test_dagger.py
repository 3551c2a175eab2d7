import numpy as np
import pytest
from line_env import Line, line_expert

from ilcourse import evaluation, theory, utils
from ilcourse.algos import dagger as dg
from ilcourse.algos import hg_dagger as hg
from ilcourse.data import Transitions, rollout

expert = line_expert


FAST_BC = {"n_epochs": 20, "hidden": (16,), "lr": 1e-2, "val_fraction": 0.0}


@pytest.mark.parametrize("bad, error", [(-0.1, ValueError), (1.5, ValueError), (float("nan"), ValueError),
                                        ("half", TypeError), (True, TypeError)])
def test_beta_outside_unit_interval_is_an_error(bad, error):
    with pytest.raises(error, match=r"beta must be a number in \[0, 1\], got"):
        utils.constant_beta(bad)
    with pytest.raises(error, match=r"beta must be a number in \[0, 1\], got"):
        dg.MixturePolicy(expert, expert, bad)
    if not isinstance(bad, str):  # a string is a schedule's name (see the errors test)
        with pytest.raises(error, match=r"beta must be a number in \[0, 1\], got"):
            dg.train(Line(), expert, n_rounds=1, beta=bad, eval_episodes=0)


def test_schedule_returning_bad_beta_names_the_round():
    with pytest.raises(ValueError, match=r"beta_2 must be a number in \[0, 1\], got 2.0"):
        dg.train(Line(), expert, n_rounds=2, episodes_per_round=1, beta=lambda n: float(n),
                 bc_kwargs=FAST_BC, eval_episodes=0)


def test_with_beta_one_the_rollouts_are_the_experts():
    learner = lambda obs: np.array([0.7])  # noqa: E731  (a learner that is always wrong)
    pi_mix = dg.MixturePolicy(expert, learner, beta=1.0, seed=0)
    mixed = rollout(Line(), pi_mix, n_episodes=3, seed=5)
    pure = rollout(Line(), expert, n_episodes=3, seed=5)
    assert all(np.array_equal(a.acts, b.acts) for a, b in zip(mixed, pure))
    # and in a batch, with no learner at all (round 1 of DAgger without demonstrations)
    batch = np.linspace(-1, 1, 8)[:, None]
    np.testing.assert_allclose(dg.MixturePolicy(expert, None, 1.0)(batch), expert(batch))


def test_mixture_coin_is_per_step_with_frequency_beta():
    learner = lambda obs: np.array([0.7])  # noqa: E731
    pi_mix = dg.MixturePolicy(expert, learner, beta=0.3, seed=1)
    trajs = rollout(Line(), pi_mix, n_episodes=100, seed=0)
    by_learner = np.concatenate([t.acts[:, 0] == 0.7 for t in trajs])
    assert abs((1 - by_learner.mean()) - 0.3) < 0.05  # the expert acted on ~30 % of the steps
    assert np.mean([np.all(t.acts == 0.7) for t in trajs]) < 0.2  # coins mix within episodes
    # batched: one coin per row, the learner called once on the rows it acts on
    calls = []

    class BatchLearner:
        accepts_batch = True

        def __call__(self, obs):
            calls.append(len(obs))
            return np.full((len(obs), 1), 0.7)

    acts = dg.MixturePolicy(expert, BatchLearner(), beta=0.5, seed=0)(np.zeros((1000, 1)))
    assert acts.shape == (1000, 1) and len(calls) == 1
    assert calls[0] == np.sum(acts[:, 0] == 0.7) and abs(calls[0] / 1000 - 0.5) < 0.05


def test_aggregation_keeps_every_labelled_pair():
    demos = Transitions.from_trajectories(rollout(Line(), expert, 2, seed=99))
    policy, h = dg.train(Line(), expert, n_rounds=3, episodes_per_round=2, beta="linear",
                         initial_data=demos, bc_kwargs=FAST_BC, eval_episodes=2)
    data = h["data"]
    assert len(data) == len(demos) + sum(h["new_labels"]) == h["labels"][-1]
    np.testing.assert_array_equal(data.obs[: len(demos)], demos.obs)  # nothing discarded
    np.testing.assert_allclose(data.acts, expert(data.obs))  # every label is the expert's
    assert h["new_labels"] == [20, 20, 20]
    assert h["beta"] == [1.0, 0.5, 0.0]


def test_dagger_beats_bc_on_the_cliff_chain_exactly():
    """Recoverable cliff: BC never saw the ditch, so it stays there; DAgger labels the ditch."""
    from ilcourse.envs.dp import optimal_expert
    from ilcourse.envs.tabular import cliff_chain

    eps = 1e-3
    J_bc, J_dagger = [], []
    for T in (25, 50, 100, 200):
        mdp = cliff_chain(horizon=T, recoverable=True, depth=8)
        pi_expert = optimal_expert(mdp)
        _, h_bc = theory.tabular_dagger(mdp, pi_expert, eps, n_rounds=1)
        _, h = theory.tabular_dagger(mdp, pi_expert, eps, n_rounds=3)
        J_bc.append(h_bc["J"][-1])
        J_dagger.append(h["J"][-1])
        assert h["known_states"][-1] == mdp.n_states > h_bc["known_states"][-1]
        assert h["J"][-1] <= theory.dagger_bound(T, eps, u=theory.recoverability(mdp)) + 1e-12
        assert h_bc["J"][0] <= theory.bc_bound(T, eps) + 1e-12
    assert all(b > 3 * d for b, d in zip(J_bc[1:], J_dagger[1:]))
    T = np.array([25, 50, 100, 200])
    assert theory.fit_exponent(T, J_bc) > 1.8
    assert theory.fit_exponent(T, J_dagger) < 1.25


def test_dagger_argument_errors():
    with pytest.raises(ValueError, match="n_rounds must be an int >= 1, got 0"):
        dg.train(Line(), expert, n_rounds=0)
    with pytest.raises(ValueError, match="episodes_per_round must be an int >= 1, got -1"):
        dg.train(Line(), expert, episodes_per_round=-1)
    with pytest.raises(TypeError, match=r"n_rounds must be an int >= 1, got float \(2.0\)"):
        dg.train(Line(), expert, n_rounds=2.0)
    with pytest.raises(ValueError, match="beta must be one of"):
        dg.train(Line(), expert, beta="cosine")
    with pytest.raises(ValueError, match="beta_1 must be 1 when initial_data is None"):
        dg.train(Line(), expert, beta=0.5, n_rounds=1, eval_episodes=0)
    with pytest.raises(ValueError, match="n_decay must be an int >= 1, got 0"):
        utils.linear_beta(0)
    with pytest.raises(TypeError):  # keyword-only: no positional n_rounds
        dg.train(Line(), expert, 3)


def test_simulated_human_reacts_delay_steps_late_even_to_a_short_spike():
    obs = np.array([0.0])  # the expert says 0 here
    spike = [np.array([1.0])] + [np.array([0.0])] * 6  # one risky step, then calm
    for delay in (0, 1, 3):
        human = hg.SimulatedHuman(expert, threshold=0.5, release=0.1, release_steps=2, delay=delay)
        control = [human.gate(obs, a) for a in spike]
        # takes over `delay` steps after the spike (a true reaction time, not a spike filter) ...
        assert control.index(True) == delay
        # ... and hands back after release_steps calm steps, also perceived `delay` steps late
        assert control[delay: delay + 3] == [True, True, False]
        assert human.expert_queries == len(spike)  # the gate asked the expert at every step
    with pytest.raises(ValueError, match="threshold must be a finite number > 0, got 0"):
        hg.SimulatedHuman(expert, threshold=0)
    with pytest.raises(ValueError, match="delay must be an int >= 0, got -1"):
        hg.SimulatedHuman(expert, delay=-1)
    with pytest.raises(ValueError, match="noise must be a finite number >= 0, got -0.5"):
        hg.SimulatedHuman(expert, noise=-0.5)
    with pytest.raises(ValueError, match=r"release must be a number in \[0, threshold=0.5\], got 0.7"):
        hg.SimulatedHuman(expert, threshold=0.5, release=0.7)


def test_noisy_operator_labels_are_zero_mean_where_the_expert_saturates():
    saturated = lambda obs: np.array([1.0])  # noqa: E731  (an expert at its motor limit)
    human = hg.SimulatedHuman(saturated, noise=0.5, seed=0)
    labels = np.array([human.act(np.array([0.0]))[0] for _ in range(4000)])
    assert abs(labels.mean() - 1.0) < 3 * 0.5 / np.sqrt(4000)  # no clipping bias at the limit
    assert abs(labels.std() - 0.5) < 0.03 and (labels > 1.0).mean() > 0.4
    assert human.expert_queries == 4000
    quiet = hg.SimulatedHuman(saturated, noise=0.0)
    assert quiet.act(np.array([0.0]))[0] == 1.0


def test_hg_dagger_adds_only_intervention_segments_and_counts_the_gate():
    demos = Transitions.from_trajectories(rollout(Line(), expert, 1, seed=7))
    human = hg.SimulatedHuman(expert, threshold=0.2, release_steps=1)

    def learner(obs):  # right near the goal, wrong (pushes right) far from it
        return expert(obs) if abs(obs[0]) < 0.5 else np.array([1.0])

    trajs, masks = hg.hg_rollout(Line(), learner, human, n_episodes=6, seed=0)
    for t, m in zip(trajs, masks):
        # the human's steps carry the expert's action; the learner's are the learner's own
        np.testing.assert_allclose(t.acts[m], expert(t.obs[:-1][m]))
        np.testing.assert_allclose(t.acts[~m], [learner(s) for s in t.obs[:-1][~m]])
    all_steps = np.concatenate(masks)
    assert all_steps.any() and not all_steps.all()  # the human stepped in, then handed back
    assert human.expert_queries == len(all_steps)  # one judgement per step, driving or not

    policy, h = hg.train(Line(), human, demos, n_rounds=2, episodes_per_round=2,
                         bc_kwargs=FAST_BC, eval_episodes=2)
    data = h["data"]
    assert len(data) == len(demos) + sum(h["new_labels"]) == h["labels"][-1]
    np.testing.assert_allclose(data.acts, expert(data.obs))  # only human (expert) labels added
    # effort: the demonstrations' labels + every step of the 2 x 2 episodes of 10 steps
    assert h["expert_queries"] == [len(demos) + 20, len(demos) + 40]
    assert h["expert_queries"][-1] > h["labels"][-1] or h["human_fraction"] == [1.0, 1.0]
    # the rounds' episodes and masks are kept: D's new rows are exactly their human-driven steps
    assert [len(r) for r in h["trajectories"]] == [2, 2] == [len(r) for r in h["human_masks"]]
    kept = np.concatenate([t.obs[: len(t)][m] for r, ms in zip(h["trajectories"], h["human_masks"])
                           for t, m in zip(r, ms)])
    np.testing.assert_array_equal(kept, data.obs[len(demos):])
    assert [int(sum(m.sum() for m in ms)) for ms in h["human_masks"]] == h["new_labels"]
    with pytest.raises(TypeError, match="human must be a SimulatedHuman, got function"):
        hg.train(Line(), expert, demos)
    with pytest.raises(TypeError, match="initial_data must be Transitions"):
        hg.train(Line(), human, None)
    with pytest.raises(ValueError, match="initial_data must be non-empty"):
        hg.train(Line(), human, demos[[]])


def test_collect_max_steps_cuts_collection_but_not_evaluation():
    demos = Transitions.from_trajectories(rollout(Line(), expert, 1, seed=3))
    policy, h = dg.train(Line(), expert, n_rounds=3, episodes_per_round=2, beta="exponential",
                    initial_data=demos, bc_kwargs=FAST_BC, eval_episodes=2,
                    collect_max_steps=4)
    assert h["new_labels"] == [8, 8, 8]  # 2 episodes x 4 steps, not 2 x 10
    assert h["labels"][-1] == len(demos) + 24
    # the evaluation inside dagger is the full-horizon one (10 steps per episode)
    full = evaluation.evaluate(Line(), policy, range(10_000, 10_002), keep_trajectories=True)
    assert [len(t.acts) for t in full.trajectories] == [10, 10]
    assert h["return"][-1] == pytest.approx(full.mean_return, abs=1e-9)  # same episodes, same policy
    _, h_full = dg.train(Line(), expert, n_rounds=1, episodes_per_round=2, bc_kwargs=FAST_BC,
                         eval_episodes=0)
    assert h_full["new_labels"] == [20]  # default None: the env's own horizon, as before
    for bad, error in ((0, ValueError), (-3, ValueError), (2.5, TypeError), (True, TypeError)):
        with pytest.raises(error, match="collect_max_steps must be an int >= 1"):
            dg.train(Line(), expert, n_rounds=1, collect_max_steps=bad)


def test_warm_start_continues_one_network_with_the_demonstrations_normaliser():
    demos = Transitions.from_trajectories(rollout(Line(), expert, 3, seed=11))
    budget = {**FAST_BC, "n_steps": 5}
    policy, h = dg.train(Line(), expert, n_rounds=3, episodes_per_round=2, initial_data=demos,
                         bc_kwargs=budget, warm_start=True, eval_episodes=2)
    first, _ = dg.bc.train(demos, seed=0, **budget)  # pi_1, fitted on the demonstrations alone
    np.testing.assert_allclose(policy.obs_mean.numpy(), first.obs_mean.numpy())  # never refitted
    assert h["seconds"] == sorted(h["seconds"]) and h["seconds"][0] > 0
    cold, _ = dg.train(Line(), expert, n_rounds=3, episodes_per_round=2, initial_data=demos,
                       bc_kwargs=budget, warm_start=False, eval_episodes=0)
    assert not np.allclose(cold.obs_mean.numpy(), first.obs_mean.numpy())  # cold: fitted on all D


def test_mixture_gap_bound_is_exact_and_below_the_union_bound():
    assert dg.mixture_gap_bound(0.3, 0, 3) == 0.0
    assert np.isclose(dg.mixture_gap_bound(0.3, 1, 3), 0.6)
    assert np.isclose(dg.mixture_gap_bound(1.0, 7, 2), 2.0)
    b = utils.exponential_beta(0.5)
    assert dg.mixture_gap_bound(b, 100, 8) < np.mean([2 * min(1, 100 * b(n)) for n in range(1, 9)])
    for bad in [(0.5, -1, 3), (0.5, 3, 0), (1.5, 3, 3)]:
        with pytest.raises(ValueError):
            dg.mixture_gap_bound(*bad)
