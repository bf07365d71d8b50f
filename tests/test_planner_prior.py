"""The planner seeded by a prior (agents.planner: ``prior``, ``first_candidates``, lean_planner)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import parachute_env  # noqa: F401  (registers the ids)
from agents.evaluation import evaluate
from agents.planner import LEAN_SEARCH, Planner, lean_planner, policy_prior
from agents.training import PLANNER_PRIORS, load_policy

GUSTY = "ParachuteGlideGusty-v0"
SEED = 62000  # test seeds apart from tuning (40000-, 45000-), reported (50000-) and training ones
N = 8


def _reach_offsets(n: int, seed: int) -> np.ndarray:
    """The aim offsets that land exactly on each Gusty target, from the env's own construction: a
    target is where the guidance, aimed at the drawn point, lands from the episode's start
    (``target_reachable``), so aiming at the drawn point, that is at target + (drawn - target),
    is a plan that lands on it."""
    kw = dict(num_envs=n, vectorization_mode="vector_entry_point")
    drawn = gym.make_vec(GUSTY, config={"target_reachable": False}, **kw)
    moved = gym.make_vec(GUSTY, **kw)
    drawn.reset(seed=seed), moved.reset(seed=seed)
    a, b = drawn.unwrapped._task, moved.unwrapped._task
    np.testing.assert_array_equal(a.X, b.X)  # the same starts and winds: only the targets moved
    assert not np.allclose(a.target, b.target)
    return a.target - b.target


def test_a_prior_that_knows_the_reaching_offset_lands_on_every_target():
    """A lean search (2 candidates, one iteration) from the offset that the env's reachability
    probe flew lands on the target to round-off: the prior's proposal is the first candidate, and
    in the true wind the rollout is the flight. From a zero proposal the same search misses."""
    star = _reach_offsets(N, SEED)
    assert np.abs(star).max() > 0.1  # the drawn points were not all reachable as they were

    def oracle(obs):
        # The N episodes decide together (true wind: no identifier columns); smaller calls come
        # from sub-envs that ended and restarted, whose new episodes are not counted.
        assert obs.shape[1] == 14
        return star if obs.shape[0] == N else np.zeros((obs.shape[0], 2))

    lean = dict(candidates=2, iterations=1, first_candidates=2, first_iterations=1, replan_every=4)
    ev = evaluate(Planner(prior=oracle, **lean), N, SEED, env_id=GUSTY)
    assert (ev.reason == "landed").all()
    assert ev.miss.max() < 1e-3
    blind = evaluate(Planner(prior=lambda obs: np.zeros((obs.shape[0], 2)), **lean), N, SEED, env_id=GUSTY)
    assert blind.miss.max() > 100 * max(ev.miss.max(), 1e-6)


@pytest.mark.slow
def test_lean_planner_on_the_student_meets_the_bar_the_student_misses():
    """The shipped prior (the Gusty DAgger student) alone lands a few tenths of an L off; the lean
    planner seeded by it, identifying the wind from its observations, lands under 0.1 L (median)
    with about LEAN_SEARCH's rollouts per decision."""
    folder = PLANNER_PRIORS[GUSTY]
    n, seed = 16, SEED + 100
    planner = lean_planner(folder)
    ev = evaluate(planner, n, seed, env_id=GUSTY)
    student = evaluate(load_policy(folder, env_id=GUSTY), n, seed, env_id=GUSTY)
    assert (ev.reason == "landed").all()
    assert np.median(ev.miss) < 0.1 < np.median(student.miss)
    per = planner.compute_per_decision()
    budget = LEAN_SEARCH["candidates"] * LEAN_SEARCH["iterations"]
    assert budget / 2 <= per["rollouts"] <= 2 * budget


def test_prior_and_first_search_refuse_bad_input():
    with pytest.raises(ValueError, match="first_candidates must be an integer >= 2"):
        Planner(first_candidates=1)
    with pytest.raises(TypeError, match="prior must be a callable"):
        Planner(prior=3.0)

    def student(obs):
        return np.zeros((obs.shape[0], 2))

    student.wind_features, student.scale = True, 20.0
    with pytest.raises(ValueError, match='use wind="identified", guidance_wind="identified"'):
        Planner(prior=student)
    with pytest.raises(ValueError, match="needs the attribute 'scale'"):
        lean_planner(lambda obs: obs[:, :2])
    with pytest.raises(ValueError, match="not a policy folder"):
        policy_prior("/nonexistent")
    envs = gym.make_vec("ParachuteGlide-v0", num_envs=2, vectorization_mode="vector_entry_point")
    obs, _ = envs.reset(seed=SEED)
    for bad, message in [(lambda o: np.zeros((1, 2)), r"shape \(2, 2\), got \(1, 2\)"),
                         (lambda o: np.full((2, 2), np.nan), "with non-finite values")]:
        with pytest.raises(ValueError, match=message):
            Planner(candidates=2, iterations=1, first_iterations=1, prior=bad).bind(envs)(obs)


def test_a_prior_without_wind_features_reads_the_env_observation_alone():
    """In wind="identified" mode the identifier's columns go to a prior that reads them only."""
    seen = []

    def felt(obs):
        seen.append(obs.shape[1])
        return np.zeros((obs.shape[0], 2))

    felt.wind_features, felt.scale = False, 20.0
    ev = evaluate(Planner(wind="identified", prior=felt, **LEAN_SEARCH), 2, SEED, env_id=GUSTY)
    assert (ev.reason == "landed").all() and set(seen) == {14}
    read = []

    def student(obs):
        read.append(obs.shape[1])
        return np.zeros((obs.shape[0], 2))

    student.wind_features, student.scale = True, 20.0
    evaluate(lean_planner(student), 2, SEED, env_id=GUSTY)
    assert set(read) == {17}


def test_a_parachute_that_was_not_active_at_its_start_still_gets_the_first_search(monkeypatch):
    """The first decision is the one without a plan: a parachute left out by ``active`` at age 0
    makes it at its next decision, with the first search's size, not the later one's."""
    calls = []
    real = Planner._decide

    def spy(self, rows, iterations, K):
        calls.append((tuple(rows.tolist()), K))
        return real(self, rows, iterations, K)

    monkeypatch.setattr(Planner, "_decide", spy)
    envs = gym.make_vec("ParachuteGlide-v0", num_envs=2, vectorization_mode="vector_entry_point")
    obs, _ = envs.reset(seed=SEED)
    planner = Planner(candidates=2, iterations=1, first_candidates=6, first_iterations=1, replan_every=4).bind(envs)
    for step in range(5):
        act = planner(obs, active=np.array([True, step > 0]))
        obs, *_ = envs.step(act)
    assert calls == [((0,), 6), ((1,), 6), ((0,), 2)]


def test_a_prior_on_other_guidance_gains_is_refused(tmp_path):
    # The planner's plans fly the default guidance: offsets learned on another law would be flown
    # on the wrong one, silently. A copy of the student, marked as correcting the turn-around law:
    import json
    import shutil

    folder = tmp_path / "student"
    shutil.copytree(PLANNER_PRIORS["ParachuteGlideGusty-v0"], folder)
    spec = json.loads((folder / "residual.json").read_text())
    (folder / "residual.json").write_text(json.dumps({**spec, "guidance_gains": {"k_turn": 0.2}}))
    with pytest.raises(ValueError, match=r"gains \{'k_turn': 0.2\}.*cannot seed them"):
        lean_planner(folder)
    with pytest.raises(ValueError, match="cannot seed them"):
        policy_prior(folder)
