"""Starts drawn ahead (GlideTask._look_ahead): a cache of the next episodes' starts, which leaves
every start, and every generator, as the resets without it leave them."""

import gymnasium as gym
import numpy as np
import pytest

import parachute_env  # noqa: F401  (registers the ids)
from parachute_env.envs import task as task_module


@pytest.fixture
def no_ahead(monkeypatch):
    """A context in which no GlideTask draws starts ahead."""
    init = task_module.GlideTask.__init__

    def plain(self, cfg, n):
        init(self, cfg, n)
        self._ahead = False

    def use():
        monkeypatch.setattr(task_module.GlideTask, "__init__", plain)

    return use


def _fly_single(env_id, config, steps, meddle=False):
    env = gym.make(env_id, config=config)
    rng = np.random.default_rng(5)
    obs, _ = env.reset(seed=9)
    seen, taken = [obs], 0
    for t in range(steps):
        obs, r, term, trunc, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        seen += [obs, np.float64(r)]
        if term or trunc:
            if meddle and t % 3 == 0:
                env.unwrapped.np_random.uniform()  # another user of the env's generator
            q = env.unwrapped._task._queue.get(0)
            taken += bool(q)
            obs, info = env.reset()
            seen += [obs, env.unwrapped._task.target[0].copy(), info.get("wind_forecast", np.zeros(6))]
    return seen, taken


@pytest.mark.parametrize("env_id, config, meddle", [
    ("ParachuteGlideField-v0", {}, False),
    ("ParachuteGlideField-v0", {}, True),
    ("ParachuteGlideGusty-v0", {}, False),
    ("ParachuteGlide-v0", {"wind_omega_range": (0.05, 0.6), "wind_direction_range": (0.0, 6.0)}, False)])
def test_single_env_starts_drawn_ahead_are_the_starts(env_id, config, meddle, no_ahead):
    ahead, taken = _fly_single(env_id, config, 2500, meddle)
    no_ahead()
    plain, none = _fly_single(env_id, config, 2500, meddle)
    assert none == 0 and taken >= 5  # the cache was used (and only where it was on)
    assert len(ahead) == len(plain)
    assert all(np.array_equal(a, b) for a, b in zip(ahead, plain))


def _fly_vector(env_id, n, steps, toggle_at=None):
    envs = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point")
    rng = np.random.default_rng(5)
    obs, _ = envs.reset(seed=3)
    seen = [obs]
    for t in range(steps):
        if t == toggle_at:
            envs.probe_targets = False
        obs, r, term, trunc, info = envs.step(rng.uniform(-1, 1, (n, 2)).astype(np.float32))
        seen += [obs, r, envs.targets, info["distance"]]
        if t == steps // 2:
            envs.reset(seed=[11 + i for i in range(n)])  # new generators: the starts drawn ahead are void
    return seen, sum(len(q) for q in envs.unwrapped._task._queue.values())


@pytest.mark.parametrize("env_id, n, toggle_at", [("ParachuteGlideField-v0", 24, None),
                                                  ("ParachuteGlideField-v0", 40, 300),
                                                  ("ParachuteGlideGusty-v0", 16, None)])
def test_vector_env_starts_drawn_ahead_are_the_starts(env_id, n, toggle_at, no_ahead):
    ahead, queued = _fly_vector(env_id, n, 500, toggle_at)
    no_ahead()
    plain, none = _fly_vector(env_id, n, 500, toggle_at)
    assert none == 0 and queued > 0
    assert len(ahead) == len(plain)
    assert all(np.array_equal(a, b) for a, b in zip(ahead, plain))


def test_the_starts_do_not_depend_on_the_thread_count():
    """The Field preset's vector env, its starts drawn ahead and its probes and steps on numba's
    pool: every flight is the same bit for bit with one thread as with all of them (blocks of
    lanes do not mix, whichever thread flies them)."""
    import numba

    threads = numba.get_num_threads()
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("numba has one thread")
    many, queued_many = _fly_vector("ParachuteGlideField-v0", 96, 300)  # 3 blocks: the parallel kernels
    numba.set_num_threads(1)
    try:
        one, queued_one = _fly_vector("ParachuteGlideField-v0", 96, 300)
    finally:
        numba.set_num_threads(threads)
    assert queued_many > 0 and queued_one > 0
    assert len(many) == len(one)
    assert all(np.array_equal(a, b) for a, b in zip(many, one))
