"""Landing-miss statistics of a controller on the ParachuteGlide tasks.

:func:`evaluate` flies ``n_episodes`` parachutes from seed ``seed`` in one native vector env (sub-env
i replays the single env reset with ``seed + i``), each exactly one episode, under a batched
controller ``controller(obs (N, 14)) -> actions (N, 2)`` (the guidance, a planner, a loaded
policy...), and reports the miss statistics. The same seed gives the same starts, winds and targets
to every controller, so their numbers compare episode for episode.
:func:`calibrated_controller` is the guidance baseline with the landing bias such an evaluation
measures aimed out.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any, Callable

import gymnasium as gym
import numpy as np

import parachute_env  # noqa: F401  (registers ParachuteGlide-v0)
from parachute_env.envs.task import SUCCESS_RADIUS
from parachute_env.guidance import GuidanceController
from parachute_env.results import Result
from parachute_env.validate import renamed, whole_number

__all__ = ["NEIGHBOURS", "Evaluation", "evaluate", "is_privileged", "zero_policy", "calibrated_controller"]

#: The neighbours of every task (``parachute-glide neighbours``): config overrides on top of the task's
#: own (None: the task). Wide targets: drawn in a disc of 0.9 R around the drift point instead of
#: 0.5 R, each moved to where the guidance law aimed at it lands (``target_reachable``); near the
#: centre: within 0.1 R of the drift point, moved the same way.
NEIGHBOURS = {
    "task": None,
    "wide targets": {"target_radius": 0.9, "target_reachable": True},
    "near the centre": {"target_radius": 0.1, "target_reachable": True},
}


def zero_policy(obs: np.ndarray) -> np.ndarray:
    """The paper's uncontrolled parachute."""
    return np.zeros((np.shape(obs)[0], 2), dtype=np.float32)


@dataclasses.dataclass(frozen=True)
class Evaluation(Result):
    """Per-episode results (``miss`` (N,), ``offset`` (N, 2) landing point minus target,
    ``reason`` (N,), ``effort`` (N,)) and their statistics (:meth:`to_dict`, also :meth:`summary`). Failed episodes
    (any end but "landed") count in ``failure_rate`` and are left out of the miss statistics."""

    miss: np.ndarray
    offset: np.ndarray
    reason: np.ndarray
    effort: np.ndarray
    reach: float
    target: np.ndarray
    winds: list = dataclasses.field(default_factory=list)  # each episode's wind (None: calm air)
    decision_s: float = float("nan")  # wall time of the controller per parachute per control step
    privileged: bool = False  # the controller read the simulator's truth: an oracle (is_privileged)

    @property
    def landed(self) -> np.ndarray:
        return self.reason == "landed"

    def by_wind(self, field: str, edges) -> list[dict]:
        """Median miss, CEP90 and failure rate of the episodes whose wind's ``field`` (say "omega" of
        an AltitudePeriodicWind) falls in each bin ``[edges[k], edges[k+1])``."""
        values = np.array([getattr(w, field, np.nan) for w in self.winds], dtype=float)
        if values.size != self.miss.size or np.isnan(values).all():
            raise ValueError(f"the episodes' winds have no field {field!r}")
        return self.by_value(values, edges)

    def by_value(self, values, edges, means: dict | None = None) -> list[dict]:
        """Median miss, CEP90 (the 90th percentile of the landed misses) and failure rate of the
        episodes whose ``values`` (one per episode) fall in each bin ``[edges[k], edges[k+1])``;
        ``means`` (name: one value per episode): also each one's mean over the bin's landed episodes."""
        values = np.asarray(values, dtype=float)
        if values.shape != self.miss.shape:
            raise ValueError(f"values must have one entry per episode ({self.miss.size}), got shape {values.shape}")
        means = {k: np.asarray(v, dtype=float) for k, v in (means or {}).items()}
        for k, v in means.items():
            if v.shape != self.miss.shape:
                raise ValueError(f"means[{k!r}] must have one entry per episode ({self.miss.size}), got shape {v.shape}")
        rows = []
        for lo, hi in zip(edges[:-1], edges[1:]):
            sel = (values >= lo) & (values < hi)
            ok = sel & self.landed
            rows.append({"low": float(lo), "high": float(hi), "episodes": int(sel.sum()),
                         "median_miss": float(np.median(self.miss[ok])) if ok.any() else float("nan"),
                         "cep90": float(np.quantile(self.miss[ok], 0.9)) if ok.any() else float("nan"),
                         "failure_rate": float(np.mean(~self.landed[sel])) if sel.any() else float("nan"),
                         **{k: float(v[ok].mean()) if ok.any() else float("nan") for k, v in means.items()}})
        return rows

    def to_dict(self) -> dict:
        """The miss statistics, JSON-ready (plain floats; not the per-episode arrays)."""
        m = self.miss[self.landed]
        stats = {
            "episodes": int(self.miss.size),
            "median_miss": float(np.median(m)) if m.size else float("inf"),
            "mean_miss": float(np.mean(m)) if m.size else float("inf"),
            # CEP about the target (the aim point): the radius holding 50 / 90 % of the landings.
            "cep50": float(np.quantile(m, 0.5)) if m.size else float("inf"),
            "cep90": float(np.quantile(m, 0.9)) if m.size else float("inf"),
            "failure_rate": float(np.mean(~self.landed)),
            # Landed within SUCCESS_RADIUS (0.5 L) of the target: the env's is_success.
            "success_rate": float(np.mean(self.landed & (self.miss <= SUCCESS_RADIUS))),
            "control_effort": float(np.mean(self.effort)),
            "compute_per_decision_ms": 1e3 * self.decision_s,
            "privileged": bool(self.privileged),
            "reach_radius": self.reach,
            # Bias and spread of the landing point minus the target, per earth axis (x1 along the wind).
            "offset_mean": [float(v) for v in self.offset[self.landed].mean(axis=0)] if m.size else [np.nan] * 2,
            "offset_std": [float(v) for v in self.offset[self.landed].std(axis=0)] if m.size else [np.nan] * 2,
        }
        stats["cep50_fraction_of_reach"] = stats["cep50"] / self.reach
        stats["cep90_fraction_of_reach"] = stats["cep90"] / self.reach
        return stats

    def summary(self) -> dict:
        """:meth:`to_dict` (the name the scripts use)."""
        return self.to_dict()


def is_privileged(controller) -> bool:
    """Whether ``controller`` reads the simulator's truth (an oracle: it says so with
    ``privileged = True``, as :class:`agents.planner.OraclePlanner`,
    :class:`agents.predictor.OraclePredictorCorrector` and a policy that carries a predictor do)
    rather than only the observations, a nominal model and its own memory (a deployable
    controller, as the guidance and :class:`agents.predictor.PredictorCorrector`)."""
    return bool(getattr(controller, "privileged", False))


@renamed(policy="controller", episodes="n_episodes")
def evaluate(controller: Callable[[np.ndarray], np.ndarray], n_episodes: int = 100, seed: int = 0,
             config: dict | None = None, max_steps: int | None = None, env_id: str = "ParachuteGlide-v0") -> Evaluation:
    """Fly ``n_episodes`` episodes (one per sub-env) of the task ``env_id`` (``config``
    updating its config) under ``controller`` and collect their ends. The scorer reads each
    episode's target and wind from the vector env's public view (``targets``, ``winds``) to score
    the landing. The controller sees the observations; one with a ``bind`` method is bound to the
    vector env first (an oracle, ``privileged = True``, as :class:`agents.planner.OraclePlanner`, reads
    its true state; a deployable controller, as :class:`agents.predictor.PredictorCorrector`,
    only its public ``config`` and ``num_envs``), and one with an ``on_reset(info)`` method is
    handed the reset's info (where the env tells a wind forecast, ``info["wind_forecast"]``).
    ``policy`` and ``episodes``, the old names of ``controller`` and ``n_episodes``, are deprecated."""
    episodes = whole_number("n_episodes", n_episodes, 1)
    if env_id not in parachute_env.ENV_IDS:
        raise ValueError(f"unknown env id {env_id!r}; registered: {list(parachute_env.ENV_IDS)}")
    envs = gym.make_vec(env_id, num_envs=int(episodes), vectorization_mode="vector_entry_point", config=config)
    if hasattr(controller, "bind"):
        controller.bind(envs)
    base = envs.unwrapped
    limit = max_steps if max_steps is not None else base.max_episode_steps
    obs, info = envs.reset(seed=seed)
    if hasattr(controller, "on_reset"):  # a controller that keeps memory per episode takes the reset info
        controller.on_reset(info)
    # Only each sub-env's first episode is read: the ones its autoreset starts after it are not
    # worth the reachable-target probe (a descent of the guidance law per reset), so they go without.
    # The episodes read are unchanged for a controller whose action on a row depends on that row's own
    # observations; a bound OraclePlanner couples rows (one rng, groups that decide together), so with
    # it a sub-env that ends a second episode while another flies its first could be planned for
    # differently (the evaluator on 100 Gusty episodes, the planners included, gave the
    # same figures with the probe and without).
    base.probe_targets = False
    n = int(episodes)
    done = np.zeros(n, dtype=bool)
    miss = np.full(n, np.nan)
    offset = np.full((n, 2), np.nan)
    reason = np.full(n, None, dtype=object)
    effort = np.full(n, np.nan)
    targets = base.targets
    winds = base.winds  # drawn at reset; fixed for the episode
    spent, calls = 0.0, 0
    for _ in range(limit + 1):
        t0 = time.perf_counter()
        actions = np.asarray(controller(obs), dtype=np.float32)
        spent += time.perf_counter() - t0
        calls += int((~done).sum())
        if actions.shape != (n, 2) or not np.all(np.isfinite(actions)):
            raise ValueError(f"the controller must return finite actions of shape ({n}, 2), got {actions.shape}")
        obs, _, term, trunc, info = envs.step(actions)
        # Every info carries the end-of-episode keys; their values are the episode's results on
        # the step where it terminates or truncates (the termination masks), not before.
        ended = (term | trunc) & ~done
        if ended.any():
            for i in np.flatnonzero(ended):
                miss[i] = info["miss_distance"][i]
                offset[i] = info["landing_point"][i] - targets[i]
                reason[i] = info["termination_reason"][i]
                effort[i] = info["control_effort"][i]
            done |= ended
        if done.all():
            break
    if not done.all():
        raise RuntimeError(f"{int((~done).sum())} episodes did not end within {limit} steps")
    reach = base.config["z_ground"] * base.config["params"].glide_ratio
    envs.close()
    return Evaluation(miss=miss, offset=offset, reason=reason, effort=effort, reach=reach, target=targets,
                      winds=winds, decision_s=spent / max(calls, 1), privileged=is_privileged(controller))


@renamed(episodes="n_episodes")
def calibrated_controller(n_episodes: int = 1000, seed: int = 0, config: dict | None = None,
                          env_id: str = "ParachuteGlide-v0", **gains: Any) -> GuidanceController:
    """**Deployable.** The guidance with its systematic landing bias calibrated out (a
    :class:`~parachute_env.guidance.GuidanceController`, which reads only the observation; the
    calibration is a campaign flown beforehand): fly ``n_episodes`` episodes of
    the task ``env_id`` (``config`` updating it) from ``seed`` (training seeds, apart from the held-out ones an evaluation uses) with ``gains``,
    and aim at the target minus their median landing offset (per axis).

    This is the engineer's answer to the question "does learning beat classical guidance?": a
    learned policy must beat a calibrated baseline, not only one that leaves a constant error in.
    """
    episodes = n_episodes
    gains.pop("aim_x", None), gains.pop("aim_y", None)
    full = gym.make(env_id, config=config).unwrapped.config  # the task's config, preset included
    ev = evaluate(GuidanceController(full, **gains), episodes, seed, config, env_id=env_id)
    if not ev.landed.any():
        raise RuntimeError(f"no landing in {episodes} calibration episodes from seed {seed}")
    # The median offset: the misses have a heavy tail in gusty winds, and the aim point should move
    # the bulk of the landings onto the target, not chase the tail.
    bx, by = np.median(ev.offset[ev.landed], axis=0)
    return GuidanceController(full, **gains, aim_x=-float(bx), aim_y=-float(by))
