"""Predictor-corrector guidance: the guidance law whose aim point is corrected by one model rollout.

:class:`PredictorCorrector` is a classical controller in the family of the numerical
predictor-corrector guidance of atmospheric entry: at every ``every``-th control step of a
parachute it *predicts* where it will land, one closed-loop rollout of the model to the ground
(:meth:`parachute_env.envs.task.GlideTask.fly`, the env's own compiled integrator) under the
guidance law aimed at ``target + c``, and *corrects* the aim offset ``c`` against the predicted
landing error ``e`` (landing point minus target, L, earth axes):

    c <- clip(c - gain * e, -max_offset, max_offset).

If the landing moved one for one with the aim point (Jacobian I), ``gain = 1`` would land on the
target after one correction; the landing moves less than that where the guidance saturates near the
edge of its reach, and a gain below 1 damps the corrections made on an early, still uncertain wind.
The default (``gain=0.5``, every step) was chosen on the tuning seeds 45000-45199 of
``ParachuteGlideGusty-v0`` (see the README); it is a fixed-point iteration whose fixed point, in an
exactly known model and wind, is a plan that lands on the target.

``wind="identified"`` (the default) is the controller a real parachute could fly: it knows the
model, not the wind; its rollouts fly the altitude-periodic law identified from its own
observations so far (:class:`agents.wind_id.WindIdentifier`), and both the flight's guidance and
the rollouts' read that law's mean wind ahead (as :class:`agents.guidance.WindIdentifiedGuidance`
does). It corrects from an episode's second observation on (the first cannot give omega).
``wind="true"`` rolls out in the episode's own wind with the guidance reading the wind felt, so a
prediction is the flight it predicts: a check of the controller, not a controller to fly.

Compute: one rollout to the ground per parachute per ``every`` control steps, each ``control_dt /
substep_dt`` RK4 steps of the 11-state model per control step left (:meth:`compute_per_decision`).
The rollouts start from the env's state, which the observation holds (attitude, velocities, rates,
position relative to the target, height) together with the target and the model parameters, so it
binds to the env as :class:`agents.planner.Planner` does.

>>> import gymnasium as gym, parachute_env
>>> from agents.predictor import PredictorCorrector
>>> envs = gym.make_vec("ParachuteGlideGusty-v0", num_envs=2, vectorization_mode="vector_entry_point")
>>> obs, _ = envs.reset(seed=0)
>>> npc = PredictorCorrector().bind(envs)
>>> npc(obs).shape
(2, 2)
"""

from __future__ import annotations

import numpy as np

from parachute_env.dynamics import Z1
from parachute_env.envs.task import LANDED, GlideTask, make_config
from parachute_env.guidance import GuidanceController
from parachute_env.validate import finite_real, whole_number
from parachute_env.wind import ALTITUDE_PERIODIC, WindBatch

from .guidance import check_guidance_gains
from .rollouts import bound_task, rollout_sim, steps_left
from .wind_id import WindIdentifier, read_law_ahead

__all__ = ["PredictorCorrector", "PREDICTOR_WINDS"]

#: What the rollouts of a :class:`PredictorCorrector` fly: the wind it identifies, or the episode's own.
PREDICTOR_WINDS = ("identified", "true")


class PredictorCorrector:
    """**Oracle.** The guidance law aimed at ``target + c``, ``c`` corrected by the landing one model
    rollout predicts (see the module). Its rollouts start from the bound env's true state and fly
    its true parameters (``privileged = True``): every table labels it an oracle.

    Parameters
    ----------
    config : dict, optional
        The full task config (``env.unwrapped.config``); if given, the env bound must have it
        (apart from the keys that shape only the reward). Default: the bound env's own.
    gain : float
        Fraction of the predicted landing error taken off the aim offset per correction, in (0, 2).
    every : int
        Control steps between a parachute's corrections (>= 1); in between it flies the offset it has.
    max_offset : float
        Largest aim offset per earth axis (L).
    wind : {"identified", "true"}
        What the rollouts fly (see the module).
    **gains
        :class:`parachute_env.guidance.GuidanceGains` of the guidance flown and rolled out (not the
        aim point, which is the controller's).
    """

    #: Reads the simulator's true state (agents.evaluation.is_privileged).
    privileged = True

    def __init__(self, config: dict | None = None, *, gain: float = 0.5, every: int = 1, max_offset: float = 20.0,
                 wind: str = "identified", **gains) -> None:
        self._given = None if config is None else make_config(config)  # what a bound env must match
        self.config = self._given
        self.gain = finite_real("gain", gain, positive=True)
        if self.gain >= 2.0:
            raise ValueError(f"gain must lie in (0, 2) (2 and above overshoot without converging), got {gain}")
        self.every = whole_number("every", every, 1)
        self.max_offset = finite_real("max_offset", max_offset, positive=True)
        if wind not in PREDICTOR_WINDS:
            raise ValueError(f"wind must be one of {PREDICTOR_WINDS}, got {wind!r}")
        self.wind = wind
        for key in ("aim_x", "aim_y"):
            if key in gains:
                raise ValueError(f"{key}: the predictor-corrector sets the aim point itself")
        self.gains = check_guidance_gains(gains)  # an unknown or bad gain is refused here, by name
        self._task: GlideTask | None = None
        self._sims: dict[int, GlideTask] = {}
        self.rollouts = 0  # rollouts to the ground so far
        self.rollout_steps = 0  # their control steps
        self.decisions = 0  # per-parachute control steps flown so far

    def bind(self, env) -> "PredictorCorrector":
        """Read the state, target (and, with ``wind="true"``, the wind) of ``env`` (a ParachuteGlide
        vector env or single env, wrapped or not) at every call. Returns self."""
        base, task = bound_task(env, self._given, "the predictor-corrector")
        if self._task is None or self._task.cfg is not base.config:
            self.config = dict(base.config)
            self.guidance = GuidanceController(self.config, **self.gains)
            self._sims.clear()
        if self.wind == "identified":
            # Raises for a wind the identifier cannot fit (only altitude-periodic winds and calm air).
            self._identifier = WindIdentifier(self.config, task.n)
        elif not task.compilable.all():
            raise ValueError("the predictor-corrector rolls out on the compiled kernel: it needs calm air or a "
                             "built-in wind")
        self._task = task
        n = task.n
        self._offset = np.zeros((n, 2))
        self._extra = np.zeros((n, 2))  # what was flown on top of the offset on the last step (hold())
        self._fade = 0.0  # the height over which that extra fades (hold())
        self._error = np.zeros((n, 2))
        self._age = np.zeros(n, dtype=np.int64)
        self._last_t = np.full(n, np.inf)
        self._guided = None
        return self

    @property
    def offset(self) -> np.ndarray:
        """The aim offset ``c`` every parachute flies now (L, earth axes), shape (n, 2)."""
        return self._offset.copy()

    @property
    def error(self) -> np.ndarray:
        """Each parachute's last predicted landing error (landing point minus target, L) of the
        offset it flew before its last correction; 0 before its first, shape (n, 2)."""
        return self._error.copy()

    def update(self, obs: np.ndarray) -> np.ndarray:
        """Take every parachute's observation of this control step (shape (n, 14), the bound env's
        state), correct the offsets of those due and return what the flight's guidance reads (the
        observation, with the identified wind ahead in place of the wind felt with
        ``wind="identified"``), float64 (n, 14). :attr:`offset` and :attr:`error` are then this
        step's."""
        task = self._task
        if task is None:
            raise RuntimeError("bind the predictor-corrector to an env first: PredictorCorrector(...).bind(env)")
        o = np.asarray(obs, dtype=np.float64).reshape(task.n, -1)[:, :14]
        # A parachute whose clock went back, or stands at 0, has started a new episode: it flies
        # without an offset. One whose clock did not move (seen again in the same control step, as
        # a vector env's partial reset shows the rows that go on) is not corrected again.
        new = (task.T <= self._last_t - 1e-12) | (task.T <= 1e-12)
        moved = new | (task.T > self._last_t + 1e-12)
        self._offset[new] = 0.0
        self._extra[new] = 0.0
        self._error[new] = 0.0
        self._age[new] = 0
        self._last_t = task.T.copy()
        start = 0
        if self.wind == "identified":
            guided = self._identifier.guidance_obs(o, self._identifier.update(o))
            start = 1  # the identifier needs two observations for omega
        else:
            guided = o.copy()
        age = self._age - start
        due = moved & (age >= 0) & (age % self.every == 0)
        if due.any():
            rows = np.flatnonzero(due)
            err, landed = self._predict(rows, self._offset[rows], self._extra[rows])
            ok = rows[landed]
            self._error[ok] = err[landed]
            self._offset[ok] = np.clip(self._offset[ok] - self.gain * err[landed], -self.max_offset, self.max_offset)
        self._age[moved] += 1
        self.decisions += int(moved.sum())
        self._guided = guided
        return guided

    def act(self, guided: np.ndarray, extra: np.ndarray | None = None, fade: float = 0.0) -> np.ndarray:
        """The guidance's actions for ``guided`` (what :meth:`update` returned) aimed at the target
        moved by :attr:`offset`, plus ``extra`` (L, (n, 2)) where given, faded over ``fade`` L
        (:meth:`hold`)."""
        self.hold(extra, fade)
        g = np.array(guided, dtype=np.float64, copy=True)
        g[:, 9:11] -= self._offset + self._faded(self._extra, g)  # obs[9:11] = payload - target
        return self.guidance(g)

    def hold(self, extra: np.ndarray | None, fade: float = 0.0) -> None:
        """Record the aim offset ``extra`` (L, (n, 2); None: 0) flown this step on top of
        :attr:`offset` (an agent's correction), times min(1, h / fade) at the height h where
        ``fade`` > 0: the next correction's rollout holds the whole aim, offset plus extra, faded
        the same way along the rollout's own heights, so the offset converges to the plan that
        lands *with* the extra flown."""
        if self._task is None:
            raise RuntimeError("bind the predictor-corrector to an env first: PredictorCorrector(...).bind(env)")
        self._fade = finite_real("fade", fade, nonneg=True)
        if extra is None:
            self._extra[:] = 0.0
            return
        e = np.asarray(extra, dtype=np.float64).reshape(self._task.n, 2)
        if not np.all(np.isfinite(e)):
            raise ValueError("extra aim offsets must be finite")
        self._extra[:] = e

    def _faded(self, extra: np.ndarray, obs: np.ndarray) -> np.ndarray:
        """``extra`` (n, 2) times min(1, h / fade) at the heights of ``obs`` (all of it without a fade)."""
        if not self._fade:
            return extra
        return extra * np.clip(obs[:, 11] / self._fade, 0.0, 1.0)[:, None]

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        o = np.asarray(obs)
        act = self.act(self.update(o))
        return act[0] if o.ndim == 1 else act

    def predict(self, offsets: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(landing error (n, 2), landed (n,)) of every parachute flying the aim offsets ``offsets``
        (default :attr:`offset`) from where it is now to the ground, in the wind the rollouts fly (the
        law identified at the last :meth:`update` with ``wind="identified"``)."""
        if self._task is None:
            raise RuntimeError("bind the predictor-corrector to an env first: PredictorCorrector(...).bind(env)")
        off = self._offset if offsets is None else np.asarray(offsets, dtype=np.float64).reshape(self._task.n, 2)
        return self._predict(np.arange(self._task.n), off, np.zeros_like(off))

    def _predict(self, rows: np.ndarray, offsets: np.ndarray, extra: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        task, k = self._task, rows.size
        sim = rollout_sim(self._sims, self.config, k)
        sim.copy_rows(task, rows)
        left = steps_left(task, rows)
        if self.wind == "identified":
            laws = self._identifier.laws(task.X[:, Z1])[rows]
            sim.set_rows(slice(None), wind=WindBatch(ALTITUDE_PERIODIC, laws))
            mean, omega = self._identifier.mean, laws[:, 2]

            def fly(ob):
                g = read_law_ahead(ob, mean, omega)
                g[:, 9:11] -= offsets + self._faded(extra, g)
                return self.guidance(g)
        else:
            def fly(ob):
                g = ob.astype(np.float64)
                g[:, 9:11] -= offsets + self._faded(extra, g)
                return self.guidance(g)

        reason, point, _, steps = sim.fly(fly, left)
        self.rollouts += k
        self.rollout_steps += steps
        return point - sim.target, reason == LANDED

    def compute_per_decision(self) -> dict:
        """Average rollouts to the ground and their control steps per per-parachute control step so far."""
        d = max(self.decisions, 1)
        return {"rollouts": self.rollouts / d, "control_steps": self.rollout_steps / d}
