"""Cost and accuracy of ``stochastic.theta_moments``: the adaptive default against the doubling scheme
it replaced and against scrambled Sobol points, each judged against a reference computed here.

    python scripts/bench_moments.py                  # theta0 in [0, 60 deg], a = b = 2, z1 = 10 20 40 60
    python scripts/bench_moments.py --range-deg 10 --levels 2 10 20 40 60

Printed, for each method: trajectories run, wall time, the reported error estimate and the largest
deviation of any mean or std from the reference, in degrees.

* reference: :func:`dense_reference`, a composite 8-point Gauss-Legendre rule with the beta density
  as a factor, its panels around every near-jump of the map re-split 10-fold five times (no code of
  ``theta_moments``), checked against ``--mc-samples`` Monte Carlo draws (the largest |z| of the
  differences, each over its own standard error);
* ``adaptive (default)``: ``theta_moments(...)`` at its defaults;
* ``doubling (old)``: the scheme the adaptive rule replaced, reimplemented in :func:`doubling`:
  Gauss-Jacobi orders 8, 16, ... 256, then a composite 8-point Gauss-Legendre rule on 8, 16, ...
  panels up to 16,384 nodes, until two successive rules agree to 1e-4 rad, every rule's
  trajectories thrown away (its error estimate: that change, the coarser rule's error);
* ``sobol``: ``method="sobol"`` at n = 2^10, 2^11, ... until its error estimate is under
  ``--sobol-target-deg`` (matched accuracy), or ``--sobol-max-log2``.
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

from parachute_env.dynamics import THETA, initial_state
from parachute_env.simulate import cross_levels
from stochastic import BetaLaw, theta_moments


def _theta(x, levels) -> np.ndarray:
    return cross_levels(initial_state(np.asarray(x, float)), levels, None, None, fields=(THETA,)).x[..., 0]


def _moments(w, th):
    w = w / w.sum()
    mean = w @ th
    return mean, np.sqrt(w @ (th - mean) ** 2)


def dense_reference(law: BetaLaw, levels, panels: int = 1000, factor: int = 10, depth: int = 5,
                    jump: float = math.radians(0.5)):
    """Mean and std (K,) [rad] of theta at ``levels`` by a composite 8-point Gauss-Legendre rule,
    and the trajectories run: ``panels`` equal panels, then every panel where theta jumps by more
    than ``jump`` between neighbouring nodes (or across to the next panel), and its neighbours,
    re-split into ``factor`` equal panels, ``depth`` times. For theta0 in [0, 60 deg] it ends with
    panels of 6e-7 deg at the near-jumps (19,680 trajectories) and agrees with panels=1000,
    factor=20, depth=4 to 4e-8 deg."""
    u, wu = np.polynomial.legendre.leggauss(8)
    edges = np.linspace(law.lo, law.hi, panels + 1)
    a, b = edges[:-1], edges[1:]
    ws, ths, spent = [], [], 0
    for d in range(depth + 1):
        x = 0.5 * (a + b)[:, None] + 0.5 * (b - a)[:, None] * u
        th = _theta(x.ravel(), levels).reshape(x.shape + (len(levels),))
        spent += x.size
        steep = np.abs(np.diff(th, axis=1)).max(axis=(1, 2)) > jump
        touch = b[:-1] == a[1:]
        across = touch & (np.abs(th[1:, 0] - th[:-1, -1]).max(axis=1) > jump)
        steep[:-1] |= across
        steep[1:] |= across
        redo = steep.copy()
        redo[:-1] |= steep[1:] & touch
        redo[1:] |= steep[:-1] & touch
        if d == depth:
            redo[:] = False
        ws.append((0.5 * (b - a)[~redo, None] * wu * law.pdf(x[~redo])).ravel())
        ths.append(th[~redo].reshape(-1, len(levels)))
        if not redo.any():
            break
        sub = np.linspace(a[redo], b[redo], factor + 1, axis=1)
        a, b = sub[:, :-1].ravel(), sub[:, 1:].ravel()
    mean, std = _moments(np.concatenate(ws), np.concatenate(ths))
    return mean, std, spent


def doubling(law: BetaLaw, levels, tol: float = 1e-4, max_nodes: int = 256, max_points: int = 16384):
    """The scheme ``theta_moments`` used before the adaptive rule: (mean, std, trajectories, nodes,
    rule, converged, its error estimate: the change from the previous rule). Needs no failed
    trajectory (none fail in this benchmark)."""
    spent, prev, n, rule, err = 0, None, 8, "gauss-jacobi", math.inf
    u, wu = np.polynomial.legendre.leggauss(8)
    while True:
        if rule == "gauss-jacobi":
            x, w = law.gauss_jacobi(n)
        else:
            edges = np.linspace(law.lo, law.hi, n // 8 + 1)
            x = (0.5 * (edges[1:] + edges[:-1])[:, None] + 0.5 * np.diff(edges)[:, None] * u).ravel()
            w = (0.5 * np.diff(edges)[:, None] * wu).ravel() * law.pdf(x)
        mean, std = _moments(w, _theta(x, levels))
        spent += x.size
        if prev is not None:
            err = max(np.abs(mean - prev[0]).max(), np.abs(std - prev[1]).max())
            if err < tol:
                return mean, std, spent, n, rule, True, err
        prev = (mean, std)
        if rule == "gauss-jacobi" and n >= max_nodes:
            rule, n, prev, err = "composite-gauss-legendre", 64, None, math.inf
            continue
        if rule != "gauss-jacobi" and n >= max_points:
            return mean, std, spent, n, rule, False, err
        n *= 2


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--range-deg", type=float, default=60.0, help="theta0 in [0, this] degrees")
    ap.add_argument("--levels", type=float, nargs="+", default=[10.0, 20.0, 40.0, 60.0])
    ap.add_argument("--a", type=float, default=2.0)
    ap.add_argument("--b", type=float, default=2.0)
    ap.add_argument("--ref-panels", type=int, default=1000, help="the reference's uniform panels")
    ap.add_argument("--mc-samples", type=int, default=200_000, help="Monte Carlo check of the reference")
    ap.add_argument("--sobol-target-deg", type=float, default=1e-3)
    ap.add_argument("--sobol-max-log2", type=int, default=17)
    ap.add_argument("--old-max-points", type=int, default=16384, help="the doubling scheme's composite budget")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", type=str, default=None, help="write the figures to this file")
    args = ap.parse_args(argv)

    rng_rad = (0.0, math.radians(args.range_deg))
    law = BetaLaw(args.a, args.b, *rng_rad)
    levels = list(args.levels)
    _theta([0.1], levels)  # compile the kernel outside the timings
    deg = math.degrees

    t0 = time.perf_counter()
    ref_mean, ref_std, ref_n = dense_reference(law, levels, panels=args.ref_panels)
    ref_s = time.perf_counter() - t0
    mc = theta_moments(levels, rng_rad, args.a, args.b, method="monte_carlo", n_samples=args.mc_samples,
                       seed=args.seed)
    z = np.concatenate([(mc.mean - ref_mean) / ((mc.mean_ci[:, 1] - mc.mean_ci[:, 0]) / 2 / 1.959964),
                        (mc.std - ref_std) / ((mc.std_ci[:, 1] - mc.std_ci[:, 0]) / 2 / 1.959964)])
    out: dict = {"range_deg": args.range_deg, "levels": levels, "a": args.a, "b": args.b,
                 "reference": {"mean_deg": np.degrees(ref_mean).tolist(), "std_deg": np.degrees(ref_std).tolist(),
                               "trajectories": ref_n, "seconds": ref_s, "mc_samples": args.mc_samples,
                               "mc_max_abs_z": float(np.abs(z).max())}}
    print(f"theta0 in [0, {args.range_deg:g}] deg, a = {args.a:g}, b = {args.b:g}, z1 = {levels}")
    print(f"reference: dense composite rule, {ref_n} trajectories, {ref_s:.1f} s; "
          f"mean {np.round(np.degrees(ref_mean), 5).tolist()} deg, std {np.round(np.degrees(ref_std), 5).tolist()} deg")
    print(f"  Monte Carlo check, {args.mc_samples} draws: largest |z| of the 2K differences {np.abs(z).max():.2f}")

    def dev(mean, std):
        return deg(max(np.abs(mean - ref_mean).max(), np.abs(std - ref_std).max()))

    rows = []
    t0 = time.perf_counter()
    r = theta_moments(levels, rng_rad, args.a, args.b)
    rows.append({"method": "adaptive (default)", "rule": r.rule, "trajectories": r.n_trajectories,
                 "seconds": time.perf_counter() - t0, "error_deg": deg(r.error), "deviation_deg": dev(r.mean, r.std),
                 "converged": r.converged})
    t0 = time.perf_counter()
    mean, std, n_run, n_nodes, rule, conv, err = doubling(law, levels, max_points=args.old_max_points)
    rows.append({"method": "doubling (old)", "rule": rule, "trajectories": n_run,
                 "seconds": time.perf_counter() - t0, "error_deg": deg(err), "deviation_deg": dev(mean, std),
                 "converged": conv})
    for k in range(10, args.sobol_max_log2 + 1):
        t0 = time.perf_counter()
        s = theta_moments(levels, rng_rad, args.a, args.b, method="sobol", n_samples=2**k, seed=args.seed)
        elapsed = time.perf_counter() - t0
        if deg(s.error) <= args.sobol_target_deg or k == args.sobol_max_log2:
            break
    rows.append({"method": f"sobol (error <= {args.sobol_target_deg:g} deg)", "rule": s.rule,
                 "trajectories": s.n_trajectories, "seconds": elapsed, "error_deg": deg(s.error),
                 "deviation_deg": dev(s.mean, s.std), "converged": deg(s.error) <= args.sobol_target_deg})
    print(f"{'method':<30} {'rule':<26} {'trajectories':>12} {'wall [s]':>9} {'error est. [deg]':>17} "
          f"{'max dev. from ref. [deg]':>25}")
    for row in rows:
        print(f"{row['method']:<30} {row['rule']:<26} {row['trajectories']:>12d} {row['seconds']:>9.2f} "
              f"{row['error_deg']:>17.2e} {row['deviation_deg']:>25.2e}"
              + ("" if row["converged"] else "  (not converged)"))
    out["methods"] = rows
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=2)
    return out


if __name__ == "__main__":
    main()
