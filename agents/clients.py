"""What other RL libraries need around the ParachuteGlide envs (light: no torch).

:class:`NumericInfo` makes every info entry a number, for libraries that turn each one into a
tensor (torchrl in SAME_STEP autoreset, its ``GymEnv(id, num_envs=N)``): the string
``termination_reason`` becomes ``termination_code`` (:data:`parachute_env.envs.glide.REASON_CODES`:
-1 while flying, else the index into ``REASONS``). An env made by ``gym.make``/``gym.make_vec``
does the same itself with ``numeric_info=True``, which is what torchrl's own constructor needs::

    GymEnv("parachute_env:ParachuteGlide-v0", num_envs=4, numeric_info=True)

(the ``parachute_env:`` prefix imports the package in torchrl's worker processes, which otherwise
do not know the id). Wrap an env that is already built (a :class:`agents.wrappers.ResidualGuidanceVector`)
with :class:`NumericInfo`:

>>> import gymnasium as gym, numpy as np, parachute_env
>>> from agents.clients import NumericInfo
>>> envs = NumericInfo(gym.make_vec("ParachuteGlide-v0", num_envs=2, vectorization_mode="vector_entry_point"))
>>> obs, info = envs.reset(seed=0)
>>> info["termination_code"].tolist(), "termination_reason" in info
([-1, -1], False)
"""

from __future__ import annotations

import gymnasium as gym

from parachute_env.envs.glide import REASON_CODES, numeric_info

__all__ = ["NumericInfo", "NumericInfoSingle", "REASON_CODES", "numeric_info"]


class NumericInfo(gym.vector.VectorWrapper):
    """A vector env (the native one, wrapped or not) whose infos, ``final_info`` included, hold
    numbers only (:func:`parachute_env.envs.glide.numeric_info`)."""

    @property
    def autoreset_mode(self):
        """The wrapped env's autoreset mode, as an attribute (torchrl's GymWrapper reads it there)."""
        return self.env.metadata.get("autoreset_mode")

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        return obs, numeric_info(info)

    def step(self, actions):
        *out, info = self.env.step(actions)
        return (*out, numeric_info(info))


class NumericInfoSingle(gym.Wrapper):
    """:class:`NumericInfo` for a single env."""

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        return obs, numeric_info(info)

    def step(self, action):
        *out, info = self.env.step(action)
        return (*out, numeric_info(info))
