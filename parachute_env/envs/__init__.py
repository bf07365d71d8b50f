"""Gymnasium environments: ParachuteGlide-v0 and its native vector env."""

from ._task import DEFAULT_CONFIG, INFO_KEYS, OBS_NAMES, REASONS, SUCCESS_RADIUS
from .glide import ParachuteGlideEnv
from .glide_vector import ParachuteGlideVectorEnv

__all__ = ["ParachuteGlideEnv", "ParachuteGlideVectorEnv", "DEFAULT_CONFIG", "OBS_NAMES", "REASONS", "INFO_KEYS",
           "SUCCESS_RADIUS"]
