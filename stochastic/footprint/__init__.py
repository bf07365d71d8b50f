"""Landing footprints at scale: Monte Carlo ensembles of drops in chunks, in-process or on Dask.

:func:`landing_footprint` draws ``n_samples`` drops whose inputs are distributions
(:class:`FootprintInputs`: theta0, the drop offset, the altitude-periodic wind's mean, amplitude,
Omega_z and phase, C_Nalpha), flies each with :func:`parachute_env.simulate.descend` and returns the
landing points, every sample's outcome and the footprint statistics (mean, covariance, CEP50/90,
1-2-3 sigma ellipses, from :func:`stochastic.landing.landing_statistics`).

Chunks and seeds
----------------
The ensemble is cut into ``ceil(n_samples / chunk_size)`` chunks of ``chunk_size`` samples (the
last one shorter). Chunk ``i`` draws all its inputs from ``np.random.default_rng(children[i])`` with
``children = np.random.SeedSequence(seed).spawn(n_chunks)`` (a ``numpy.random.Generator`` as
``seed``: the root SeedSequence is drawn from it), in the field order of
:class:`FootprintInputs` (theta0, x0, y0, wind_mean, wind_amplitude, wind_omega, wind_phase, CNalpha;
each non-fixed input draws its ``size`` values in one call; a :class:`Fixed` input draws nothing).
Two more streams hang under each chunk's child c = ``children[i]``, built directly from its
spawn key (``SeedSequence(c.entropy, spawn_key=c.spawn_key + (key,))``, so nothing in the first
stream moves): the per-drop parameter draws (``FootprintInputs.params_ranges``) from
``default_rng`` of key ``PARAMS_STREAM_KEY`` = 2**32 + 1, field by field; and, with turbulence
(``FootprintInputs.turbulence``), the drops' own seeds, the children j = 0 .. size - 1 of key
``GUST_STREAM_KEY`` = 2**32 + 2: drop j of chunk i flies the Dryden gusts of its seed alone, realised
on a grid of ``gust_spacing`` over [0, max_time] (``Dryden.gust_table``, then
``descend(..., gusts=table)``), in blocks of at most 4096 drops so that no table exceeds a few
hundred MB. Inputs without parameter draws and turbulence give the footprints they gave before
them, bit for bit; zero-intensity turbulence gives the calm-gust footprint (tested).
A chunk is a pure function of (index, size, seed child, inputs), so the result is bit-identical
whether the chunks run in this process (``client=None``, the default: a plain loop) or on any
number of Dask workers (``client=``: one task per chunk, gathered by index).

The result is NOT invariant under a change of ``chunk_size``: sample j of chunk i is the j-th draw
of stream i, so another chunk size assigns samples to other streams and other stream positions. The
two ensembles are different, equally valid Monte Carlo samples of the same law (their statistics
agree within the Monte Carlo error); keep ``chunk_size`` fixed, with the seed, to reproduce a run.

Accounting
----------
Every sample ends as one :class:`parachute_env.simulate.Status`: LANDED, DIVERGED, SINGULAR (Euler
angle limit) or TIMEOUT (still airborne at ``max_time``). The client checks that every chunk index
arrives exactly once with its expected size and that its outcome counts sum to that size, so the
final ``counts`` sum to ``n_samples`` or the run raises. A Dask worker that dies mid-run loses its
chunks; the scheduler runs them again elsewhere (``distributed.scheduler.allowed-failures`` times at
most) and, the chunk being pure, with the same numbers.

Streaming mode
--------------
``streaming=True`` reduces each chunk on its worker to a fixed 2-D histogram of the landed points
(int64 counts on ``bins`` over ``extent``) and the moment sums (count, sum x, sum y, sum xx, sum xy,
sum yy, taken about the centre of the extent so that the variance does not cancel), so the client
holds O(bins + n_chunks) numbers whatever ``n_samples`` is. Histograms are added as integers and the
per-chunk sums with :func:`math.fsum` (correctly rounded), so the merge does not depend on the
order the chunks arrive in and streaming results are bit-identical wherever they run too.

* The extent must be fixed before the chunks run. Given (``extent=((x_lo, x_hi), (y_lo, y_hi))``)
  it is used as is. Otherwise it is estimated from a pilot ensemble of ``min(n_samples, 4096)``
  drops run in this process from its own child of the same seed tree
  (``SeedSequence(seed, spawn_key=(2**32,))``, beyond any chunk index): the pilot's range of landed
  x and y, widened by half that range on each side (an axis with a degenerate range, e.g. y when
  every drop is planar, gets 5 % of the other axis' width). Landings outside the extent are counted
  in ``hist_outside`` (not lost: they are in the moments and the counts).
* The mean and covariance are exact (from the moment sums; equal to the non-streaming ones to
  rounding). CEP50/90 come from the histogram: each landing is moved to its bin centre, which moves
  its distance from the (exact) mean by at most half the bin diagonal
  h = 0.5 sqrt(dx^2 + dy^2), so every order statistic of the distances, and hence the CEP
  (``np.quantile``'s linear interpolation of two order statistics), is within h of the empirical CEP
  of the same landings. ``summary.cep_resolution`` holds h (0 without streaming). Landings outside
  the extent count as infinitely far; a RuntimeWarning says when a CEP reaches the extent's edge.
  The sigma-ellipse coverages are likewise counted at bin centres.

Units: nondimensional (lengths in L, time in L / V0*), z1 positive down, angles in radians.

>>> fp = landing_footprint(200, seed=1, chunk_size=100)
>>> sum(fp.counts.values()), fp.counts["LANDED"]
(200, 200)

Where things live
-----------------
* :mod:`stochastic.footprint.inputs`: the input distributions and :class:`FootprintInputs`;
* :mod:`stochastic.footprint.ensemble`: :func:`landing_footprint`, :class:`Footprint`,
  :func:`local_cluster`;
* :mod:`stochastic.footprint.figures`: :func:`plot_footprint`, :func:`plot_steered`,
  :func:`plot_turbulence_spread`;
* :mod:`stochastic.footprint.turbulent`: :func:`turbulence_spread`, the paper drop's footprint in
  Dryden turbulence of rising intensity;
* :mod:`stochastic.landing`: the statistics (:class:`LandingStatistics`, whose old name here,
  ``FootprintSummary``, is the same class).
"""

from ..beta import BetaLaw
from ..landing import LandingStatistics
from ..steered import MissSummary
from .ensemble import PILOT_SIZE, STATUS_NAMES, Footprint, landing_footprint, local_cluster
from .figures import plot_footprint, plot_steered, plot_turbulence_spread
from .inputs import (GUST_STREAM_KEY, PARAM_RANGE_FIELDS, PARAMS_STREAM_KEY, W20_KT, Fixed, FootprintInputs, Normal,
                     Uniform, check_params_ranges, check_turbulence)
from .turbulent import SpreadRow, TurbulenceSpread, turbulence_spread

#: The footprint's statistics: :class:`stochastic.landing.LandingStatistics` (the same class).
FootprintSummary = LandingStatistics

__all__ = [
    "PILOT_SIZE",
    "local_cluster",
    "STATUS_NAMES",
    "BetaLaw",
    "Fixed",
    "Footprint",
    "FootprintInputs",
    "FootprintSummary",
    "GUST_STREAM_KEY",
    "PARAM_RANGE_FIELDS",
    "PARAMS_STREAM_KEY",
    "W20_KT",
    "check_params_ranges",
    "check_turbulence",
    "LandingStatistics",
    "MissSummary",
    "Normal",
    "Uniform",
    "landing_footprint",
    "plot_footprint",
    "plot_steered",
    "plot_turbulence_spread",
    "SpreadRow",
    "TurbulenceSpread",
    "turbulence_spread",
]
