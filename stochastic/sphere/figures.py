"""The falling sphere's figures (paper Figs. 2 and 3): the numbers behind each (``analyse_``) and
the figure itself (``plot_``; matplotlib, the "plot" extra, imported when called)."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from parachute_env.results import Result, jsonable
from parachute_env.validate import finite_real, generator, renamed

from ..beta import BetaLaw
from .model import FIG2A_LAW, FIG2B_LAW, Z_Q, _switch, drag_change, drag_change_rk4, switch_time
from .statistics import (DragMoments, SphereDensity, density, density_distances, drag_change_moments, fold_points,
                         monte_carlo_speeds)

if TYPE_CHECKING:  # matplotlib is optional (the "plot" extra) and imported lazily
    from matplotlib.figure import Figure

__all__ = ["Fig2Result", "analyse_fig2", "plot_fig2", "Fig3aResult", "analyse_fig3a", "plot_fig3a", "plot_fig3b"]

# --------------------------------------------------------------------------------------------
# figures
# --------------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Fig2Result(Result):
    """Numbers behind Fig. 2a / 2b.

    Attributes
    ----------
    panel : str
        "a" or "b".
    law : BetaLaw
        The law of xi'_0.
    times : ndarray, shape (T,)
        V/g.
    tv_liouville_mc, tv_exact_mc, ks_liouville_mc, ks_exact_mc : ndarray, shape (T,)
        Distances of each density method from the Monte Carlo histogram / ECDF.
    tv_noise : ndarray, shape (T,)
        TV expected from sampling noise alone with this many draws and bins.
    max_rel_liouville_vs_exact : ndarray, shape (T,)
        max |P_liouville - P_exact| / max P_exact: the two methods coincide for the sphere.
    mode_speed : ndarray, shape (T,)
        xi' of maximum probability (moves towards 1, the paper's observation).
    n_samples, bins : int
        (``n_mc`` is ``n_samples``.)
    seed : the seed given
    liouville, exact : SphereDensity
        The densities, for plotting.
    """

    panel: str
    law: BetaLaw
    times: np.ndarray
    tv_liouville_mc: np.ndarray
    tv_exact_mc: np.ndarray
    ks_liouville_mc: np.ndarray
    ks_exact_mc: np.ndarray
    tv_noise: np.ndarray
    max_rel_liouville_vs_exact: np.ndarray
    mode_speed: np.ndarray
    n_samples: int
    bins: int
    seed: object
    liouville: SphereDensity
    exact: SphereDensity
    samples: np.ndarray = dataclasses.field(repr=False, default=None)

    @property
    def n_mc(self) -> int:
        """``n_samples`` (the name before the one convention)."""
        return self.n_samples

    def to_dict(self) -> dict:
        """JSON-ready numbers (lists of floats; not the densities nor the samples)."""
        return {"panel": self.panel, "law": dataclasses.asdict(self.law), "times": self.times.tolist(),
                "tv_liouville_mc": self.tv_liouville_mc.tolist(), "tv_exact_mc": self.tv_exact_mc.tolist(),
                "ks_liouville_mc": self.ks_liouville_mc.tolist(), "ks_exact_mc": self.ks_exact_mc.tolist(),
                "tv_noise": self.tv_noise.tolist(),
                "max_rel_liouville_vs_exact": self.max_rel_liouville_vs_exact.tolist(),
                "mode_speed": self.mode_speed.tolist(), "n_samples": self.n_samples, "bins": self.bins,
                "seed": jsonable(self.seed)}

    def summary(self) -> dict:
        """:meth:`to_dict` (the name before the one convention)."""
        return self.to_dict()


def _panel_law(panel: str) -> BetaLaw:
    if panel not in ("a", "b"):
        raise ValueError(f"panel must be 'a' or 'b', got {panel!r}")
    return FIG2A_LAW if panel == "a" else FIG2B_LAW


@renamed(n_mc="n_samples")
def analyse_fig2(panel: str = "a", times: Sequence[float] = (0.0, 0.5, 1.0, 1.5, 2.0), *,
                 n_points: int = 2001, n_samples: int = 1_000_000, bins: int = 100, seed=0,
                 integrator: str = "rk4", dt: float = 1e-3) -> Fig2Result:
    """Densities of Fig. 2a/2b by the Liouville and the exact method, judged by a Monte Carlo.

    Parameters
    ----------
    panel : {"a", "b"}
        "a": P0 = 2 on [0, 0.5]; "b": Beta(3, 3) on [0, 1] (module docstring).
    times : sequence of float
        Non-decreasing times >= 0, V/g.
    n_points : int
        xi'_0 grid size of the densities.
    n_samples : int
        Monte Carlo draws (closed form for each draw).
    bins : int
        Histogram bins over the support at each time.
    seed : int >= 0, numpy.random.SeedSequence or numpy.random.Generator
        Seed of the Monte Carlo draws.
    integrator : {"rk4", "closed_form"}
        How the densities get J and d xi'/d xi'_0 (default: the paper's numerical route, Eq. 20).
    dt : float
        RK4 step, V/g.
    """
    law = _panel_law(panel)
    rng = generator("seed", seed)
    liou = density(times, law, method="liouville", integrator=integrator, n_points=n_points, dt=dt)
    exact = density(times, law, method="exact", integrator=integrator, n_points=n_points, dt=dt)
    samples = monte_carlo_speeds(liou.t, law, n_samples, seed=rng)
    d_l = density_distances(liou, samples, bins)
    d_e = density_distances(exact, samples, bins)
    rel = np.max(np.abs(liou.density - exact.density), axis=1) / np.max(exact.density, axis=1)
    mode = liou.xi_dot[np.arange(liou.t.size), np.argmax(liou.density, axis=1)]
    return Fig2Result(panel, law, liou.t, d_l.tv, d_e.tv, d_l.ks, d_e.ks, d_l.tv_noise, rel, mode, n_samples, bins,
                      seed, liou, exact, samples)


def plot_fig2(panel: str = "a", times: Sequence[float] = (0.0, 0.5, 1.0, 1.5, 2.0), **kwargs
              ) -> tuple[Figure, Fig2Result]:
    """Fig. 2a or 2b: P_n against xi' at several times, the Monte Carlo histogram underneath.

    Keyword arguments go to :func:`analyse_fig2`. Returns the Figure and the numbers.
    """
    from matplotlib.figure import Figure

    res = analyse_fig2(panel, times, **kwargs)
    fig = Figure(figsize=(7.5, 4.8), layout="constrained")
    ax = fig.add_subplot()
    colours = [f"C{k % 10}" for k in range(res.times.size)]
    for k, tk in enumerate(res.times):
        x = res.liouville.xi_dot[k]
        edges = np.linspace(x[0], x[-1], res.bins + 1)
        h = np.histogram(res.samples[k], bins=edges, density=True)[0]
        ax.stairs(h, edges, color=colours[k], alpha=0.35, fill=True, linewidth=0)
        ax.plot(x, res.liouville.density[k], color=colours[k], lw=1.8,
                label=f"t = {tk:g}  (TV vs MC {res.tv_liouville_mc[k]:.4f})")
        ax.plot(x, res.exact.density[k], color="k", lw=0.8, ls=":")
    law_txt = ("$P_0 = 2$, $0 \\leq \\dot\\xi_0 \\leq 0.5$" if panel == "a"
               else "$P_0 = 30\\,\\dot\\xi_0^2(1-\\dot\\xi_0)^2$ (Beta(3,3)), $0 \\leq \\dot\\xi_0 \\leq 1$")
    ax.set_title(f"Fig. 2{panel}  Falling sphere, random initial speed: $P_n(\\dot\\xi, t)$, {law_txt}",
                 fontsize=9)
    ax.set_xlabel("speed $\\dot\\xi$  [units of limit speed V]")
    ax.set_ylabel("$P_n$  [1/V]")
    ax.plot([], [], color="k", lw=0.8, ls=":", label="exact 1-D change of variables")
    ax.stairs([], [0], color="grey", alpha=0.35, fill=True, label=f"Monte Carlo, {res.n_samples:.0e} draws")
    ax.legend(fontsize=7, title="Liouville $P_0 J$ (lines); t in V/g", title_fontsize=7)
    ax.set_xlim(left=0.0, right=1.02)
    return fig, res


@dataclasses.dataclass(frozen=True)
class Fig3aResult(Result):
    """Numbers behind Fig. 3a.

    Attributes
    ----------
    t_q_min, t_q_max : float
        Earliest (xi'_0 = hi) and latest (xi'_0 = lo) switch times, V/g.
    times : ndarray, shape (T,)
        Probe times of the fold detector, V/g.
    monotone : ndarray of bool, shape (T,)
    direction : ndarray of int, shape (T,)
    folds : list of ndarray
        See :class:`FoldReport`.
    rk4_max_abs_err : float
        max |xi'_RK4 - xi'_closed| over the plotted trajectories.
    """

    t_q_min: float
    t_q_max: float
    times: np.ndarray
    monotone: np.ndarray
    direction: np.ndarray
    folds: list
    rk4_max_abs_err: float

    def to_dict(self) -> dict:
        """JSON-ready numbers."""
        return {"t_q_min": self.t_q_min, "t_q_max": self.t_q_max, "times": self.times.tolist(),
                "monotone": self.monotone.tolist(), "direction": self.direction.tolist(),
                "folds": [f.tolist() for f in self.folds], "rk4_max_abs_err": self.rk4_max_abs_err}

    def summary(self) -> dict:
        """:meth:`to_dict` (the name before the one convention)."""
        return self.to_dict()


def analyse_fig3a(times: Sequence[float] = (0.3, 0.6, 0.7, 0.9, 1.1, 1.3, 2.0, 4.0), z_q: float = Z_Q,
                  a_after: float = 2.0, dt: float = 1e-3) -> Fig3aResult:
    """Fold detection of the Fig. 3 map and an RK4 cross-check of the closed form (xi'_0 uniform on [0, 1])."""
    t_q = switch_time([0.0, 1.0], z_q)
    rep = fold_points(times, z_q=z_q, a_after=a_after)
    v0 = np.linspace(0.0, 1.0, 11)
    tt = np.linspace(0.0, 3.0, 61)
    err = float(np.max(np.abs(drag_change_rk4(v0, tt, z_q, a_after, dt=dt).xi_dot
                              - drag_change(v0, tt, z_q, a_after).xi_dot)))
    return Fig3aResult(float(t_q[1]), float(t_q[0]), rep.t, rep.monotone, rep.direction, rep.folds, err)


def plot_fig3a(times: Sequence[float] = (0.3, 0.6, 0.7, 0.9, 1.1, 1.3, 2.0, 4.0), z_q: float = Z_Q,
               a_after: float = 2.0, t_end: float = 3.0) -> tuple[Figure, Fig3aResult]:
    """Fig. 3a: xi'(xi'_0, t) for xi'_0 = 0, 0.1, ..., 1 against t, and xi' against xi'_0 at fixed times.

    Returns the Figure and the numbers (:class:`Fig3aResult`).
    """
    from matplotlib.figure import Figure

    res = analyse_fig3a(times, z_q, a_after)
    t_end = finite_real("t_end", t_end, positive=True)
    fig = Figure(figsize=(10, 4.3), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    v0 = np.linspace(0.0, 1.0, 11)
    tt = np.linspace(0.0, t_end, 601)
    dc = drag_change(v0, tt, z_q, a_after)
    from matplotlib import colormaps

    cmap = colormaps["viridis"]
    for j in range(v0.size):
        ax1.plot(tt, dc.xi_dot[:, j], color=cmap(j / (v0.size - 1)), lw=1.2, label=f"{v0[j]:.1f}")
    v_q = _switch(v0, z_q, 1.0)[1]
    ax1.plot(dc.t_q, v_q, "kx", ms=5, label="switch $\\xi = z_q$")
    ax1.axvspan(res.t_q_min, res.t_q_max, color="grey", alpha=0.15)
    ax1.axhline(1.0 / a_after, color="k", lw=0.6, ls="--")
    ax1.set_xlabel("t  [V/g]")
    ax1.set_ylabel("$\\dot\\xi$  [V]")
    ax1.legend(title="$\\dot\\xi_0$", fontsize=6, title_fontsize=7, ncol=2)
    vg = np.linspace(0.0, 1.0, 401)
    probe = drag_change(vg, res.times, z_q, a_after)
    for k, tk in enumerate(res.times):
        ax2.plot(vg, probe.xi_dot[k], color=f"C{k % 10}",
                 label=f"t = {tk:g}" + ("" if res.monotone[k] else " (folded)"))
        for f in res.folds[k]:
            ax2.plot(f, drag_change([f], [tk], z_q, a_after).xi_dot[0, 0], "ko", ms=3)
    ax2.set_xlabel("$\\dot\\xi_0$  [V]")
    ax2.set_ylabel("$\\dot\\xi(t)$  [V]")
    ax2.legend(fontsize=6)
    fig.suptitle(f"Fig. 3a  Falling weight, drag change (a: 1 -> {a_after:g}) at $z_q = {z_q:g}$: "
                 f"$\\dot\\xi(\\dot\\xi_0, t)$; not one-to-one for {res.t_q_min:.3f} < t < {res.t_q_max:.3f}",
                 fontsize=9)
    return fig, res


@renamed(t_eval="times")
def plot_fig3b(times=None, z_q: float = Z_Q, a_after: float = 2.0, **kwargs) -> tuple[Figure, DragMoments]:
    """Fig. 3b: mean and standard deviation of xi' against t (quadrature lines, Monte Carlo with CI).

    Keyword arguments go to :func:`drag_change_moments`. Returns the Figure and :class:`DragMoments`.
    """
    from matplotlib.figure import Figure

    if times is None:
        times = np.linspace(0.0, 4.0, 81)
    mom = drag_change_moments(times, z_q, a_after, **kwargs)
    fig = Figure(figsize=(7, 4.3), layout="constrained")
    ax = fig.add_subplot()
    ax.plot(mom.t, mom.mean, "C0", label="mean $m_{\\dot\\xi}$ (Gauss-Legendre)")
    ax.plot(mom.t, mom.std, "C1", label="std $\\sigma_{\\dot\\xi}$ (Gauss-Legendre)")
    sub = slice(None, None, max(1, mom.t.size // 20))
    for val, ci, c in ((mom.mc_mean, mom.mc_mean_ci, "C0"), (mom.mc_std, mom.mc_std_ci, "C1")):
        ax.errorbar(mom.t[sub], val[sub], yerr=np.abs(ci[sub].T - val[sub]), fmt="o", ms=3, color=c,
                    mfc="none", capsize=2)
    ax.plot([], [], "ko", mfc="none", ms=3,
            label=f"Monte Carlo, {mom.n_samples:.0e} draws, {100 * mom.confidence:g}% CI")
    ax.axhline(1.0 / a_after, color="k", lw=0.6, ls="--", label=f"limit speed {1 / a_after:g}")
    ax.set_xlabel("t  [V/g]")
    ax.set_ylabel("$\\dot\\xi$ statistics  [V]")
    ax.set_title(f"Fig. 3b  Falling weight, drag change at $z_q = {z_q:g}$: mean and standard deviation "
                 "of $\\dot\\xi$ ($P_0 = 1$ on [0, 1])", fontsize=9)
    ax.legend(fontsize=7)
    return fig, mom
