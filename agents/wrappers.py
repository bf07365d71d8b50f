"""Gymnasium wrappers that make the guidance baseline part of the action: the set-up the shipped
policies train with, usable from any RL library (Stable-Baselines3, rl-zoo3, torchrl, tianshou,
CleanRL-style loops).

:class:`ResidualGuidance` wraps a single ParachuteGlide env and :class:`ResidualGuidanceVector` its
native vector env. The agent's action ``a`` in [-1, 1]^2 becomes the env's action:

* mode ``"aim"`` (the shipped policies): the guidance law flown toward the target moved by
  ``scale * a`` L along the earth axes x1, y1 (a correction of its aim point);
* mode ``"action"``: ``clip(guidance(obs) + scale * a, -1, 1)`` (a correction of its moments).

A zero action flies the guidance baseline exactly, and a constant one is a calibration. The
observation, reward and ``info`` are the env's. With the landing objective of the shipped policies
(``config={"reward": "landing", "effort_cost": 0.001, "failure_penalty": 10.0}``, the env's own
reward mode; see the env's docstring) any client trains on the same objective:

>>> import gymnasium as gym, numpy as np, parachute_env
>>> from agents.wrappers import ResidualGuidance
>>> env = ResidualGuidance(gym.make("ParachuteGlideGusty-v0", config={"reward": "landing"}), scale=1.0)
>>> obs, info = env.reset(seed=0)
>>> obs, reward, terminated, truncated, info = env.step(np.zeros(2, np.float32))
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium.vector import VectorWrapper

from parachute_env._validate import finite_real
from parachute_env.envs._task import check_actions
from parachute_env.guidance import GuidanceController

__all__ = ["RESIDUAL_MODES", "ResidualGuidance", "ResidualGuidanceVector", "residual_action"]

RESIDUAL_MODES = ("action", "aim")


def residual_action(guidance, obs: np.ndarray, actions: np.ndarray, scale: float, mode: str) -> np.ndarray:
    """The env action of a residual policy whose own output is ``actions`` (one or a batch)."""
    a = np.asarray(actions, dtype=np.float64)
    if mode == "action":
        return np.clip(guidance(obs) + scale * a, -1.0, 1.0).astype(np.float32)
    if mode == "aim":
        o = np.array(obs, dtype=np.float64, copy=True)
        # obs[9:11] = payload - target: moving the target by +s a moves these by -s a.
        o[..., 9:11] -= scale * np.clip(a, -1.0, 1.0)
        return guidance(o)
    raise ValueError(f"residual mode must be one of {RESIDUAL_MODES}, got {mode!r}")


def _residual_step(wrapper, actions, shape: tuple, name: str):
    """Step ``wrapper.env`` with the env action of the agent's ``actions`` (single or vector)."""
    if wrapper._obs is None:
        raise RuntimeError("step() called before reset()")
    a = check_actions(actions, shape, name)
    out = wrapper.env.step(residual_action(wrapper.guidance, wrapper._obs, a, wrapper.scale, wrapper.mode))
    wrapper._obs = out[0]
    return out


def _check(scale, mode) -> float:
    if mode not in RESIDUAL_MODES:
        raise ValueError(f"residual mode must be one of {RESIDUAL_MODES}, got {mode!r}")
    return finite_real("scale", scale, positive=True)


class ResidualGuidance(gym.Wrapper):
    """The agent corrects the guidance baseline of a single ParachuteGlide env (see the module).

    Parameters
    ----------
    env : gymnasium.Env
        A ParachuteGlide env (any registered id), wrapped or not.
    scale : float
        L per unit action (mode "aim") or action units per unit action (mode "action").
    mode : str
        "aim" or "action".
    """

    def __init__(self, env: gym.Env, scale: float = 1.0, mode: str = "aim"):
        super().__init__(env)
        self.scale = _check(scale, mode)
        self.mode = mode
        self.guidance = GuidanceController(env.unwrapped.config)
        self._obs = None

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._obs = obs
        return obs, info

    def step(self, action):
        return _residual_step(self, action, (2,), "action")


class ResidualGuidanceVector(VectorWrapper):
    """:class:`ResidualGuidance` for the native vector env (or any Gymnasium vector env of a
    ParachuteGlide id). Under NEXT_STEP autoreset the action of a restart step is ignored by the
    env, whatever the guidance makes of it."""

    def __init__(self, env, scale: float = 1.0, mode: str = "aim"):
        super().__init__(env)
        self.scale = _check(scale, mode)
        self.mode = mode
        self.guidance = GuidanceController(env.unwrapped.config)
        self._obs = None

    @property
    def autoreset_mode(self):
        """The wrapped vector env's autoreset mode (``metadata["autoreset_mode"]``), as an attribute:
        torchrl's ``GymWrapper`` reads it there, and Gymnasium's ``VectorWrapper`` forwards no attributes."""
        return self.env.metadata.get("autoreset_mode")

    def reset(self, *, seed=None, options=None):
        obs, info = self.env.reset(seed=seed, options=options)
        self._obs = obs
        return obs, info

    def step(self, actions):
        return _residual_step(self, actions, (self.num_envs, 2), "actions")
