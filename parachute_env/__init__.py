"""ParachuteGlide: the 5-DOF gliding-parachute model of de Matteis and de Socio, its winds, a fast
batch integrator, stability analysis, and Gymnasium environments."""

from .params import GlideParams

__all__ = ["GlideParams"]
__version__ = "0.1.0"
