"""The controllers the commands build by name from a task config (evaluate's rows, stress-test's
named controllers): one builder, so that a name flies the same controller in every command.

Everything is imported inside the functions: a command's ``--help`` loads no torch.
"""

from __future__ import annotations

#: The names :func:`named_controller` builds; True for an oracle.
NAMED = {"guidance": False, "guidance_turn_around": False, "guidance_identified": False,
         "predictor_corrector": False, "predictor_estimating": False, "predictor_ekf": False,
         "oracle_predictor": True}


def identifiable(config: dict) -> bool:
    """Whether the wind of the task ``config`` is one the wind identifier fits: an altitude-periodic
    wind or calm air."""
    from parachute_env.wind import AltitudePeriodicWind

    return config["wind"] is None or isinstance(config["wind"], AltitudePeriodicWind)


def identifies_wind(config: dict) -> bool:
    """Whether a controller on the task ``config`` can identify its wind: an identifiable wind
    (:func:`identifiable`) and wind columns in the observation (the identifier reads them)."""
    return identifiable(config) and config.get("wind_columns", "true") != "none"


def parse_spec(spec: str, names=None) -> tuple[str, dict]:
    """A named controller's spec, ``NAME`` or ``NAME:GAIN=VALUE[,GAIN=VALUE...]`` (guidance gains,
    :class:`parachute_env.guidance.GuidanceGains` fields, over the controller's own), as ``(NAME,
    {GAIN: VALUE})``, NAME one of ``names`` (default :data:`NAMED`). Any other spec is returned
    whole, a policy spec: one whose part before ``:`` is not a name, one without ``=`` after it (a
    ``module:function``), an existing path. ValueError naming a malformed, repeated, unknown or bad gain.

    >>> parse_spec("predictor_ekf:k_tgo=3.25")
    ('predictor_ekf', {'k_tgo': 3.25})
    >>> parse_spec("guidance:build")
    ('guidance:build', {})
    """
    import pathlib

    name, sep, rest = spec.partition(":")
    if not sep or name not in (NAMED if names is None else names) or "=" not in rest or pathlib.Path(spec).exists():
        return spec, {}
    gains: dict = {}
    for item in rest.split(","):
        key, eq, value = (part.strip() for part in item.partition("="))
        if not eq or not key:
            raise ValueError(f"{spec!r}: {item!r} is not GAIN=VALUE (a GuidanceGains field and a number)")
        if key in gains:
            raise ValueError(f"{spec!r}: the gain {key} is given twice")
        try:
            gains[key] = float(value)
        except ValueError:
            raise ValueError(f"{spec!r}: the gain {key} must be a number, got {value!r}") from None
    from agents.guidance import check_guidance_gains

    check_guidance_gains(gains)  # unknown, misspelt, the aim point, not finite, out of range: by name
    return name, gains


def named_controller(name: str, config: dict | None, *, gain: float = 0.5, every: int = 1,
                     predictor_wind: str | None = None, gains: dict | None = None):
    """The controller ``name`` (one of :data:`NAMED`) on the task ``config``.

    Parameters
    ----------
    name : str
        ``"guidance"`` (the guidance law with its default gains), ``"guidance_turn_around"`` (with
        parachute_env.guidance.TURN_AROUND_GAINS), ``"guidance_identified"``
        (agents.guidance.WindIdentifiedGuidance), ``"predictor_corrector"`` (deployable,
        agents.predictor.PredictorCorrector), ``"predictor_estimating"`` (deployable,
        agents.estimation.EstimatingPredictorCorrector: the same on a Kalman filter of position
        and wind, with actuator-delay compensation), ``"predictor_ekf"`` (deployable,
        agents.kalman.EKFPredictorCorrector: the same on one extended Kalman filter of the state,
        the wind and six model parameters) or ``"oracle_predictor"``
        (agents.predictor.OraclePredictorCorrector).
    config : dict or None
        The task's validated config (``env.unwrapped.config``); None only for
        ``"oracle_predictor"``, which then binds to each env it flies (its true state and parameters).
    gain, every : float, int
        The predictor-correctors' gain and control steps between rollouts.
    predictor_wind : {"identified", "forecast"}, optional
        What the deployable predictor-corrector's rollouts fly; default the wind it identifies where
        it can (:func:`identifies_wind`), else the forecast.
    gains : dict, optional
        Guidance gains (GuidanceGains fields) the controller's guidance law flies, over its own
        (``guidance_turn_around``: over TURN_AROUND_GAINS); see :func:`parse_spec`.
    """
    g = dict(gains or {})
    if name not in NAMED:
        raise KeyError(name)
    if name == "oracle_predictor":
        from agents.predictor import OraclePredictorCorrector

        return OraclePredictorCorrector(config, gain=gain, every=every, **g)
    if name == "predictor_ekf":
        from agents.kalman import EKFPredictorCorrector

        return EKFPredictorCorrector(config, gain=gain, every=every, **g)
    if name == "predictor_estimating":
        from agents.estimation import EstimatingPredictorCorrector

        return EstimatingPredictorCorrector(config, gain=gain, every=every, **g)
    if name == "predictor_corrector":
        from agents.predictor import PredictorCorrector

        wind = predictor_wind or ("identified" if identifies_wind(config) else "forecast")
        return PredictorCorrector(config, wind=wind, gain=gain, every=every, **g)
    if name == "guidance_identified":
        from agents.guidance import WindIdentifiedGuidance

        return WindIdentifiedGuidance(config, **g)
    from agents.guidance import GuidanceController

    if name == "guidance_turn_around":
        from parachute_env.guidance import TURN_AROUND_GAINS

        return GuidanceController(config, **{**TURN_AROUND_GAINS, **g})
    return GuidanceController(config, **g)
