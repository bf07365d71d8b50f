"""ParachuteGlide-v0: steer the gliding parachute of de Matteis and de Socio onto a landing target."""

from __future__ import annotations

import sys
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.wrappers import TimeLimit

from ..rendering import GlideRenderer
from .task import (check_actions, check_seed, check_starts, INFO_KEYS, N_OBS, REASONS, RUNNING, SUCCESS_RADIUS, TIME_LIMIT, GlideTask, env_config,
                    observation_bounds)

#: How many callers up reset() looks for a TimeLimit wrapper around the env.
_WRAPPER_DEPTH = 32
#: ``termination_code`` of :func:`numeric_info`: -1 while flying, else the index of the reason in REASONS.
REASON_CODES = {"": -1, **{reason: i for i, reason in enumerate(REASONS)}}


def numeric_info(info: dict) -> dict:
    """``info`` (a single env's, a vector env's, with its ``final_info``) with every value a number:
    ``termination_reason`` (a str, or an object array of them) replaced by ``termination_code``
    (:data:`REASON_CODES`: -1 while flying, else the index into REASONS; int64), its mask
    ``_termination_reason`` by ``_termination_code``. For libraries that turn every info entry
    into a tensor (torchrl); the env does it itself with ``numeric_info=True``."""
    out = {}
    for key, value in info.items():
        if isinstance(value, dict):
            out[key] = numeric_info(value)
        elif key == "termination_reason":
            if isinstance(value, np.ndarray):
                out["termination_code"] = np.array([REASON_CODES[v or ""] for v in value], dtype=np.int64)
            else:
                out["termination_code"] = np.int64(REASON_CODES[value])
        elif key == "_termination_reason":
            out["_termination_code"] = value
        else:
            out[key] = value
    return out


class ParachuteGlideEnv(gym.Env):
    r"""
    ## Description

    A symmetric parachute with its payload glides down from z1 ~ 0 to the ground at z1 = 60 (earth
    axes, z1 positive down, lengths in units of the canopy-payload distance L) in a horizontal wind
    along +x1 (or along a direction drawn per episode, ``wind_direction_range``). The model is the 5-degree-of-freedom glide model of G. de Matteis and L. M. de Socio,
    *Effects of Random Initial Conditions and Deterministic Winds on Simulated Parachute Motion*,
    with the corrected equations derived in the docstring of ``parachute_env.dynamics``. The drop starts with a
    random pitch angle theta0 drawn from the paper's beta law; the agent pulls the risers (two
    steering moments) to land as close as possible to a target on the ground. With a zero action
    the parachute is exactly the paper's uncontrolled one.

    ## Action Space

    ``Box(-1, 1, (2,), float32)``: steering angular accelerations about the body x axis (roll,
    added to dp/dt) and the body y axis (pitch, added to dq/dt), each equal to
    ``action * control_authority`` (nondimensional, default 0.05; the gravity restoring moment at
    theta = 10 deg is about 0.0055). Out-of-range actions are clipped; NaN or infinite actions raise
    ``ValueError``. The action is held over the control interval ``control_dt``.

    ## Observation Space

    ``Box(low, high, (14,), float32)`` with finite bounds (``env.observation_space``):

    | Num | Observation                               | Min            | Max           | Unit          |
    |-----|-------------------------------------------|----------------|---------------|---------------|
    | 0   | pitch angle theta                         | -pi/2          | pi/2          | rad           |
    | 1   | roll angle phi                            | -pi/2          | pi/2          | rad           |
    | 2   | sin(yaw angle psi)                        | -1             | 1             |               |
    | 3   | cos(yaw angle psi)                        | -1             | 1             |               |
    | 4-6 | air velocity u, v, w of the mass centre   | -rate_limit    | rate_limit    | V0* (body)    |
    | 7-8 | body rates p, q                           | -rate_limit    | rate_limit    | V0*/L         |
    | 9   | x1 - target x (payload)                   | -bound         | bound         | L             |
    | 10  | y1 - target y                             | -bound         | bound         | L             |
    | 11  | height above ground z_ground - z1         | -1             | z_ground+bound| L             |
    | 12  | wind speed V_w at the payload, clipped    | -20            | 20            | V0*           |
    | 13  | wind shear dV_w/dz1, clipped              | -20            | 20            | V0*/L         |

    Columns 12 and 13 are the true wind along its direction by default; ``config["wind_columns"]``
    makes them the parachute's own estimate ("estimated") or 0 ("none", bounds 0 too): see
    Uncertainty below.

    ``bound = position_limit`` plus the distance one control interval can cover at the rate limit
    and a 20 V0* wind. Observations never contain NaN and never leave the space: an episode ends
    (attitude failure, divergence or out of bounds) before a state could, and the position entries
    are clipped to the bounds in the one case that can outrun them (a wind stronger than 20 V0*).

    With ``config["sensor_noise"]`` the observation is a measurement (see Uncertainty below),
    clipped to the same bounds.

    ## Uncertainty: hidden parameters, sensors, the wind's direction and forecast, the truth in info

    Six config keys, each off by default (a config without them flies bit for bit as before;
    the exact rules are in the comments of ``parachute_env.envs.config``):

    * ``params_ranges`` (default None): ``{field: (low, high)}`` over ``CNalpha``, ``CT0``,
      ``CTalpha``, ``alpha0``, ``i``, ``k``, ``R1``, ``R2``. Each episode flies ``config["params"]``
      with these fields drawn uniformly, independently, once the start is drawn, from a child
      stream of the episode's generator (the start draws, this episode's and every later one's,
      are unchanged). The drop is the drawn parachute's trim; the target disc, the reachable-target
      probe and the reward's reach R use the nominal ``config["params"]``, which is what a
      deployable controller is given. The drawn values are never in the observation.
    * ``sensor_noise`` (default None): ``{group: std}`` with groups ``"attitude"`` (theta, phi,
      psi; rad), ``"air_velocity"`` (u, v, w; V0*), ``"rates"`` (p, q; V0*/L), ``"position"`` (x1,
      y1 to the target; L), ``"height"`` (L), ``"wind"`` (speed V0*, shear V0*/L), each a number
      or one per column, and ``"position_bias"`` (L per step, one or two values): a random walk
      from 0 at reset added to the position columns, each step adding N(0, s^2) per axis. Every
      measurement (at reset and after each step) is the exact observation plus zero-mean Gaussian
      noise of these stds (psi's noise enters sin/cos psi, which stay on the unit circle),
      clipped to the observation space. The noise comes from the episode's child stream, so the
      vector env's sub-env i measures exactly as the single env reset with seed s + i.
      ``"ground_velocity"`` (V0*, one or two values) is the GNSS ground velocity's noise, which
      the estimated wind columns read.
    * ``wind_columns`` (default ``"true"``): ``"estimated"`` makes column 12 the wind a real
      parachute can form, its GNSS ground velocity minus its air velocity (the measured air
      velocity and rates rotated to earth axes by the measured attitude), projected on the told
      forecast's direction: without noise V_w cos(chi - chi_f), with the sensors' noise carried
      through; column 13 the finite difference of successive estimates over the measured height
      change (at reset, the forecast's shear). ``"none"``: both columns 0.
    * ``wind_direction_range`` (default None): (low, high) radians; each episode's wind blows
      along a direction drawn uniformly from it (the built-in winds' ``direction``). The target
      disc's drift point rotates with the wind, and the reachable-target probe's guidance law
      aims knowing the direction.
    * ``wind_forecast_error`` (default None): standard deviations ``{"mean", "amplitude",
      "omega", "phase", "direction"}`` (a shear wind: ``"scale"``, ``"x_gradient"``,
      ``"direction"``) of Gaussian errors added to the episode's true wind to make the forecast
      the controller is told, drawn from a child stream of its own. With this key or
      ``wind_direction_range``, every info holds ``wind_forecast``: the forecast's kernel row,
      float64 (6,) (code, the four formula parameters, direction), constant over the episode;
      ``parachute_env.wind.forecast_wind(row)`` gives the wind object, and
      ``parachute_env.envs.task.forecast_of(config)`` the no-error forecast of a config's wind.
    * ``info_truth`` (default False): True adds ``true_params`` ((8,) float64, the parachute's
      GlideParams in ``parachute_env.params.FIELDS`` order), ``true_state`` ((11,) float64) and
      ``true_obs`` (the noise-free (14,) float32 observation, the true wind columns) and
      ``true_wind`` (the episode's true wind as a kernel row, (6,) float64; NaN for a custom wind)
      to every info, after INFO_KEYS (and ``wind_forecast``), for analysis code; a deployable
      controller never reads them.

    An unknown field or group, a range that is not a finite pair with low <= high, a value the
    model refuses (alpha0 outside (0, pi/2), i or k not positive), a C_Nalpha range reaching the
    stability boundary (:func:`parachute_env.stability.stability_boundary`, at any corner of the
    other ranges) while the nominal parachute is stable, a noise std that is negative, non-finite
    or of the wrong count, an unknown ``wind_columns``, a direction range that is not a finite pair
    with low <= high, a forecast error of an unknown field or a negative or non-finite std, a
    direction range or forecast error for calm air or a custom wind: ``ValueError`` naming the key,
    when the env is built.

    ## Rewards

    With d the horizontal distance from the payload to the target and R = z_ground tan(alpha0) the
    reach of a steady glide (27.98 L by default), each step gives the potential-based shaping
    ``(d_prev - d) / R`` minus ``effort_cost * |action|^2`` (default 0.01). Touchdown adds
    ``-miss / R``; a failure adds ``-d / R - failure_penalty`` (default 1). The return of a landed
    episode is therefore ``(d0 - 2 miss) / R - effort``: for a given start it falls linearly with
    the landing miss.

    ``config["reward"] = "landing"`` (the objective the shipped policies train on) replaces this by
    the miss itself, in L: ``-effort_cost * |action|^2`` per step, ``-miss`` at touchdown, and
    ``-d - failure_penalty`` at any other end, a truncation at the step limit included (with
    ``effort_cost`` 0.001 and ``failure_penalty`` 10, ``agents.training.landing_config()``).
    ``config["miss_scale"]`` = s > 0 (landing reward only; default 0: the miss itself) makes the
    touchdown penalty ``s ln(1 + miss / s)``: the miss for misses well under s, growing with its
    logarithm beyond, so that halving a small miss earns as much as halving a large one.

    ## Starting State

    Eq. 22 of the paper: mass centre at the origin, the air velocity (sin alpha0, 0, cos alpha0) in
    earth axes, phi = psi = p = q = 0, and theta0 = lo + (hi - lo) s with s ~ Beta(a + 1, b + 1)
    (defaults: ``theta0_range`` = (0, 10 deg), a = b = 2, the paper's small-perturbation case). The
    wind is ``config["wind"]`` (default: the paper's 1 + 0.1 sin(0.1 z1)), with its omega, amplitude
    and phase (and direction, ``wind_direction_range``) drawn uniformly per episode from
    ``wind_omega_range`` etc. when these are set. The
    target is drawn uniformly in a disc of radius ``target_radius * R`` (default 0.5 R) around the
    drift point: where the steady glide would land in this wind, less the glide's own run (for a
    wind with a direction, the glide flown along the wind)
    (``target_density="radius"`` draws its distance from the drift point uniformly instead, as many
    targets near the centre of the reach as near its edge).
    With ``target_reachable`` (the Gusty preset) the drawn target is then moved to where the
    guidance law :class:`parachute_env.guidance.GuidanceController`, aimed at it, lands from this
    start in this wind: a point a controller reaches exactly (near the wind resonance part of the
    disc is out of reach).
    ``reset(options=...)`` accepts ``{"theta0": float (rad), "wind": wind or None, "target": (x, y)}``
    to replay the paper's exact cases.
    A drawn start that the rules refuse (the steady glide does not land in the drawn wind, the
    target lies beyond ``position_limit``, the start is faster than ``rate_limit``) is drawn again
    from the same generator (the laws above, conditioned on a valid start), so a reset with drawn
    values never fails for an unlucky draw; a refused value that no redraw changes (one given in
    ``options``, a fixed wind or theta0) raises ``ValueError`` naming it, as does a config refused
    1000 draws in a row. A config that can produce no valid start without ``options`` (a fixed wind
    the steady glide does not land in), or whose trial starts are refused nine times in ten, is
    refused when the env is built (:func:`parachute_env.envs.task.check_starts`), so that an
    autoreset inside ``step`` never raises. After a ``reset`` that raised, ``step`` raises ``RuntimeError`` until a
    reset succeeds.

    ## Episode End

    Termination: touchdown (``termination_reason`` "landed", the state interpolated at the ground
    crossing, not the last sub-step), |theta| or |phi| reaching ``theta_limit`` / ``phi_limit``
    (80 deg; "attitude_failure"), a speed or rate beyond ``rate_limit`` ("diverged"), or the payload
    farther than ``position_limit`` from the target along x1 or y1 ("out_of_bounds"). Truncation:
    after ``max_episode_steps`` control steps, reason "time_limit" (a descent takes about 130).
    The limit is the smallest of ``config["max_episode_steps"]`` (default 400), a
    ``max_episode_steps`` keyword to the constructor, the env's spec, and every ``TimeLimit`` wrapper
    around the env (``gymnasium.wrappers.TimeLimit(gym.make(id), 50)`` ends at step 50 with reason
    "time_limit"): the ids are registered with ``max_episode_steps=400``
    (``gym.spec(id).max_episode_steps``, so ``TimeAwareObservation`` accepts ``gym.make(id)``), and
    ``gym.make(id, max_episode_steps=N)`` wraps the env in a TimeLimit of N, which the env reads
    from the wrapper at reset and applies itself, ending on the same step with reason
    "time_limit". Longer episodes need both: ``gym.make(id, max_episode_steps=N,
    config={"max_episode_steps": N})``.

    ## Info

    Every ``info``, from ``reset`` and from each ``step``, holds the same keys
    (``parachute_env.envs.glide.INFO_KEYS``) of the same types: the numbers as numpy scalars
    (``np.float64``, ``is_success`` an ``np.bool_``), ``landing_point`` a ``(2,)`` float64 array
    and ``termination_reason`` a ``str``: while the parachute flies, its current values; at the
    episode's end, the episode's results. A told forecast adds ``wind_forecast``
    (``parachute_env.envs.task.FORECAST_KEYS``) and ``config["info_truth"]`` the hidden truth
    (``parachute_env.envs.task.TRUTH_KEYS``, see Uncertainty) after these keys.

    | Key                  | While flying                         | At the end                              |
    |----------------------|--------------------------------------|-----------------------------------------|
    | ``distance``         | horizontal payload-target distance   | the same, at the end                    |
    | ``landing_point``    | payload (x1, y1), float64 array      | where it landed (or ended)              |
    | ``miss_distance``    | equal to ``distance``                | the landing miss (L)                    |
    | ``flight_time``      | time since the drop                  | the flight time (at touchdown)          |
    | ``max_abs_theta``    | max abs(theta) so far                | over the episode                        |
    | ``control_effort``   | integral of abs(action)^2 dt so far  | over the episode                        |
    | ``termination_reason``| ``""``                              | one of ``REASONS``                      |
    | ``is_success``       | False                                | landed within ``SUCCESS_RADIUS`` (0.5 L)|

    ``is_success`` is what SB3 logs as the success rate. The radius, 0.5 L (half the
    canopy-payload distance, under 2 % of the reach R), is a landing on the target at the scale of
    the parachute itself; it is a module constant, ``parachute_env.envs.glide.SUCCESS_RADIUS``.

    ## Arguments

    ``gym.make("ParachuteGlide-v0", render_mode=None, config=None, **overrides)``; ``config`` and
    keyword overrides update ``parachute_env.envs.DEFAULT_CONFIG``: ``params`` (GlideParams),
    ``z_ground``, ``control_dt`` (0.5) and ``substep_dt`` (0.05, the RK4 step), ``theta0_range``,
    ``beta_a``, ``beta_b``, ``wind``, ``wind_omega_range``, ``wind_amplitude_range``,
    ``wind_phase_range``, ``target_radius``, ``target_density``, ``control_authority``, ``effort_cost``,
    ``failure_penalty``, ``miss_scale``, ``theta_limit``, ``phi_limit``, ``rate_limit``, ``position_limit``,
    ``max_episode_steps``, ``reward`` ("progress" or "landing"), ``target_reachable``,
    ``params_ranges``, ``sensor_noise``, ``info_truth``, ``wind_columns``, ``wind_direction_range``,
    ``wind_forecast_error`` (see Uncertainty). An unknown
    keyword raises the ``TypeError`` Python raises for an unexpected keyword argument (with the
    list of keys); an unknown key inside ``config`` raises ``ValueError``. A ``max_episode_steps``
    keyword lowers ``config["max_episode_steps"]`` (the smaller limit wins; see Episode End).
    ``preset`` (set by the registered ids other than ``ParachuteGlide-v0``) names the entry of
    :data:`parachute_env.envs.presets.PRESETS` that ``config`` updates.

    >>> import gymnasium as gym, parachute_env
    >>> env = gym.make("ParachuteGlide-v0", control_authority=0.03)
    >>> obs, info = env.reset(seed=0, options={"theta0": 0.1, "wind": None})
    >>> obs.shape
    (14,)

    ## Vectorized environment

    ``gym.make_vec("ParachuteGlide-v0", num_envs=N, vectorization_mode="vector_entry_point")``
    returns :class:`parachute_env.envs.ParachuteGlideVectorEnv`, which steps all N parachutes in one
    batched call of the same physics, in any of Gymnasium's autoreset modes (``autoreset_mode=``
    NEXT_STEP, the default, SAME_STEP or DISABLED).

    The env can be pickled and deep-copied, rendered or not (the renderer is rebuilt on demand).
    ``render_mode="rgb_array"`` returns each frame; ``"human"`` shows it in a matplotlib window and
    on a machine without a display (a non-interactive matplotlib backend such as Agg) draws
    nothing, silently, instead of spending a frame's drawing (about 0.2 s) on every step.
    The vector env renders too (``render_mode="rgb_array"``: the first parachute), so video
    recorders work over it.

    >>> envs = gym.make_vec("ParachuteGlide-v0", num_envs=8, vectorization_mode="vector_entry_point")
    >>> obs, infos = envs.reset(seed=0)
    >>> obs.shape
    (8, 14)
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 30}

    def __init__(self, render_mode: str | None = None, config: dict | None = None, preset: str | None = None,
                 **overrides: Any):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self.preset = preset
        limit = overrides.pop("max_episode_steps", None)
        self.numeric_info = _numeric_flag(overrides.pop("numeric_info", False))
        self.config = env_config(type(self).__qualname__ + ".__init__", preset, config, overrides, limit)
        self.render_mode = render_mode
        self._task = GlideTask(self.config, 1)
        check_starts(self.config, type(self).__qualname__)
        low, high = observation_bounds(self.config)
        self.observation_space = spaces.Box(low, high, shape=(N_OBS,), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self._steps = 0
        self._limit = self.config["max_episode_steps"]
        self._done = True
        self._reset_error: str | None = None
        self._renderer = None
        self._history: list[np.ndarray] = []

    def _step_limit(self) -> int:
        """The episode's step limit: config["max_episode_steps"], lowered to the limit of this
        env's spec and of a TimeLimit wrapper around it (``gym.make`` adds one with the
        registered or the given ``max_episode_steps``, and a user may add their own; the env
        truncates itself on the same step as the tightest, so that the final info says
        "time_limit"). The wrappers are those whose reset() is calling this env's, found on the
        call stack (up to _WRAPPER_DEPTH frames): Gymnasium gives a wrapped env no other sign of a
        TimeLimit around it (``gym.make`` even clears ``max_episode_steps`` in the env's own spec)."""
        limit = self.config["max_episode_steps"]
        spec_limit = getattr(self.spec, "max_episode_steps", None)
        if spec_limit is not None:
            limit = min(limit, int(spec_limit))
        frame = sys._getframe(2)
        for _ in range(_WRAPPER_DEPTH):
            if frame is None:
                break
            caller = frame.f_locals.get("self")
            # Every TimeLimit around the env, not only the innermost: a user's own
            # TimeLimit(gym.make(id), 50) wraps gym.make's TimeLimit(400).
            if isinstance(caller, TimeLimit) and caller.unwrapped is self:
                limit = min(limit, int(caller._max_episode_steps))
            frame = frame.f_back
        return limit

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        check_seed("seed", seed)
        super().reset(seed=seed)
        self._done = True  # until the reset below succeeds
        try:
            self._task.reset(np.array([0]), [self.np_random], [options])
        except Exception as err:
            self._reset_error = f"{type(err).__name__}: {err}"
            raise
        self._reset_error = None
        self._limit = self._step_limit()
        self._steps = 0
        self._done = False
        # The path is kept for rendering only (render() needs a render_mode).
        self._history = [self._task.X[0].copy()] if self.render_mode is not None else []
        if self.render_mode == "human":
            self.render()
        info = self._task.info(0)
        return self._task.observe()[0], numeric_info(info) if self.numeric_info else info

    def step(self, action):
        if self._done:
            if self._reset_error is not None:
                raise RuntimeError(f"step() after a reset() that failed ({self._reset_error}): "
                                   "call reset() again")
            raise RuntimeError("step() called on an ended episode: call reset() first")
        action = check_actions(action, (2,))
        res = self._task.step(action[None, :])
        self._steps += 1
        terminated = bool(res.terminated[0])
        truncated = not terminated and self._steps >= self._limit
        reward = float(res.reward[0])
        if truncated:
            reward += self._task.time_limit_reward(0)
        reason = int(res.reason[0]) if terminated else TIME_LIMIT if truncated else RUNNING
        info = self._task.info(0, reason)
        self._done = terminated or truncated
        if self.render_mode is not None:
            self._history.append(self._task.X[0].copy())
        if self.render_mode == "human":
            self.render()
        return res.obs[0], reward, terminated, truncated, numeric_info(info) if self.numeric_info else info

    def __getstate__(self):
        # The renderer holds matplotlib objects (modules, figures): dropped, and rebuilt by the next render().
        state = self.__dict__.copy()
        state["_renderer"] = None
        return state

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        if self._done and not self._history:
            raise RuntimeError("render() called before reset()")
        if self.render_mode == "human" and not _can_show():
            # Nothing can be shown (no display): drawing would cost ~0.2 s a step for no window. No
            # warning either: checkers (SB3's check_env) render every mode with warnings as errors.
            return None
        if self._renderer is None:
            self._renderer = GlideRenderer(self.config, human=self.render_mode == "human",
                                           fps=self.metadata["render_fps"])
        frame = self._renderer.draw(np.array(self._history), self._task.target[0], self._task.winds[0],
                                    float(self._task.T[0]))
        return frame if self.render_mode == "rgb_array" else None

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


#: matplotlib's backends that draw to files or buffers only: "human" rendering shows nothing there.
_NON_INTERACTIVE = {"agg", "cairo", "pdf", "pgf", "ps", "svg", "template"}


def _can_show() -> bool:
    """Whether matplotlib can open a window (an interactive backend, which needs a display)."""
    try:
        import matplotlib
    except ImportError:
        return True  # the renderer raises its own ImportError naming the extra
    backend = str(matplotlib.get_backend()).lower()
    return backend not in _NON_INTERACTIVE


def _numeric_flag(value) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"numeric_info must be True or False, got {value!r}")
    return bool(value)


__all__ = ["ParachuteGlideEnv", "REASONS", "REASON_CODES", "SUCCESS_RADIUS", "INFO_KEYS", "numeric_info"]
