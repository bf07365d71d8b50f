"""The paper's stochastic analysis on top of :mod:`parachute_env`: the density of theta at altitude
levels by the exact change of variables, the paper's Liouville method and Monte Carlo; the mean and
variance where the density method breaks down; resonance with the wind; the falling sphere of
Sec. III and the group drop of Sec. VI; landing footprints of uncontrolled and steered drops.

Where things live (each big part a subpackage split by role: model, statistics, figures):

* :mod:`stochastic.beta`: :class:`BetaLaw`, the paper's initial-value law;
* :mod:`stochastic.density`, :mod:`stochastic.flow`, :mod:`stochastic.moments`,
  :mod:`stochastic.resonance`: the parachute's theta at altitude levels;
* :mod:`stochastic.sphere` (``model``, ``statistics``, ``figures``): the falling sphere, Sec. III;
* :mod:`stochastic.group` (``model``, ``statistics``, ``figures``): the group drop, Sec. VI;
* :mod:`stochastic.footprint` (``inputs``, ``ensemble``, ``figures``, ``turbulent``) and
  :mod:`stochastic.steered`: landing footprints, uncontrolled (with per-drop parameter draws and
  Dryden turbulence) and steered;
* :mod:`stochastic.landing`: the landing-point statistics all of them share
  (:class:`LandingStatistics`);
* :mod:`stochastic.plots`: the figures of the parachute's densities and moments.

Conventions: whatever draws takes ``seed`` (an int, a ``numpy.random.SeedSequence`` or a
``numpy.random.Generator``); sample counts are ``n_samples``, altitude levels ``levels``, time grids
``times``; results are frozen dataclasses with ``to_dict()`` (:mod:`parachute_env.results`).
"""

from . import footprint, group, landing, sphere, steered
from .beta import BetaLaw
from .density import ThetaDensity, kolmogorov_smirnov, theta_density, total_variation
from .flow import LevelMap, liouville_map, tangent_map
from .footprint import (Fixed, Footprint, FootprintInputs, FootprintSummary, Normal, Uniform, landing_footprint,
                        local_cluster, plot_footprint, plot_steered)
from .group import (GroupDrop, GroupDropResult, ground_density_exact, ground_density_mc, group_drop, landing_jacobian,
                    plot_fig8a, plot_fig8b, plot_fig8c)
from .landing import LandingStatistics, SigmaEllipse, gaussian_cep, landing_statistics
from .moments import ThetaMoments, moments_from_rollouts, theta_moments
from .resonance import WindSweep, wind_sweep
from .steered import MissSummary

__all__ = [
    # modules
    "footprint", "group", "landing", "sphere", "steered",
    # the parachute's theta at altitude levels
    "BetaLaw", "ThetaDensity", "theta_density", "total_variation", "kolmogorov_smirnov", "LevelMap",
    "tangent_map", "liouville_map", "ThetaMoments", "theta_moments", "moments_from_rollouts", "WindSweep",
    "wind_sweep",
    # landing statistics
    "LandingStatistics", "SigmaEllipse", "landing_statistics", "gaussian_cep",
    # footprints
    "landing_footprint", "local_cluster", "Footprint", "FootprintInputs", "FootprintSummary", "Fixed", "Uniform",
    "Normal", "plot_footprint", "plot_steered", "MissSummary",
    # the group drop
    "GroupDrop", "GroupDropResult", "group_drop", "ground_density_exact", "ground_density_mc", "landing_jacobian",
    "plot_fig8a", "plot_fig8b", "plot_fig8c",
]
