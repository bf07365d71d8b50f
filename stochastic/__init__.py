"""The paper's stochastic analysis on top of :mod:`parachute_env`: the density of theta at altitude
levels by the exact change of variables, the paper's Liouville method and Monte Carlo; the mean and
variance where the density method breaks down; resonance with the wind; the falling sphere of
Sec. III and the group drop of Sec. VI; landing footprints of uncontrolled and steered drops
(:mod:`stochastic.footprint`, :mod:`stochastic.steered`)."""

from .beta import BetaLaw
from .density import ThetaDensity, kolmogorov_smirnov, theta_density, total_variation
from .flow import LevelMap, liouville_map, tangent_map
from .footprint import (Fixed, Footprint, FootprintInputs, Normal, Uniform, landing_footprint, plot_footprint,
                        plot_steered)
from .group import GroupDrop, ground_density_exact, ground_density_mc, group_drop, landing_statistics
from .moments import ThetaMoments, moments_from_rollouts, theta_moments
from .resonance import WindSweep, wind_sweep
from .steered import MissSummary

__all__ = [
    "BetaLaw", "ThetaDensity", "theta_density", "total_variation", "kolmogorov_smirnov", "LevelMap",
    "tangent_map", "liouville_map", "ThetaMoments", "theta_moments", "moments_from_rollouts", "WindSweep",
    "wind_sweep", "landing_footprint", "Footprint", "FootprintInputs", "Fixed", "Uniform", "Normal",
    "plot_footprint", "plot_steered", "MissSummary", "GroupDrop", "group_drop", "ground_density_exact", "ground_density_mc", "landing_statistics",
]
