"""Distil the identified-wind planner into a policy network: DAgger (dataset aggregation).

Reinforcement learning with the wind-feature residual (:mod:`agents.wind_id`) stalls in the
randomised winds of ``ParachuteGlideGusty-v0`` at a median miss of about 0.4 L, though the
information it needs is in its observations: :class:`agents.planner.Planner` with
``wind="identified"``, which sees only what the policy sees plus the model, lands every held-out
episode within 0.5 L. What the planner finds is a nearly constant per-episode correction of the
guidance's aim point, a few tenths of an L in most episodes but several L near the resonance,
which a small exploratory Gaussian policy does not find.

So the planner teaches. With ``guidance_wind="identified"`` its guidance reads the identified mean
wind ahead, exactly as the guidance of a ``wind_features`` aim residual does
(:class:`agents.wrappers.ResidualGuidanceVector`), and each of its aim offsets ``o`` (L) is the
residual action ``o / scale`` of such a policy; the planner's ``max_offset`` is set to ``scale``, so
every label is an action the policy can take (with ``base_policy``, a residual student on a frozen
one: the teacher's ``max_offset`` is the base's scale, and each label, the teacher's offset minus the
base's over ``scale``, is clipped to [-1, 1]). :func:`distill` then runs DAgger (Ross, Gordon and
Bagnell, 2011):

1. iteration 0: the planner flies ``episodes`` episodes; every control step gives a sample (the
   policy's observation, the planner's current offset / scale);
2. fit the policy network (an SB3 PPO ``MlpPolicy``: its Gaussian mean, by a Huber loss on all
   samples so far; the observation normalisation is fixed from iteration 0's samples). The loss is
   on the aim offset's error (``loss="offset"``), or on the landing error it causes
   (``loss="landing"``): the planner then also measures, at every sample, how the landing moves
   with the offset (:meth:`agents.planner.Planner.sensitivity`), and an offset error along a
   direction that does not move the landing (the guidance saturated at the edge of the reach)
   costs little;
3. iterations 1, 2, ...: the *policy* flies (the planner with probability ``beta`` per episode,
   halved each iteration), the planner labels every state the policy visits; aggregate; refit.

The result is an ordinary policy folder (``agents.training.save_policy``: model, statistics as
numbers, ``residual.json``), loaded and evaluated like every shipped policy; its ``train_args.json``
records the command, the seeds and the wall time. Data collection runs in worker processes, one per
core, each flying its own share of the episodes (seeds ``seed + 10**5 * iteration + episode``): the
planner is the cost (about 100 rollouts to the ground per decision).
"""

from __future__ import annotations

import dataclasses
import pathlib
import time

import gymnasium as gym
import numpy as np

import parachute_env  # noqa: F401  (registers the ids)
from parachute_env.validate import finite_real, whole_number

__all__ = ["DistillConfig", "LOSSES", "LABELS", "collect", "fit", "distill", "landing_error", "holdout", "teacher_agreement"]

#: What the student's fit penalises (:func:`fit`).
LOSSES = ("offset", "landing")
#: Which control steps give a sample (:func:`collect`).
LABELS = ("every_step", "decisions")


@dataclasses.dataclass(frozen=True)
class DistillConfig:
    """Settings of :func:`distill` (defaults: the shipped Gusty student's)."""

    env_id: str = "ParachuteGlideGusty-v0"
    scale: float = 20.0  # L per unit action; the planner's max_offset
    iterations: int = 4  # DAgger iterations after the planner-flown one
    episodes: int = 512  # episodes flown per iteration
    beta: float = 0.5  # probability that the planner flies an episode in iteration 1 (halved after)
    net_arch: tuple = (256, 256)
    fit_steps: int = 20000  # gradient steps per fit (on all samples so far)
    batch_size: int = 1024
    learning_rate: float = 1e-3
    huber_delta: float = 0.25  # L: the fit's loss is quadratic below, linear above
    loss: str = "offset"  # "offset": the error of the aim offset; "landing": of the landing it causes
    sensitivity_delta: float = 0.2  # L: finite-difference step of the landing's Jacobian (loss="landing")
    offset_weight: float = 0.1  # loss="landing": weight of the offset error beside the landing's
    label: str = "every_step"  # or "decisions": samples only where the planner has just planned
    log_std_init: float = -4.0  # of the saved Gaussian (exploration of a later fine-tuning only)
    workers: int = 2
    planner: tuple = ()  # (name, value) pairs passed to the teacher Planner
    base_policy: str | None = None  # a frozen student: the new one learns the teacher's correction of it
    teacher_prior: bool = False  # the teacher's search starts from the base's proposal (a lean planner)

    def __post_init__(self):
        from .training import check_env_id

        check_env_id(self.env_id)
        finite_real("scale", self.scale, positive=True)
        whole_number("iterations", self.iterations, 0)
        whole_number("episodes", self.episodes, 1)
        whole_number("fit_steps", self.fit_steps, 1)
        finite_real("huber_delta", self.huber_delta, positive=True)
        if self.loss not in LOSSES:
            raise ValueError(f"loss must be one of {LOSSES}, got {self.loss!r}")
        finite_real("sensitivity_delta", self.sensitivity_delta, positive=True)
        finite_real("offset_weight", self.offset_weight, nonneg=True)
        if self.label not in LABELS:
            raise ValueError(f"label must be one of {LABELS}, got {self.label!r}")
        whole_number("batch_size", self.batch_size, 1)
        whole_number("workers", self.workers, 1)
        finite_real("learning_rate", self.learning_rate, positive=True)
        finite_real("log_std_init", self.log_std_init)
        b = finite_real("beta", self.beta, nonneg=True)
        if b > 1.0:
            raise ValueError(f"beta must be a probability in [0, 1], got {self.beta}")
        if self.base_policy is not None:
            from .training import base_actor

            object.__setattr__(self, "base_policy", str(self.base_policy))  # a path of any kind, kept as text
            _, _, wind_features = base_actor(self.base_policy)  # ValueError naming what does not fit
            from .training import policy_guidance_gains

            gains = policy_guidance_gains(self.base_policy)
            if gains:
                raise ValueError(f"base_policy {self.base_policy} corrects the guidance with gains {gains}; the planner "
                                 "teaching here flies the default one")
            if not wind_features:
                raise ValueError(f"base_policy {self.base_policy} must read the identified wind (wind_features)")
        if self.teacher_prior and self.base_policy is None:
            raise ValueError("teacher_prior seeds the teacher with the base policy's proposal: give base_policy")


def _task_config() -> dict:
    from .training import landing_config

    return landing_config(0.001)


def _teacher(envs, scale: float, base_policy, teacher_prior: bool, seed: int, planner_kwargs: dict | None):
    """The identified-wind planner that labels the samples, bound to ``envs``, with the base it
    corrects: (planner, base actor or None, base scale). Its offsets are bounded by ``scale``, or by
    the base's scale where there is a base; ``teacher_prior`` seeds its search with the base's proposal."""
    from .planner import Planner, policy_prior
    from .training import base_actor

    base, base_scale = (None, 0.0) if base_policy is None else base_actor(base_policy)[:2]
    if teacher_prior and base is None:
        raise ValueError("teacher_prior seeds the teacher with the base policy's proposal: give base_policy")
    planner = Planner(wind="identified", guidance_wind="identified",
                      max_offset=float(scale if base is None else base_scale), seed=int(seed),
                      prior=policy_prior(base_policy) if teacher_prior else None,
                      **(planner_kwargs or {})).bind(envs)
    return planner, base, base_scale


def _finite_jacobians(jac: np.ndarray) -> np.ndarray:
    """``jac`` (N, 2, 2) with every row that is not finite (a probe that did not land) the identity."""
    jac = np.asarray(jac)
    bad = ~np.isfinite(jac).all(axis=(1, 2))
    return np.where(bad[:, None, None], np.eye(2, dtype=jac.dtype), jac)


def _landing_difference(jac: np.ndarray, d: np.ndarray) -> np.ndarray:
    """|J d| per sample: the landing change (L) that the offset change ``d`` (N, 2; L) makes to first
    order, J = :func:`_finite_jacobians` of ``jac``."""
    return np.hypot(*np.einsum("nab,nb->na", _finite_jacobians(jac), np.asarray(d, dtype=np.float64)).T)


def collect(student, episodes: int, seed: int, *, env_id: str, scale: float, beta: float,
            planner_kwargs: dict | None = None, sensitivity_delta: float | None = None,
            label: str = "every_step", base_policy=None, teacher_prior: bool = False) -> dict:
    """Fly ``episodes`` episodes (sub-env i from ``seed + i``), each by the planner (probability
    ``beta``, drawn from ``seed``) or by ``student`` (a policy folder, or None: the planner flies
    all), the planner labelling every control step. Returns the samples ``obs`` (the policy's
    observations, wind columns included), ``label`` (the planner's offset / scale, clipped to
    [-1, 1]), ``episode`` (its seed) and ``step`` (control step) of each sample, and per episode
    ``miss``, ``reason``, ``teacher`` (who flew it). With ``sensitivity_delta`` (L), also ``jac``:
    the landing's Jacobian with respect to the offset at every sample
    (:meth:`agents.planner.Planner.sensitivity`, L per L; NaN where a probe failed).
    ``label="decisions"``: a sample only where the planner has just planned for the state it is in
    (every ``replan_every``-th step; more episodes for the same compute, no stale plan).

    With ``base_policy`` (a frozen student's folder) the samples are those of a residual on it: the
    observation gains the base's action (two columns, as :class:`agents.wrappers.ResidualGuidance`
    shows it), the label is the planner's offset *minus the base's*, over ``scale``, and the
    teacher's offsets are bounded by the base's scale; ``teacher_prior`` seeds the teacher's search
    with the base's proposal (:func:`agents.planner.lean_planner`'s way)."""
    if label not in LABELS:
        raise ValueError(f"label must be one of {LABELS}, got {label!r}")
    from .training import load_policy

    n = int(episodes)
    cfg = _task_config()
    envs = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", config=cfg)
    planner, base, base_scale = _teacher(envs, scale, base_policy, teacher_prior, seed, planner_kwargs)
    policy = None if student is None else load_policy(student, config=cfg, env_id=env_id)
    teacher = np.random.default_rng(int(seed)).random(n) < (1.0 if policy is None else float(beta))
    obs, _ = envs.reset(seed=int(seed))
    done = np.zeros(n, dtype=bool)
    miss = np.full(n, np.nan)
    reason = np.full(n, None, dtype=object)
    xs, ys, es, ks, js = [], [], [], [], []
    for k in range(envs.unwrapped.max_episode_steps + 1):
        u = planner(obs, active=~done)  # the finished episodes (restarted by the env) are not planned
        # What the student sees: the observation and the identified columns (the planner's own
        # identifier reads the same observations as the student's would).
        seen = np.concatenate([obs, planner.features.astype(obs.dtype)], axis=1)
        target = planner.plan
        if base is not None:  # the residual's view: the base's action too, and the label the rest
            b = base(seen.astype(np.float32))
            seen = np.concatenate([seen, b.astype(obs.dtype)], axis=1)
            target = target - base_scale * b
        keep = ~done if label == "every_step" else ~done & planner.decided
        xs.append(seen[keep].astype(np.float32))
        ys.append(np.clip(target[keep] / scale, -1.0, 1.0).astype(np.float32))
        es.append(np.flatnonzero(keep))
        ks.append(np.full(int(keep.sum()), k))
        if sensitivity_delta is not None:
            js.append(planner.sensitivity(keep, sensitivity_delta).astype(np.float32))
        if policy is not None:
            u = np.where(teacher[:, None], u, policy(obs))
        obs, _, term, trunc, info = envs.step(np.asarray(u, dtype=np.float32))
        ended = (term | trunc) & ~done
        for i in np.flatnonzero(ended):
            miss[i] = info["miss_distance"][i]
            reason[i] = info["termination_reason"][i]
        done |= ended
        if done.all():
            break
    envs.close()
    out = {"obs": np.concatenate(xs), "label": np.concatenate(ys), "episode": np.concatenate(es) + int(seed),
           "step": np.concatenate(ks), "miss": miss, "reason": reason, "teacher": teacher}
    if sensitivity_delta is not None:
        out["jac"] = np.concatenate(js)
    return out


def _collect_job(args):
    """One worker's share; the worker takes its share of the cores (torch one thread, numba the
    cores over the workers), so that the workers do not oversubscribe them."""
    import numba
    import torch

    student, episodes, seed, workers, kwargs = args
    torch.set_num_threads(1)
    numba.set_num_threads(max(1, numba.config.NUMBA_NUM_THREADS // int(workers)))
    return collect(student, episodes, seed, **kwargs)


def _collect_parallel(student, episodes: int, seed: int, workers: int, **kwargs) -> dict:
    """:func:`collect` split over ``workers`` processes (episode i always from seed + i)."""
    shares = [s for s in np.array_split(np.arange(int(episodes)), int(workers)) if s.size]
    jobs = [(None if student is None else str(student), int(s.size), int(seed + s[0]), len(shares), kwargs)
            for s in shares]
    if len(jobs) == 1:  # in this process, its thread settings as they are
        parts = [collect(jobs[0][0], jobs[0][1], jobs[0][2], **kwargs)]
    else:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(len(jobs), mp_context=mp.get_context("spawn")) as pool:
            parts = list(pool.map(_collect_job, jobs))
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def _made_by(cfg: DistillConfig, seed: int, it: int, beta: float) -> str:
    """The settings that make iteration ``it``'s samples and its fit, as a canonical string (a
    setting added after the first release is left out at its default, so older data stays valid)."""
    import json

    settings = {k: v for k, v in dataclasses.asdict(cfg).items() if k not in ("workers", "iterations")}
    for key, default in (("label", "every_step"), ("base_policy", None), ("teacher_prior", False)):
        if settings[key] == default:
            del settings[key]
    return json.dumps({"seed": int(seed), "iteration": it, "iteration_beta": beta, **settings}, sort_keys=True)


def _iteration_data(data_dir, it: int, cfg: DistillConfig, seed: int, student, beta: float, kwargs: dict) -> dict:
    """Iteration ``it``'s samples: read from ``data_dir`` if made there with the same settings (the
    collection settings and every earlier fit's), else collected (and written there)."""
    import json

    made_by = _made_by(cfg, seed, it, beta)
    file = None if data_dir is None else pathlib.Path(data_dir) / f"iteration{it}.npz"
    if file is not None and file.is_file():
        with np.load(file, allow_pickle=False) as saved:
            if str(saved["made_by"]) == made_by:
                return {k: saved[k] for k in saved.files if k != "made_by"}
    data = _collect_parallel(student, cfg.episodes, seed + 10**5 * it, cfg.workers, beta=beta, **kwargs)
    if file is not None:
        file.parent.mkdir(parents=True, exist_ok=True)
        tmp = file.with_name(file.name + ".partial.npz")
        np.savez(tmp, made_by=made_by, **{k: v for k, v in data.items() if k != "reason"},
                 reason=data["reason"].astype(str))
        tmp.replace(file)
    return data


def _kept_student(folder: pathlib.Path, made_by: str) -> float | None:
    """The fit loss of the student kept in ``folder`` if it was fitted on samples made by
    ``made_by`` (and every earlier iteration's, which the same settings make), else None."""
    import json

    try:
        record = json.loads((folder / "train_args.json").read_text())
    except (OSError, ValueError):
        return None
    if record.get("data_made_by") != made_by or not record.get("history"):
        return None
    return float(record["history"][-1]["loss"])


def _new_student(cfg: DistillConfig, seed: int):
    from stable_baselines3 import PPO

    from .training import make_vec_env

    env = make_vec_env(1, 0, _task_config(), env_id=cfg.env_id, training=False, residual_scale=cfg.scale,
                       residual_mode="aim", wind_features=True, base_policy=cfg.base_policy)
    arch = list(cfg.net_arch)
    model = PPO("MlpPolicy", env, seed=int(seed), device="cpu",
                policy_kwargs={"net_arch": {"pi": arch, "vf": arch}, "log_std_init": float(cfg.log_std_init)})
    return model, env


def _mean_action(policy, x):
    features = policy.extract_features(x, policy.pi_features_extractor)
    return policy.action_net(policy.mlp_extractor.forward_actor(features))


def fit(model, norm, obs: np.ndarray, label: np.ndarray, *, steps: int, batch_size: int, learning_rate: float,
        scale: float, huber_delta: float, seed: int, jac: np.ndarray | None = None,
        offset_weight: float = 0.1) -> float:
    """Fit the Gaussian mean of ``model``'s policy to ``label`` on the normalised ``obs``: Huber loss
    of the aim-offset error in L (``scale`` times the action's; quadratic below ``huber_delta``, so
    the many small corrections count as much as the few large ones near the resonance), Adam,
    ``steps`` minibatches with a cosine-decayed step size. Returns the mean loss of the last
    tenth of the steps.

    With ``jac`` (the landing's Jacobian with respect to the offset per sample, (N, 2, 2)), the
    loss is that of the landing error the offset error causes to first order, ``J d``, plus
    ``offset_weight`` times the offset error's own (which keeps the offset defined where J is
    singular); a sample whose J is not finite counts by its offset error alone."""
    import torch

    x = torch.as_tensor(norm.normalize_obs(obs).astype(np.float32))
    y = torch.as_tensor(label)
    if jac is not None:
        jac = np.asarray(jac, dtype=np.float32)
        if jac.shape != (len(obs), 2, 2):
            raise ValueError(f"jac must have shape {(len(obs), 2, 2)}, got {jac.shape}")
        J = torch.as_tensor(_finite_jacobians(jac))
    w = finite_real("offset_weight", offset_weight, nonneg=True)
    policy = model.policy
    params = list(policy.pi_features_extractor.parameters()) + list(policy.mlp_extractor.policy_net.parameters()) \
        + list(policy.action_net.parameters())
    opt = torch.optim.Adam(params, lr=float(learning_rate))
    steps = int(steps)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, steps)
    gen = torch.Generator().manual_seed(int(seed))
    huber = torch.nn.HuberLoss(delta=float(huber_delta))
    policy.set_training_mode(True)
    tail = []
    for step in range(steps):
        idx = torch.randint(len(x), (int(batch_size),), generator=gen)
        d = float(scale) * (_mean_action(policy, x[idx]) - y[idx])
        if jac is None:
            loss = huber(d, torch.zeros_like(d))
        else:
            e = torch.einsum("nab,nb->na", J[idx], d)
            loss = huber(e, torch.zeros_like(e)) + w * huber(d, torch.zeros_like(d))
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        if step >= steps - max(1, steps // 10):
            tail.append(float(loss.detach()))
    policy.set_training_mode(False)
    return float(np.mean(tail))


def landing_error(model, norm, obs: np.ndarray, label: np.ndarray, jac: np.ndarray, scale: float, *,
                  zero: bool = False) -> np.ndarray:
    """Per sample, the landing error (L) that the fitted policy's offset error causes to first order,
    |J (scale * (clip(action) - label))| (``J`` the identity where it is not finite); ``zero``: of
    the zero action instead (the guidance, or the base of a residual student)."""
    import torch

    x = torch.as_tensor(norm.normalize_obs(np.asarray(obs)).astype(np.float32))
    with torch.no_grad():
        a = np.clip(_mean_action(model.policy, x).numpy(), -1.0, 1.0)
    if zero:
        a = np.zeros_like(a)
    return _landing_difference(np.asarray(jac, dtype=np.float64), float(scale) * (a - np.asarray(label)))


def holdout(data_dir, cfg: DistillConfig, *, iterations: int = 1, every: int = 10, fraction: float = 1.0,
            seed: int = 0) -> dict:
    """Is a student limited by its samples or by its fit? Fit a new student (``cfg``'s network and fit
    settings; the loss must be ``"landing"``) on the samples of iterations 0 .. ``iterations`` - 1
    kept in ``data_dir`` by a :func:`distill` run with the same collection settings as ``cfg``
    (checked), leaving out every ``every``-th episode (its seed modulo ``every`` is 0); with
    ``fraction`` < 1 only that fraction of the other episodes is fitted on. The observation
    statistics are iteration 0's, held-out episodes included, as :func:`distill` takes them (inputs
    only, no labels). Returns the median and 90th percentile of :func:`landing_error` on the fitted
    and on the held-out samples, and of the zero action on the held-out ones: a student whose
    held-out error is far above its fitted one wants more episodes, not more fitting."""
    import json

    if cfg.loss != "landing":
        raise ValueError(f"holdout measures the landing error: give a cfg with loss='landing', got {cfg.loss!r}")
    whole_number("iterations", iterations, 1)
    whole_number("every", every, 2)
    f = finite_real("fraction", fraction, positive=True)
    if f > 1.0:
        raise ValueError(f"fraction must be in (0, 1], got {fraction}")
    parts = []
    for it in range(int(iterations)):
        file = pathlib.Path(data_dir) / f"iteration{it}.npz"
        if not file.is_file():
            raise ValueError(f"no samples {file}: run distill with this data folder first")
        with np.load(file, allow_pickle=False) as saved:
            if "jac" not in saved.files:
                raise ValueError(f"{file} has no Jacobians: holdout needs samples of a loss='landing' run")
            made = json.loads(str(saved["made_by"]))
            ours = json.loads(_made_by(cfg, made["seed"], it, made["iteration_beta"]))
            keys = ("env_id", "scale", "base_policy", "teacher_prior", "label", "planner", "sensitivity_delta")
            differ = [k for k in keys if made.get(k) != ours.get(k)]
            if differ:
                raise ValueError(f"{file} was collected with other settings than cfg's: "
                                 + ", ".join(f"{k} {made.get(k)!r} (cfg {ours.get(k)!r})" for k in differ))
            parts.append({k: saved[k] for k in ("obs", "label", "jac", "episode")})
    data = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    held = data["episode"] % int(every) == 0
    rest = np.unique(data["episode"][~held])
    if not held.any() or rest.size == 0:
        raise ValueError(f"every={every} leaves {'no episode out' if not held.any() else 'no episode to fit on'} "
                         f"of the {np.unique(data['episode']).size} in {data_dir}")
    chosen = np.random.default_rng(int(seed)).permutation(rest)[:max(1, int(round(f * rest.size)))]
    fitted = np.isin(data["episode"], chosen)
    model, norm = _new_student(cfg, seed)
    first = data["obs"][: len(parts[0]["obs"])]
    norm.obs_rms.mean = first.mean(axis=0).astype(np.float64)  # as distill: iteration 0's statistics
    norm.obs_rms.var = first.var(axis=0).astype(np.float64) + 1e-8
    loss = fit(model, norm, data["obs"][fitted], data["label"][fitted], steps=cfg.fit_steps, batch_size=cfg.batch_size,
               learning_rate=cfg.learning_rate, scale=cfg.scale, huber_delta=cfg.huber_delta, seed=seed,
               jac=data["jac"][fitted], offset_weight=cfg.offset_weight)

    def q(e):
        return {"median": float(np.median(e)), "p90": float(np.quantile(e, 0.9))}

    args = lambda sel: (data["obs"][sel], data["label"][sel], data["jac"][sel], cfg.scale)  # noqa: E731
    return {"fit_loss": loss, "episodes_fitted": int(chosen.size), "samples_fitted": int(fitted.sum()),
            "episodes_held_out": int(np.unique(data["episode"][held]).size),
            "fitted": q(landing_error(model, norm, *args(fitted))),
            "held_out": q(landing_error(model, norm, *args(held))),
            "zero_action_held_out": q(landing_error(model, norm, *args(held), zero=True))}


def teacher_agreement(cfg: DistillConfig, episodes: int, seed: int, teacher_seeds=(1, 2)) -> dict:
    """Are the teacher's labels a function of the state? Two teachers of ``cfg`` (its planner
    settings, base and prior) that differ only in their planner seeds ``teacher_seeds`` plan the
    first decision of the same ``episodes`` episodes (sub-env i from ``seed + i``; the states are the
    same there, as no plan has been flown yet). Returns the median and 90th percentile of the
    difference d of their offsets (L) and of the landing difference |J d| it makes to first order
    (J the first teacher's, :meth:`agents.planner.Planner.sensitivity`): zero for a teacher whose
    plan is the state's one exact solution, and both teachers land their plans."""
    whole_number("episodes", episodes, 1)
    if len(teacher_seeds) != 2:
        raise ValueError(f"teacher_seeds must be two planner seeds, got {teacher_seeds!r}")
    n = int(episodes)
    plans, jac = [], None
    for pseed in teacher_seeds:
        envs = gym.make_vec(cfg.env_id, num_envs=n, vectorization_mode="vector_entry_point", config=_task_config())
        planner = _teacher(envs, cfg.scale, cfg.base_policy, cfg.teacher_prior, pseed, dict(cfg.planner))[0]
        obs, _ = envs.reset(seed=int(seed))
        for _ in range(envs.unwrapped.max_episode_steps):
            u = planner(obs)
            if planner.decided.all():
                break
            obs, *_ = envs.step(u)
        plans.append(planner.plan.copy())
        if jac is None:
            jac = planner.sensitivity(None, cfg.sensitivity_delta)
        envs.close()
    d = plans[0] - plans[1]
    e = _landing_difference(jac, d)
    o = np.hypot(*d.T)
    return {"episodes": n, "offset_difference": {"median": float(np.median(o)), "p90": float(np.quantile(o, 0.9))},
            "landing_difference": {"median": float(np.median(e)), "p90": float(np.quantile(e, 0.9))}}


def distill(out, cfg: DistillConfig = DistillConfig(), *, seed: int, command: str = "", log=print,
            data_dir=None) -> pathlib.Path:
    """Run DAgger (see the module) and write the student's policy folder ``out``; episode seeds from
    ``seed`` (iteration k: ``seed + 10**5 k + i``), network seed ``seed``.

    ``data_dir``: keep each iteration's samples there (``iteration{k}.npz``, with the settings that
    made them); an iteration whose file is there with the same settings is read, not flown again, so
    an interrupted run resumes where it stopped. Each iteration's student is kept there too
    (``student{k}``, a policy folder, with the settings it was fitted under), to be evaluated while
    the next iteration flies, and read back instead of refitted on a rerun with the same settings."""
    import json
    import shutil
    import tempfile

    from .training import check_policy_out, save_policy

    whole_number("seed", seed, 0)
    out = check_policy_out(out)
    t0 = time.perf_counter()
    kwargs = {"env_id": cfg.env_id, "scale": cfg.scale, "planner_kwargs": dict(cfg.planner),
              "sensitivity_delta": cfg.sensitivity_delta if cfg.loss == "landing" else None, "label": cfg.label,
              "base_policy": cfg.base_policy, "teacher_prior": cfg.teacher_prior}
    model, norm = _new_student(cfg, seed)
    work = pathlib.Path(tempfile.mkdtemp(prefix="distill-"))
    history = []
    try:
        student = None
        obs = label = jac = None
        for it in range(cfg.iterations + 1):
            beta = 1.0 if it == 0 else cfg.beta * 0.5 ** (it - 1)
            data = _iteration_data(data_dir, it, cfg, seed, student, beta, kwargs)
            if it == 0:
                norm.obs_rms.mean = data["obs"].mean(axis=0).astype(np.float64)
                norm.obs_rms.var = data["obs"].var(axis=0).astype(np.float64) + 1e-8
                norm.obs_rms.count = float(len(data["obs"]))
            obs = data["obs"] if obs is None else np.concatenate([obs, data["obs"]])
            label = data["label"] if label is None else np.concatenate([label, data["label"]])
            if cfg.loss == "landing":
                jac = data["jac"] if jac is None else np.concatenate([jac, data["jac"]])
            made_by = _made_by(cfg, seed, it, beta)
            kept = None if data_dir is None else _kept_student(pathlib.Path(data_dir) / f"student{it}", made_by)
            if kept is not None:  # this fit was made before (same samples, same settings): read it back
                from .training import _start_from

                count = norm.obs_rms.count
                _start_from(model, norm, pathlib.Path(data_dir) / f"student{it}", "ppo", cfg.scale, "aim", True, None)
                norm.obs_rms.count = count
                loss = kept
            else:
                loss = fit(model, norm, obs, label, steps=cfg.fit_steps, batch_size=cfg.batch_size,
                           learning_rate=cfg.learning_rate, scale=cfg.scale, huber_delta=cfg.huber_delta,
                           seed=seed + it, jac=jac, offset_weight=cfg.offset_weight)
            flown = ~data["teacher"]
            row = {"iteration": it, "beta": beta, "samples": int(len(obs)), "loss": loss,
                   "jacobians_not_finite": None if jac is None else int((~np.isfinite(jac).all(axis=(1, 2))).sum()),
                   "teacher_median_miss": float(np.median(data["miss"][data["teacher"]])) if data["teacher"].any() else None,
                   "student_median_miss": float(np.median(data["miss"][flown])) if flown.any() else None,
                   "wall_s": round(time.perf_counter() - t0, 1)}
            history.append(row)
            log(json.dumps(row))
            student = work / f"it{it}" if data_dir is None else pathlib.Path(data_dir) / f"student{it}"
            save_policy(model, norm, student, cfg.scale, "aim", wind_features=True, base_policy=cfg.base_policy,
                        train_args={"algo": "dagger", "env_id": cfg.env_id, "env_config": None, "seed": int(seed),
                                    "history": history, "command": command, "data_made_by": made_by})
        args = {"algo": "dagger", "env_id": cfg.env_id, "env_config": None, "seed": int(seed),
                "distill": {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(cfg).items()},
                "history": history, "command": command, "wall_time_s": round(time.perf_counter() - t0)}
        save_policy(model, norm, out, cfg.scale, "aim", wind_features=True, base_policy=cfg.base_policy,
                    train_args=args)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return pathlib.Path(out)
