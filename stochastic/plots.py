"""Figures of the parachute results (paper Figs. 4-7 and the wind sweep). matplotlib is imported
lazily, so the analysis itself needs only numpy and scipy."""

from __future__ import annotations

import numpy as np


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def plot_theta_curves(z, theta0, theta, title: str, wind=None):
    """theta(z1; theta0) for a few theta0 (Figs. 4a, 5a, 6a, 7a, 7c): z (L,), theta (M, L) [rad]."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for th0, th in zip(theta0, theta):
        ax.plot(z, np.rad2deg(th), lw=1.2, label=f"theta0 = {np.rad2deg(th0):.1f} deg")
    ax.set_xlabel("altitude z1 [L] (down)")
    ax.set_ylabel("theta [deg]")
    ax.set_title(title)
    ax.axhline(0, color="0.6", lw=0.6)
    if wind is not None:
        tw = ax.twinx()
        V = wind(np.zeros_like(z), z, 0.0)[0]
        tw.plot(z, V, color="tab:green", lw=1, ls="--")
        tw.set_ylabel("V_w(z1) [V0*]", color="tab:green")
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    return fig


def plot_densities(results: dict, title: str, levels_to_show=None):
    """P_n(theta) at each level for several methods: results maps a label to a ThetaDensity."""
    plt = _plt()
    first = next(iter(results.values()))
    K = first.levels.size
    show = range(K) if levels_to_show is None else levels_to_show
    show = list(show)
    ncol = min(3, len(show))
    nrow = int(np.ceil(len(show) / ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(4 * ncol, 2.8 * nrow), squeeze=False)
    styles = {"exact": dict(color="k", lw=1.6), "monte_carlo": dict(color="tab:orange", lw=0, marker=".", ms=3),
              "liouville": dict(color="tab:blue", lw=1.2, ls="--")}
    for ax, k in zip(axes.ravel(), show):
        for label, res in results.items():
            st = styles.get(res.method, {})
            ax.plot(np.rad2deg(res.theta[k]), res.density[k] * np.pi / 180, label=label, **st)
        fold = " (folded)" if first.folded[k] else ""
        ax.set_title(f"z1 = {first.levels[k]:g}{fold}", fontsize=9)
        ax.set_xlabel("theta [deg]", fontsize=8)
        ax.set_ylabel("P_n [1/deg]", fontsize=8)
        ax.tick_params(labelsize=7)
    for ax in axes.ravel()[len(show):]:
        ax.axis("off")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def plot_moments(quad, mc, title: str):
    """Mean and standard deviation of theta against z1: quadrature lines and Monte Carlo bands."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.2))
    z = quad.levels
    ax.plot(z, np.rad2deg(quad.mean), "k-", label="mean (quadrature)")
    ax.plot(z, np.rad2deg(quad.std), "b-", label="std (quadrature)")
    if mc is not None:
        ax.fill_between(z, *np.rad2deg(mc.mean_ci.T), color="0.6", alpha=0.5, label="mean, MC 95% CI")
        ax.fill_between(z, *np.rad2deg(mc.std_ci.T), color="tab:blue", alpha=0.3, label="std, MC 95% CI")
    ax.set_xlabel("altitude z1 [L] (down)")
    ax.set_ylabel("theta [deg]")
    ax.set_title(title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot_sweep(sweep, title: str):
    """Response near the ground against Omega_z, with the characteristic frequencies marked both as
    Omega_z (the paper's reading) and as Omega_z * descent rate = characteristic (the forcing the
    parachute feels)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    ax.plot(sweep.omega, np.rad2deg(sweep.response_mean), "k.-", label="max |mean theta|, z1 in [40, 60]")
    ax.plot(sweep.omega, np.rad2deg(sweep.response_std), "b.-", label="max std theta, z1 in [40, 60]")
    rate = float(np.mean(sweep.descent_rate))
    for c in sweep.characteristic:
        ax.axvline(c, color="tab:red", ls=":", lw=1)
        ax.axvline(c / rate, color="tab:red", ls="-", lw=1)
        ax.axvline(2 * c / rate, color="tab:purple", ls="-.", lw=0.8)
    ax.set_xlabel("Omega_z [1/L]")
    ax.set_ylabel("theta response [deg]")
    ax.set_title(title)
    ax.text(0.99, 0.97, f"dotted: Omega_z = 0.1942, 0.4817; solid: Omega_z x {rate:.3f} = them;\n"
            "dash-dot: twice them (parametric)", transform=ax.transAxes, ha="right", va="top", fontsize=7)
    ax.legend(fontsize=8, loc="center right")
    fig.tight_layout()
    return fig
