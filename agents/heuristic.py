"""The classical steering baseline for ParachuteGlide: the guidance law and its calibrated variant.

:class:`GuidanceController` (defined in :mod:`parachute_env.guidance`, where the envs use it to place
reachable targets; its docstring derives every loop) maps observations, one (14,) or a batch
(N, 14), to steering actions. :func:`calibrated_controller` aims out its median landing bias.
:class:`WindIdentifiedGuidance` flies the same law on the wind it identifies along the way
(:mod:`agents.wind_id`) instead of the wind it feels now.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from parachute_env.guidance import GuidanceController, GuidanceGains

__all__ = ["GuidanceGains", "GuidanceController", "WindIdentifiedGuidance", "calibrated_controller"]


def calibrated_controller(episodes: int = 1000, seed: int = 0, config: dict | None = None,
                          env_id: str = "ParachuteGlide-v0", **gains: Any) -> GuidanceController:
    """The guidance with its systematic landing bias calibrated out: fly ``episodes`` episodes of
    the task ``env_id`` (``config`` updating it) from ``seed`` (training seeds, apart from the held-out ones an evaluation uses) with ``gains``,
    and aim at the target minus their median landing offset (per axis).

    This is the engineer's answer to the question "does learning beat classical guidance?": a
    learned policy must beat a calibrated baseline, not only one that leaves a constant error in.
    """
    from .evaluation import evaluate

    gains.pop("aim_x", None), gains.pop("aim_y", None)
    import gymnasium as gym

    full = gym.make(env_id, config=config).unwrapped.config  # the task's config, preset included
    ev = evaluate(GuidanceController(full, **gains), episodes, seed, config, env_id=env_id)
    if not ev.landed.any():
        raise RuntimeError(f"no landing in {episodes} calibration episodes from seed {seed}")
    # The median offset: the misses have a heavy tail in gusty winds, and the aim point should move
    # the bulk of the landings onto the target, not chase the tail.
    bx, by = np.median(ev.offset[ev.landed], axis=0)
    return GuidanceController(full, **gains, aim_x=-float(bx), aim_y=-float(by))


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
