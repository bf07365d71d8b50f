"""The registered tasks: ``ParachuteGlide-v0`` and its presets, each a documented config.

Every id is ``gym.make``-able and ``gym.make_vec``-able (native vector env); ``config=`` and keyword
overrides given to ``gym.make`` update the preset's config, which updates
:data:`parachute_env.envs.DEFAULT_CONFIG`. All presets keep the observation and action spaces of
``ParachuteGlide-v0`` and its reward (config ``"reward": "progress"``); ``"reward": "landing"`` is
the objective the shipped policies train on (see the env's docstring).

==============================  ============================================================
id                              what differs from ``ParachuteGlide-v0``
==============================  ============================================================
``ParachuteGlide-v0``           nothing: the paper's wind 1 + 0.1 sin(0.1 z1), theta0 in
                                [0, 10 deg] from Beta(3, 3), the stable parachute
``ParachuteGlideCalm-v0``       calm air (``wind: None``)
``ParachuteGlideGusty-v0``      a new altitude-periodic wind per episode, 1 + A sin(omega z1 +
                                phase) with omega ~ U[0.05, 0.6] (spans 0.53, where the
                                descending parachute feels the 0.4817 mode), A ~ U[0, 0.3],
                                phase ~ U[0, 2 pi]; targets placed where the guidance law
                                actually lands (``target_reachable``), since near resonance
                                part of the usual target disc cannot be reached
``ParachuteGlideLargeTilt-v0``  the paper's large perturbations: theta0 in [0, 60 deg]
``ParachuteGlideUnstable-v0``   the paper's unstable parachute, C_Nalpha = 0.152
==============================  ============================================================
"""

from __future__ import annotations

import math
from typing import Any

from ..params import GlideParams

PRESETS: dict[str, dict[str, Any]] = {
    "ParachuteGlide-v0": {},
    "ParachuteGlideCalm-v0": {"wind": None},
    "ParachuteGlideGusty-v0": {"wind_omega_range": (0.05, 0.6), "wind_amplitude_range": (0.0, 0.3),
                               "wind_phase_range": (0.0, 2.0 * math.pi), "target_reachable": True},
    "ParachuteGlideLargeTilt-v0": {"theta0_range": (0.0, math.radians(60.0))},
    "ParachuteGlideUnstable-v0": {"params": GlideParams.unstable()},
}


def preset_config(preset: str | None, config: dict | None = None) -> dict:
    """The preset's config updated by ``config`` (a new dict; validated later by make_config)."""
    if preset is None:
        return dict(config or {})
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; known: {sorted(PRESETS)}")
    if config is not None and not isinstance(config, dict):
        raise ValueError(f"config must be a dict, got {type(config).__name__}")
    return {**PRESETS[preset], **(config or {})}
