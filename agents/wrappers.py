"""Gymnasium wrappers that make the guidance baseline part of the action: the set-up the shipped
policies train with, usable from any RL library (Stable-Baselines3, rl-zoo3, torchrl, tianshou,
CleanRL-style loops).

:class:`ResidualGuidance` wraps a single ParachuteGlide env and :class:`ResidualGuidanceVector` its
native vector env. The agent's action ``a`` in [-1, 1]^2 becomes the env's action:

* mode ``"aim"`` (the shipped policies): the guidance law flown toward the target moved by
  ``scale * a`` L along the earth axes x1, y1 (a correction of its aim point);
* mode ``"action"``: ``clip(guidance(obs) + scale * a, -1, 1)`` (a correction of its moments).

A zero action flies the guidance baseline exactly, and a constant one is a calibration. With
``frame="forecast"`` the agent sees its heading and its position from the target in the axes of
the wind direction it was told (the forecast's, ``info["wind_forecast"]``; x1 downwind), and its
aim correction is along those axes: on a task whose wind blows toward a random direction
(``ParachuteGlideField-v0``) one network then serves every direction. On a task without a told
direction (the wind along +x1) the two frames are the same, bit for bit. With
``wind_estimate=True`` the agent's observation gains two columns: the wind's departure from the
told forecast as a Kalman filter of the observations estimates it
(:class:`agents.estimation.WindEstimate`; in the agent's frame, V0*), which a memoryless network
could not form from one observation. The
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

from parachute_env.envs.task import check_actions
from parachute_env.guidance import GuidanceController
from parachute_env.validate import finite_real

from .estimation import EstimatingPredictorCorrector, WindEstimate
from .guidance import check_guidance_gains
from .kalman import EKFPredictorCorrector
from .predictor import OraclePredictorCorrector, PredictorCorrector
from .wind_id import H, WindIdentifier

__all__ = ["ESTIMATE_BOUND", "FRAMES", "PREDICTOR_BOUND", "PREDICTOR_KEYS", "RESIDUAL_MODES", "ResidualGuidance", "ResidualGuidanceVector",
           "check_frame", "check_guidance_gains", "check_predictor", "check_residual_setup", "earth_aim", "forecast_aim_action",
           "forecast_frame", "identified",
           "make_predictor", "predictor_columns", "predictor_settings", "predictor_share", "residual_action"]

RESIDUAL_MODES = ("action", "aim")
#: The axes a residual agent sees and aims in: the earth's (x1, y1) or the told forecast's (x1
#: along the wind direction it was told, :func:`forecast_frame`).
FRAMES = ("earth", "forecast")
#: The observation columns the forecast frame turns: (sin psi, cos psi) and the position from the target.
_HEADING, _POSITION = (2, 3), (9, 10)
#: Bound of the wind-estimate columns (V0*; the estimates are clipped to it).
ESTIMATE_BOUND = 5.0


def check_frame(frame) -> str:
    """``frame`` if it is one of :data:`FRAMES`, else a ValueError naming it."""
    if not isinstance(frame, str) or frame not in FRAMES:
        raise ValueError(f"frame must be one of {FRAMES}, got {frame!r}")
    return frame


def _turn(direction, rows: int | None):
    d = np.asarray(direction, dtype=np.float64)
    if d.ndim == 1 and rows is None:
        raise ValueError("one observation takes one wind direction")
    c, s = np.cos(d), np.sin(d)
    return (c[:, None], s[:, None]) if d.ndim == 1 else (c, s)


def forecast_frame(obs, direction):
    """The observation(s) ``obs`` ((14 + k,) or (N, 14 + k)) in the axes of the told wind
    ``direction`` (rad, toward which it blows; one, or one per row): the heading psi becomes
    psi - direction (its sine and cosine, columns 2 and 3) and the position from the target
    (columns 9 and 10) is turned by -direction; the other columns are as they came. Direction 0
    gives ``obs`` back bit for bit."""
    o = np.asarray(obs)
    x = np.array(o, dtype=np.float64, copy=True)
    rows = x.reshape(-1, x.shape[-1])
    c, s = _turn(direction, rows.shape[0] if x.ndim == 2 else None)
    c, s = (np.ravel(c), np.ravel(s)) if x.ndim == 2 else (c, s)
    # both turned by -direction: the heading's unit vector (cos psi, sin psi) and the position
    rows[:, _HEADING[1]], rows[:, _HEADING[0]] = _rotate(rows[:, _HEADING[1]], rows[:, _HEADING[0]], c, -s)
    rows[:, _POSITION[0]], rows[:, _POSITION[1]] = _rotate(rows[:, _POSITION[0]], rows[:, _POSITION[1]], c, -s)
    return x.astype(o.dtype, copy=False)


def _rotate(x, y, c, s):
    """(x, y) turned by the angle whose cosine and sine are ``c``, ``s``."""
    return x * c - y * s, x * s + y * c


def earth_aim(actions, direction):
    """Aim corrections ``actions`` ((2,) or (N, 2)) given in the told wind's axes
    (:func:`forecast_frame`), turned back to the earth's x1, y1."""
    a = np.asarray(actions, dtype=np.float64)
    rows = a.reshape(-1, 2)
    c, s = _turn(direction, rows.shape[0] if a.ndim == 2 else None)
    c, s = (np.ravel(c), np.ravel(s)) if a.ndim == 2 else (c, s)
    out = np.stack(_rotate(rows[:, 0], rows[:, 1], c, s), axis=1)
    return out.reshape(a.shape)


def residual_action(guidance, obs: np.ndarray, actions: np.ndarray, scale: float, mode: str,
                    aim_offset: np.ndarray | None = None) -> np.ndarray:
    """The env action of a residual policy whose own output is ``actions`` (one or a batch);
    ``aim_offset`` (mode "aim"): an aim offset in L added to the agent's (the predictor-corrector's)."""
    a = np.asarray(actions, dtype=np.float64)
    if mode == "action":
        if aim_offset is not None:
            raise ValueError("an aim offset moves the aim point: residual mode 'aim' only")
        return np.clip(guidance(obs) + scale * a, -1.0, 1.0).astype(np.float32)
    if mode == "aim":
        o = np.array(obs, dtype=np.float64, copy=True)
        # obs[9:11] = payload - target: moving the target by +s a moves these by -s a.
        o[..., 9:11] -= scale * np.clip(a, -1.0, 1.0)
        if aim_offset is not None:
            o[..., 9:11] -= aim_offset
        return guidance(o)
    raise ValueError(f"residual mode must be one of {RESIDUAL_MODES}, got {mode!r}")


def _residual_step(wrapper, actions, shape: tuple, name: str, observe: bool = True):
    """Step ``wrapper.env`` with the env action of the agent's ``actions`` (single or vector); the
    observation is the agent's (``observe``) or the env's as it came."""
    if wrapper._obs is None:
        raise RuntimeError("step() called before reset()")
    a = check_actions(actions, shape, name)
    if getattr(wrapper, "estimating", False):  # the field controller's aim, corrected
        env_action = estimating_action(wrapper.predictor, wrapper.predictor_spec, wrapper._obs, a, wrapper.scale,
                                       wrapper.frame, wrapper.guidance.wind_direction, wrapper._single)
    elif wrapper.frame == "forecast" and wrapper.mode == "aim":
        env_action = forecast_aim_action(wrapper.guidance, wrapper._obs, a, wrapper.scale, wrapper.mode)
    else:
        offset = None
        flown = a
        if wrapper.predictor is not None:  # the predictor-corrector's aim offset, under the agent's correction
            offset = wrapper.predictor.offset[0] if wrapper._single else wrapper.predictor.offset
            flown = predictor_share(wrapper.predictor, wrapper.predictor_spec, wrapper._obs, a, wrapper.scale)
        env_action = residual_action(wrapper.guidance, wrapper._obs, flown, wrapper.scale, wrapper.mode, offset)
    out = wrapper.env.step(env_action)
    reward = out[1]
    if wrapper.residual_cost:
        # The agent's own correction costs: where the return hardly depends on it, zero (the guidance) wins.
        c = np.clip(np.asarray(a, dtype=np.float64), -1.0, 1.0)
        cost = wrapper.residual_cost * np.sum(c * c, axis=-1)
        restarting = getattr(wrapper, "_restarting", None)
        if restarting is not None:
            cost = np.where(restarting, 0.0, cost)  # a NEXT_STEP restart step: the env ignored the action
        reward = np.asarray(reward, dtype=np.float64) - cost
        reward = float(reward) if np.ndim(reward) == 0 else reward
    if wrapper.residual_cost and hasattr(wrapper, "_restarting"):
        next_step = wrapper.autoreset_mode == gym.vector.AutoresetMode.NEXT_STEP
        wrapper._restarting = np.asarray(out[2] | out[3], dtype=bool) if next_step else None
    return ((wrapper._observe(out[0]) if observe else out[0]), reward) + tuple(out[2:])


class _Residual:
    """What both wrappers share: the guidance, the optional wind identification, the observation."""

    def _setup(self, env, scale, mode, wind_features: bool, n: int | None, residual_cost: float = 0.0,
               guidance_gains: dict | None = None, predictor: dict | None = None, frame: str = "earth",
               wind_estimate: bool = False) -> None:
        self.scale = _check(scale, mode)
        self.frame = check_frame(frame)
        if not isinstance(wind_estimate, (bool, np.bool_)):
            raise ValueError(f"wind_estimate must be true or false, got {wind_estimate!r}")
        self.wind_estimate = bool(wind_estimate)
        self.residual_cost = finite_real("residual_cost", residual_cost, nonneg=True)
        self.mode = mode
        config = env.unwrapped.config
        self.guidance_gains = check_guidance_gains(guidance_gains)
        self.guidance = GuidanceController(config, **self.guidance_gains)
        self.wind_features = bool(wind_features)
        self.identifier = WindIdentifier(config, 1 if n is None else n) if self.wind_features else None
        self._obs = None  # what the guidance reads
        self._single = n is None
        self.estimate = None
        if self.wind_estimate:
            self.estimate = WindEstimate(config, 1 if n is None else n)
        self.predictor_spec = check_predictor(predictor)
        self.predictor = None
        self.estimating = bool(self.predictor_spec and self.predictor_spec.get("estimating"))
        if self.predictor_spec is not None:
            check_residual_setup(mode, self.wind_features, self.predictor_spec, self.frame, self.wind_estimate)
            self.predictor = make_predictor(self.predictor_spec, config, self.guidance_gains).bind(env)

    def _space(self, space: gym.spaces.Box) -> gym.spaces.Box:
        low, high = [space.low], [space.high]
        if self.wind_features:
            lo, hi = self.identifier.feature_bounds
            low.append(lo)
            high.append(hi)
        if self.predictor is not None:
            low.append(np.full(4, -PREDICTOR_BOUND, space.dtype))
            high.append(np.full(4, PREDICTOR_BOUND, space.dtype))
        if self.wind_estimate:
            low.append(np.full(2, -ESTIMATE_BOUND, space.dtype))
            high.append(np.full(2, ESTIMATE_BOUND, space.dtype))
        if len(low) == 1 and self.frame == "earth":
            return space
        low, high = np.concatenate(low), np.concatenate(high)
        if self.frame == "forecast":  # a position turned may reach sqrt(2) times a bound of the earth's axes
            for k in _POSITION:
                high[k] = np.float32(high[k] * np.sqrt(2.0))
                low[k] = -high[k]
        return gym.spaces.Box(low, high, dtype=space.dtype)

    def _observe(self, obs):
        if not self.wind_features:
            self._obs = seen = obs
        else:
            seen, self._obs = identified(self.identifier, obs)
        if self.predictor is not None:
            guided = self.predictor.update(obs)
            if self.estimating:
                self._obs = guided  # the field controller's estimates, predicted to where the command acts
            seen = predictor_columns(self.predictor, seen)
            if self.frame == "forecast":
                seen = _turn_predictor_columns(seen, self.guidance.wind_direction)
        if self.estimate is not None:
            seen = estimate_columns(self.estimate, obs, seen, self.guidance.wind_direction, self.frame)
        if self.frame == "forecast":
            seen = forecast_frame(seen, self.guidance.wind_direction)
        return seen


#: The keys of a residual's ``predictor`` spec (:func:`check_predictor`).
PREDICTOR_KEYS = ("gain", "every", "max_offset", "agent_in_rollouts", "agent_fade", "deployable", "estimating", "ekf")
#: Bound of the predictor columns in the observation Box (L): the aim offset (at most the
#: predictor's ``max_offset``, 20 L by default) and the predicted landing error are clipped to it.
PREDICTOR_BOUND = 50.0


def check_predictor(spec) -> dict | None:
    """``spec`` (None, or a dict of the predictor-corrector's ``gain``, ``every`` and ``max_offset``,
    the agent's ``agent_in_rollouts`` and ``agent_fade``, ``deployable``, ``estimating`` and
    ``ekf``) as a plain dict; ValueError naming a bad or unknown key. ``deployable`` true: the
    deployable :class:`agents.predictor.PredictorCorrector` (kept in the dict only when true);
    false or absent: :class:`agents.predictor.OraclePredictorCorrector`, as every policy trained
    before it. ``estimating`` true (with ``deployable``): the field controller,
    :class:`agents.estimation.EstimatingPredictorCorrector`; ``ekf`` true as well: the joint
    filter's, :class:`agents.kalman.EKFPredictorCorrector` (each kept only when true)."""
    if spec is None:
        return None
    if not isinstance(spec, dict):
        raise ValueError(f"predictor must be a dict of gain, every and max_offset, got {type(spec).__name__}")
    unknown = sorted(set(spec) - set(PREDICTOR_KEYS))
    if unknown:
        raise ValueError(f"predictor: unknown keys {unknown} (known: {', '.join(PREDICTOR_KEYS)})")
    inside = spec.get("agent_in_rollouts", True)
    if not isinstance(inside, (bool, np.bool_)):
        raise ValueError(f"predictor: agent_in_rollouts must be true or false, got {inside!r}")
    fade = finite_real("predictor: agent_fade", spec.get("agent_fade", 0.0), nonneg=True)
    deployable = spec.get("deployable", False)
    if not isinstance(deployable, (bool, np.bool_)):
        raise ValueError(f"predictor: deployable must be true or false, got {deployable!r}")
    estimating = spec.get("estimating", False)
    if not isinstance(estimating, (bool, np.bool_)):
        raise ValueError(f"predictor: estimating must be true or false, got {estimating!r}")
    if estimating and not deployable:
        raise ValueError("predictor: estimating (the field controller, agents.estimation) is deployable: give "
                         "deployable true with it")
    ekf = spec.get("ekf", False)
    if not isinstance(ekf, (bool, np.bool_)):
        raise ValueError(f"predictor: ekf must be true or false, got {ekf!r}")
    if ekf and not estimating:
        raise ValueError("predictor: ekf (the joint filter's predictor-corrector, agents.kalman) is an estimating "
                         "controller: give estimating true and deployable true with it")
    npc = OraclePredictorCorrector(**predictor_settings(spec))  # checks every value, naming it; defaults fill the rest
    if npc.max_offset > PREDICTOR_BOUND:
        raise ValueError(f"predictor: max_offset must be at most {PREDICTOR_BOUND} (the bound of its observation "
                         f"column), got {npc.max_offset}")
    out = {"gain": npc.gain, "every": int(npc.every), "max_offset": npc.max_offset, "agent_in_rollouts": bool(inside),
           "agent_fade": fade}
    if ekf:
        return {**out, "deployable": True, "estimating": True, "ekf": True}
    if estimating:
        return {**out, "deployable": True, "estimating": True}
    return {**out, "deployable": True} if deployable else out


def check_residual_setup(mode: str, wind_features: bool, predictor: dict | None, frame: str = "earth",
                         wind_estimate: bool = False, scale: float | None = None) -> None:
    """Refuse (ValueError, naming it) a residual set-up the wrappers cannot fly: a frame other than
    the earth's and ``wind_estimate`` belong to a residual agent (``scale`` > 0, where given); a
    predictor corrects an aim (mode "aim"); the predictor-corrector reads the identified wind
    (``wind_features``) in the earth's axes (frame "earth", no ``wind_estimate``); the field
    controller (``predictor["estimating"]``) identifies its wind itself (no ``wind_features``)."""
    check_frame(frame)
    if scale is not None and not scale:
        if frame != "earth":
            raise ValueError(f"frame {frame!r} is the axes a residual agent sees and aims in (residual_scale > 0); "
                             "this policy flies the env bare")
        if wind_estimate:
            raise ValueError("wind_estimate is the columns of a residual agent (residual_scale > 0); this policy "
                             "flies the env bare")
    if predictor is None:
        return
    if predictor.get("estimating"):
        if mode != "aim" or wind_features:
            raise ValueError("predictor: the field controller (estimating) identifies the wind itself: give residual "
                             "mode 'aim' and wind_features false")
        return
    if mode != "aim" or not wind_features:
        raise ValueError("predictor: the predictor-corrector's guidance is corrected by an aim residual that "
                         f"reads the identified wind: give mode='aim' and wind_features=True (got mode={mode!r}, "
                         f"wind_features={bool(wind_features)})")
    if frame != "earth" or wind_estimate:
        raise ValueError("predictor: the predictor-corrector's aim offsets are in the earth's axes: give frame 'earth' "
                         "and no wind_estimate with it (the estimating one takes both)")


def predictor_settings(spec: dict) -> dict:
    """The predictor-corrector's arguments of a predictor spec (``gain``, ``every``, ``max_offset``)."""
    return {k: v for k, v in spec.items() if k in ("gain", "every", "max_offset")}


def make_predictor(spec: dict, config: dict | None, gains: dict | None = None):
    """The predictor-corrector of a checked predictor ``spec`` (:func:`check_predictor`) with the
    guidance ``gains``: the deployable :class:`agents.predictor.PredictorCorrector` (``config``
    its nominal task; None: the public config of the env it is bound to) where ``spec["deployable"]``,
    else the oracle :class:`agents.predictor.OraclePredictorCorrector` (``config`` the task the
    env it binds to must have; None: that env's); ``spec["estimating"]``: the field controller
    (``spec["ekf"]``: the joint filter's)."""
    if spec.get("ekf"):
        return EKFPredictorCorrector(config, **predictor_settings(spec), **(gains or {}))
    if spec.get("estimating"):
        return EstimatingPredictorCorrector(config, **predictor_settings(spec), **(gains or {}))
    cls = PredictorCorrector if spec.get("deployable") else OraclePredictorCorrector
    return cls(config, **predictor_settings(spec), **(gains or {}))


def forecast_aim_action(guidance, guided, actions, scale: float, mode: str):
    """The guidance's action(s) for ``guided`` with an agent's aim correction ``actions`` given in the
    told wind's axes (frame "forecast"): clipped there, turned to the earth's (:func:`earth_aim`,
    the guidance's wind direction) and times ``scale`` L, as the aim offset of :func:`residual_action`."""
    aim = earth_aim(np.clip(np.asarray(actions, dtype=np.float64), -1.0, 1.0), guidance.wind_direction)
    return residual_action(guidance, guided, np.zeros_like(aim), scale, mode, scale * aim)


def estimating_action(predictor, spec: dict, guided, actions, scale: float, frame: str, direction, single: bool):
    """The env action(s) of the field controller (:class:`agents.estimation.EstimatingPredictorCorrector`)
    whose aim an agent's ``actions`` correct: ``scale`` times the clipped actions (turned from the
    told wind's axes with ``frame`` "forecast") as the controller's extra aim, faded over
    ``spec["agent_fade"]`` L and held in its rollouts (:meth:`agents.predictor.PredictorCorrector.act`,
    which also keeps its actuator replay)."""
    a = np.clip(np.asarray(actions, dtype=np.float64), -1.0, 1.0).reshape(-1, 2)
    if frame == "forecast":
        a = earth_aim(a, direction if np.ndim(direction) else float(direction))
    out = predictor.act(np.asarray(guided, dtype=np.float64).reshape(a.shape[0], -1), scale * a, spec["agent_fade"])
    out = np.asarray(out, dtype=np.float32)
    return out[0] if single else out


def predictor_share(predictor, spec: dict, guided, actions, scale: float):
    """The agent's ``actions`` (one or a batch) as flown on top of the predictor-corrector: clipped
    to [-1, 1] and, with ``spec["agent_fade"]`` = H > 0, scaled by min(1, h / H) at the height h of
    ``guided`` (the agent's authority fades over the last H L of the descent, where the predictor
    has no time left to take a correction back); the predictor's next rollout holds ``scale`` times
    it where ``spec["agent_in_rollouts"]``."""
    raw = np.clip(np.asarray(actions, dtype=np.float64), -1.0, 1.0)
    a = raw
    if spec["agent_fade"]:
        h = np.asarray(guided, dtype=np.float64)[..., H]
        a = raw * np.clip(h / spec["agent_fade"], 0.0, 1.0)[..., None]
    # the rollout fades the held correction along its own heights, as the flight will
    predictor.hold(scale * raw.reshape(-1, 2) if spec["agent_in_rollouts"] else None, spec["agent_fade"])
    return a


def predictor_columns(predictor, seen):
    """``seen`` (one observation or a batch) with the predictor-corrector's aim offset and last
    predicted landing error (L, earth axes; :class:`agents.predictor.OraclePredictorCorrector`) appended,
    clipped to :data:`PREDICTOR_BOUND`."""
    rows = np.asarray(seen)[None] if np.ndim(seen) == 1 else np.asarray(seen)
    cols = np.clip(np.concatenate([predictor.offset, predictor.error], axis=1), -PREDICTOR_BOUND, PREDICTOR_BOUND)
    out = np.concatenate([rows, cols.astype(rows.dtype)], axis=1)
    return out[0] if np.ndim(seen) == 1 else out


def _turn_predictor_columns(seen, direction):
    """``seen`` whose last four columns are the predictor's (offset, error; earth axes) with both
    pairs turned by -``direction`` (the forecast frame)."""
    out = np.array(seen, copy=True)
    rows = out.reshape(-1, out.shape[-1])
    d = -np.asarray(direction, dtype=np.float64)
    for k in (-4, -2):
        rows[:, k:k + 2 if k + 2 else None] = earth_aim(rows[:, k:k + 2 if k + 2 else None].astype(np.float64),
                                                        d if out.ndim == 2 else float(d))
    return out


def estimate_columns(estimate, obs, seen, direction, frame: str):
    """``seen`` (one observation or a batch) with the wind estimate's two columns appended: the
    departure :class:`agents.estimation.WindEstimate` estimates from the env's ``obs`` (it takes
    them as this step's), in the earth's axes or turned by -``direction`` (``frame`` "forecast"),
    clipped to :data:`ESTIMATE_BOUND`."""
    rows = np.asarray(seen)[None] if np.ndim(seen) == 1 else np.asarray(seen)
    b = estimate.observe(np.asarray(obs).reshape(rows.shape[0], -1))
    if frame == "forecast":
        b = earth_aim(b, -np.asarray(direction, dtype=np.float64))
    out = np.concatenate([rows, np.clip(b, -ESTIMATE_BOUND, ESTIMATE_BOUND).astype(rows.dtype)], axis=1)
    return out[0] if np.ndim(seen) == 1 else out


def identified(identifier, obs):
    """(what the agent sees, what the guidance reads) for the observation(s) ``obs`` (one (14,) or
    a batch): :meth:`agents.wind_id.WindIdentifier.observe`."""
    return identifier.observe(obs)


def _check(scale, mode) -> float:
    if mode not in RESIDUAL_MODES:
        raise ValueError(f"residual mode must be one of {RESIDUAL_MODES}, got {mode!r}")
    return finite_real("scale", scale, positive=True)


class ResidualGuidance(_Residual, gym.Wrapper):
    """The agent corrects the guidance baseline of a single ParachuteGlide env (see the module).

    Parameters
    ----------
    env : gymnasium.Env
        A ParachuteGlide env (any registered id), wrapped or not.
    scale : float
        L per unit action (mode "aim") or action units per unit action (mode "action").
    mode : str
        "aim" or "action".
    wind_features : bool
        Identify the episode's altitude-periodic wind from the observations so far
        (:class:`agents.wind_id.WindIdentifier`): the guidance reads the predicted mean wind ahead
        in place of the wind felt now, and the agent's observation gains the identifier's three
        columns (:data:`agents.wind_id.FEATURE_NAMES`) after the env's 14.
    residual_cost : float
        Subtracted from every step's reward per unit of the agent's squared action, ``|a|^2`` (a
        training device: a correction the return does not pay for decays to zero, the baseline's
        own flight; the vector wrapper charges nothing on a NEXT_STEP restart step,
        whose action the env ignores). 0 (the default) leaves the env's reward as it is.
    guidance_gains : dict, optional
        Overrides of :class:`parachute_env.guidance.GuidanceGains` for the guidance the agent
        corrects (say :data:`parachute_env.guidance.TURN_AROUND_GAINS`); the default law without.
    predictor : dict, optional
        With ``wind_features`` (mode "aim"): the agent corrects the predictor-corrector
        guidance (the oracle :class:`agents.predictor.OraclePredictorCorrector`, bound to the
        env's task, or with ``deployable`` true the deployable
        :class:`agents.predictor.PredictorCorrector`, on the env's public config as its nominal
        model; with these ``gain``, ``every``, ``max_offset``) instead of the plain guidance: the aim point is moved by the predictor's
        offset, which one model rollout in the identified wind corrects at every ``every``-th step,
        plus the agent's correction. With ``agent_in_rollouts`` (the default) each rollout holds the
        agent's correction of the step before as well, so the predictor corrects the agent too (an
        agent's constant correction is taken back by the predictor; what the agent can change is
        how the aim gets there); with false the rollouts hold the predictor's offset alone and the
        agent's correction lands on top. The agent sees the offset and the last predicted landing
        error (four columns after the identifier's). ``agent_fade`` = H > 0 fades the agent's
        correction over the last H L of height (times min(1, h / H)), where the predictor could
        not take it back. A zero action flies the predictor-corrector exactly.
    frame : str
        ``"earth"`` (the default) or ``"forecast"``: the agent sees its heading and position, and
        aims, in the axes of the wind direction it was told (:func:`forecast_frame`; the Box of
        the two position columns grows by sqrt(2)). Not with the plain predictor-corrector (the
        estimating one, ``predictor["estimating"]``, takes it).
    wind_estimate : bool
        Append the wind's departure from the told forecast as :class:`agents.estimation.WindEstimate`
        estimates it from the observations (two columns, in the agent's frame, V0*, clipped to
        :data:`ESTIMATE_BOUND`). Not with the plain predictor-corrector (the estimating one takes
        it); the vector wrapper flies it under the NEXT_STEP autoreset only.
    """

    def __init__(self, env: gym.Env, scale: float = 1.0, mode: str = "aim", wind_features: bool = False, *,
                 residual_cost: float = 0.0, guidance_gains: dict | None = None, predictor: dict | None = None,
                 frame: str = "earth", wind_estimate: bool = False):
        super().__init__(env)
        self._setup(env, scale, mode, wind_features, None, residual_cost, guidance_gains, predictor, frame,
                    wind_estimate)
        self.observation_space = self._space(env.observation_space)

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self.guidance.on_reset(info)  # the wind direction of a told forecast
        if self.estimate is not None:
            self.estimate.restart(info)
        if hasattr(self.predictor, "on_reset"):  # the deployable predictor takes the told forecast
            self.predictor.on_reset(info)
        return self._observe(obs), info

    def step(self, action):
        return _residual_step(self, action, (2,), "action")


class ResidualGuidanceVector(_Residual, VectorWrapper):
    """:class:`ResidualGuidance` for the native vector env (or any Gymnasium vector env of a
    ParachuteGlide id). Under NEXT_STEP autoreset the action of a restart step is ignored by the
    env, whatever the guidance makes of it."""

    def __init__(self, env, scale: float = 1.0, mode: str = "aim", wind_features: bool = False, *,
                 residual_cost: float = 0.0, guidance_gains: dict | None = None, predictor: dict | None = None,
                 frame: str = "earth", wind_estimate: bool = False):
        super().__init__(env)
        self._setup(env, scale, mode, wind_features, env.num_envs, residual_cost, guidance_gains, predictor, frame,
                    wind_estimate)
        if self.wind_estimate and self.autoreset_mode != gym.vector.AutoresetMode.NEXT_STEP:
            raise ValueError("wind_estimate filters each episode's observations in turn: fly it under the NEXT_STEP "
                             "autoreset (the native vector env's default)")
        self._restarting = None  # the sub-envs whose next step is a NEXT_STEP restart
        self._ended = None  # the sub-envs whose episode ended on the last step
        if self.wind_features or self.frame != "earth" or self.wind_estimate:
            self.single_observation_space = self._space(env.single_observation_space)
            self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, env.num_envs)

    @property
    def autoreset_mode(self):
        """The wrapped vector env's autoreset mode (``metadata["autoreset_mode"]``), as an attribute:
        torchrl's ``GymWrapper`` reads it there, and Gymnasium's ``VectorWrapper`` forwards no attributes."""
        return self.env.metadata.get("autoreset_mode")

    def reset(self, *, seed=None, options=None):
        obs, info = self.env.reset(seed=seed, options=options)
        mask = (options or {}).get("reset_mask")
        if self._restarting is not None:
            self._restarting = self._restarting & ~np.asarray(mask, dtype=bool) if mask is not None else None
        self.guidance.on_reset(info, rows=mask)  # the wind directions of told forecasts
        if self.estimate is not None:
            self.estimate.restart(info, rows=mask)
        if hasattr(self.predictor, "on_reset"):  # the deployable predictor takes the told forecasts
            self.predictor.on_reset(info, rows=mask)
        return self._observe(obs), info

    def step(self, actions):
        told = np.array(self.guidance.wind_direction, dtype=np.float64, copy=True)  # before any restart takes its own
        obs, reward, terminated, truncated, info = _residual_step(self, actions, (self.num_envs, 2), "actions",
                                                                  observe=False)
        if self._ended is not None and self._ended.any() and self.autoreset_mode == gym.vector.AutoresetMode.NEXT_STEP:
            # This step restarted the episodes that ended on the last: take their told forecasts.
            self.guidance.on_reset(info, rows=self._ended)
            if self.estimate is not None:
                self.estimate.restart(info, rows=self._ended)
            if hasattr(self.predictor, "on_reset"):
                self.predictor.on_reset(info, rows=self._ended)
        self._ended = np.asarray(terminated | truncated, dtype=bool)
        if self.autoreset_mode != gym.vector.AutoresetMode.NEXT_STEP and self._ended.any():
            self.guidance.on_reset(info, rows=self._ended)  # a same-step restart: its forecast is in this info
            if hasattr(self.predictor, "on_reset"):
                self.predictor.on_reset(info, rows=self._ended)
            self._ended = None
        if (self.wind_features or self.frame != "earth") and "final_obs" in info:
            # SAME_STEP autoreset: the episodes that ended leave their last observation in the info.
            # It gets the identified columns of the episode it ends, taken before the restart is seen
            # (the other rows see their observation twice: a zero interval, which adds nothing).
            ended = np.asarray(info["_final_obs"], dtype=bool)
            last = np.array(obs, copy=True)
            last[ended] = np.stack(list(info["final_obs"][ended]))
            seen = identified(self.identifier, last)[0] if self.wind_features else last
            if self.frame == "forecast":  # in the axes of the forecast of the episode it ends
                seen = forecast_frame(seen, told)
            if self.predictor is not None:
                # The predictor's columns as the agent saw them on the episode's last step: its
                # rollouts run from the env's state, which has restarted.
                seen = predictor_columns(self.predictor, seen)
            final = info["final_obs"].copy()
            for i in np.flatnonzero(ended):
                final[i] = seen[i]
            info = {**info, "final_obs": final}
        return self._observe(obs), reward, terminated, truncated, info
