"""What the model-based controllers share: the rollout tasks they fly their models on
(:func:`rollout_sim`: :class:`agents.planner.OraclePlanner`, both predictor-correctors of
:mod:`agents.predictor`), and, for the oracles among them, binding to a ParachuteGlide env and the
steps left of its episodes (:func:`bound_task`, :func:`steps_left`)."""

from __future__ import annotations

from parachute_env.envs.task import GlideTask, task_differences

__all__ = ["bound_task", "rollout_sim", "steps_left"]


def rollout_sim(cache: dict, config: dict, n: int) -> GlideTask:
    """A :class:`GlideTask` of ``n`` parachutes with ``config`` to fly rollouts on, kept in ``cache``
    (a dict by size, emptied once it holds more than 32 sizes): the planner's and the
    predictor-corrector's rollouts reuse their kernels' buffers."""
    sim = cache.get(n)
    if sim is None:
        if len(cache) > 32:
            cache.clear()
        sim = cache[n] = GlideTask(config, n)
    return sim


def steps_left(task: GlideTask, rows) -> int:
    """Control steps a rollout of ``task``'s parachutes ``rows`` may take: to the episode limit of
    the earliest of them (at least one)."""
    cfg = task.cfg
    return max(int(cfg["max_episode_steps"] - round(float(task.T[rows].min()) / cfg["control_dt"])), 1)


def bound_task(env, config: dict | None, who: str):
    """(the unwrapped env, its :class:`GlideTask`) of ``env`` (a ParachuteGlide vector env or single
    env, wrapped or not, or anything with ``_task`` and ``config``), for a controller ``who`` that
    reads the env's state at every call; TypeError for another env, ValueError where ``config`` (if
    given) differs from the env's in a key that is not the reward's."""
    base = env.unwrapped if hasattr(env, "unwrapped") else env
    task = getattr(base, "_task", None)
    if not isinstance(task, GlideTask):
        raise TypeError(f"{who} binds to a ParachuteGlide env, got {env!r}")
    if config is not None:
        differ = task_differences(config, base.config)
        if differ:
            raise ValueError(f"{who}'s config differs from the env's in {differ}")
    return base, task


class NominalView:
    """What a deployable controller's ``bind`` may read of an env, its public ``config`` and
    ``num_envs``, standing in for an env: binds a controller to a nominal task of one's choosing
    (the stress matrix's nominal task in every condition; a loaded policy's own task)."""

    def __init__(self, config: dict, num_envs: int = 1) -> None:
        self.config, self.num_envs = config, num_envs
