"""The native vector environment of ParachuteGlide-v0: N parachutes in one batched physics call."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from .presets import preset_config
from ._task import N_OBS, REASONS, TIME_LIMIT, GlideTask, make_config, observation_bounds
from .._validate import whole_number


class ParachuteGlideVectorEnv(VectorEnv):
    """N copies of :class:`parachute_env.envs.ParachuteGlideEnv` stepped in one batched call.

    Same observation, action, reward, termination and ``info`` semantics as the single env (its
    docstring is the reference), with autoreset mode NEXT_STEP: the step after an episode ends
    returns the new episode's first observation, reward 0 and ``terminated = truncated = False``.
    Truncation happens here, after ``max_episode_steps`` steps (default 400).

    Seeding: ``reset(seed=s)`` gives sub-env i its own generator seeded with ``s + i`` (a list of
    seeds sets each one), so sub-env i replays exactly the single env reset with ``seed=s + i``,
    episode after episode. ``reset(options=...)`` applies the single env's options
    (``theta0``, ``wind``, ``target``) to every sub-env, or to those of ``options["reset_mask"]``.

    Per-episode ``info`` entries follow Gymnasium's vector convention: arrays over the envs, with a
    boolean ``"_key"`` mask saying which envs carry the key this step. ``termination_reason`` is an
    object array of strings.

    >>> import gymnasium as gym, parachute_env
    >>> envs = gym.make_vec("ParachuteGlide-v0", num_envs=4, vectorization_mode="vector_entry_point")
    >>> obs, infos = envs.reset(seed=0)
    >>> obs, rewards, terminated, truncated, infos = envs.step(np.zeros((4, 2), np.float32))
    """

    metadata = {"render_modes": [], "render_fps": 30, "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, render_mode: str | None = None, config: dict | None = None,
                 preset: str | None = None, **overrides: Any):
        whole_number("num_envs", num_envs, 1)
        if render_mode is not None:
            raise ValueError("the vector env does not render; render a single ParachuteGlide-v0 instead")
        self.num_envs = int(num_envs)
        self.render_mode = None
        self.preset = preset
        self.config = make_config(preset_config(preset, config), **overrides)
        self.max_episode_steps = self.config["max_episode_steps"]
        self._task = GlideTask(self.config, self.num_envs)
        low, high = observation_bounds(self.config)
        self.single_observation_space = spaces.Box(low, high, shape=(N_OBS,), dtype=np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._rngs: list[np.random.Generator] | None = None
        self._steps = np.zeros(self.num_envs, dtype=np.int64)
        self._prev_done = np.zeros(self.num_envs, dtype=bool)

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict | None = None):
        is_int = isinstance(seed, (int, np.integer)) and not isinstance(seed, bool)
        super().reset(seed=int(seed) if is_int else None)
        if seed is None:
            seeds = [None] * self.num_envs
        elif is_int:
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"reset(seed=...) needs {self.num_envs} seeds, got {len(seeds)}")
        if self._rngs is None:
            self._rngs = [seeding.np_random(s)[0] for s in seeds]
        else:
            self._rngs = [seeding.np_random(s)[0] if s is not None else g for s, g in zip(seeds, self._rngs)]
        options = dict(options or {})
        mask = np.asarray(options.pop("reset_mask", np.ones(self.num_envs, dtype=bool)), dtype=bool)
        if mask.shape != (self.num_envs,):
            raise ValueError(f"options['reset_mask'] must have shape ({self.num_envs},), got {mask.shape}")
        idx = np.flatnonzero(mask)
        self._task.reset(idx, [self._rngs[i] for i in idx], [options] * idx.size)
        self._steps[idx] = 0
        self._prev_done[idx] = False
        return self._task.observe(), {"distance": self._task.dist.copy(), "_distance": np.ones(self.num_envs, bool)}

    def step(self, actions):
        if self._rngs is None:
            raise RuntimeError("step() called before reset()")
        actions = np.asarray(actions, dtype=np.float64)
        if actions.shape != (self.num_envs, 2):
            raise ValueError(f"actions must have shape ({self.num_envs}, 2), got {actions.shape}")
        restart = self._prev_done.copy()
        # Parachutes about to be restarted are stepped with the rest (their results are discarded):
        # one batched call for all is cheaper than splitting the batch.
        res = self._task.step(np.where(restart[:, None], 0.0, actions))
        self._steps += 1
        terminated = res.terminated & ~restart
        truncated = ~terminated & ~restart & (self._steps >= self.max_episode_steps)
        ended = terminated | truncated
        rewards = np.where(restart, 0.0, res.reward)
        for i in np.flatnonzero(truncated):
            rewards[i] += self._task.time_limit_reward(i)
        infos: dict[str, Any] = {}
        if ended.any():
            idx = np.flatnonzero(ended)
            rows = [self._task.end_info(i, int(res.reason[i]) if terminated[i] else TIME_LIMIT) for i in idx]
            for key in rows[0]:
                values = [r[key] for r in rows]
                if key == "termination_reason":
                    arr = np.full(self.num_envs, None, dtype=object)
                elif key == "landing_point":
                    arr = np.zeros((self.num_envs, 2))
                else:
                    arr = np.zeros(self.num_envs)
                for i, v in zip(idx, values):
                    arr[i] = v
                infos[key] = arr
                infos["_" + key] = ended.copy()
        if restart.any():
            idx = np.flatnonzero(restart)
            self._task.reset(idx, [self._rngs[i] for i in idx], [None] * idx.size)
            self._steps[idx] = 0
        infos["distance"] = self._task.dist.copy()
        infos["_distance"] = np.ones(self.num_envs, dtype=bool)
        self._prev_done = ended
        obs = self._task.observe() if restart.any() else res.obs
        return obs, rewards, terminated, truncated, infos


__all__ = ["ParachuteGlideVectorEnv", "REASONS"]
