"""The native vector environment of ParachuteGlide-v0: N parachutes in one batched physics call."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..rendering import GlideRenderer
from .glide import _numeric_flag, numeric_info
from .task import check_actions, check_seed, check_starts, N_OBS, REASONS, RUNNING, TIME_LIMIT, GlideTask, env_config, observation_bounds
from ..validate import whole_number


class ParachuteGlideVectorEnv(VectorEnv):
    """N copies of :class:`parachute_env.envs.ParachuteGlideEnv` stepped in one batched call.

    Same observation, action, reward, termination and ``info`` semantics as the single env (its
    docstring is the reference). Truncation happens here, after ``max_episode_steps`` steps: the
    smaller of ``config["max_episode_steps"]`` (default 400) and a ``max_episode_steps`` keyword
    (``gym.make_vec`` passes the registered 400, or its own ``max_episode_steps=N``).

    ``autoreset_mode`` (a ``gymnasium.vector.AutoresetMode`` or its value; also the instance's
    ``autoreset_mode`` attribute and ``metadata["autoreset_mode"]``) behaves as Gymnasium's
    ``SyncVectorEnv`` over single envs, which the tests check step for step:

    * NEXT_STEP (default): the step after an episode ends returns the new episode's first
      observation and info, reward 0 and ``terminated = truncated = False`` (its action unused).
    * SAME_STEP: the step that ends an episode returns the new episode's first observation and
      info; the last observation is in ``info["final_obs"]`` (an object array, None for the other
      sub-envs) and the last info in ``info["final_info"]`` (a vector info dict whose ``"_key"``
      masks select the sub-envs that ended), each with its ``"_final_obs"`` / ``"_final_info"`` mask.
    * DISABLED: no autoreset; stepping a sub-env whose episode ended raises ``RuntimeError``
      until it is reset with ``reset(options={"reset_mask": mask})``.

    Seeding: ``reset(seed=s)`` gives sub-env i its own generator seeded with ``s + i`` (a list of
    seeds sets each one), so sub-env i replays exactly the single env reset with ``seed=s + i``,
    episode after episode: its starts, its hidden parameters (``config["params_ranges"]``) and its
    sensor noise (``config["sensor_noise"]``), its wind's direction and its told forecast alike
    (``info["wind_forecast"]`` (N, 6), every info, with ``wind_forecast_error`` or
    ``wind_direction_range``); ``config["info_truth"]`` adds the truth (``true_params`` (N, 8),
    ``true_state`` (N, 11), ``true_obs`` (N, 14), ``true_wind`` (N, 6)) to every info. ``reset(options=...)`` applies the single env's options
    (``theta0``, ``wind``, ``target``) to every sub-env, or to those of ``options["reset_mask"]``
    (a bool array with at least one True). The first reset must start every sub-env (a partial
    mask then raises ``ValueError``), and so must the reset after one that raised; until a reset
    succeeds, ``step`` raises ``RuntimeError`` naming the failure. Autoresets never raise: a start
    the rules refuse is drawn again (see the single env's Starting State).

    ``info`` follows Gymnasium's vector convention: every key of the single env's info, every
    step, as an array over the sub-envs (``landing_point`` (N, 2), ``termination_reason`` an object
    array of strings, "" while flying, ``is_success`` bool), with a boolean ``"_key"`` mask saying
    which sub-envs carry it (all, after a step; the reset ones, after a reset). The end-of-episode
    values of sub-env i are those of the step where ``terminated[i] | truncated[i]`` (in
    SAME_STEP mode, in ``info["final_info"]``).

    >>> import gymnasium as gym, parachute_env
    >>> envs = gym.make_vec("ParachuteGlide-v0", num_envs=4, vectorization_mode="vector_entry_point")
    >>> obs, infos = envs.reset(seed=0)
    >>> obs, rewards, terminated, truncated, infos = envs.step(np.zeros((4, 2), np.float32))
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30, "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, render_mode: str | None = None, config: dict | None = None,
                 preset: str | None = None, autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
                 **overrides: Any):
        whole_number("num_envs", num_envs, 1)
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be 'rgb_array' (the first parachute's flight) or None, got "
                             f"{render_mode!r}; render a single ParachuteGlide-v0 for 'human'")
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            raise ValueError(f"autoreset_mode must be one of {[m for m in AutoresetMode]} (or their values "
                             f"{[m.value for m in AutoresetMode]}), got {autoreset_mode!r}") from None
        self.autoreset_mode = mode
        self.metadata = {**type(self).metadata, "autoreset_mode": mode}
        self.num_envs = int(num_envs)
        self.render_mode = render_mode
        self._renderer = None
        self._history: list[np.ndarray] = []  # sub-env 0's path since its episode started (rendering)
        self.preset = preset
        self.numeric_info = _numeric_flag(overrides.pop("numeric_info", False))
        limit = overrides.pop("max_episode_steps", None)
        self.config = env_config(type(self).__qualname__ + ".__init__", preset, config, overrides, limit)
        self.max_episode_steps = self.config["max_episode_steps"]
        self._task = GlideTask(self.config, self.num_envs)
        check_starts(self.config, type(self).__qualname__)
        low, high = observation_bounds(self.config)
        self.single_observation_space = spaces.Box(low, high, shape=(N_OBS,), dtype=np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._rngs: list[np.random.Generator] | None = None
        self._steps = np.zeros(self.num_envs, dtype=np.int64)
        self._prev_done = np.zeros(self.num_envs, dtype=bool)
        # Sub-envs without a valid episode: never started, or their last reset raised (the cause kept).
        self._unstarted = np.ones(self.num_envs, dtype=bool)
        self._reset_error: str | None = None
        self._running = np.full(self.num_envs, RUNNING, dtype=np.int64)

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict | None = None):
        is_int = isinstance(seed, (int, np.integer)) and not isinstance(seed, bool)
        options = dict(options or {})
        mask = np.asarray(options.pop("reset_mask", np.ones(self.num_envs, dtype=bool)))
        if mask.shape != (self.num_envs,) or mask.dtype != np.bool_:
            raise ValueError(f"options['reset_mask'] must be a bool array of shape ({self.num_envs},), "
                             f"got {mask.dtype} {mask.shape}")
        if not mask.any():
            raise ValueError("options['reset_mask'] must select at least one sub-env")
        left = self._unstarted & ~mask
        if left.any():
            what = "were never started" if self._reset_error is None else f"lost their episode to a failed reset ({self._reset_error})"
            raise ValueError(f"options['reset_mask'] leaves out sub-envs {np.flatnonzero(left).tolist()}, which "
                             f"{what}: reset them too (the first reset starts every sub-env)")
        for s_ in (seed if isinstance(seed, (list, tuple)) else [seed]):
            check_seed("reset(seed=...)", s_)
        if seed is None:
            seeds = [None] * self.num_envs
        elif is_int:
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"reset(seed=...) needs {self.num_envs} seeds, got {len(seeds)}")
        super().reset(seed=int(seed) if is_int else None)
        if self._rngs is None:
            self._rngs = [seeding.np_random(s)[0] for s in seeds]
        else:
            self._rngs = [seeding.np_random(s)[0] if s is not None else g for s, g in zip(seeds, self._rngs)]
        idx = np.flatnonzero(mask)
        self._start(idx, options)
        info = self._task.batch_info(self._running)
        return self._task.observe(), self._with_masks(info, mask)

    def _start(self, idx: np.ndarray, options: dict | None) -> None:
        """Start sub-envs ``idx`` anew; if that raises, they stay unstarted and step() refuses."""
        self._unstarted[idx] = True
        try:
            self._task.reset(idx, [self._rngs[i] for i in idx], [options or None] * idx.size)
        except Exception as err:
            self._reset_error = f"{type(err).__name__}: {err}"
            raise
        self._unstarted[idx] = False
        if not self._unstarted.any():
            self._reset_error = None
        if self.render_mode is not None and idx.size and idx[0] == 0:
            self._history = [self._task.X[0].copy()]
        self._steps[idx] = 0
        self._prev_done[idx] = False

    def _with_masks(self, info: dict, mask: np.ndarray) -> dict:
        out: dict[str, Any] = {}
        for key, value in info.items():
            out[key] = value
            out["_" + key] = mask.copy()
        return numeric_info(out) if self.numeric_info else out

    def step(self, actions):
        if self._rngs is None:
            raise RuntimeError("step() called before reset()")
        if self._unstarted.any():
            raise RuntimeError(f"step() after a reset() that failed ({self._reset_error}): sub-envs "
                               f"{np.flatnonzero(self._unstarted).tolist()} have no episode; call reset() again")
        mode = self.autoreset_mode
        if mode == AutoresetMode.DISABLED and self._prev_done.any():
            raise RuntimeError(f"sub-envs {np.flatnonzero(self._prev_done).tolist()} ended their episodes and "
                               "autoreset_mode is DISABLED: reset them (reset(options={'reset_mask': ...})) "
                               "before stepping")
        actions = check_actions(actions, (self.num_envs, 2), "actions")
        restart = self._prev_done.copy() if mode == AutoresetMode.NEXT_STEP else np.zeros(self.num_envs, bool)
        # Parachutes about to be restarted are stepped with the rest (their results are discarded):
        # one batched call for all is cheaper than splitting the batch.
        res = self._task.step(np.where(restart[:, None], 0.0, actions))
        self._steps += 1
        if self.render_mode is not None:
            self._history.append(self._task.X[0].copy())
        terminated = res.terminated & ~restart
        truncated = ~terminated & ~restart & (self._steps >= self.max_episode_steps)
        ended = terminated | truncated
        rewards = np.where(restart, 0.0, res.reward)
        for i in np.flatnonzero(truncated):
            rewards[i] += self._task.time_limit_reward(i)
        reasons = np.where(terminated, res.reason, np.where(truncated, TIME_LIMIT, RUNNING))
        infos: dict[str, Any]
        if mode == AutoresetMode.SAME_STEP and ended.any():
            idx = np.flatnonzero(ended)
            final_obs = np.full(self.num_envs, None, dtype=object)
            for i in idx:
                final_obs[i] = res.obs[i]
            final_info = self._task.batch_info(reasons)
            for key, value in final_info.items():  # Gymnasium leaves the other sub-envs' entries empty
                blank = None if value.dtype == object else 0
                value[~ended] = blank
            self._start(idx, None)
            infos = self._with_masks(self._task.batch_info(self._running), np.ones(self.num_envs, bool))
            infos.update({"final_obs": final_obs, "_final_obs": ended.copy(),
                          "final_info": self._with_masks(final_info, ended), "_final_info": ended.copy()})
            self._prev_done[:] = False
            return self._task.observe(), rewards, terminated, truncated, infos
        if restart.any():
            self._start(np.flatnonzero(restart), None)
        infos = self._with_masks(self._task.batch_info(reasons), np.ones(self.num_envs, bool))
        self._prev_done = ended
        obs = self._task.observe() if restart.any() else res.obs
        return obs, rewards, terminated, truncated, infos

    # -- what a scorer reads (agents.evaluation.evaluate): the episode's truth, never a controller's input --
    @property
    def targets(self) -> np.ndarray:
        """Each parachute's target (n, 2), as drawn at its last reset (a copy)."""
        return self._task.target.copy()

    @property
    def winds(self) -> list:
        """Each parachute's wind, as drawn at its last reset (the objects)."""
        return list(self._task.winds)

    @property
    def probe_targets(self) -> bool:
        """With ``target_reachable``, whether a reset moves its target to where the guidance law
        lands (one descent per reset); a scorer that reads only each parachute's first episode
        turns it off after the first reset."""
        return self._task.probe_targets

    @probe_targets.setter
    def probe_targets(self, on: bool) -> None:
        self._task.probe_targets = bool(on)

    def render(self):
        """With ``render_mode="rgb_array"``: the frame of the first parachute (sub-env 0), its flight
        since its episode started, as the single env draws it ((480, 960, 3) uint8); None without
        a render mode. Gymnasium's and SB3's video recorders read it (SB3's through
        :class:`agents.vec_adapter.NativeVecEnvAdapter`)."""
        if self.render_mode is None:
            return None
        if not self._history:
            raise RuntimeError("render() called before reset()")
        if self._renderer is None:
            self._renderer = GlideRenderer(self.config, fps=self.metadata["render_fps"])
        return self._renderer.draw(np.array(self._history), self._task.target[0], self._task.winds[0],
                                   float(self._task.T[0]))

    def close_extras(self, **kwargs):
        self._renderer = None

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_renderer"] = None
        return state


__all__ = ["ParachuteGlideVectorEnv", "REASONS"]
