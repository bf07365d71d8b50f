"""The footprint figures (matplotlib, the "plot" extra, imported when called)."""

from __future__ import annotations

import math
import pathlib

import numpy as np

from .. import steered
from .ensemble import Footprint
from .turbulent import TurbulenceSpread

__all__ = ["plot_footprint", "plot_steered", "plot_turbulence_spread"]


# --- plot ---------------------------------------------------------------------------------------------------

def plot_footprint(fp: Footprint, title: str | None = None):
    """The footprint on the ground: landing density (histogram, 1/L^2), the mean point, CEP50/90
    circles (red) and 1-2-3 sigma ellipses (orange). Returns a matplotlib Figure."""
    import matplotlib.figure
    import matplotlib.patches as mpatches

    if not isinstance(fp, Footprint):
        raise ValueError(f"fp must be a Footprint, got {type(fp).__name__}")  # noqa: TRY004 (bad input is a ValueError)
    s = fp.summary
    fig = matplotlib.figure.Figure(figsize=(7.0, 5.5), layout="constrained")
    ax = fig.add_subplot()
    area = np.outer(np.diff(fp.x_edges), np.diff(fp.y_edges))
    dens = fp.hist / (max(s.n_landed, 1) * area)
    img = ax.pcolormesh(fp.x_edges, fp.y_edges, np.ma.masked_equal(dens, 0.0).T, cmap="viridis", shading="flat")
    fig.colorbar(img, ax=ax, label="landing density [1/L^2]")
    if s.n_landed >= 3:
        ax.plot(*s.mean, "r+", ms=10)
        for r, name in ((s.cep50, "CEP50"), (s.cep90, "CEP90")):
            if math.isfinite(r):
                ax.add_patch(mpatches.Circle(s.mean, r, fill=False, ec="r", ls="--", lw=1.0, label=f"{name} = {r:.3g}"))
        for e in s.ellipses:
            ax.add_patch(mpatches.Ellipse(s.mean, 2 * e.semi_major, 2 * e.semi_minor, angle=math.degrees(e.angle),
                                          fill=False, ec="orange", lw=1.0,
                                          label=f"{e.k} sigma: {100 * e.coverage:.1f} % (Gauss {100 * e.coverage_gauss:.1f})"))
        ax.legend(fontsize=7, loc="upper right")
    ax.set_aspect("equal", adjustable="datalim")  # CEP circles drawn as circles
    ax.set_xlabel("x1f [L]")
    ax.set_ylabel("y1f [L]")
    ax.set_title(title or f"landing footprint: {fp.n_samples} drops, {fp.n_failed} failed "
                          f"({', '.join(f'{k} {v}' for k, v in fp.counts.items() if v)})", fontsize=9)
    return fig


def plot_steered(free: Footprint, steered_fp: Footprint, max_points: int = 20_000):
    """Uncontrolled and steered footprints of the same drops, each about the target with its miss
    CEP50/CEP90 circles (the axes scale to each), and the steered CEP90 with its order-statistic
    interval against the number of drops (the first n of the ensemble). Both need their per-drop
    landings (not streaming). Returns a matplotlib Figure."""
    import matplotlib.figure
    import matplotlib.patches as mpatches

    for name, fp in (("free", free), ("steered_fp", steered_fp)):
        if not isinstance(fp, Footprint) or fp.x is None or fp.miss is None:
            raise ValueError(f"{name} must be a non-streaming Footprint with miss statistics")
    if not np.allclose(free.target, steered_fp.target):
        raise ValueError(f"the footprints have other targets: {free.target} and {steered_fp.target}")
    fig = matplotlib.figure.Figure(figsize=(15.0, 4.8), layout="constrained")
    axes = fig.subplots(1, 3)
    tx, ty = steered_fp.target
    name = steered_fp.controller
    for prefix in ("policy ",):
        if name.startswith(prefix):
            name = prefix + pathlib.Path(name.removeprefix(prefix)).name
    for ax, fp, label in ((axes[0], free, "uncontrolled"), (axes[1], steered_fp, f"steered: {name}")):
        ok = fp.ok
        dx, dy = fp.x[ok][:max_points] - tx, fp.y[ok][:max_points] - ty
        ax.plot(dx, dy, ".", ms=1.5, alpha=0.4, rasterized=True)
        ax.plot(0.0, 0.0, "r+", ms=12, mew=2)
        m = fp.miss
        for r, ls, nm in ((m.cep50, "--", "CEP50"), (m.cep90, ":", "CEP90")):
            ax.add_patch(mpatches.Circle((0.0, 0.0), r, fill=False, ec="k", ls=ls, lw=1.2, label=f"{nm} {r:.3g} L"))
        ax.set_aspect("equal", adjustable="datalim")
        ax.legend(fontsize=8, loc="upper right")
        ax.set_xlabel("x1f - target [L]")
        ax.set_ylabel("y1f - target [L]")
        ax.set_title(f"{label}: {fp.counts['LANDED']} landed, {fp.n_failed} failed", fontsize=9)
    ax = axes[2]
    ok = steered_fp.ok
    r = np.hypot(steered_fp.x[ok] - tx, steered_fp.y[ok] - ty)
    ns = np.unique(np.geomspace(min(30, r.size), r.size, 30).astype(int))
    est = np.array([steered.quantile_ci(np.sort(r[:n]), 0.9) for n in ns])
    ax.fill_between(ns, est[:, 1], np.minimum(est[:, 2], est[:, 0] * 10), alpha=0.3, label="95 % interval")
    ax.plot(ns, est[:, 0], "o-", ms=3, label="CEP90 estimate")
    ax.set_xscale("log")
    ax.set_xlabel("landed drops")
    ax.set_ylabel("steered CEP90 [L]")
    ax.legend(fontsize=8)
    ax.set_title("how well the CEP90 is known", fontsize=9)
    return fig


def plot_turbulence_spread(res, max_points: int = 4000):
    """The footprints of :func:`stochastic.footprint.turbulent.turbulence_spread`: left, the landing
    points of each theta0-random case about their own mean with its CEP90 circle (the theta0-alone
    footprint, a segment along x1f, inset at its own scale); right, CEP50, CEP90 and the standard
    deviations of x1f and y1f against W20 (log scale), theta0 random (from W20 = 0: theta0 alone)
    and theta0 = 0 (turbulence alone), with the theta0-alone levels. Returns a matplotlib Figure."""
    import matplotlib.figure
    import matplotlib.patches as mpatches

    if not isinstance(res, TurbulenceSpread):
        raise ValueError(f"res must be a TurbulenceSpread, got {type(res).__name__}")  # noqa: TRY004
    fig = matplotlib.figure.Figure(figsize=(11.0, 4.8), layout="constrained")
    ax, bx = fig.subplots(1, 2)
    colors = {"none": "k", "light": "tab:blue", "moderate": "tab:orange", "severe": "tab:red"}
    random_rows = [r for r in res.rows if r.theta0_random]
    for r in reversed(random_rows):
        ok = np.isfinite(r.x)
        dx, dy = r.x[ok][:max_points] - r.mean[0], r.y[ok][:max_points] - r.mean[1]
        ax.plot(dx, dy, ".", ms=1.5, color=colors[r.intensity], alpha=0.5,
                label=f"{r.intensity}: CEP90 {r.cep90:.3g} L")
        ax.add_patch(mpatches.Circle((0.0, 0.0), r.cep90, fill=False, ec=colors[r.intensity], lw=1.0, ls="--"))
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x1f - mean [L]")
    ax.set_ylabel("y1f - mean [L]")
    ax.set_title(f"landing points about their mean ({res.n_samples} drops per case), theta0 ~ beta", fontsize=9)
    ax.legend(fontsize=7, loc="upper right", markerscale=6)
    calm = [r for r in random_rows if r.intensity == "none"]
    if calm:
        r = calm[0]
        ins = ax.inset_axes([0.04, 0.04, 0.36, 0.2])
        ok = np.isfinite(r.x)
        ins.plot(r.x[ok][:max_points] - r.mean[0], r.y[ok][:max_points] - r.mean[1], ".", ms=1.5, color="k")
        ins.set_title(f"no turbulence (theta0 alone): CEP90 {r.cep90:.3g} L", fontsize=6)
        ins.tick_params(labelsize=6)
    for theta0_random, ls, tag in ((True, "-", "theta0 ~ beta"), (False, ":", "theta0 = 0")):
        # theta0 random: from W20 = 0 (theta0 alone); theta0 = 0 has no spread there (off the log scale)
        rows = [r for r in res.rows if r.theta0_random == theta0_random]
        if not rows:
            continue
        w = [r.w20_kt for r in rows]

        def positive(values):  # a zero spread (y1f of the planar drop) is off the log scale
            return [v if v > 0.0 else np.nan for v in values]

        for key, color, label in (("cep50", "tab:green", "CEP50"), ("cep90", "tab:red", "CEP90")):
            bx.plot(w, positive([getattr(r, key) for r in rows]), ls, marker="o", color=color, label=f"{label}, {tag}")
        for k, color, label in ((0, "tab:blue", "std x1f"), (1, "tab:purple", "std y1f")):
            bx.plot(w, positive([r.std[k] for r in rows]), ls, marker="s", ms=4, color=color, label=f"{label}, {tag}")
    if calm:
        r = calm[0]
        for value, label in ((r.cep90, "CEP90"), (r.std[0], "std x1f")):
            bx.axhline(value, color="0.4", lw=0.8, ls="--")
            bx.text(1.0, value, f" theta0 alone: {label} {value:.3g} L", fontsize=6, va="bottom")
    bx.set_yscale("log")
    bx.set_xlim(0.0, 50.0)
    bx.set_xlabel("W20 [kt] (light 15, moderate 30, severe 45)")
    bx.set_ylabel("spread [L]")
    bx.set_title(f"low-altitude Dryden turbulence at {res.height:g} L above the ground", fontsize=9)
    bx.legend(fontsize=6, loc="lower right", ncol=2)
    return fig
