"""Gymnasium environments: ParachuteGlide-v0 and its native vector env."""

from ._task import DEFAULT_CONFIG, OBS_NAMES, REASONS
from .glide import ParachuteGlideEnv
from .glide_vector import ParachuteGlideVectorEnv

__all__ = ["ParachuteGlideEnv", "ParachuteGlideVectorEnv", "DEFAULT_CONFIG", "OBS_NAMES", "REASONS"]
