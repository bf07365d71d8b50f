"""The guidance baseline for ParachuteGlide: the guidance law and its identified-wind variant.

:class:`GuidanceController` (defined in :mod:`parachute_env.guidance`, where the envs use it to place
reachable targets; its docstring derives every loop) maps observations, one (14,) or a batch
(N, 14), to steering actions; :func:`agents.evaluation.calibrated_controller` aims out its median
landing bias, measured on evaluation episodes.
:class:`WindIdentifiedGuidance` flies the same law on the wind it identifies along the way
(:mod:`agents.wind_id`) instead of the wind it feels now. :func:`check_guidance_gains` checks the
gain overrides a controller built on the law takes (a residual policy, the predictor-corrector).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from parachute_env.guidance import GuidanceController, GuidanceGains

from .wind_id import WindIdentifier

__all__ = ["GuidanceGains", "GuidanceController", "WindIdentifiedGuidance", "check_guidance_gains"]


def check_guidance_gains(gains) -> dict:
    """``gains`` (None or a dict of :class:`parachute_env.guidance.GuidanceGains` fields other than
    the aim point) as a plain dict of floats; ValueError naming an unknown, misspelt or bad gain."""
    if gains is None:
        return {}
    if not isinstance(gains, dict):
        raise ValueError(f"guidance_gains must be a dict of GuidanceGains fields, got {type(gains).__name__}")
    bad = [k for k in gains if not isinstance(k, str)]
    if bad:
        raise ValueError(f"guidance_gains keys must be GuidanceGains field names, got {bad}")
    aim = sorted({"aim_x", "aim_y"} & set(gains))
    if aim:
        raise ValueError(f"guidance_gains: {aim} is the aim point, which the residual moves, not a gain of the law it "
                         "corrects (agents.evaluation.calibrated_controller sets it for the baseline)")
    fields = {f.name for f in dataclasses.fields(GuidanceGains)} - {"aim_x", "aim_y"}
    unknown = sorted(set(gains) - fields)
    if unknown:
        raise ValueError(f"unknown guidance gain(s) {unknown}; known: {sorted(fields)}")
    GuidanceGains(**gains)  # finite, in range: the dataclass checks
    default = GuidanceGains()
    # A gain given at its default value is the default law: left out, so that the same law reads the same.
    return {k: float(gains[k]) for k in sorted(gains) if float(gains[k]) != getattr(default, k)}


class WindIdentifiedGuidance:
    """**Deployable.** The guidance law reading the mean wind it predicts over the rest of the
    descent from the altitude-periodic law it has identified so far (:class:`agents.wind_id.WindIdentifier`), in place
    of the wind it feels now. Stateful per parachute (a batch of another size, or an observation
    higher than the last, starts anew), so it takes every step's observations in turn.

    It reads the observations, the config's mean wind and its own memory, nothing a policy could not
    observe; in the randomised winds of
    ``ParachuteGlideGusty-v0`` it cuts the baseline's median miss by a third and its CEP90 by 43 %
    on the held-out episodes of the README's leaderboard (the evaluator reports it as
    ``guidance_identified``).

    >>> import gymnasium as gym, parachute_env
    >>> env = gym.make("ParachuteGlideGusty-v0")
    >>> ctrl = WindIdentifiedGuidance(env.unwrapped.config)
    >>> obs, _ = env.reset(seed=0)
    >>> ctrl(obs).shape
    (2,)
    """

    def __init__(self, config: dict | None = None, **gains: Any) -> None:
        self.guidance = GuidanceController(config, **gains)
        self.identifier = WindIdentifier(config or {})

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.guidance(self.identifier.observe(np.asarray(obs, dtype=np.float64))[1])

    def on_reset(self, info: dict | None = None, rows=None) -> None:
        """The told forecast's wind direction (:meth:`GuidanceController.on_reset`)."""
        self.guidance.on_reset(info, rows)
