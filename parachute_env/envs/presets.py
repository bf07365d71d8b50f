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
``ParachuteGlideTurbulent-v0``  the paper's wind plus Dryden turbulence (``TURBULENCE``), a
                                new frozen realisation per episode; ideal sensors and actuators
``ParachuteGlideField-v0``      the uncertain world at once: the Gusty preset's wind laws
                                blowing toward a random direction, told to the controller as a
                                forecast with errors; the turbulence of the Turbulent preset;
                                the sensors of ``FIELD_SENSORS``; the actuator of
                                ``FIELD_ACTUATOR``; hidden parameters
                                (``FIELD_PARAMS_RANGES``); targets placed where the guidance
                                law lands, as in the Gusty preset
==============================  ============================================================

Where the uncertain world's magnitudes come from
------------------------------------------------
The project's units are V0* (the steady-glide airspeed) and L (the canopy-payload mass-centre
distance); with the nominal physical scales of :mod:`parachute_env.turbulence`, V0* = 10 m/s and
L = 5 m, one time unit is L / V0* = 0.5 s.

* **Turbulence** (:data:`TURBULENCE`): the low-altitude model of MIL-F-8785C / MIL-HDBK-1797
  (:func:`parachute_env.turbulence.low_altitude_parameters`) at mid-descent, 30 L = 150 m, with the
  20-ft wind W20 = 1 V0* = 10 m/s (19.4 kt: between the handbook's light, 15 kt, and moderate,
  30 kt), the paper's mean wind: sigma_w = 0.1 W20 = 0.1 V0*, sigma_u = sigma_v = 0.124 V0*,
  L_w = 30 L, L_u = L_v = 57 L. The handbook's intensities and scales vary with height; a gust
  table is a function of the flown distance, so the preset takes them at one height (a user who
  wants other heights gives ``config["turbulence"]`` from ``low_altitude_parameters`` at theirs).
* **Wind and forecast** (:data:`FIELD_FORECAST_ERROR`): the Gusty preset's altitude-periodic laws,
  blowing toward a direction drawn uniformly over the circle; the controller is told a forecast
  whose mean is off by 0.15 V0* (1.5 m/s, the size of a numerical forecast's RMS error in
  low-level wind speed), its direction by 15 deg, the profile's amplitude by 0.05 V0*, its
  frequency by 0.05 and its phase by 0.5 rad (standard deviations). The observed wind columns are
  estimates (``wind_columns: "estimated"``: GNSS ground velocity minus the measured air velocity).
* **Sensors** (:data:`FIELD_SENSORS`): GNSS horizontal position noise 0.5 L (2.5 m, a
  single-frequency receiver's) with a drifting bias of 0.01 L per control step (a random walk, 0.1 L
  = 0.5 m after 100 steps), its velocity 0.01 V0* (0.1 m/s); barometric height 0.2 L (1 m); a MEMS
  attitude and heading reference, pitch and roll 0.5 deg, heading 2 deg; gyro rates 0.002 per time
  unit (0.23 deg/s); air velocity 0.05 V0* (0.5 m/s).
* **Actuator** (:data:`FIELD_ACTUATOR`): a riser servo or winch with a 0.2 s time constant (0.4),
  75 ms of transport delay (0.15: three substeps, the latency of a servo loop and its link) and
  full travel (-1 to 1) in 0.5 s (a rate limit of 2 per time unit).
* **Hidden parameters** (:data:`FIELD_PARAMS_RANGES`): the aerodynamic coefficients C_Nalpha and
  C_T0 within 10 %, C_Talpha within 20 %, the trim angle alpha0 within 2 degrees, the moment of
  inertia i and the mass ratio k within 10 %: the spread between canopies of one design and one
  canopy's wear (C_Nalpha's low end stays above the stability boundary at every corner).
"""

from __future__ import annotations

import math
from typing import Any

from ..params import GlideParams
from ..turbulence import low_altitude_parameters

_SIGMA, _LENGTH = low_altitude_parameters(30.0, 1.0)
#: The Turbulent and Field presets' Dryden turbulence (see "Where the uncertain world's magnitudes come from").
TURBULENCE = {"sigma": tuple(_SIGMA.tolist()), "length": tuple(_LENGTH.tolist())}
#: The Field preset's sensor model (config["sensor_noise"]).
FIELD_SENSORS = {"position": 0.5, "position_bias": 0.01, "height": 0.2,
                 "attitude": (math.radians(0.5), math.radians(0.5), math.radians(2.0)),
                 "rates": 0.002, "air_velocity": 0.05, "ground_velocity": 0.01}
#: The Field preset's forecast errors (config["wind_forecast_error"], standard deviations).
FIELD_FORECAST_ERROR = {"mean": 0.15, "direction": math.radians(15.0), "amplitude": 0.05, "omega": 0.05,
                        "phase": 0.5}
#: The Field preset's actuator (config["actuator"]).
FIELD_ACTUATOR = {"time_constant": 0.4, "delay": 0.15, "rate_limit": 2.0}
#: The Field preset's hidden parameters (config["params_ranges"]) about the nominal GlideParams().
FIELD_PARAMS_RANGES = {"CNalpha": (0.4968, 0.6072), "CT0": (0.63, 0.77), "CTalpha": (-0.12, -0.08),
                       "alpha0": (math.radians(23.0), math.radians(27.0)), "i": (0.9, 1.1), "k": (0.9, 1.1)}
_GUSTY_WINDS = {"wind_omega_range": (0.05, 0.6), "wind_amplitude_range": (0.0, 0.3),
                "wind_phase_range": (0.0, 2.0 * math.pi)}

PRESETS: dict[str, dict[str, Any]] = {
    "ParachuteGlide-v0": {},
    "ParachuteGlideCalm-v0": {"wind": None},
    "ParachuteGlideGusty-v0": {"wind_omega_range": (0.05, 0.6), "wind_amplitude_range": (0.0, 0.3),
                               "wind_phase_range": (0.0, 2.0 * math.pi), "target_reachable": True},
    "ParachuteGlideLargeTilt-v0": {"theta0_range": (0.0, math.radians(60.0))},
    "ParachuteGlideUnstable-v0": {"params": GlideParams.unstable()},
    "ParachuteGlideTurbulent-v0": {"turbulence": TURBULENCE},
    "ParachuteGlideField-v0": {**_GUSTY_WINDS, "target_reachable": True, "target_probe": "compiled",
                               "wind_direction_range": (0.0, 2.0 * math.pi), "wind_forecast_error": FIELD_FORECAST_ERROR,
                               "wind_columns": "estimated", "turbulence": TURBULENCE,
                               "sensor_noise": FIELD_SENSORS, "actuator": FIELD_ACTUATOR,
                               "params_ranges": FIELD_PARAMS_RANGES},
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
