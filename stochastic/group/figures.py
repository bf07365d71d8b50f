"""The group drop's figures (paper Figs. 8a-c; matplotlib, the "plot" extra, imported when called)."""

from __future__ import annotations

import math

import numpy as np

from .model import GroupDrop, _resolve
from .statistics import GroupDropCase, GroupDropResult, initial_density

__all__ = ["plot_fig8a", "plot_fig8b", "plot_fig8c"]

# --- plots -------------------------------------------------------------------------------------------

def plot_fig8a(drop: GroupDrop | None = None, n: int = 101):
    """Fig. 8a: P0 against y1(0) and z1(0), with x1(0) = x_per_y y1(0) on the top axis. Returns a Figure."""
    import matplotlib.figure

    dens = initial_density(drop, n, n)
    drop = _resolve(drop)
    fig = matplotlib.figure.Figure(figsize=(6.4, 5.0), layout="constrained")
    ax = fig.add_subplot()
    cs = ax.contourf(dens.y, dens.z, dens.density.T, levels=14, cmap="viridis")
    ax.contour(dens.y, dens.z, dens.density.T, levels=7, colors="k", linewidths=0.5)
    fig.colorbar(cs, ax=ax, label="P0 [1/L^2]")
    ax.invert_yaxis()  # z1 positive down: higher drops at the top
    ax.set_xlabel("y1(0) [L]")
    ax.set_ylabel("z1(0) [L] (positive down)")
    top = ax.secondary_xaxis("top", functions=(lambda v: drop.x_per_y * v, lambda v: v / drop.x_per_y))
    top.set_xlabel(f"x1(0) = {drop.x_per_y:g} y1(0) [L]")
    ax.set_title("Fig. 8a: density of the drop points P0[y1(0), z1(0)]", fontsize=10)
    return fig


def _fine_density(case: GroupDropCase, n: int = 160) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    xe, ye = case.mc.x_edges, case.mc.y_edges
    xs, ys = np.linspace(xe[0], xe[-1], n), np.linspace(ye[0], ye[-1], n)
    return xs, ys, case.exact.pdf(xs[:, None], ys[None, :])


def _draw_ground(ax, case: GroupDropCase, cmap="viridis", reference: GroupDropCase | None = None):
    import matplotlib.patches as mpatches

    xs, ys, dens = _fine_density(case)
    img = ax.pcolormesh(xs, ys, dens.T, cmap=cmap, shading="nearest")
    xe, ye = case.mc.x_edges, case.mc.y_edges
    area = np.outer(np.diff(xe), np.diff(ye))
    hist = case.p_mc / area
    xc, yc = 0.5 * (xe[1:] + xe[:-1]), 0.5 * (ye[1:] + ye[:-1])
    if hist.max() > 0:
        ax.contour(xc, yc, hist.T, levels=np.linspace(0.15, 0.9, 5) * hist.max(), colors="w", linewidths=0.6)
    if reference is not None:
        rx, ry, rd = _fine_density(reference)
        ax.contour(rx, ry, rd.T, levels=np.linspace(0.15, 0.9, 4) * rd.max(), colors="0.6", linestyles="--",
                   linewidths=0.7)
    st = case.stats
    m = st.mean
    ax.plot(*m, "r+", ms=10)
    for r, name in ((st.cep50, "CEP50"), (st.cep90, "CEP90")):
        ax.add_patch(mpatches.Circle(m, r, fill=False, ec="r", ls="--", lw=1.0, label=f"{name} = {r:.2f}"))
    for e in st.ellipses:
        ax.add_patch(mpatches.Ellipse(m, 2 * e.semi_major, 2 * e.semi_minor, angle=math.degrees(e.angle), fill=False,
                                      ec="orange", lw=1.0,
                                      label=f"{e.k} sigma: {100 * e.coverage:.1f} % "
                                            f"(Gauss {100 * e.coverage_gauss:.1f})"))
    ax.set_xlabel("x1f [L]")
    ax.set_ylabel("y1f [L]")
    ax.legend(fontsize=6, loc="upper right")
    return img


def plot_fig8b(result: GroupDropResult):
    """Fig. 8b: the landing density in calm air (exact: image; Monte Carlo histogram: white contours),
    CEP circles (red) and 1-2-3 sigma ellipses (orange) of the Monte Carlo landings. Returns a Figure."""
    import matplotlib.figure

    c = result.calm
    fig = matplotlib.figure.Figure(figsize=(7.0, 5.0), layout="constrained")
    ax = fig.add_subplot()
    img = _draw_ground(ax, c)
    fig.colorbar(img, ax=ax, label="P_ground [1/L^2]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(f"Fig. 8b: landing density at z1f = {result.drop.z_ground:g}, no wind "
                 f"(TV exact-MC {c.tv:.3f}, {c.mc.n_failed} failed)", fontsize=9)
    return fig


def plot_fig8c(result: GroupDropResult):
    """Fig. 8c: the landing density in the shear wind (as Fig. 8b; grey dashes: the calm-air density),
    and the x1f marginals with and without wind (the paper's "spreading" and "shorter x1f").
    Returns a Figure."""
    import matplotlib.figure

    w, c = result.windy, result.calm
    fig = matplotlib.figure.Figure(figsize=(12.0, 4.8), layout="constrained")
    ax, ax2 = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.4, 1.0]})
    img = _draw_ground(ax, w, reference=c)
    fig.colorbar(img, ax=ax, label="P_ground [1/L^2]")
    ax.set_title(f"Fig. 8c: landing density, shear wind (TV exact-MC {w.tv:.3f}, {w.mc.n_failed} failed)",
                 fontsize=9)
    for case, name in ((c, "no wind"), (w, "shear wind")):
        xe = case.mc.x_edges
        ax2.stairs(case.p_exact.sum(axis=1) / np.diff(xe), xe, label=f"{name}, exact")
        ax2.stairs(case.p_mc.sum(axis=1) / np.diff(xe), xe, ls=":", label=f"{name}, Monte Carlo")
    ax2.set_xlabel("x1f [L]")
    ax2.set_ylabel("marginal density of x1f [1/L]")
    ax2.set_title(f"x1f spread x{result.spreading:.2f}; {100 * result.p_short:.0f} % land short of the calm mean",
                  fontsize=9)
    ax2.legend(fontsize=7)
    return fig
