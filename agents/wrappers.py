"""Gymnasium wrappers that make the guidance baseline part of the action: the set-up the shipped
policies train with, usable from any RL library (Stable-Baselines3, rl-zoo3, torchrl, tianshou,
CleanRL-style loops).

:class:`ResidualGuidance` wraps a single ParachuteGlide env and :class:`ResidualGuidanceVector` its
native vector env. The agent's action ``a`` in [-1, 1]^2 becomes the env's action:

* mode ``"aim"`` (the shipped policies): the guidance law flown toward the target moved by
  ``scale * a`` L along the earth axes x1, y1 (a correction of its aim point);
* mode ``"action"``: ``clip(guidance(obs) + scale * a, -1, 1)`` (a correction of its moments).

A zero action flies the guidance baseline exactly, and a constant one is a calibration. The
observation, reward and ``info`` are the env's.

A ``base`` policy (mode "aim" only) stacks two corrections: a frozen policy ``base`` (a callable
from the agent's observation to actions in [-1, 1]^2, e.g. a DAgger student, see
:func:`agents.training.base_actor`) moves the aim point by ``base_scale * base(obs)`` L and the
agent adds ``scale * a`` on top; the agent also sees the base's action (two more columns). A zero
action then flies the base policy exactly. With the landing objective of the shipped policies
(``config={"reward": "landing", "effort_cost": 0.001, "failure_penalty": 10.0}``, the env's own
reward mode; see the env's docstring) any client trains on the same objective:

>>> import gymnasium as gym, numpy as np, parachute_env
>>> from agents.wrappers import ResidualGuidance
>>> env = ResidualGuidance(gym.make("ParachuteGlideGusty-v0", config={"reward": "landing"}), scale=1.0)
>>> obs, info = env.reset(seed=0)
>>> obs, reward, terminated, truncated, info = env.step(np.zeros(2, np.float32))
"""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
from gymnasium.vector import VectorWrapper

from parachute_env.envs.task import check_actions
from parachute_env.guidance import GuidanceController, GuidanceGains
from parachute_env.validate import finite_real, whole_number

from .wind_id import WindIdentifier

__all__ = ["MOMENT_BOUND", "PREDICTOR_BOUND", "RESIDUAL_MODES", "SHAPINGS", "ActionRepeat", "HoldPotential", "ResidualGuidance",
           "ResidualGuidanceVector", "SmoothedBase", "check_base_smoothing", "check_guidance_gains", "check_predictor", "identified",
           "predictor_columns", "residual_action"]

RESIDUAL_MODES = ("action", "aim")
#: The reward shapings of the residual wrappers (``shaping=``): None (the env's reward as it is) or
#: "hold" (potential-based, :class:`HoldPotential`).
SHAPINGS = (None, "hold")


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


def residual_action(guidance, obs: np.ndarray, actions: np.ndarray, scale: float, mode: str,
                    base_offset: np.ndarray | None = None) -> np.ndarray:
    """The env action of a residual policy whose own output is ``actions`` (one or a batch);
    ``base_offset`` (mode "aim"): an aim offset in L added to the agent's (a base policy's)."""
    a = np.asarray(actions, dtype=np.float64)
    if mode == "action":
        if base_offset is not None:
            raise ValueError("a base policy corrects the aim point: residual mode 'aim' only")
        return np.clip(guidance(obs) + scale * a, -1.0, 1.0).astype(np.float32)
    if mode == "aim":
        o = np.array(obs, dtype=np.float64, copy=True)
        # obs[9:11] = payload - target: moving the target by +s a moves these by -s a.
        o[..., 9:11] -= scale * np.clip(a, -1.0, 1.0)
        if base_offset is not None:
            o[..., 9:11] -= base_offset
        return guidance(o)
    raise ValueError(f"residual mode must be one of {RESIDUAL_MODES}, got {mode!r}")


def check_base_smoothing(alpha, name: str = "base_smoothing") -> float:
    """``alpha`` as the weight on the past of :class:`SmoothedBase`, a float in [0, 1) (0: no
    smoothing); ValueError naming ``name`` otherwise."""
    a = finite_real(name, alpha, nonneg=True)
    if a >= 1.0:
        raise ValueError(f"{name} must be in [0, 1) (the weight of the past proposals), got {alpha}")
    return a


class SmoothedBase:
    """A frozen base policy whose proposals are smoothed along each parachute's descent: the
    exponential moving average ``v <- alpha v + (1 - alpha) base(obs)`` per control step, with
    ``v`` the raw proposal on an episode's first two observations (before the identifier knows
    omega, a wind-reading base proposes from a wind it cannot yet predict).

    A base fitted to labels (a DAgger student of the constant-aim oracle) errs from one state to the
    next by a few tenths of an L that do not persist along a descent, and the guidance chases every
    one of them; the average keeps the correction that does persist. Stateful per parachute, as
    :class:`agents.wind_id.WindIdentifier` is and with its rule, read from the height column: an
    observation higher than the last starts an episode (so it needs no reset signal and works
    under any autoreset), one at the same height (a SAME_STEP autoreset's repeat) changes
    nothing, and a batch of another size starts every row anew.

    ``base``: a batched callable from observations (N, D), whose column 11 is the height, to
    actions (N, 2), clipped to [-1, 1] here; ``alpha`` in [0, 1) (0: the base itself)."""

    def __init__(self, base, alpha: float):
        a = check_base_smoothing(alpha)
        if not callable(base):
            raise ValueError(f"base must be a callable policy (observations -> actions), got {base!r}")
        self.base, self.alpha = base, a
        self._height = self._value = self._count = None

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        from .wind_id import H

        rows = np.asarray(obs)
        raw = np.asarray(self.base(rows), dtype=np.float64).reshape(rows.shape[0], 2)
        if not np.all(np.isfinite(raw)):
            raise ValueError("the base policy returned a non-finite action")  # it would stay in the average
        raw = np.clip(raw, -1.0, 1.0)
        h = rows[:, H].astype(np.float64)
        if self._height is None or self._height.shape != h.shape:
            self._height, self._value, self._count = np.full(h.shape, np.nan), raw.copy(), np.zeros(h.shape, np.int64)
        start = ~(h <= self._height)  # higher than before, or no observation before (NaN)
        down = h < self._height
        self._count[start] = 0
        self._count[down] += 1
        fresh = start | (self._count <= 1)
        value = np.where(down[:, None], self.alpha * self._value + (1.0 - self.alpha) * raw, self._value)
        self._value = np.where(fresh[:, None], raw, value)
        self._height = h
        return self._value.copy()


class HoldPotential:
    """The potential of the residual wrappers' ``shaping="hold"``: for parachutes ``rows`` of a
    ParachuteGlide env, minus what landing from where each one is now would cost if its aim offset
    were held from here on: the guidance law (the wrapper's, reading the wind as the wrapper's does)
    flown toward the target moved by the offset, in the episode's own wind, on the batch integrator,
    to the end of the episode; the cost is the landing reward's, the miss in L, plus the env's
    ``failure_penalty`` where the flight does not land (an attitude failure, a divergence, out of
    bounds or the time limit).

    It reads the env's true state and wind: a training signal only. The policy still acts on its
    observations; what it is credited for at each step is how much its aim improved the landing it
    is heading for, instead of one number at touchdown about 130 steps later. The shaping adds
    ``Phi(next) - Phi(now)`` to every step's reward with ``Phi = 0`` at an episode's start and end
    (after Ng, Harada and Russell 1999), so the undiscounted return of every episode is the env's
    own; an agent that discounts (PPO's gamma < 1) optimises a slightly different objective, since
    the shaping is not gamma Phi(next) - Phi(now). With ``wind_features`` the rollout's guidance
    reads the mean wind ahead of the episode's true law (the identifier's prediction once it has
    identified the law); else the wind felt now. The rollouts of one call fly to the step limit of
    the config counted from the earliest clock among them (a row further on may fly past its own;
    any potential keeps the returns, this one is only approximate there)."""

    def __init__(self, env, guidance, wind_features: bool):
        from parachute_env.envs.task import GlideTask

        base = env.unwrapped
        task = getattr(base, "_task", None)
        if not isinstance(task, GlideTask):
            raise TypeError(f"shaping 'hold' needs a ParachuteGlide env, got {env!r}")
        if base.config["reward"] != "landing":
            raise ValueError(f"shaping 'hold' shapes the landing reward (its potential is a miss in L): give the env "
                             f"config reward 'landing', got {base.config['reward']!r}")
        if base.config["miss_scale"]:
            raise ValueError("shaping 'hold' credits the miss itself: give config miss_scale 0 with it, got "
                             f"{base.config['miss_scale']}")
        self.task, self.guidance, self.wind_features = task, guidance, bool(wind_features)
        self.penalty = float(base.config["failure_penalty"])
        self._sims: dict = {}
        self.rollouts = 0  # closed-loop rollouts so far
        self.rollout_steps = 0  # their control steps

    def __call__(self, rows: np.ndarray, offsets: np.ndarray) -> np.ndarray:
        from parachute_env.envs.task import LANDED
        from parachute_env.wind import ALTITUDE_PERIODIC

        from .wind_id import read_law_ahead

        from .planner import rollout_sim, steps_left

        task, rows = self.task, np.asarray(rows)
        n = rows.size
        sim = rollout_sim(self._sims, task.cfg, n)
        sim.copy_rows(task, rows)
        off = np.asarray(offsets, dtype=np.float64).reshape(n, 2)
        periodic = sim.codes == ALTITUDE_PERIODIC
        mean, omega = np.where(periodic, sim.wp[:, 0], 0.0), np.where(periodic, sim.wp[:, 2], 0.0)

        def fly(obs):
            o = read_law_ahead(obs, mean, omega) if self.wind_features else obs.astype(np.float64)
            o[:, 9:11] -= off
            return self.guidance(o)

        reason, _, dist, steps = sim.fly(fly, steps_left(sim, slice(None)))
        self.rollouts += n
        self.rollout_steps += steps
        return -(dist + np.where(reason == LANDED, 0.0, self.penalty))


def _shape(wrapper, reward, terminated, truncated, offset):
    """``reward`` with the hold shaping's ``Phi(next) - Phi(now)`` (see :class:`HoldPotential`):
    every ``shaping_every`` calls ``Phi`` of the parachutes still flying is found anew, from where
    they are with the aim offset just flown (``offset``, L, one row per parachute), and held in
    between; 0 where an episode ended or restarts."""
    n = 1 if wrapper._single else wrapper.num_envs
    r = np.array(reward, dtype=np.float64).reshape(n)
    ended = (np.asarray(terminated) | np.asarray(truncated)).reshape(n)
    restarting = getattr(wrapper, "_restarting", None)
    restarting = np.zeros(n, dtype=bool) if restarting is None else restarting.reshape(n)
    flying = ~ended & ~restarting
    phi = np.where(flying, wrapper._phi, 0.0)
    due = wrapper._shape_clock % wrapper.shaping_every == 0
    wrapper._shape_clock += 1
    if due and flying.any():
        phi[flying] = wrapper.potential(np.flatnonzero(flying), np.asarray(offset).reshape(n, 2)[flying])
    # a restart step's reward is the env's (0): the episode before it was closed on its last step
    r[~restarting] += phi[~restarting] - wrapper._phi[~restarting]
    wrapper._phi = phi
    return float(r[0]) if wrapper._single else r


def _residual_step(wrapper, actions, shape: tuple, name: str, observe: bool = True):
    """Step ``wrapper.env`` with the env action of the agent's ``actions`` (single or vector); the
    observation is the agent's (``observe``) or the env's as it came."""
    if wrapper._obs is None:
        raise RuntimeError("step() called before reset()")
    a = check_actions(actions, shape, name)
    offset = None if wrapper.base is None else wrapper.base_scale * wrapper._base_action
    flown = a
    if wrapper.predictor is not None:  # the predictor-corrector's aim offset, under the agent's correction
        offset = wrapper.predictor.offset[0] if wrapper._single else wrapper.predictor.offset
        flown = predictor_share(wrapper.predictor, wrapper.predictor_spec, wrapper._obs, a, wrapper.scale)
    out = wrapper.env.step(residual_action(wrapper.guidance, wrapper._obs, flown, wrapper.scale, wrapper.mode, offset))
    reward = out[1]
    if wrapper.potential is not None:
        held = wrapper.scale * np.clip(np.asarray(a, dtype=np.float64), -1.0, 1.0)
        reward = _shape(wrapper, reward, out[2], out[3], held if offset is None else held + offset)
    if wrapper.residual_cost:
        # The agent's own correction costs: where the return hardly depends on it, zero (the base) wins.
        c = np.clip(np.asarray(a, dtype=np.float64), -1.0, 1.0)
        cost = wrapper.residual_cost * np.sum(c * c, axis=-1)
        restarting = getattr(wrapper, "_restarting", None)
        if restarting is not None:
            cost = np.where(restarting, 0.0, cost)  # a NEXT_STEP restart step: the env ignored the action
        reward = np.asarray(reward, dtype=np.float64) - cost
        reward = float(reward) if np.ndim(reward) == 0 else reward
    if (wrapper.residual_cost or wrapper.potential is not None) and hasattr(wrapper, "_restarting"):
        next_step = wrapper.autoreset_mode == gym.vector.AutoresetMode.NEXT_STEP
        wrapper._restarting = np.asarray(out[2] | out[3], dtype=bool) if next_step else None
    return ((wrapper._observe(out[0]) if observe else out[0]), reward) + tuple(out[2:])


class _Residual:
    """What both wrappers share: the guidance, the optional wind identification, the observation."""

    def _setup(self, env, scale, mode, wind_features: bool, n: int | None, base=None, base_scale: float = 0.0,
               base_policy=None, residual_cost: float = 0.0, guidance_gains: dict | None = None,
               shaping: str | None = None, shaping_every: int = 1, wind_moments: int = 0,
               base_smoothing: float = 0.0, predictor: dict | None = None) -> None:
        self.scale = _check(scale, mode)
        self.residual_cost = finite_real("residual_cost", residual_cost, nonneg=True)
        self.mode = mode
        config = env.unwrapped.config
        self.guidance_gains = check_guidance_gains(guidance_gains)
        self.guidance = GuidanceController(config, **self.guidance_gains)
        self.wind_features = bool(wind_features)
        self.identifier = WindIdentifier(config, 1 if n is None else n) if self.wind_features else None
        self.wind_moments = whole_number("wind_moments", wind_moments, 0)
        if self.wind_moments and not self.wind_features:
            raise ValueError("wind_moments are moments of the identified wind: give wind_features=True")
        self._obs = None  # what the guidance reads
        self.base, self.base_scale, self._base_action = None, 0.0, None
        if base_policy is not None:
            if base is not None:
                raise ValueError("give base (a callable) or base_policy (a policy folder), not both")
            from .training import base_actor  # the training stack imports this module

            from .training import policy_guidance_gains

            base, base_scale, base_wind = base_actor(base_policy)
            if base_wind != self.wind_features:
                raise ValueError(f"base_policy {base_policy} was trained with wind_features={base_wind}: "
                                 f"give the same wind_features, got {self.wind_features}")
            theirs = policy_guidance_gains(base_policy)
            if theirs != self.guidance_gains:
                raise ValueError(f"base_policy {base_policy} corrects the guidance with gains {theirs}: give the same "
                                 f"guidance_gains, got {self.guidance_gains}")
        if base is not None:
            if mode != "aim":
                raise ValueError(f"a base policy corrects the aim point: mode must be 'aim', got {mode!r}")
            if not callable(base):
                raise ValueError(f"base must be a callable policy (observations -> actions), got {base!r}")
            self.base, self.base_scale = base, finite_real("base_scale", base_scale, positive=True)
        self.base_smoothing = check_base_smoothing(base_smoothing)
        if self.base_smoothing:
            if self.base is None:
                raise ValueError("base_smoothing smooths a base policy's proposals: give base or base_policy")
            self.base = SmoothedBase(self.base, self.base_smoothing)
        self._single = n is None
        if shaping not in SHAPINGS:
            raise ValueError(f"shaping must be one of {SHAPINGS}, got {shaping!r}")
        if shaping == "hold" and mode != "aim":
            raise ValueError(f"shaping 'hold' holds the aim point: residual mode must be 'aim', got {mode!r}")
        self.shaping = shaping
        self.potential = HoldPotential(env, self.guidance, self.wind_features) if shaping == "hold" else None
        self._phi = np.zeros(1 if n is None else n)  # the potential now, per parachute (0 at a start)
        self.shaping_every = whole_number("shaping_every", shaping_every, 1)
        self._shape_clock = 0  # steps shaped so far: the potential is found anew on every shaping_every-th
        self.predictor_spec = check_predictor(predictor)
        self.predictor = None
        if self.predictor_spec is not None:
            if mode != "aim" or not self.wind_features or self.base is not None or self.wind_moments or shaping:
                raise ValueError("a predictor corrects the aim point of the guidance on the identified wind: give mode "
                                 "'aim' and wind_features=True, without a base, wind moments or a shaping")
            from .predictor import PredictorCorrector

            self.predictor = PredictorCorrector(config, **predictor_settings(self.predictor_spec),
                                                **self.guidance_gains).bind(env)

    def _space(self, space: gym.spaces.Box) -> gym.spaces.Box:
        low, high = [space.low], [space.high]
        if self.wind_features:
            lo, hi = self.identifier.feature_bounds
            low.append(lo)
            high.append(hi)
        if self.wind_moments:
            low.append(np.full(self.wind_moments, -MOMENT_BOUND, space.dtype))
            high.append(np.full(self.wind_moments, MOMENT_BOUND, space.dtype))
        if self.predictor is not None:
            low.append(np.full(4, -PREDICTOR_BOUND, space.dtype))
            high.append(np.full(4, PREDICTOR_BOUND, space.dtype))
        if self.base is not None:
            low.append(-np.ones(2, space.dtype))
            high.append(np.ones(2, space.dtype))
        if len(low) == 1:
            return space
        return gym.spaces.Box(np.concatenate(low), np.concatenate(high), dtype=space.dtype)

    def _observe(self, obs):
        if not self.wind_features:
            self._obs = seen = obs
        else:
            seen, self._obs = identified(self.identifier, obs, self.wind_moments)
        if self.predictor is not None:
            self.predictor.update(obs)
            seen = predictor_columns(self.predictor, seen)
        if self.base is None:
            return seen
        seen, self._base_action = self._with_base(seen)
        return seen

    def _with_base(self, seen):
        """(the agent's observation, the base's action) for the observation ``seen``; the base reads
        it without the wind moments (a base is a policy of the env's and the identifier's columns)."""
        rows = np.asarray(seen)[None] if self._single else np.asarray(seen)
        read = rows[:, :rows.shape[1] - self.wind_moments]
        b = np.clip(np.asarray(self.base(read), dtype=np.float64).reshape(rows.shape[0], 2), -1.0, 1.0)
        if not np.all(np.isfinite(b)):
            raise ValueError("the base policy returned a non-finite action")
        out = np.concatenate([rows, b.astype(rows.dtype)], axis=-1)
        return (out[0], b[0]) if self._single else (out, b)


#: Bound of a wind-moment column in the observation Box: the columns are clipped to it (a moment
#: is at most h max|s(y)|, h <= 120 L, which the Gusty laws keep far below it; a law identified with
#: a tiny omega from a large shear could exceed it, and is clipped).
MOMENT_BOUND = 1.0e5


#: The keys of a residual's ``predictor`` spec (:func:`check_predictor`).
PREDICTOR_KEYS = ("gain", "every", "max_offset", "agent_in_rollouts", "agent_fade")
#: Bound of the predictor columns in the observation Box (L): the aim offset (at most the
#: predictor's ``max_offset``, 20 L by default) and the predicted landing error are clipped to it.
PREDICTOR_BOUND = 50.0


def check_predictor(spec) -> dict | None:
    """``spec`` (None, or a dict of :class:`agents.predictor.PredictorCorrector`'s ``gain``, ``every``
    and ``max_offset``) as a plain dict; ValueError naming a bad or unknown key."""
    if spec is None:
        return None
    if not isinstance(spec, dict):
        raise ValueError(f"predictor must be a dict of gain, every and max_offset, got {type(spec).__name__}")
    unknown = sorted(set(spec) - set(PREDICTOR_KEYS))
    if unknown:
        raise ValueError(f"predictor: unknown keys {unknown} (known: {', '.join(PREDICTOR_KEYS)})")
    from .predictor import PredictorCorrector

    inside = spec.get("agent_in_rollouts", True)
    if not isinstance(inside, (bool, np.bool_)):
        raise ValueError(f"predictor: agent_in_rollouts must be true or false, got {inside!r}")
    fade = finite_real("predictor: agent_fade", spec.get("agent_fade", 0.0), nonneg=True)
    npc = PredictorCorrector(**predictor_settings(spec))  # checks every value, naming it; defaults fill the rest
    if npc.max_offset > PREDICTOR_BOUND:
        raise ValueError(f"predictor: max_offset must be at most {PREDICTOR_BOUND} (the bound of its observation "
                         f"column), got {npc.max_offset}")
    return {"gain": npc.gain, "every": int(npc.every), "max_offset": npc.max_offset, "agent_in_rollouts": bool(inside),
            "agent_fade": fade}


def predictor_settings(spec: dict) -> dict:
    """The :class:`agents.predictor.PredictorCorrector` arguments of a predictor spec."""
    return {k: v for k, v in spec.items() if k in ("gain", "every", "max_offset")}


def predictor_share(predictor, spec: dict, guided, actions, scale: float):
    """The agent's ``actions`` (one or a batch) as flown on top of the predictor-corrector: clipped
    to [-1, 1] and, with ``spec["agent_fade"]`` = H > 0, scaled by min(1, h / H) at the height h of
    ``guided`` (the agent's authority fades over the last H L of the descent, where the predictor
    has no time left to take a correction back); the predictor's next rollout holds ``scale`` times
    it where ``spec["agent_in_rollouts"]``."""
    from .wind_id import H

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
    predicted landing error (L, earth axes; :class:`agents.predictor.PredictorCorrector`) appended,
    clipped to :data:`PREDICTOR_BOUND`."""
    rows = np.asarray(seen)[None] if np.ndim(seen) == 1 else np.asarray(seen)
    cols = np.clip(np.concatenate([predictor.offset, predictor.error], axis=1), -PREDICTOR_BOUND, PREDICTOR_BOUND)
    out = np.concatenate([rows, cols.astype(rows.dtype)], axis=1)
    return out[0] if np.ndim(seen) == 1 else out


def identified(identifier, obs, moments: int = 0):
    """(what the agent sees, what the guidance reads) for the observation(s) ``obs`` (one (14,) or
    a batch): :meth:`agents.wind_id.WindIdentifier.observe`, with ``moments`` Legendre moments of
    the identified wind over the remaining height after the identifier's columns
    (:func:`agents.oracle.wind_moments`: *where* on the way down the wind deviates, which the
    wind and shear felt now show only through the law's phase). Before omega is identified (an
    episode's first observation, or no amplitude to see) the deviation felt now is held over the
    remaining height, as :func:`agents.wind_id.wind_ahead`'s prediction holds the wind felt:
    moment 0 is h times it and the others 0 (not the shear extrapolated down the whole height)."""
    from .wind_id import H, WIND

    seen, guided = identifier.observe(obs)
    if not moments:
        return seen, guided
    from .oracle import wind_moments

    rows = np.asarray(seen)[None] if np.ndim(seen) == 1 else np.asarray(seen)
    o, omega = rows[:, :14].astype(np.float64), rows[:, 15].astype(np.float64)
    m = wind_moments(o, omega, identifier.mean, moments)
    unknown = ~(omega > 1e-9)
    m[unknown] = 0.0
    m[unknown, 0] = np.maximum(o[unknown, H], 0.0) * (o[unknown, WIND] - identifier.mean)
    out = np.concatenate([rows, np.clip(m, -MOMENT_BOUND, MOMENT_BOUND).astype(rows.dtype)], axis=1)
    return (out[0] if np.ndim(seen) == 1 else out), guided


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
    base, base_scale : callable, float
        A frozen base policy (mode "aim"): a batched callable from observations (the env's, plus
        the identified wind with ``wind_features``) to actions, whose action moves the aim point by
        ``base_scale`` L per unit before the agent's correction; the agent's observation gains
        the base's action (two columns, last).
    base_smoothing : float
        In [0, 1): fly and show the base's proposals averaged along each parachute's descent
        (:class:`SmoothedBase`, weight ``base_smoothing`` on the past per control step); 0 (the
        default): the base's own proposal at every step.
    base_policy : path
        A policy folder to load as ``base`` and ``base_scale`` (:func:`agents.training.base_actor`;
        an aim residual with the same ``wind_features``): the form a config file can name, e.g. for
        rl-zoo3.
    residual_cost : float
        Subtracted from every step's reward per unit of the agent's squared action, ``|a|^2`` (a
        training device: a correction the return does not pay for decays to zero, the baseline's
        or the base's own flight; the vector wrapper charges nothing on a NEXT_STEP restart step,
        whose action the env ignores). 0 (the default) leaves the env's reward as it is.
    guidance_gains : dict, optional
        Overrides of :class:`parachute_env.guidance.GuidanceGains` for the guidance the agent
        corrects (say :data:`parachute_env.guidance.TURN_AROUND_GAINS`); the default law without.
    wind_moments : int
        With ``wind_features``: that many Legendre moments of the identified wind's deviation over
        the remaining height after the identifier's columns (:func:`identified`; a base reads the
        observation without them, the agent sees them before the base's action).
    shaping : {None, "hold"}
        "hold" (mode "aim", the env's ``reward: "landing"``): potential-based reward shaping whose
        potential is minus the cost of landing from here with the aim offset just flown held
        (:class:`HoldPotential`, one closed-loop rollout per parachute and step on the batch
        integrator). Every episode's return stays the env's (the potential is 0 at its start and
        end); each step's reward says how much that step's aim moved the landing it heads for.
        None (the default): the env's reward.
    shaping_every : int
        Find the potential anew every this many steps (of the wrapper, all parachutes at once) and
        hold it in between: the rollouts cost 1 / shaping_every as much, the credit comes in steps
        of that many control steps; the return is the env's whatever the value.
    predictor : dict, optional
        With ``wind_features`` (mode "aim", no base): the agent corrects the predictor-corrector
        guidance (:class:`agents.predictor.PredictorCorrector` with these ``gain``, ``every``,
        ``max_offset``) instead of the plain guidance: the aim point is moved by the predictor's
        offset, which one model rollout in the identified wind corrects at every ``every``-th step,
        plus the agent's correction. With ``agent_in_rollouts`` (the default) each rollout holds the
        agent's correction of the step before as well, so the predictor corrects the agent too (an
        agent's constant correction is taken back by the predictor; what the agent can change is
        how the aim gets there); with false the rollouts hold the predictor's offset alone and the
        agent's correction lands on top. The agent sees the offset and the last predicted landing
        error (four columns after the identifier's). ``agent_fade`` = H > 0 fades the agent's
        correction over the last H L of height (times min(1, h / H)), where the predictor could
        not take it back. A zero action flies the predictor-corrector exactly.
    """

    def __init__(self, env: gym.Env, scale: float = 1.0, mode: str = "aim", wind_features: bool = False,
                 base=None, base_scale: float = 0.0, base_policy=None, residual_cost: float = 0.0,
                 guidance_gains: dict | None = None, shaping: str | None = None, shaping_every: int = 1,
                 wind_moments: int = 0, base_smoothing: float = 0.0, predictor: dict | None = None):
        super().__init__(env)
        self._setup(env, scale, mode, wind_features, None, base, base_scale, base_policy, residual_cost, guidance_gains,
                    shaping, shaping_every, wind_moments, base_smoothing, predictor)
        self.observation_space = self._space(env.observation_space)

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._phi[:] = 0.0
        self._shape_clock = 0
        return self._observe(obs), info

    def step(self, action):
        return _residual_step(self, action, (2,), "action")


class ResidualGuidanceVector(_Residual, VectorWrapper):
    """:class:`ResidualGuidance` for the native vector env (or any Gymnasium vector env of a
    ParachuteGlide id). Under NEXT_STEP autoreset the action of a restart step is ignored by the
    env, whatever the guidance makes of it."""

    def __init__(self, env, scale: float = 1.0, mode: str = "aim", wind_features: bool = False,
                 base=None, base_scale: float = 0.0, base_policy=None, residual_cost: float = 0.0,
                 guidance_gains: dict | None = None, shaping: str | None = None, shaping_every: int = 1,
                 wind_moments: int = 0, base_smoothing: float = 0.0, predictor: dict | None = None):
        super().__init__(env)
        self._setup(env, scale, mode, wind_features, env.num_envs, base, base_scale, base_policy, residual_cost,
                    guidance_gains, shaping, shaping_every, wind_moments, base_smoothing, predictor)
        self._restarting = None  # the sub-envs whose next step is a NEXT_STEP restart
        if self.wind_features or self.base is not None:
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
        if mask is None:
            self._phi[:] = 0.0
            self._shape_clock = 0
        else:
            self._phi[np.asarray(mask, dtype=bool)] = 0.0
        if self._restarting is not None:
            self._restarting = self._restarting & ~np.asarray(mask, dtype=bool) if mask is not None else None
        return self._observe(obs), info

    def step(self, actions):
        obs, reward, terminated, truncated, info = _residual_step(self, actions, (self.num_envs, 2), "actions",
                                                                  observe=False)
        if (self.wind_features or self.base is not None) and "final_obs" in info:
            # SAME_STEP autoreset: the episodes that ended leave their last observation in the info.
            # It gets the identified columns of the episode it ends, taken before the restart is seen
            # (the other rows see their observation twice: a zero interval, which adds nothing),
            # and the base's action there.
            ended = np.asarray(info["_final_obs"], dtype=bool)
            last = np.array(obs, copy=True)
            last[ended] = np.stack(list(info["final_obs"][ended]))
            seen = identified(self.identifier, last, self.wind_moments)[0] if self.wind_features else last
            if self.predictor is not None:
                # The predictor's columns as the agent saw them on the episode's last step: its
                # rollouts run from the env's state, which has restarted.
                seen = predictor_columns(self.predictor, seen)
            if self.base is not None:
                seen = self._with_base(seen)[0]
            final = info["final_obs"].copy()
            for i in np.flatnonzero(ended):
                final[i] = seen[i]
            info = {**info, "final_obs": final}
        return self._observe(obs), reward, terminated, truncated, info


class ActionRepeat(gym.Wrapper):
    """Hold every action of the agent for ``repeat`` control steps of ``env`` (action repeat, as the
    DeepMind Control benchmarks fly SAC): one agent step is up to ``repeat`` env steps, its reward the
    sum of theirs, and an episode that ends inside the hold ends the agent's step there (with that
    step's observation and info). Outside :class:`ResidualGuidance` it holds the agent's correction
    while the guidance still acts on every control step:

    >>> import gymnasium as gym, parachute_env
    >>> from agents.wrappers import ActionRepeat, ResidualGuidance
    >>> env = ActionRepeat(ResidualGuidance(gym.make("ParachuteGlideCalm-v0"), scale=1.0), repeat=4)

    A policy trained so flies the same way when loaded (:func:`agents.training.load_policy` holds its
    action ``repeat`` control steps, from each episode's first)."""

    def __init__(self, env: gym.Env, repeat: int):
        super().__init__(env)
        whole_number("repeat", repeat, 1)
        self.repeat = int(repeat)

    def step(self, action):
        total = 0.0
        for _ in range(self.repeat):
            obs, reward, terminated, truncated, info = self.env.step(action)
            total += float(reward)
            if terminated or truncated:
                break
        return obs, total, terminated, truncated, info
