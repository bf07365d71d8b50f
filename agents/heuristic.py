"""Deprecated alias of :mod:`agents.guidance` (the guidance baseline's module), kept one release."""

import warnings

from .guidance import GuidanceController, GuidanceGains, WindIdentifiedGuidance, check_guidance_gains  # noqa: F401

__all__ = ["GuidanceGains", "GuidanceController", "WindIdentifiedGuidance"]

warnings.warn("agents.heuristic is deprecated: import agents.guidance instead", DeprecationWarning, stacklevel=2)
