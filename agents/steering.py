"""The controllers of :mod:`agents` as controllers of a closed-loop landing footprint
(:func:`stochastic.footprint.landing_footprint`, :mod:`stochastic.steered`).

:func:`footprint_controller` returns the picklable :class:`stochastic.steered.ControllerFactory` of
``"planner"`` (:class:`agents.planner.OraclePlanner`, an oracle: the yardstick), ``"predictor"``
(:class:`agents.predictor.PredictorCorrector`, deployable: it flies the chunk's nominal model from
the observations), ``"oracle_predictor"`` (:class:`agents.predictor.OraclePredictorCorrector`, an
oracle: its rollouts copy each drop's true state and drawn parameters), ``"guidance"``
(stochastic's own, deployable) or a policy folder (:func:`agents.training.load_policy`, run on
the worker). Importing :mod:`agents` registers the three names and the policy-folder loader with
:mod:`stochastic.steered`, so that ``landing_footprint(controller="planner")`` (or a folder) works
once ``agents`` is imported:

>>> import agents
>>> from stochastic.steered import controller_names
>>> sorted(controller_names())
['guidance', 'oracle_predictor', 'planner', 'predictor']

This module stays light (no Stable-Baselines3 or torch until a policy is built on a worker).
"""

from __future__ import annotations

import contextlib
import dataclasses
import pathlib

import numpy as np

from parachute_env.envs.presets import preset_config
from parachute_env.envs.task import REWARD_KEYS, make_config, task_differences
from stochastic.steered import (GuidanceFactory, implied_config, register_controller,
                                register_policy_loader)

from .planner import OraclePlanner
from .policy_folder import MODEL_FILE, SHIPPED_POLICIES, TARGET_KEYS, check_removed_devices, policy_task
from .predictor import OraclePredictorCorrector, PredictorCorrector

__all__ = ["OraclePredictorFactory", "PlannerFactory", "PolicyFactory", "PredictorFactory", "footprint_controller",
           "policy_mismatch"]


def _child_seed(seed: np.random.SeedSequence) -> int:
    """A seed of the controller's own stream, a child of the chunk's ``seed`` (the draws use the
    chunk's seed itself)."""
    child = np.random.SeedSequence(seed.entropy, spawn_key=(*seed.spawn_key, 1), pool_size=seed.pool_size)
    return int(child.generate_state(1)[0])


@dataclasses.dataclass(frozen=True)
class PlannerFactory:
    """``"planner"``: :class:`agents.planner.OraclePlanner` with its default search, seeded per chunk."""

    name: str = "planner"

    def build(self, config: dict, seed: np.random.SeedSequence) -> OraclePlanner:
        return OraclePlanner(config, seed=_child_seed(seed))


@dataclasses.dataclass(frozen=True)
class PredictorFactory:
    """``"predictor"``: the deployable :class:`agents.predictor.PredictorCorrector` with its default
    settings, its nominal model the chunk's config (the inputs' nominal parameters and wind)."""

    name: str = "predictor"

    def build(self, config: dict, seed: np.random.SeedSequence) -> PredictorCorrector:
        return PredictorCorrector(config)


@dataclasses.dataclass(frozen=True)
class OraclePredictorFactory:
    """``"oracle_predictor"``: :class:`agents.predictor.OraclePredictorCorrector` with its default
    settings, bound to the chunk's task (each drop's true state and parameters)."""

    name: str = "oracle_predictor"

    def build(self, config: dict, seed: np.random.SeedSequence) -> OraclePredictorCorrector:
        return OraclePredictorCorrector(config)


def policy_mismatch(path, inputs) -> list[str]:
    """The task config keys in which the policy in ``path`` and the footprint's ``inputs`` differ
    (leaving out those of the reward, the target draw and the episode's bounds)."""
    env_id, overrides = policy_task(path)
    trained = make_config(preset_config(env_id, overrides))
    cfg, loose = implied_config(inputs)
    mine = make_config(cfg)
    ignore = {*TARGET_KEYS, "max_episode_steps", "position_limit"}
    return sorted((set(task_differences(trained, mine)) | set(loose)) - ignore)


def _policy_overrides(cfg: dict, env_id: str) -> dict:
    """The footprint's config as overrides of the policy's preset (so its guidance is built for the
    drops it flies), leaving the reward, and the bounds that shape its observation space
    (position_limit) and its episodes, as the policy has them."""
    keep = set(REWARD_KEYS) | {"position_limit", "max_episode_steps"}
    return {k: v for k, v in cfg.items() if k not in keep}


@dataclasses.dataclass(frozen=True)
class PolicyFactory:
    """A policy folder (an absolute path), loaded on the worker with :func:`agents.training.load_policy`
    for the chunk's config."""

    folder: str

    @property
    def name(self) -> str:
        return f"policy {self.folder}"

    def check(self, inputs, allow_config_mismatch: bool) -> None:
        """ValueError unless the policy was trained on the task the footprint's ``inputs`` imply
        (or ``allow_config_mismatch``)."""
        if not allow_config_mismatch:
            differ = policy_mismatch(self.folder, inputs)
            if differ:
                raise ValueError(f"the policy in {self.folder} was trained on another task than the footprint's "
                                 f"inputs: they differ in {differ} (allow_config_mismatch=True flies it anyway)")

    def build(self, config: dict, seed: np.random.SeedSequence):
        from .training import load_policy  # Stable-Baselines3 and torch: on the worker, when a policy flies

        env_id, _ = policy_task(self.folder)
        return load_policy(self.folder, config=_policy_overrides(config, env_id), env_id=env_id)

    @contextlib.contextmanager
    def flying(self):
        """torch on one thread while a chunk flies: a policy's small MLP runs fastest so, and torch's
        intra-op pool would fight the kernel's numba pool for the cores; restored afterwards."""
        import torch

        saved = torch.get_num_threads()
        torch.set_num_threads(1)
        try:
            yield
        finally:
            torch.set_num_threads(saved)


_NAMED = {"guidance": GuidanceFactory, "planner": PlannerFactory, "predictor": PredictorFactory,
          "oracle_predictor": OraclePredictorFactory}


def footprint_controller(name_or_folder):
    """The picklable :class:`stochastic.steered.ControllerFactory` of ``name_or_folder``: "planner",
    "predictor", "oracle_predictor", "guidance", a policy folder (``str`` or ``pathlib.Path``, holding ``model.zip``) or
    a task id (its shipped policy, :data:`agents.policy_folder.SHIPPED_POLICIES`); ValueError
    otherwise, or where it asks for a device this release removed."""
    if isinstance(name_or_folder, str) and name_or_folder in _NAMED:
        return _NAMED[name_or_folder]()
    if isinstance(name_or_folder, str) and name_or_folder in SHIPPED_POLICIES:
        name_or_folder = SHIPPED_POLICIES[name_or_folder]
    if not isinstance(name_or_folder, (str, pathlib.Path)):
        raise ValueError(f"a footprint controller is one of {sorted(_NAMED)} or a policy folder, got {name_or_folder!r}")
    path = pathlib.Path(name_or_folder)
    if not (path / MODEL_FILE).is_file():
        raise ValueError(f"controller must be None, one of {sorted(_NAMED)}, a policy folder or a callable; "
                         f"{str(name_or_folder)!r} is none of them (no {path / MODEL_FILE})")
    check_removed_devices(path)
    return PolicyFactory(str(path.resolve()))


def register() -> None:
    """Register ``"planner"``, ``"predictor"``, ``"oracle_predictor"`` and the policy-folder loader
    with :mod:`stochastic.steered` (``import agents`` does)."""
    register_controller("planner", PlannerFactory())
    register_controller("predictor", PredictorFactory())
    register_controller("oracle_predictor", OraclePredictorFactory())
    register_policy_loader(footprint_controller)


register()
