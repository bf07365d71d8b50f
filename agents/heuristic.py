"""The classical steering baseline for ParachuteGlide: the guidance law and its identified-wind variant.

:class:`GuidanceController` (defined in :mod:`parachute_env.guidance`, where the envs use it to place
reachable targets; its docstring derives every loop) maps observations, one (14,) or a batch
(N, 14), to steering actions; :func:`agents.evaluation.calibrated_controller` aims out its median
landing bias, measured on evaluation episodes.
:class:`WindIdentifiedGuidance` flies the same law on the wind it identifies along the way
(:mod:`agents.wind_id`) instead of the wind it feels now.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from parachute_env.guidance import GuidanceController, GuidanceGains

__all__ = ["GuidanceGains", "GuidanceController", "WindIdentifiedGuidance"]


class WindIdentifiedGuidance:
    """The guidance law reading the mean wind it predicts over the rest of the descent from the
    altitude-periodic law it has identified so far (:class:`agents.wind_id.WindIdentifier`), in place
    of the wind it feels now. Stateful per parachute (a batch of another size, or an observation
    higher than the last, starts anew), so it takes every step's observations in turn.

    It uses nothing a policy could not observe; in the randomised winds of
    ``ParachuteGlideGusty-v0`` it cuts the baseline's median miss by a third and its CEP90 by 43 %
    on the held-out episodes of the README's leaderboard (``scripts/evaluate_agent.py`` reports it
    as ``heuristic_wind_id``).

    >>> import gymnasium as gym, parachute_env
    >>> env = gym.make("ParachuteGlideGusty-v0")
    >>> ctrl = WindIdentifiedGuidance(env.unwrapped.config)
    >>> obs, _ = env.reset(seed=0)
    >>> ctrl(obs).shape
    (2,)
    """

    def __init__(self, config: dict | None = None, **gains: Any) -> None:
        from .wind_id import WindIdentifier

        self.guidance = GuidanceController(config, **gains)
        self.identifier = WindIdentifier(config or {})

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.guidance(self.identifier.observe(np.asarray(obs, dtype=np.float64))[1])
