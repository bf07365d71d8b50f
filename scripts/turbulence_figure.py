"""Realised Dryden spectra against the closed forms (a developer tool; not part of the package).

    python scripts/turbulence_figure.py                      # docs/figures/turbulence_psd.png
    python scripts/turbulence_figure.py --n-seeds 4 --out /tmp/psd.png
    python scripts/turbulence_figure.py --low-altitude-table    # the handbook's low-altitude values, project units

Realises ``parachute_env.turbulence.Dryden`` (``--sigma``, ``--length``, project units: V0*, L)
on a uniform grid of ``--n-points`` points ``--spacing`` apart for ``--n-seeds`` seeds, estimates
each component's one-sided spectrum with Welch's method (``scipy.signal.welch``, Hann segments of
``--segment`` points), converts it to the handbook's convention in spatial frequency Omega = 2 pi f
(Phi(Omega) = P(f) / (2 pi), so that integral_0^inf Phi dOmega = sigma^2), averages over the seeds
and draws it against ``Dryden.psd`` and against that spectrum aliased at the grid spacing (what a
sampled sequence's spectrum is). Prints, per component, sigma^2, the realised variance (mean
over seeds) and the integral of the Welch estimate. ``--low-altitude-table`` prints instead
``Dryden.low_altitude`` at a few heights for the handbook's light and moderate 20-ft winds, in
V0* and L at the nominal scales (L = 5 m, V0* = 10 m/s).
"""

from __future__ import annotations

import argparse
import pathlib

import numpy as np
from scipy.signal import welch

from parachute_env.turbulence import KNOT_MPS, SPEED_SCALE_MPS, W20_LIGHT_KT, W20_MODERATE_KT, Dryden


def low_altitude_table(heights=(2.0, 10.0, 20.0, 40.0, 60.0)) -> list[dict]:
    rows = []
    print("height (L)  turbulence (W20)      sigma_u = sigma_v  sigma_w (V0*)  L_u = L_v  L_w (L)")
    for h in heights:
        for name, kt in (("light", W20_LIGHT_KT), ("moderate", W20_MODERATE_KT)):
            w20 = kt * KNOT_MPS / SPEED_SCALE_MPS
            d = Dryden.low_altitude(h, w20)
            rows.append({"height": h, "w20": w20, "sigma": d.sigma, "length": d.length})
            print(f"{h:10g}  {name:>8} ({w20:.3f} V0*)  {d.sigma[0]:17.4f}  {d.sigma[2]:13.4f}  "
                  f"{d.length[0]:9.2f}  {d.length[2]:7.2f}")
    return rows


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sigma", type=float, nargs=3, default=(0.12, 0.12, 0.08))
    ap.add_argument("--length", type=float, nargs=3, default=(40.0, 40.0, 20.0))
    ap.add_argument("--spacing", type=float, default=0.5)
    ap.add_argument("--n-points", type=int, default=2**18)
    ap.add_argument("--segment", type=int, default=16384)
    ap.add_argument("--n-seeds", type=int, default=8)
    ap.add_argument("--out", default="docs/figures/turbulence_psd.png")
    ap.add_argument("--low-altitude-table", action="store_true")
    args = ap.parse_args(argv)
    if args.low_altitude_table:
        return {"low_altitude": low_altitude_table()}

    d = Dryden(sigma=args.sigma, length=args.length)
    xi = np.arange(args.n_points) * args.spacing
    spectra, variances = [], []
    for seed in range(args.n_seeds):
        g = d.realise(xi, seed=seed)
        f, P = welch(g, fs=1.0 / args.spacing, nperseg=args.segment, axis=0)
        spectra.append(P / (2.0 * np.pi))
        variances.append(g.var(axis=0))
    Om = 2.0 * np.pi * f
    phi = np.mean(spectra, axis=0)
    var = np.mean(variances, axis=0)
    integral = np.trapezoid(phi, Om, axis=0)
    out = {"sigma2": np.square(d.sigma).tolist(), "realised_variance": var.tolist(), "welch_integral": integral.tolist()}
    print(f"{d!r}, {args.n_seeds} seeds x {args.n_points} points, spacing {args.spacing} L")
    print("component  sigma^2      realised var  integral of Welch PSD")
    for k, c in enumerate("uvw"):
        print(f"{c:>9}  {out['sigma2'][k]:.6f}     {var[k]:.6f}      {integral[k]:.6f}")

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(12, 3.8), sharey=True)
    exact = d.psd(Om[1:])
    # The sampled sequence's spectrum is the continuous one folded at the Nyquist frequency:
    # sum over k of Phi(Omega + k Omega_s), Omega_s = 2 pi / spacing (Phi is even).
    Om_s = 2.0 * np.pi / args.spacing
    aliased = sum(d.psd(np.abs(Om[1:] + k * Om_s)) for k in range(-400, 401))
    for k, (ax, c) in enumerate(zip(axes, "uvw")):
        ax.loglog(Om[1:], phi[1:, k], lw=1.0, label=f"Welch, {args.n_seeds} realisations")
        ax.loglog(Om[1:], exact[:, k], "k--", lw=1.2, label="closed form")
        ax.loglog(Om[1:], aliased[:, k], "r:", lw=1.4, zorder=3, label="closed form, aliased at the grid spacing")
        ax.set_title(f"{c}: sigma = {d.sigma[k]:g} V0*, L = {d.length[k]:g} L")
        ax.set_xlabel("Omega (rad / L)")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("Phi(Omega) (V0*^2 L), one-sided")
    axes[0].legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    path = pathlib.Path(args.out)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")
    return out


if __name__ == "__main__":
    main()
