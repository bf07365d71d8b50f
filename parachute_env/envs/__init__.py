"""Gymnasium environments: ParachuteGlide-v0 and its native vector env, and the steering task
(:mod:`parachute_env.envs.task`) both run, for planners and ensembles that fly it directly."""

from .glide import ParachuteGlideEnv
from .glide_vector import ParachuteGlideVectorEnv
from .task import (DEFAULT_CONFIG, INFO_KEYS, OBS_NAMES, REASONS, REWARD_KEYS, SUCCESS_RADIUS, GlideTask, make_config,
                   task_differences)

__all__ = ["ParachuteGlideEnv", "ParachuteGlideVectorEnv", "DEFAULT_CONFIG", "OBS_NAMES", "REASONS", "INFO_KEYS",
           "SUCCESS_RADIUS", "REWARD_KEYS", "GlideTask", "make_config", "task_differences"]
