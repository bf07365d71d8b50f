"""Stable-Baselines3's ``VecEnv`` interface over a native Gymnasium ``VectorEnv``.

SB3 steps its own ``VecEnv`` type and cannot use a Gymnasium ``VectorEnv`` directly; wrapping the
single env in SB3's ``DummyVecEnv`` would step the parachutes one by one in Python. This adapter
keeps the batched physics (:class:`parachute_env.envs.ParachuteGlideVectorEnv`, one compiled call
for all parachutes) and translates the two contracts:

* Gymnasium's native env autoresets on the NEXT step; SB3 expects the SAME step: when an episode
  ends, ``step_wait`` returns the first observation of the next episode, the last one in
  ``infos[i]["terminal_observation"]``, and ``infos[i]["TimeLimit.truncated"]`` True when the end
  was a truncation. The adapter restarts the ended parachutes at once with
  ``reset(options={"reset_mask": ended})``, so no action is ever spent on a restart step.
* ``reset()`` returns observations only; seeds set with ``seed(s)`` (sub-env i gets s + i) and
  options set with ``set_options`` go to the next reset, as SB3 documents.

Every ``infos[i]`` carries the native env's info keys (``landing_point``, ``miss_distance``,
``termination_reason``, ``is_success``, ...; Gymnasium's ``"_key"`` masks decide which env gets a
key); where ``dones[i]`` they are the results of env i's episode (SB3 reads ``is_success``
there), otherwise its current values.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnv

from parachute_env.validate import whole_number

__all__ = ["NativeVecEnvAdapter", "SETTABLE"]


def _steps(name: str, value) -> int:
    return int(whole_number(name, value, 1))


#: What ``set_attr`` may change on the native vector env after it is built, with the check of the
#: value: ``max_episode_steps``, the step limit its next steps truncate at.
SETTABLE = {"max_episode_steps": _steps}


class NativeVecEnvAdapter(VecEnv):
    """SB3 ``VecEnv`` over a Gymnasium ``VectorEnv`` with autoreset mode NEXT_STEP.

    Parameters
    ----------
    venv : gymnasium.vector.VectorEnv
        For instance ``gym.make_vec("ParachuteGlide-v0", num_envs=64,
        vectorization_mode="vector_entry_point")``.

    >>> import gymnasium as gym, parachute_env
    >>> venv = gym.make_vec("ParachuteGlide-v0", num_envs=4, vectorization_mode="vector_entry_point")
    >>> env = NativeVecEnvAdapter(venv)
    >>> env.reset().shape
    (4, 14)
    """

    def __init__(self, venv):
        self.venv = venv
        base = venv.unwrapped if hasattr(venv, "unwrapped") else venv
        mode = base.metadata.get("autoreset_mode")
        if mode is not None and getattr(mode, "value", mode) != "NextStep":
            raise ValueError(f"the adapter needs a vector env with autoreset mode NEXT_STEP, got {mode!r}")
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
        self._actions: np.ndarray | None = None

    # --- the SB3 contract ------------------------------------------------------------------------

    def reset(self) -> np.ndarray:
        """Start every parachute, each with its own seed and options (``seed()``, ``set_options()``).
        The native env takes one options dict per call, so parachutes with options of their own
        are started again, re-seeded alike, with them: each start is what a single env reset with
        that seed and those options gives."""
        seeds = list(self._seeds) if any(s is not None for s in self._seeds) else None
        opts = [o or None for o in (self._options or [None] * self.num_envs)]
        common = opts[0] if all(o == opts[0] for o in opts) else None
        obs, info = self.venv.reset(seed=seeds, options=common)
        if common is None:
            groups: list[tuple[dict, np.ndarray]] = []
            for i, o in enumerate(opts):
                if o is None:
                    continue
                for g, members in groups:
                    if g == o:
                        members[i] = True
                        break
                else:
                    members = np.zeros(self.num_envs, dtype=bool)
                    members[i] = True
                    groups.append((o, members))
            for o, members in groups:
                again = None if seeds is None else [s if m else None for s, m in zip(seeds, members)]
                part, part_info = self.venv.reset(seed=again, options={**o, "reset_mask": members})
                obs = np.where(members[:, None], part, obs)
                for key, value in part_info.items():
                    if not key.startswith("_"):
                        info[key] = np.where(members if np.ndim(value) == 1 else members[:, None], value, info[key])
        self.reset_infos = self._rows(info)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_wait() without step_async()")
        obs, rewards, terminated, truncated, info = self.venv.step(self._actions)
        self._actions = None
        ended = np.asarray(terminated) | np.asarray(truncated)
        infos = self._rows(info, ended)
        if ended.any():
            for i in np.flatnonzero(ended):
                infos[i]["terminal_observation"] = obs[i].copy()
                infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            # SB3 restarts at once (same step): start the ended parachutes anew now.
            reset_obs, _ = self.venv.reset(options={"reset_mask": ended})
            obs = np.where(ended[:, None], reset_obs, obs)
        return obs, np.asarray(rewards, dtype=np.float32), ended, infos

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        value = getattr(self._base, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        """Set one of :data:`SETTABLE` (the native env is one object: for every sub-env at once);
        AttributeError for any other name, ValueError for a subset of the sub-envs."""
        if attr_name not in SETTABLE:
            raise AttributeError(f"set_attr({attr_name!r}): the native vector env takes only {sorted(SETTABLE)} after "
                                 "it is built (a config is fixed at construction: make a new env)")
        self._all(indices, "set_attr")
        setattr(self._base, attr_name, SETTABLE[attr_name](attr_name, value))

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        """Call the native vector env's public method ``method_name`` once (it is one object for
        every sub-env; its result is returned for each); AttributeError for a name it lacks,
        ValueError for a subset of the sub-envs."""
        method = getattr(self._base, method_name, None) if not method_name.startswith("_") else None
        if not callable(method):
            raise AttributeError(f"env_method({method_name!r}): the native vector env has no such method")
        self._all(indices, "env_method")
        result = method(*method_args, **method_kwargs)
        return [result for _ in range(self.num_envs)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self):
        """The native env's frame (``render_mode="rgb_array"``: the first parachute) as the one image
        SB3's ``render()`` tiles (``VecVideoRecorder`` records it)."""
        if self._base.render_mode != "rgb_array":
            raise ValueError("get_images() needs the native vector env made with render_mode='rgb_array'")
        return [self.venv.render()]

    # --- helpers ---------------------------------------------------------------------------------

    @property
    def _base(self):
        return self.venv.unwrapped if hasattr(self.venv, "unwrapped") else self.venv

    def _all(self, indices, what: str) -> None:
        if indices is not None and sorted(self._get_indices(indices)) != list(range(self.num_envs)):
            raise ValueError(f"{what}: the native vector env is one object for all {self.num_envs} sub-envs; "
                             f"indices {indices} cannot be set apart")

    def _get_indices(self, indices):
        if indices is None:
            return range(self.num_envs)
        if isinstance(indices, int):
            return [indices]
        return indices

    def _rows(self, info: dict, full: np.ndarray | None = None) -> list[dict]:
        """A Gymnasium vector info dict split into one dict per env (a key goes to the envs whose
        "_key" mask is set). With ``full`` (a bool mask), only those envs get every key and the
        others only "distance": SB3 reads an env's info when its episode ends, and splitting every
        key for every env on every step would cost more than the batched physics step itself."""
        rows = [{} for _ in range(self.num_envs)]
        for key, value in info.items():
            if key.startswith("_"):
                continue
            mask = info.get("_" + key)
            mask = np.ones(self.num_envs, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
            if full is not None and key != "distance":
                mask = mask & full
            for i in np.flatnonzero(mask):
                rows[i][key] = value[i]
        return rows
