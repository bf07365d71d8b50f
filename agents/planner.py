"""A model-predictive planner that knows the true model and wind: the achievable-miss yardstick.

:class:`OraclePlanner` is not a product controller (a real parachute does not know its wind profile); it
answers, for any task of the benchmark, "how close can this parachute land from this start in this
wind, with this control authority?". A learned or classical controller is judged against it.

How it plans
------------
The episode is deterministic once it has started (the start, the wind and the target are drawn at
reset), so a plan rolled out on the exact model lands exactly where the env will land it. The
planner searches over the guidance baseline's aim point: a candidate is the aim offset ``o`` (in L,
earth axes), flown closed-loop to the ground by :class:`agents.guidance.GuidanceController`
aiming at ``target + o``; that family spans the reachable disc with smooth, attitude-stabilised
trajectories, and a two-number plan is cheap to search. At every ``replan_every``-th control step,
for each parachute:

1. roll out ``candidates`` offsets to the ground, all parachutes' candidates in one compiled batch
   (the env's own task kernel, :class:`parachute_env.envs.task.GlideTask`, same physics, same
   sub-step): the previous plan, its fixed-point correction ``o - (landing - target)`` (exact if
   the landing point moved one for one with the aim point), and Gaussian samples around the mean;
2. cost = miss distance at touchdown, plus ``failure_cost`` for an attitude failure, divergence or
   time limit;
3. cross-entropy update (the ``elite`` best set the next mean and spread), ``iterations`` times;
4. fly the best candidate found. It is kept among the next decision's candidates, so the planned
   miss never grows from one decision to the next (the rollout is the flight).

Compute per decision: ``candidates * iterations`` closed-loop rollouts over the steps left to the
ground (``first_candidates * first_iterations`` at an episode's first decision), each step ``control_dt /
substep_dt`` RK4 steps of the 11-state model (defaults: 32 x 3 rollouts, 32 x 8 at the first,
re-planned every 4 control steps; :meth:`OraclePlanner.compute_per_decision` counts them).

``wind="identified"`` makes it a controller a real parachute could fly: it knows the model but not
the wind, and plans in the altitude-periodic law it has identified from its own observations so far
(:class:`agents.wind_id.WindIdentifier`; calm air or an altitude-periodic wind only). It flies the
guidance baseline on its first control step, when one observation cannot give omega yet, and plans
from the second on; its rollouts are then no longer the flight, only as good as the identified law.

``prior=`` seeds the search with a proposed aim offset (any callable from observations to
offsets): it is a candidate at every decision and the start of an episode's first search.

Use it on a vector env (or a single env) by binding it, then call it like any batched policy:

>>> import gymnasium as gym, parachute_env
>>> from agents.planner import OraclePlanner
>>> envs = gym.make_vec("ParachuteGlide-v0", num_envs=2, vectorization_mode="vector_entry_point")
>>> obs, _ = envs.reset(seed=0)
>>> planner = OraclePlanner(candidates=8, iterations=1, first_iterations=1).bind(envs)
>>> planner(obs).shape
(2, 2)
"""

from __future__ import annotations

import numpy as np

from parachute_env.dynamics import Z1
from parachute_env.envs.task import LANDED, GlideTask, make_config
from parachute_env.guidance import GuidanceController
from parachute_env.validate import finite_real, generator, whole_number
from parachute_env.wind import ALTITUDE_PERIODIC, WindBatch

from .rollouts import bound_task, rollout_sim, steps_left
from .wind_id import WindIdentifier, read_law_ahead

__all__ = ["OraclePlanner", "Planner", "WIND_MODES", "GUIDANCE_WINDS"]  # Planner: deprecated (__getattr__)

#: What the planner's rollouts fly: the episode's true wind (with the episode's own future gusts,
#: where it has turbulence: the clairvoyant yardstick), the wind it identified, or the forecast
#: the controllers are told, without gusts (the informed yardstick: true state and parameters,
#: the forecast's wind).
WIND_MODES = ("true", "identified", "forecast")
#: What the guidance of a plan reads as the wind (the ``guidance_wind`` argument).
GUIDANCE_WINDS = ("felt", "identified")


class OraclePlanner:
    """**Oracle.** Cross-entropy model-predictive control over the guidance baseline's aim point.
    It binds to the env it flies and rolls out that env's true state (``privileged = True``): a
    yardstick of what can be achieved, not a deployable controller; every table labels it so.

    Parameters
    ----------
    config : dict, optional
        The full task config (``env.unwrapped.config``); if given, the env bound must have it
        (apart from the keys that shape only the reward). Default: the bound env's own.
    candidates : int
        Rollouts per parachute per iteration (>= 2).
    iterations : int
        Cross-entropy iterations per decision (>= 1).
    first_iterations : int
        Iterations of an episode's first decision, which starts from no plan (>= 1).
    first_candidates : int, optional
        Rollouts per iteration of an episode's first decision (>= 2; default ``candidates``). The
        first decision finds the plan that the later ones refine: 2 candidates and 1 iteration after
        a first search of 32 x 8 keep most of the default search's precision at a sixth of its
        compute.
    replan_every : int
        Control steps between decisions (>= 1); in between the current plan is flown.
    sigma : float
        Initial spread of the sampled aim offsets (L); also the spread a decision starts from.
    elite : float
        Fraction of candidates that set the next mean and spread (0 < elite <= 1).
    max_offset : float
        Largest aim offset per axis (L).
    failure_cost : float
        Added to the miss of a rollout that ends without landing (L).
    seed : int >= 0, numpy.random.SeedSequence or numpy.random.Generator
        Seed of the planner's own sampling generator (:func:`parachute_env.validate.generator`).
    wind : {"true", "identified", "forecast"}
        Plan in the episode's true wind, its future gusts included where the task has turbulence
        (the clairvoyant yardstick, ``oracle_clairvoyant``), in the wind identified from the
        observations (see the module), or in the forecast the env tells the controllers
        (``info["wind_forecast"]``; the true mean wind where none is told) without gusts (the
        informed yardstick, ``oracle_informed``). Every mode reads the true state and parameters.
    guidance_wind : {"felt", "identified"}
        What the guidance flown toward each aim point reads as the wind: the wind felt now (the
        baseline's own input), or (with ``wind="identified"``) the identified mean wind ahead, as
        the guidance of a ``wind_features`` residual policy does
        (:meth:`agents.wind_id.WindIdentifier.guidance_obs`); then an aim offset ``o`` of the plan is
        the residual action ``o / scale`` of such a policy.
    prior : callable, optional
        A proposal of the aim offset: maps the observations of the parachutes deciding, with the
        identifier's columns after them where the prior reads them (what a ``wind_features`` policy
        reads: its attribute ``wind_features``, else ``guidance_wind == "identified"``), shape
        (m, D), to offsets in L, shape (m, 2). At every decision the proposal is a candidate beside
        the current plan, and an episode's first decision starts its search from it, so a small
        search refines what the prior proposes instead of finding a plan from nothing.
    """

    #: Reads the simulator's true state (agents.evaluation.is_privileged).
    privileged = True

    def __init__(self, config: dict | None = None, *, candidates: int = 32, iterations: int = 3,
                 first_iterations: int = 8, first_candidates: int | None = None, replan_every: int = 4,
                 sigma: float = 1.0, elite: float = 0.25, max_offset: float = 20.0, failure_cost: float = 100.0,
                 seed: int = 0, wind: str = "true", guidance_wind: str = "felt", prior=None) -> None:
        self._given = None if config is None else make_config(config)  # what a bound env must match
        self.config = self._given
        whole_number("candidates", candidates, 2)
        whole_number("iterations", iterations, 1)
        whole_number("first_iterations", first_iterations, 1)
        self.first_iterations = int(first_iterations)
        if first_candidates is None:
            first_candidates = candidates
        whole_number("first_candidates", first_candidates, 2)
        self.first_candidates = int(first_candidates)
        whole_number("replan_every", replan_every, 1)
        self.candidates, self.iterations, self.replan_every = int(candidates), int(iterations), int(replan_every)
        self.sigma = finite_real("sigma", sigma, positive=True)
        self.elite = finite_real("elite", elite, positive=True)
        if self.elite > 1.0:
            raise ValueError(f"elite must be a fraction in (0, 1], got {elite}")
        self.max_offset = finite_real("max_offset", max_offset, positive=True)
        self.failure_cost = finite_real("failure_cost", failure_cost, nonneg=True)
        self.rng = generator("seed", seed)
        if wind not in WIND_MODES:
            raise ValueError(f"wind must be one of {WIND_MODES}, got {wind!r}")
        self.wind = wind
        if guidance_wind not in GUIDANCE_WINDS:
            raise ValueError(f"guidance_wind must be one of {GUIDANCE_WINDS}, got {guidance_wind!r}")
        if guidance_wind == "identified" and wind != "identified":
            raise ValueError('guidance_wind="identified" needs wind="identified"')
        self.guidance_wind = guidance_wind
        if prior is not None and not callable(prior):
            raise TypeError(f"prior must be a callable from observations to aim offsets, got {prior!r}")
        if getattr(prior, "wind_features", False) and guidance_wind != "identified":
            raise ValueError("a prior trained with wind_features proposes offsets for the guidance on the identified "
                             'wind: use wind="identified", guidance_wind="identified"')
        self.prior = prior
        self._proposal = None  # the prior's offsets of the parachutes deciding now
        self._decided = None  # which parachutes planned in the last call
        self._features = None  # the identifier's last columns (wind ahead, omega, amplitude)
        self._identifier = None
        self._laws = None  # (n, 4) identified wind parameters, in wind="identified" mode
        # First-decision grid: radii max_offset * (1/8, 1/4, 1/2, 1), 8 bearings each (more with more candidates).
        m = max(1, (self.first_candidates // 2) // 4)
        ang = 2.0 * np.pi * np.arange(m) / m
        rad = self.max_offset * np.array([0.125, 0.25, 0.5, 1.0])
        self._grid = (rad[:, None, None] * np.stack([np.cos(ang), np.sin(ang)], axis=-1)[None]).reshape(-1, 2)
        self._task: GlideTask | None = None  # the bound env's truth: this is an oracle (privileged)
        self.n_sub = 0
        self._sims: dict[int, GlideTask] = {}
        self.rollouts = 0  # closed-loop rollouts run so far
        self.rollout_steps = 0  # control steps of all rollouts so far
        self.decisions = 0  # per-parachute decisions so far
        self.probe_rollouts = 0  # rollouts of sensitivity() so far

    # --- binding ---------------------------------------------------------------------------------

    def bind(self, env) -> "OraclePlanner":
        """Read the true state, wind and target from ``env`` (a ParachuteGlide vector env or single
        env, wrapped or not) at every call. Returns self."""
        base, task = bound_task(env, self._given, "the planner")
        if self._task is None or self._task.cfg is not base.config:
            self.config = dict(base.config)
            self.guidance = GuidanceController(self.config)
            self.n_sub = int(round(self.config["control_dt"] / self.config["substep_dt"]))
            self._sims.clear()
        self._task = task
        n = task.n
        self._plan = np.zeros((n, 2))
        self._sig = np.full(n, self.sigma)
        self._cost = np.full(n, np.inf)
        self._last_t = np.full(n, np.inf)
        self._age = np.zeros(n, dtype=np.int64)
        if self.wind == "identified":
            self._identifier = WindIdentifier(self.config, n)
        return self

    # --- acting ----------------------------------------------------------------------------------

    def __call__(self, obs: np.ndarray, active: np.ndarray | None = None) -> np.ndarray:
        """The actions of every parachute for ``obs``. ``active`` (boolean, one per parachute;
        default all): only those plan; the others fly their last plan (a data collector's finished
        episodes, which the vector env has already restarted)."""
        task = self._task
        if task is None:
            raise RuntimeError("bind the planner to an env first: OraclePlanner(...).bind(env)")
        o = np.asarray(obs, dtype=np.float64)
        single = o.ndim == 1
        o = o.reshape(task.n, -1)
        # A parachute whose clock went back has started a new episode: forget its plan.
        new = task.T <= self._last_t - 1e-12
        self._plan[new] = 0.0
        self._sig[new] = self.sigma
        self._cost[new] = np.inf
        self._age[new] = 0
        self._last_t = task.T.copy()
        age = self._age
        if self._identifier is not None:
            # The identified law for every parachute; planning starts at its second observation.
            self._features = self._identifier.update(o)  # every step; the laws only when some parachute decides
            age = age - 1
        due = (age >= 0) & (age % self.replan_every == 0)
        if active is not None:
            due &= np.asarray(active, dtype=bool).reshape(task.n)
        if self._identifier is not None and due.any():
            self._laws = self._identifier.laws(task.X[:, Z1])
        self._decided = due.copy()
        if self.prior is not None and due.any():
            self._propose(o, due)
        # A parachute's first decision is the one it makes without a plan (age 0, or later if it
        # was not active then): the wide first search, started from the prior's proposal.
        first = due & ~np.isfinite(self._cost)
        if first.any():
            self._decide(np.flatnonzero(first), self.first_iterations, self.first_candidates)
        if (due & ~first).any():
            self._decide(np.flatnonzero(due & ~first), self.iterations, self.candidates)
        self._age += 1
        if self.guidance_wind == "identified":
            o = self._identifier.guidance_obs(o, self._features)
        self.guidance.set_wind_direction(self._believed_directions())
        act = self._fly(o, self._plan)
        return act[0] if single else act

    def _believed_directions(self) -> np.ndarray:
        """The wind direction each parachute's guidance flies with: the told forecast's in the
        informed mode, else the true wind's."""
        task = self._task
        if self.wind == "forecast" and getattr(task, "told", False):
            return task.forecast[:, -1].copy()
        return task.wp[:, -1].copy()

    @property
    def plan(self) -> np.ndarray:
        """The aim offset (L, earth axes) every parachute flies now, shape (n, 2)."""
        return self._plan.copy()

    @property
    def decided(self) -> np.ndarray:
        """Which parachutes planned (re-planned) in the last call, shape (n,): their :attr:`plan`
        is fresh for the state they are in; the others fly an older one."""
        return np.zeros(0 if self._task is None else self._task.n, dtype=bool) if self._decided is None \
            else self._decided.copy()

    @property
    def features(self) -> np.ndarray | None:
        """With ``wind="identified"``: the identifier's columns after the last call
        (:data:`agents.wind_id.FEATURE_NAMES`, shape (n, 3)), what a wind-feature policy sees
        beside the observation; else None."""
        return None if self._features is None else self._features.copy()

    def sensitivity(self, rows=None, delta: float = 0.2) -> np.ndarray:
        """How the landing moves with the aim offset: the Jacobian ``J[i, a, b]`` = d landing_a /
        d offset_b (L per L, earth axes) of parachutes ``rows`` (default all) at their current plan,
        flown closed-loop from their current state in the wind the planner plans in, by central
        differences of step ``delta`` (L; one-sided where the plan sits at ``max_offset``): four
        rollouts to the ground per parachute. A row whose probes did not all land is NaN.

        Where the guidance saturates at the edge of the reachable region, J is nearly singular: the
        landing hardly moves along some direction of the offset: a controller fitted to the plan's
        offset can then err along that direction at no cost in landing."""
        task = self._task
        if task is None:
            raise RuntimeError("bind the planner to an env first: OraclePlanner(...).bind(env)")
        delta = finite_real("delta", delta, positive=True)
        rows = np.arange(task.n) if rows is None else np.arange(task.n)[rows]
        n = rows.size
        if n == 0:
            return np.zeros((0, 2, 2))
        if self._identifier is not None:
            self._laws = self._identifier.laws(task.X[:, Z1])
        elif not task.compilable[rows].all():
            raise ValueError("the planner rolls out on the compiled kernel: it needs calm air or a built-in wind")
        probes = np.repeat(self._plan[rows][:, None, :], 4, axis=1)  # +x, -x, +y, -y
        for b in range(2):
            probes[:, 2 * b, b] += delta
            probes[:, 2 * b + 1, b] -= delta
        np.clip(probes, -self.max_offset, self.max_offset, out=probes)
        counts = self.rollouts, self.rollout_steps  # probes are not decisions: kept out of compute_per_decision
        _, err, landed = self._rollout(rows, probes.reshape(4 * n, 2), self._steps_left(rows))
        self.probe_rollouts += self.rollouts - counts[0]
        self.rollouts, self.rollout_steps = counts
        land = err.reshape(n, 4, 2)
        failed = ~landed.reshape(n, 4).all(axis=1)
        jac = np.empty((n, 2, 2))
        for b in range(2):
            jac[:, :, b] = (land[:, 2 * b] - land[:, 2 * b + 1]) / (probes[:, 2 * b, b] - probes[:, 2 * b + 1, b])[:, None]
        jac[failed] = np.nan
        return jac

    def _propose(self, obs: np.ndarray, due: np.ndarray) -> None:
        """The prior's aim offsets for the parachutes ``due``, kept per parachute (NaN elsewhere)."""
        reads_wind = getattr(self.prior, "wind_features", self.guidance_wind == "identified")
        x = obs[due] if self._features is None or not reads_wind else np.hstack([obs[due], self._features[due]])
        p = np.asarray(self.prior(x), dtype=np.float64)
        if p.shape != (int(due.sum()), 2) or not np.all(np.isfinite(p)):
            raise ValueError(f"prior must return finite aim offsets of shape ({int(due.sum())}, 2), got "
                             f"{p.shape}{'' if np.all(np.isfinite(p)) else ' with non-finite values'}")
        self._proposal = np.full((self._task.n, 2), np.nan)
        self._proposal[due] = np.clip(p, -self.max_offset, self.max_offset)

    def _fly(self, obs: np.ndarray, offsets: np.ndarray) -> np.ndarray:
        o = obs.copy()
        o[:, 9:11] -= offsets  # obs[9:11] = payload - target; aiming at target + o
        return self.guidance(o)

    def _fly_law(self, obs: np.ndarray, offsets: np.ndarray, omega: np.ndarray) -> np.ndarray:
        """:meth:`_fly` in a rollout whose guidance reads the mean wind ahead of the rollout's own
        (identified) law, omega per row: what the identifier would predict on that flight."""
        return self._fly(read_law_ahead(obs, self._identifier.mean, omega), offsets)

    def _sim(self, n: int) -> GlideTask:
        if self.wind == "forecast":  # the informed planner: no gusts in its rollouts
            return rollout_sim(self._sims, {**self.config, "turbulence": None}, n)
        return rollout_sim(self._sims, self.config, n)

    def _decide(self, rows: np.ndarray, iterations: int, K: int) -> None:
        task = self._task
        if self._laws is None and not task.compilable[rows].all():
            raise ValueError("the planner rolls out on the compiled kernel: it needs calm air or a built-in wind")
        n = rows.size
        fresh = not np.isfinite(self._cost[rows]).any()
        mean, sig = self._plan[rows].copy(), self._sig[rows].copy()
        proposal = None if self.prior is None else self._proposal[rows]
        if fresh and proposal is not None:
            mean = proposal.copy()  # the first search starts from the prior's proposal
        best, best_cost = self._plan[rows].copy(), np.full(n, np.inf)
        best_err = np.zeros((n, 2))
        n_elite = max(1, int(round(self.elite * K)))
        for it in range(iterations):
            cand = mean[:, None, :] + sig[:, None, None] * self.rng.standard_normal((n, K, 2))
            if fresh and it == 0:
                # No plan yet: half the candidates on a polar grid of offsets out to max_offset, so
                # that the search also sees the saturated plans that reach the edge of the region.
                g = self._grid[: K // 2]
                cand[:, K - g.shape[0]:] = g[None]
            cand[:, 0] = best if it else mean
            if it:
                cand[:, 1] = best - best_err
            elif proposal is not None and not fresh:
                cand[:, 1] = proposal
            np.clip(cand, -self.max_offset, self.max_offset, out=cand)
            cost, err, _ = self._rollout(rows, cand.reshape(n * K, 2), self._steps_left(rows))
            cost, err = cost.reshape(n, K), err.reshape(n, K, 2)
            order = np.argsort(cost, axis=1)
            top = np.take_along_axis(cand, order[:, :n_elite, None], axis=1)
            k0 = order[:, 0]
            c0 = cost[np.arange(n), k0]
            better = c0 < best_cost
            best[better] = cand[better, k0[better]]
            best_err[better] = err[better, k0[better]]
            best_cost[better] = c0[better]
            mean = top.mean(axis=1)
            sig = np.maximum(top.std(axis=1).max(axis=1), 1e-3)
        self._plan[rows] = best
        self._cost[rows] = best_cost
        # The next decision starts from the spread this one ended with, not below a tenth of sigma.
        self._sig[rows] = np.maximum(sig, 0.1 * self.sigma)
        self.decisions += n

    def _steps_left(self, rows: np.ndarray) -> int:
        return steps_left(self._task, rows)

    def _rollout(self, rows: np.ndarray, offsets: np.ndarray, max_steps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Fly parachutes ``rows`` (each repeated len(offsets) / len(rows) times) to the end under
        the guidance aimed at ``target + offsets``; returns the cost, the landing offset and whether
        it landed."""
        task = self._task
        K = offsets.shape[0] // rows.size
        src = np.repeat(rows, K)
        sim = self._sim(src.size)
        sim.copy_rows(task, src)
        if self._laws is not None:  # plan in the identified wind, not the episode's
            sim.set_rows(slice(None), wind=WindBatch(ALTITUDE_PERIODIC, self._laws[src]))
        elif self.wind == "forecast" and getattr(task, "told", False):
            told = task.forecast[src]
            sim.set_rows(slice(None), wind=WindBatch(told[:, 0].astype(np.int64), told[:, 1:]))
        self.guidance.set_wind_direction(sim.wp[:, -1])
        if self.guidance_wind == "identified":
            omega = self._laws[src, 2]
            reason, point, dist, steps = sim.fly(lambda obs: self._fly_law(obs, offsets, omega), max_steps)
        else:
            reason, point, dist, steps = sim.fly(lambda obs: self._fly(obs.astype(np.float64), offsets), max_steps)
        # A rollout still flying at the time limit, or ended any other way than landing, failed.
        cost = dist + np.where(reason == LANDED, 0.0, self.failure_cost)
        self.rollout_steps += steps
        self.rollouts += src.size
        return cost, point - sim.target, reason == LANDED

    def compute_per_decision(self) -> dict:
        """Average closed-loop rollouts and control steps (each ``control_dt / substep_dt`` RK4
        steps) per per-parachute decision so far."""
        d = max(self.decisions, 1)
        return {"rollouts": self.rollouts / d, "control_steps": self.rollout_steps / d,
                "rk4_steps": self.rollout_steps * self.n_sub / d}


def __getattr__(name: str):
    """``Planner``: :class:`OraclePlanner` under the name it had before it was named an oracle
    (deprecated in 0.2.0, kept through the next release with a DeprecationWarning)."""
    if name == "Planner":
        import warnings

        warnings.warn("agents.planner.Planner is deprecated: it is an oracle, named OraclePlanner",
                      DeprecationWarning, stacklevel=2)
        return OraclePlanner
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
