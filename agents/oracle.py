"""How much of a task's landing miss a constant aim correction removes, and whether it can be learnt.

The aim-point residual of the shipped policies moves the guidance law's aim point. In the randomised
winds of ``ParachuteGlideGusty-v0`` the planner (:mod:`agents.planner`), which re-plans that aim
every few steps, lands every held-out episode; the learned policies stall near 0.35 L. This module
measures the two halves of that gap.

1. :func:`constant_aim_oracle`: the aim correction that is *constant over the episode* and lands
   exactly, found per episode by the fixed-point iteration ``a_{k+1} = a_k - (landing_k - target)``
   on the same seeded episode (each episode is deterministic once drawn), safeguarded: a step that
   lands farther from the target than the best aim so far, or does not land, is halved back toward
   that best aim. It knows the episode's outcome, so it is a yardstick like the planner, not a
   controller; it shows whether one number per episode, rather than a steering strategy, is what
   the law lacks. The best iterate of each episode is kept; an episode whose iteration does not
   settle keeps its best miss, counted as it is.
2. :func:`aim_samples` and :func:`fit_aim_regressor`: the oracle's correction as a label at every
   state of its own trajectory (constant along it, so the labels are consistent), and a network
   fitted to it from what a policy observes (:class:`agents.wind_id.WindIdentifier`'s observation,
   optionally with :func:`wind_moments`); :class:`RegressedAim` flies the fit. The fit's error on
   held-out episodes is how learnable the correction is from the observations, free of the noise
   of exploration and of a re-planning teacher.

3. :func:`from_here_aims` and :func:`oracle_dagger`: the same fixed point started at a state a
   *policy* reached, the policy flying the episode up to that state and the law with a constant aim
   from it to the ground: labels on the states the policy visits, for DAgger with the oracle as
   teacher (about 8 flights per label, against the planner teacher's hundred rollouts per decision).

``scripts/aim_oracle.py`` runs 1 and 2, ``scripts/oracle_dagger.py`` runs 3; the README's
"Steering" section quotes them.
"""

from __future__ import annotations

import hashlib

import gymnasium as gym
import numpy as np

import parachute_env  # noqa: F401  (registers the ids)
from parachute_env.validate import finite_real, whole_number
from parachute_env.wind import AltitudePeriodicWind

from .evaluation import evaluate
from .heuristic import GuidanceController
from .training import check_env_id
from .wind_id import WindIdentifier
from .wrappers import residual_action

__all__ = ["LAWS", "PARAM_NAMES", "AimedLaw", "constant_aim_oracle", "wind_moments", "aim_samples",
           "episode_parameters", "airborne_steps", "fit_aim_regressor", "RegressedAim", "from_here_aims",
           "oracle_dagger"]

#: The laws the aim corrects: the guidance on the wind felt now, or on the identified wind (the law
#: under a ``wind_features`` residual, the Gusty recipe).
LAWS = ("default", "wind_id")
H, WIND, SHEAR = 11, 12, 13  # observation indices (parachute_env.envs.task.OBS_NAMES)
#: What :func:`episode_parameters` gives per episode: everything a task draws at reset (theta0, the
#: target, the altitude-periodic wind's omega, amplitude and phase; 0 without such a wind).
PARAM_NAMES = ("theta0", "target_x", "target_y", "omega", "amplitude", "sin_phase", "cos_phase")


def _check_law(name: str) -> str:
    if name not in LAWS:
        raise ValueError(f"law must be one of {LAWS}, got {name!r}")
    return name


class AimedLaw:
    """The guidance law ``law`` (one of :data:`LAWS`) flown toward each parachute's target moved by
    ``aim`` L along x1, y1: an array of shape (N, 2), or a callable from what a policy observes (the
    observation with the identified wind features, as :meth:`agents.wind_id.WindIdentifier.observe`
    gives them, and ``moments`` :func:`wind_moments`) to such an array. The aim moves the target as an aim
    residual's base offset does (:func:`agents.wrappers.residual_action`), and the ``wind_id`` law
    reads the wind its one identifier predicts, as :class:`agents.heuristic.WindIdentifiedGuidance`
    does. With ``record``, every call's policy observation is kept in :attr:`records`."""

    def __init__(self, config: dict, aim, law: str = "wind_id", record: bool = False, moments: int = 0):
        self.law = _check_law(law)
        self.guidance = GuidanceController(config)
        if callable(aim):
            self.aim = aim
        else:
            self.aim = np.asarray(aim, dtype=np.float64)
            if self.aim.ndim != 2 or self.aim.shape[1] != 2 or not np.all(np.isfinite(self.aim)):
                raise ValueError(f"aim must be a finite array of shape (N, 2) or a callable, got shape {self.aim.shape}")
        self.moments = whole_number("moments", moments, 0)
        self.identifier = WindIdentifier(config)
        self.record = bool(record)
        self.records: list[np.ndarray] = []

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        o = np.asarray(obs)
        if o.ndim != 2 or o.shape[1] != 14 or (not callable(self.aim) and len(o) != len(self.aim)):
            raise ValueError(f"obs must have shape (N, 14), one row per aim, got {o.shape}")
        o = o.astype(np.float64)
        features = self.identifier.update(o)  # omega in column 1 (agents.wind_id.FEATURE_NAMES)
        if self.record or callable(self.aim):
            # what the policy sees (the observation and the features in the env's float32), and the moments
            seen = np.concatenate([o, features], axis=1).astype(np.float32).astype(np.float64)
            x = np.concatenate([seen, wind_moments(o, features[:, 1], self.identifier.mean, self.moments)], axis=1)
            if self.record:
                self.records.append(x.astype(np.float32))
        aim = self.aim(x) if callable(self.aim) else self.aim
        read = self.identifier.guidance_obs(o, features) if self.law == "wind_id" else o
        return residual_action(self.guidance, read, np.zeros((len(o), 2)), 1.0, "aim", base_offset=aim)


def constant_aim_oracle(env_id: str, episodes: int, seed: int, *, iterations: int = 8, law: str = "wind_id",
                        config: dict | None = None) -> dict:
    """Per-episode constant aim corrections by safeguarded fixed-point iteration (see the module):
    ``iterations`` flights of every episode, the first with no correction (the law itself).

    Returns a dict: ``aim`` (episodes, 2), the best iterate of each episode; ``miss`` (episodes,),
    its miss (inf where no iterate landed); ``history``, per flight the ``median_miss``, ``cep90``
    and ``failure_rate`` of that iterate and of the best so far.
    """
    check_env_id(env_id)
    whole_number("episodes", episodes, 1)
    whole_number("iterations", iterations, 1)
    _check_law(law)
    full = gym.make(env_id, config=config).unwrapped.config
    n = int(episodes)
    best, best_miss, history = _fixed_point(lambda aim: evaluate(AimedLaw(full, aim, law), n, seed, config,
                                                                 env_id=env_id), np.zeros((n, 2)), iterations)
    return {"aim": best, "miss": best_miss, "history": history}


def _fixed_point(fly, aim: np.ndarray, iterations: int):
    """The safeguarded fixed-point iteration from ``aim`` (N, 2): ``iterations`` flights ``fly(aim)``
    (an :class:`agents.evaluation.Evaluation` of the N episodes); from an iterate that improved on
    the best so far, the aim moves by minus its landing offset, otherwise halfway back to the best.
    Returns the best aims, their misses (inf where no flight landed) and per flight the stats of
    the iterate and of the best so far."""
    aim = np.array(aim, dtype=np.float64)
    best, best_miss = aim.copy(), np.full(len(aim), np.inf)
    history = []
    for _ in range(int(iterations)):
        ev = fly(aim)
        miss = np.where(ev.landed, ev.miss, np.inf)
        better = miss < best_miss
        best[better], best_miss[better] = aim[better], miss[better]
        history.append({"iterate": _stats(miss), "best": _stats(best_miss)})
        aim = np.where(better[:, None], aim - np.where(ev.landed[:, None], ev.offset, 0.0), best + 0.5 * (aim - best))
    return best, best_miss, history


def _stats(miss: np.ndarray) -> dict:
    ok = np.isfinite(miss)
    m = miss[ok]
    return {"median_miss": float(np.median(m)) if m.size else float("inf"),
            "cep90": float(np.quantile(m, 0.9)) if m.size else float("inf"),
            "failure_rate": float(np.mean(~ok))}


def wind_moments(obs: np.ndarray, omega: np.ndarray, mean: float, k: int) -> np.ndarray:
    """The first ``k`` Legendre moments over the remaining height h of the identified wind's
    deviation from its mean, ``integral_0^h s(y) P_j(2 y / h - 1) dy`` for j < k (L V0*), with
    s(y) = s cos(omega y) + (c / omega) sin(omega y) the law m + A sin(omega z1 + phase) a height y
    further down (s, c: the deviation and shear observed now). Moment 0 is h times the mean
    deviation ahead (:func:`agents.wind_id.wind_ahead`); the others say *where* on the way down the
    wind deviates, which no single observation shows. By Gauss-Legendre quadrature (at least 48
    nodes, more where omega h is large)."""
    from numpy.polynomial import legendre

    k = whole_number("moments", k, 0)
    if k == 0:
        return np.zeros((len(obs), 0))
    h_all = np.maximum(np.asarray(obs, dtype=np.float64)[:, H], 0.0)
    phase = float(np.max(np.abs(np.asarray(omega, dtype=np.float64)) * h_all, initial=0.0))
    x, w = legendre.leggauss(max(48, int(np.ceil(phase)) + k + 16))  # enough nodes for omega h radians
    u, w = (x + 1.0) / 2.0, w / 2.0
    h = np.maximum(obs[:, H], 0.0)[:, None]
    s, c = obs[:, WIND:WIND + 1] - mean, obs[:, SHEAR:SHEAR + 1]
    om = np.maximum(np.asarray(omega, dtype=np.float64), 1e-6)[:, None]
    d = u[None] * h
    sy = s * np.cos(om * d) + (c / om) * np.sin(om * d)
    basis = legendre.legvander(x, k - 1)  # (nodes, k): P_j at the nodes
    return h * (sy * w[None]) @ basis


def aim_samples(env_id: str, episodes: int, seed: int, *, iterations: int = 8, law: str = "wind_id",
                per_episode: int = 8, tolerance: float = 0.05, moments: int = 0, rng: np.random.Generator,
                config: dict | None = None) -> dict:
    """Labelled states: :func:`constant_aim_oracle` on ``episodes`` episodes from ``seed``, then
    ``per_episode`` states drawn by ``rng`` from the airborne steps of each episode whose oracle
    landed within ``tolerance`` L, each with the policy's observation (the env's, the identified wind
    features, ``moments`` wind moments) and the oracle's aim as label. Returns ``x``, ``y``,
    ``episode`` (the seed of each sample's episode), ``params`` (its :func:`episode_parameters`), ``step``
    (the index of the sample's call in its episode) and ``settled`` (the fraction of episodes kept)."""
    whole_number("per_episode", per_episode, 1)
    finite_real("tolerance", tolerance, nonneg=True)
    whole_number("moments", moments, 0)
    oracle = constant_aim_oracle(env_id, episodes, seed, iterations=iterations, law=law, config=config)
    full = gym.make(env_id, config=config).unwrapped.config
    ctl = AimedLaw(full, oracle["aim"], law, record=True, moments=moments)
    flight = evaluate(ctl, int(episodes), seed, config, env_id=env_id)
    rec = np.stack(ctl.records, axis=1)  # (episodes, steps, features)
    params = episode_parameters(flight, rec[:, 0, 0])
    xs, ys, es, ps, ks = [], [], [], [], []
    for i in np.flatnonzero(oracle["miss"] <= tolerance):
        steps = airborne_steps(rec[i, :, H])
        pick = rng.choice(steps, min(int(per_episode), steps.size), replace=False)
        xs.append(rec[i, pick])
        ys.append(np.repeat(oracle["aim"][i][None], pick.size, axis=0))
        es.append(np.full(pick.size, seed + i))
        ps.append(np.repeat(params[i][None], pick.size, axis=0))
        ks.append(pick)
    width = rec.shape[2]
    return {"x": np.concatenate(xs) if xs else np.zeros((0, width), np.float32),
            "y": np.concatenate(ys).astype(np.float32) if ys else np.zeros((0, 2), np.float32),
            "episode": np.concatenate(es) if es else np.zeros(0, np.int64),
            "params": np.concatenate(ps).astype(np.float32) if ps else np.zeros((0, len(PARAM_NAMES)), np.float32),
            "step": np.concatenate(ks) if ks else np.zeros(0, np.int64),
            "settled": float(np.mean(oracle["miss"] <= tolerance))}


def episode_parameters(flight, theta0: np.ndarray) -> np.ndarray:
    """Everything the task drew for each episode of ``flight`` (an :class:`agents.evaluation.Evaluation`),
    as the columns :data:`PARAM_NAMES`: ``theta0`` (each episode's first observed theta), the target
    drawn, and the omega, amplitude and phase of its altitude-periodic wind. A function of these
    is a function of the episode, so a fit from them bounds what any controller could learn of it.
    (Without an altitude-periodic wind the wind's columns are 0.)"""
    rows = []
    for w in flight.winds:
        if isinstance(w, AltitudePeriodicWind):
            rows.append((w.omega, w.amplitude, np.sin(w.phase), np.cos(w.phase)))
        else:
            rows.append((0.0, 0.0, 0.0, 0.0))
    return np.column_stack([np.asarray(theta0, np.float64), flight.target, np.asarray(rows, np.float64)])


def airborne_steps(h: np.ndarray) -> np.ndarray:
    """Indices of the calls of one parachute's recorded heights ``h`` (one per policy call) before
    its episode ended: up to the first height at or below the ground (0) or above the one before
    (the vector env's autoreset starts the next episode at the drop height)."""
    h = np.asarray(h, dtype=np.float64)
    ended = (h <= 0.0) | np.r_[False, h[1:] > h[:-1]]
    stop = int(np.argmax(ended)) if ended.any() else h.size
    return np.arange(stop)


def fit_aim_regressor(x: np.ndarray, y: np.ndarray, *, steps: int = 4000, width: int = 256, batch_size: int = 4096,
                      learning_rate: float = 1e-3, huber_delta: float = 0.25, seed: int = 0):
    """A 3-hidden-layer SiLU network from ``x`` (standardised) to ``y`` (L), fitted by Adam with a cosine
    learning-rate decay on a Huber loss; returns a callable from a batch of rows like ``x`` to (n, 2)."""
    import torch

    whole_number("steps", steps, 1)
    whole_number("width", width, 1)
    whole_number("batch_size", batch_size, 1)
    finite_real("learning_rate", learning_rate, positive=True)
    finite_real("huber_delta", huber_delta, positive=True)
    x, y = np.asarray(x, np.float32), np.asarray(y, np.float32)
    if x.ndim != 2 or y.shape != (len(x), 2):
        raise ValueError(f"x must have shape (n, d) and y shape (n, 2), got {x.shape} and {y.shape}")
    if len(x) == 0:
        raise ValueError("no samples to fit (no episode's oracle settled)")
    torch.manual_seed(seed)
    xt, yt = torch.tensor(x), torch.tensor(y)
    mu, sd = xt.mean(0), xt.std(0) + 1e-6
    d = xt.shape[1]
    net = torch.nn.Sequential(torch.nn.Linear(d, width), torch.nn.SiLU(), torch.nn.Linear(width, width), torch.nn.SiLU(),
                              torch.nn.Linear(width, width), torch.nn.SiLU(), torch.nn.Linear(width, 2))
    opt = torch.optim.Adam(net.parameters(), learning_rate)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, int(steps))
    gen = torch.Generator().manual_seed(seed)
    for _ in range(int(steps)):
        i = torch.randint(0, len(xt), (min(batch_size, len(xt)),), generator=gen)
        loss = torch.nn.functional.huber_loss(net((xt[i] - mu) / sd), yt[i], delta=huber_delta)
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
    net.eval()

    def predict(rows: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return net((torch.tensor(np.asarray(rows, np.float32)) - mu) / sd).numpy().astype(np.float64)

    return predict


class RegressedAim(AimedLaw):
    """The law flown toward the target moved by ``predict(what a policy observes)`` at every step: a
    reactive controller from the observations (the fitted :func:`fit_aim_regressor`)."""

    def __init__(self, config: dict, predict, law: str = "wind_id", moments: int = 0):
        if not callable(predict):
            raise ValueError(f"predict must be a callable, got {predict!r}")
        super().__init__(config, predict, law, moments=moments)


class _SwitchedAim:
    """What :func:`from_here_aims` flies: each row's aim is ``scale`` times ``actor``'s proposal before
    its call ``switch[j]`` and ``aim[j]`` from that call on (``switch`` None: the proposals throughout,
    recorded with what the actor saw).

    ``replay``: the proposals recorded by a flight without a switch of the same episodes (a list,
    one (N, 2) array per call), used instead of calling the actor. Up to its switch a row flies
    exactly as it did there (the episodes are deterministic and a row's action depends on its own
    observation alone), so its proposals are the recorded ones; after it they are not used."""

    def __init__(self, actor, scale: float, switch=None, aim=None, replay=None):
        self.actor, self.scale, self.switch, self.aim, self.calls = actor, float(scale), switch, aim, 0
        self.replay = replay
        self.proposals: list[np.ndarray] = []
        self.seen: list[np.ndarray] = []

    def __call__(self, x: np.ndarray) -> np.ndarray:
        seen = x[:, :N_SEEN]
        if self.switch is not None and self.replay is not None:
            # past the recording every row has switched (each switch lies inside its own flight)
            out = self.aim if self.calls >= len(self.replay) else \
                np.where((self.calls >= self.switch)[:, None], self.aim, self.replay[self.calls])
            self.calls += 1
            return out
        proposal = self.scale * np.asarray(self.actor(seen), dtype=np.float64)
        if self.switch is None:
            self.proposals.append(proposal)
            self.seen.append(seen.astype(np.float32))
            out = proposal
        else:
            out = np.where((self.calls >= self.switch)[:, None], self.aim, proposal)
        self.calls += 1
        return out


#: Width of a wind-feature policy's observation: the env's 14 and the identifier's 3.
N_SEEN = 17
#: Fixed-point flights per from-here label in :func:`oracle_dagger`.
FROM_HERE_FLIGHTS = 8


def from_here_aims(actor, scale: float, env_id: str, episodes: int, seed: int, *, per_episode: int = 4,
                   iterations: int = 8, rng: np.random.Generator | None = None, steps: np.ndarray | None = None,
                   config: dict | None = None, replay: bool = True) -> dict:
    """Labels on a policy's own states: ``actor`` (a wind-feature aim residual's deterministic actor,
    :func:`agents.training.base_actor`, stateless: its action on a row depends on that row's
    observation alone; its aim offset is ``scale`` L per unit action) flies
    ``episodes`` episodes from ``seed`` with the ``wind_id`` law; at ``per_episode`` of each episode's
    airborne calls (drawn by ``rng`` with replacement, or given as ``steps``, shape (episodes, per_episode)) the
    constant aim that lands from there is found by :func:`constant_aim_oracle`'s safeguarded fixed
    point, started from the actor's own proposal there: each of ``iterations`` flights re-flies the
    episode (deterministic) under the actor up to that call and under the law with the aim from it on.
    ``replay`` (the default): those flights replay the actor's proposals recorded in its own flight
    instead of calling it again (the same labels to the bit, :class:`_SwitchedAim`); False calls it.

    Returns ``x`` (what the actor saw at each labelled call), ``y`` (the best aim, L), ``miss`` (its
    landing miss; inf where no flight landed), ``episode``, ``step`` and ``flight`` (the actor's own
    flight of the episodes: ``median_miss``, ``cep90``, ``failure_rate``)."""
    check_env_id(env_id)
    n = whole_number("episodes", episodes, 1)
    k = whole_number("per_episode", per_episode, 1)
    whole_number("iterations", iterations, 1)
    scale = finite_real("scale", scale, positive=True)
    if not callable(actor):
        raise ValueError(f"actor must be a callable, got {actor!r}")
    full = gym.make(env_id, config=config).unwrapped.config
    own = _SwitchedAim(actor, scale)
    flight = evaluate(AimedLaw(full, own), n, seed, config, env_id=env_id)
    proposals, seen = np.stack(own.proposals, axis=1), np.stack(own.seen, axis=1)  # (episodes, calls, .)
    airborne = [airborne_steps(seen[i, :, H]).size for i in range(n)]
    if steps is None:
        if rng is None:
            raise ValueError("give rng (to draw the labelled calls) or steps")
        # slot by slot, each episode's call drawn anew (with replacement: a call may be labelled twice)
        steps = np.array([[rng.choice(airborne[i]) for i in range(n)] for _ in range(k)]).T
    steps = np.asarray(steps)
    if steps.shape != (n, k):
        raise ValueError(f"steps must have shape {(n, k)} (episodes, per_episode), got {steps.shape}")
    for i in range(n):
        bad = (steps[i] < 0) | (steps[i] >= airborne[i])
        if bad.any():
            raise ValueError(f"steps[{i}] = {steps[i][bad][0]} is not an airborne call of episode {seed + i} "
                             f"(0 to {airborne[i] - 1})")
    rows = np.arange(n)
    xs, ys, ms = [], [], []
    for slot in range(k):
        t = steps[:, slot]
        best, best_miss, _ = _fixed_point(
            lambda aim: evaluate(AimedLaw(full, _SwitchedAim(actor, scale, t, aim,
                                                             replay=own.proposals if replay else None)),
                                 n, seed, config, env_id=env_id),
            proposals[rows, t], iterations)
        xs.append(seen[rows, t])
        ys.append(best)
        ms.append(best_miss)
    own_miss = np.where(flight.landed, flight.miss, np.inf)
    return {"x": np.concatenate(xs), "y": np.concatenate(ys), "miss": np.concatenate(ms),
            "episode": np.tile(seed + rows, k), "step": steps.T.reshape(-1), "flight": _stats(own_miss)}


def oracle_dagger(start, out, *, episodes: int = 8000, iterations: int = 4, per_episode: int = 4,
                  fit_steps: int = 4000, learning_rate: float = 3e-4, tolerance: float = 0.05, seed: int,
                  env_id: str = "ParachuteGlideGusty-v0", command: str = "", log=print, data_dir=None):
    """DAgger with the from-here oracle as teacher: starting from the student in the policy folder
    ``start`` (a wind-feature aim residual, as :mod:`agents.distill` writes), each iteration k flies
    the current student on ``episodes`` episodes from ``seed + 10**5 k``, labels ``per_episode`` of
    each one's calls with :func:`from_here_aims` (keeping those whose best flight lands within
    ``tolerance`` L; ``inf``: every one that landed), and fits the student on all labels so far
    (:func:`agents.distill.fit`, ``fit_steps`` steps from its present weights). Writes each
    iteration's student beside ``out`` (``OUT-itK``, as :mod:`agents.distill`'s pilots are kept) and
    the last to ``out``; returns the per-iteration history.

    ``data_dir``: keep each iteration's labels there (``iteration{k}.npz``) with the settings that
    made them (the start's weights by their SHA-256 among them) and the state of the label draws
    after them, and its student (``student{k}``); a rerun with the same settings reads them back
    instead of flying and fitting again, up to the first iteration not kept (that one and every later
    one run anew, their labels coming from its student), so an interrupted run resumes where it
    stopped, with the same labels and students as an uninterrupted one."""
    import json
    import pathlib
    import time

    from . import distill
    from .training import _start_from, base_actor, check_policy_out, residual_spec, save_policy

    whole_number("seed", seed, 0)
    whole_number("iterations", iterations, 1)
    whole_number("fit_steps", fit_steps, 1)
    finite_real("learning_rate", learning_rate, positive=True)
    try:
        tol = float(tolerance)
    except (TypeError, ValueError):
        raise ValueError(f"tolerance must be a number of L (inf: every label that landed), got {tolerance!r}") from None
    if not tol >= 0.0:  # inf allowed, NaN not
        raise ValueError(f"tolerance must be >= 0, got {tolerance}")
    tolerance = tol
    out = check_policy_out(out)
    for it in range(int(iterations)):  # every folder this run writes, before any flight
        check_policy_out(out.parent / f"{out.name}-it{it}")
    scale, mode, wind_features = residual_spec(start)
    if not wind_features:  # from_here_aims reads the identified wind the start must see
        raise ValueError(f"start {start} must read the identified wind (wind_features)")
    cfg = distill.DistillConfig(env_id=env_id, scale=scale or 1.0)
    model, norm = distill._new_student(cfg, seed)
    _start_from(model, norm, start, "ppo", scale, mode, wind_features, None)  # names what does not fit
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    history, x, y, current = [], None, None, pathlib.Path(start)
    data_dir = None if data_dir is None else pathlib.Path(data_dir)
    if data_dir is not None:
        if data_dir.exists() and not data_dir.is_dir():
            raise ValueError(f"data_dir {data_dir} exists and is not a folder")
        data_dir.mkdir(parents=True, exist_ok=True)
    start_digest = hashlib.sha256((pathlib.Path(start) / "model.zip").read_bytes()).hexdigest()
    resuming = True  # an iteration run anew makes every later one run anew (its labels come from its student)
    for it in range(int(iterations)):
        made_by = json.dumps({"start": str(start), "start_sha256": start_digest, "seed": int(seed),
                              "episodes": int(episodes), "iteration": it, "per_episode": int(per_episode),
                              "fixed_point_flights": FROM_HERE_FLIGHTS, "fit_steps": int(fit_steps), "env_id": env_id,
                              "learning_rate": float(learning_rate), "tolerance": float(tolerance)}, sort_keys=True)
        kept = _kept_iteration(data_dir, it, made_by) if resuming else None
        resuming = kept is not None
        if kept is not None:
            lab, loss, state = kept
            rng.bit_generator.state = state
        else:
            actor, _, _ = base_actor(current)
            lab = from_here_aims(actor, scale, env_id, episodes, seed + 10**5 * it, per_episode=per_episode,
                                 iterations=FROM_HERE_FLIGHTS, rng=rng)
        keep = np.isfinite(lab["miss"]) & (lab["miss"] <= tolerance)
        if x is None and not keep.any():
            raise ValueError(f"no label of iteration 0 lands within tolerance {tolerance} L: raise it")
        x = lab["x"][keep] if x is None else np.concatenate([x, lab["x"][keep]])
        label = (lab["y"][keep] / scale).astype(np.float32)
        y = label if y is None else np.concatenate([y, label])
        if kept is not None:  # the same labels and settings: read the student fitted on them back
            _start_from(model, norm, data_dir / f"student{it}", "ppo", scale, mode, wind_features, None)
        else:
            loss = distill.fit(model, norm, x, y, steps=fit_steps, batch_size=cfg.batch_size,
                               learning_rate=learning_rate, scale=scale, huber_delta=cfg.huber_delta, seed=seed + it)
        row = {"iteration": it, "student_flight": lab["flight"], "kept": float(keep.mean()),
               # labels beyond the student's clipped action (|a| <= 1 per axis): no student can fly them
               "beyond_reach": int((np.abs(lab["y"][keep]) > scale).any(axis=1).sum()),
               "label_median": float(np.median(np.hypot(*lab["y"][keep].T))) if keep.any() else None,
               "samples": int(len(x)), "loss": loss, "wall_s": round(time.perf_counter() - t0, 1)}
        history.append(row)
        log(json.dumps(row))
        current = check_policy_out(out.parent / f"{out.name}-it{it}")
        args = {"algo": "dagger", "env_id": env_id, "env_config": None, "seed": int(seed), "start": str(start),
                "teacher": "from_here_oracle", "history": history, "command": command,
                "wall_time_s": round(time.perf_counter() - t0)}
        save_policy(model, norm, current, scale, "aim", wind_features=True, train_args=args)
        if data_dir is not None and kept is None:
            # the labels last: a run stopped between the two writes leaves no label file to pair with a student
            (data_dir / f"iteration{it}.npz").unlink(missing_ok=True)
            save_policy(model, norm, data_dir / f"student{it}", scale, "aim", wind_features=True, train_args=args)
            np.savez_compressed(data_dir / f"iteration{it}.npz", made_by=made_by, loss=loss,
                                rng_state=json.dumps(rng.bit_generator.state), flight=json.dumps(lab["flight"]),
                                **{k: lab[k] for k in ("x", "y", "miss", "episode", "step")})
    save_policy(model, norm, out, scale, "aim", wind_features=True, train_args=args)
    return history


def _kept_iteration(data_dir, it: int, made_by: str):
    """(labels, fit loss, label-draw state) of iteration ``it`` kept in ``data_dir`` with the settings
    ``made_by``, or None (no such files, or other settings: that iteration runs anew)."""
    import json

    if data_dir is None:
        return None
    f, student = data_dir / f"iteration{it}.npz", data_dir / f"student{it}"
    if not f.is_file() or not (student / "model.zip").is_file():
        return None
    with np.load(f) as d:
        if str(d["made_by"]) != made_by:
            return None
        lab = {k: d[k] for k in ("x", "y", "miss", "episode", "step")}
        lab["flight"] = json.loads(str(d["flight"]))
        return lab, float(d["loss"]), json.loads(str(d["rng_state"]))
