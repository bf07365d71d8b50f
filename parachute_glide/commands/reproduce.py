"""Reproduce every result of the paper: `parachute-glide reproduce --out DIR`.

Writes fig2a ... fig8c (PNG), fig9_turbulence (beyond the paper: the uncontrolled footprint of the
paper's drop in Dryden turbulence of rising intensity, against the spread of the random theta0
alone), ``results.json`` (every key number) and ``report.md`` (each result beside the paper's
claim, and the distance of each density method from a Monte Carlo of 10^6 draws at every plotted
altitude) into DIR. ``--quick`` runs everything on small samples (a smoke
test, not a reproduction) wherever no flag sets the size. The paper gives no theta0 intervals and no Fig. 8 spreads; the choices
are the options below, and the report states them.

The outputs appear together at the end of the run (written under temporary names, then renamed,
report.md last): an interrupted run leaves DIR as it was. An unwritable DIR is refused up front.
"""

from __future__ import annotations

import argparse
import json
import math
import pathlib
import time

import numpy as np

from parachute_env import GlideParams
from parachute_env._outputs import OutputSet, writable_or_error
from parachute_env.dynamics import THETA, initial_state
from parachute_env.simulate import check_array_bytes, cross_levels, descend
from parachute_env.stability import lateral_eigenvalues, longitudinal_eigenvalues, stability_boundary
from parachute_env.validate import finite_real, whole_number
from parachute_env.wind import AltitudePeriodicWind
from stochastic import kolmogorov_smirnov, theta_density, theta_moments, total_variation, wind_sweep
from stochastic import group, plots, sphere
from stochastic.footprint import plot_turbulence_spread, turbulence_spread


class Progress:
    def __init__(self, total: int):
        self.total, self.done, self.t0 = total, 0, time.perf_counter()

    def __call__(self, what: str) -> None:
        self.done += 1
        print(f"[{self.done:>2}/{self.total}] {time.perf_counter() - self.t0:6.1f} s  {what}", flush=True)



def _status_phrase(code: int) -> str:
    """How the report names a trajectory's end status (parachute_env.simulate.Status)."""
    from parachute_env.simulate import Status

    name = Status(code).name
    phrases = {"SINGULAR": "in the Euler-angle limit (SINGULAR)", "LANDED": "on the ground (LANDED)",
               "DIVERGED": "diverging (DIVERGED)", "TIMEOUT": "at the time limit (TIMEOUT)"}
    return f"{phrases.get(name, name)}, status {code}"

def _pairs(eig):
    return [[round(float(e.real), 6), round(float(e.imag), 6)] for e in eig if e.imag >= 0]


def model_results() -> dict:
    stable, unstable = GlideParams.stable(), GlideParams.unstable()
    eig_s, eig_u = longitudinal_eigenvalues(stable), longitudinal_eigenvalues(unstable)
    glide = descend(initial_state(0.0, stable), stable)
    return {
        "stability_boundary_CNalpha": {"paper": 0.352, "measured": round(stability_boundary(stable), 6)},
        "stable_eigenvalues_CNalpha_0.552": {"paper": [[-0.4997, 0.1942], [-0.0565, 0.4817]],
                                              "measured": _pairs(eig_s)},
        "characteristic_frequencies": {"paper": [0.1942, 0.4817],
                                       "measured": sorted(round(float(e.imag), 4) for e in eig_s if e.imag > 0)},
        "unstable_eigenvalues_CNalpha_0.152": {"paper": "an unstable oscillatory pair", "measured": _pairs(eig_u),
                                                "max_real_part": round(float(eig_u.real.max()), 6)},
        "lateral_pendulum_frequency": {"spec": 0.178,
                                       "measured": round(float(np.max(np.abs(lateral_eigenvalues(stable).imag))), 4)},
        "steady_glide_landing_x1": {"closed_form": (60 - stable.e) * math.tan(stable.alpha0),
                                    "measured": float(glide.x_land[0, 3])},
    }


def theta_curves(theta0_deg, params, wind, z_max=60.0):
    th0 = np.deg2rad(np.asarray(theta0_deg, dtype=float))
    z = np.linspace(0.5, z_max, 400)
    cr = cross_levels(initial_state(th0, params), z, params, wind, fields=(THETA,))
    return z, th0, cr.x[..., 0]


def density_table(results: dict, judge) -> list[dict]:
    rows = []
    folded = results["exact"].folded
    for label, res in results.items():
        for k, z in enumerate(judge.levels):
            rows.append({"method": label, "z1": float(z), "folded": bool(folded[k]),
                         "tv": total_variation(res.mass[k], judge.mass[k]),
                         "ks": kolmogorov_smirnov(res.mass[k], judge.mass[k])})
    return rows


def density_case(name, law_ab, theta0_range, params, wind, levels, args, mc_rollouts=None, rollout_pdf=None):
    a, b = law_ab
    exact = theta_density(levels, theta0_range, a, b, params, wind, "exact", n_theta0=args.n_theta0)
    edges = exact.edges
    liou = theta_density(levels, theta0_range, a, b, params, wind, "liouville", n_theta0=args.n_liouville,
                         edges=edges)
    mc = theta_density(levels, theta0_range, a, b, params, wind, "monte_carlo", n_samples=args.mc,
                       seed=args.seed, edges=edges, rollouts=mc_rollouts, rollout_pdf=rollout_pdf)
    return {"exact": exact, "liouville": liou, "monte_carlo": mc}


#: The sample sizes: flag -> (the default, the default with --quick). A flag given wins over both.
SIZES = {"mc": (1_000_000, 20_000), "mc_moments": (50_000, 5_000), "n_theta0": (801, 201), "n_liouville": (201, 101),
         "n_omega": (50, 8), "mc_group": (100_000, 5_000), "mc_turbulence": (10_000, 400)}
#: The files a run writes into --out (each checked before the computation).
FIGURES = ("fig2a", "fig2b", "fig3a", "fig3b", "fig4a", "fig4b", "fig4c", "fig7a", "fig7b", "fig7c", "fig5a", "fig5b",
           "fig6a", "fig6b", "fig7d_sweep", "fig8a", "fig8b", "fig8c", "fig9_turbulence")
OUTPUT_FILES = tuple(f"{name}.png" for name in FIGURES) + ("results.json", "report.md")


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="parachute-glide reproduce", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=pathlib.Path, default=pathlib.Path("results"), help="output folder")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--mc", type=int, help="Monte Carlo draws judging the densities")
    ap.add_argument("--mc-moments", type=int, help="Monte Carlo draws for mean / std")
    ap.add_argument("--n-theta0", type=int, help="theta0 samples of the exact method")
    ap.add_argument("--n-liouville", type=int, help="theta0 samples of the Liouville method")
    ap.add_argument("--small-deg", type=float, default=10.0, help="small perturbations: theta0 in [0, this] deg")
    ap.add_argument("--large-deg", type=float, default=60.0, help="large perturbations: theta0 in [0, this] deg")
    ap.add_argument("--n-omega", type=int, help="Omega_z values of the wind sweep in [0.05, 2.5]")
    ap.add_argument("--mc-group", type=int, help="Monte Carlo drops per case of Fig. 8")
    ap.add_argument("--group-mean-z", type=float, default=40.0, help="Fig. 8: mean drop altitude z1(0)")
    ap.add_argument("--group-half-width", type=float, default=5.0,
                    help="Fig. 8: half-width of the beta laws of y1(0) and z1(0)")
    ap.add_argument("--group-wind-scale", type=float, default=-0.23,
                    help="Fig. 8c: scale of the shear law scale (1 + 0.03 x1) (60 - z1)^0.7 (the paper prints "
                         "0.23; the default -0.23 blows against the glide, see the report)")
    ap.add_argument("--mc-turbulence", type=int, help="drops per case of the turbulence footprints")
    ap.add_argument("--turbulence-height", type=float, default=30.0,
                    help="height above the ground (L) whose low-altitude Dryden intensities and scales the "
                         "turbulence footprints take (default 30, the middle of the descent)")
    ap.add_argument("--quick", action="store_true",
                    help="small samples wherever no flag sets one (smoke test)")
    for action in ap._actions:
        if action.dest in SIZES:
            full, quick = SIZES[action.dest]
            action.help += f" (default {full:,}; --quick {quick:,})"
    return ap


def run(argv=None) -> dict:
    """The command; returns results.json's content."""
    ap = build_parser()
    args = ap.parse_args(argv)
    for flag, (full, quick) in SIZES.items():  # --quick sets only what no flag gave
        if getattr(args, flag) is None:
            setattr(args, flag, quick if args.quick else full)
    try:  # numeric flags: an argparse message naming the flag, not a traceback midway through the run
        for flag in ("mc", "mc_moments", "n_theta0", "n_liouville", "n_omega", "mc_group"):
            whole_number("--" + flag.replace("_", "-"), getattr(args, flag), 2)
        whole_number("--mc-turbulence", args.mc_turbulence, 3)
        from parachute_env.turbulence import low_altitude_parameters

        low_altitude_parameters(finite_real("--turbulence-height", args.turbulence_height, positive=True), 1.0)
        for flag in ("small_deg", "large_deg"):
            deg = finite_real("--" + flag.replace("_", "-"), getattr(args, flag), positive=True)
            if deg >= 89.0:
                raise ValueError(f"--{flag.replace('_', '-')} must be below 89 deg (the Euler-angle limit), got {deg}")
        finite_real("--group-mean-z", args.group_mean_z)
        finite_real("--group-half-width", args.group_half_width, nonneg=True)
        finite_real("--group-wind-scale", args.group_wind_scale)
    except ValueError as exc:
        ap.error(str(exc))
    try:  # the Monte Carlo arrays (the draws through the density levels)
        check_array_bytes("--mc", (args.mc, 9, 2), hint=": fewer draws")
        check_array_bytes("--mc-group", (args.mc_group, 11, 2), hint=": fewer drops")
    except ValueError as exc:
        ap.error(str(exc))
    writable_or_error(ap, "--out", args.out, folder=True)
    for name in OUTPUT_FILES:  # every file the run will write there
        writable_or_error(ap, "--out", args.out / name)
    out = args.out
    # Every output is written under a temporary name and renamed into place at the end, report.md
    # last (an older results.json and report.md are removed first): an interrupted run leaves the
    # previous outputs as they were, never new figures beside an old report.
    outputs = OutputSet()
    try:
        return _run(args, out, outputs)
    finally:
        outputs.discard()


def _run(args, out, outputs) -> dict:
    progress = Progress(11)
    results: dict = {"settings": {k: (str(v) if isinstance(v, pathlib.Path) else v) for k, v in vars(args).items()}}
    figures: dict = {}

    def save(name, fig):
        if name not in FIGURES:  # FIGURES lists what the run writes: each is checked up front
            raise RuntimeError(f"{name} is not in FIGURES")
        fig.savefig(outputs.path(out / f"{name}.png"), dpi=110)
        figures[name] = f"{name}.png"
        import matplotlib.pyplot as plt

        plt.close(fig)

    results["model"] = model_results()
    progress("stability analysis (Sec. IV-V numbers)")

    # Sec. III: the falling sphere, Figs. 2 and 3.
    sph = {}
    for panel in ("a", "b"):
        fig, res = sphere.plot_fig2(panel, n_samples=args.mc, seed=args.seed)
        save(f"fig2{panel}", fig)
        sph[f"fig2{panel}"] = res.to_dict()
    fig, res3a = sphere.plot_fig3a()
    save("fig3a", fig)
    fig, res3b = sphere.plot_fig3b(n_samples=min(args.mc, 200_000), seed=args.seed)
    save("fig3b", fig)
    sph["fig3a"] = res3a.to_dict()
    sph["fig3b"] = {"t": res3b.t.tolist(), "mean": res3b.mean.tolist(), "std": res3b.std.tolist(),
                    "converged": bool(np.all(res3b.converged)), "max_error": float(max(res3b.mean_err.max(),
                                                                                      res3b.std_err.max())),
                    "mc_mean_inside_ci": float(np.mean((res3b.mean >= res3b.mc_mean_ci[:, 0])
                                                       & (res3b.mean <= res3b.mc_mean_ci[:, 1])))}
    results["sphere"] = sph
    progress("Sec. III: the falling sphere (Figs. 2a, 2b, 3a, 3b)")

    stable, unstable = GlideParams.stable(), GlideParams.unstable()
    small = (0.0, math.radians(args.small_deg))
    levels = np.array([2.0, 5.0, 10.0, 15.0, 20.0, 30.0, 40.0, 50.0, 60.0])
    results["levels"] = levels.tolist()

    # Fig. 4: calm air, stable, small perturbations. One Monte Carlo of uniform theta0 judges both
    # beta laws (importance weights P0 / uniform, self-normalised; ESS ~ 0.7 and 0.6 of the draws).
    rng = np.random.default_rng(args.seed)
    th0_mc = rng.uniform(*small, args.mc)
    cr = cross_levels(initial_state(th0_mc, stable), levels, stable, None, fields=(THETA,))
    rollouts = (th0_mc, cr.x[..., 0])
    uniform_pdf = lambda x: np.full_like(x, 1.0 / (small[1] - small[0]))  # noqa: E731
    progress(f"Monte Carlo, calm air: {args.mc} descents through {levels.size} levels")
    z, th0, curves = theta_curves([2, 4, 6, 8, 10], stable, None)
    save("fig4a", plots.plot_theta_curves(z, th0, curves, "Fig. 4a  theta(z1; theta0), C_Nalpha = 0.552"))
    dens = {}
    for fig, ab in (("fig4b", (2, 2)), ("fig4c", (1, 3))):
        dens[fig] = density_case(fig, ab, small, stable, None, levels, args, rollouts, uniform_pdf)
        title = f"Fig. {fig[3:]}  P_n(theta) at z1, beta a={ab[0]}, b={ab[1]}, theta0 in [0, {args.small_deg:g}] deg"
        save(fig, plots.plot_densities(dens[fig], title))
    progress("Fig. 4: densities by the exact, Liouville and Monte Carlo methods")

    # Fig. 7: the altitude-periodic wind.
    w01, w48 = AltitudePeriodicWind(omega=0.1), AltitudePeriodicWind(omega=0.4817)
    z, th0, curves = theta_curves([2, 4, 6, 8, 10], stable, w01)
    save("fig7a", plots.plot_theta_curves(z, th0, curves, "Fig. 7a  theta(z1; theta0), wind Omega_z = 0.1", w01))
    dens["fig7b"] = density_case("fig7b", (2, 2), small, stable, w01, levels, args)
    save("fig7b", plots.plot_densities(dens["fig7b"], "Fig. 7b  P_n(theta) at z1, wind Omega_z = 0.1"))
    z, th0, curves = theta_curves([2, 4, 6, 8, 10], stable, w48)
    save("fig7c", plots.plot_theta_curves(z, th0, curves, "Fig. 7c  theta(z1; theta0), wind Omega_z = 0.4817", w48))
    progress(f"Fig. 7: wind; Monte Carlo of {args.mc} descents for 7b")
    results["densities"] = {name: {"table": density_table({m: d[m] for m in ("exact", "liouville")}, d["monte_carlo"]),
                                   "folded_levels": [float(z) for z, f in zip(levels, d["exact"].folded) if f],
                                   "n_failed": {m: d[m].n_failed for m in d},
                                   "mc_effective_samples": d["monte_carlo"].extra.get("effective_samples",
                                                                                        d["monte_carlo"].n_samples)}
                            for name, d in dens.items()}

    # Figs. 5 and 6: mean and standard deviation where the density method breaks down.
    zl = np.linspace(2.0, 60.0, 59)
    mom = {}
    for fig, params, rng_deg, label in (("fig5", unstable, args.small_deg, "C_Nalpha = 0.152 (unstable)"),
                                        ("fig6", stable, args.large_deg, "C_Nalpha = 0.552, large theta0")):
        rng_rad = (0.0, math.radians(rng_deg))
        z, th0, curves = theta_curves(np.linspace(rng_deg / 5, rng_deg, 5), params, None)
        save(f"{fig}a", plots.plot_theta_curves(z, th0, curves, f"Fig. {fig[3:]}a  theta(z1; theta0), {label}"))
        # tol 2.5e-4 rad (0.014 deg) on the quadrature's error estimate: a tenth of the Monte Carlo
        # interval's half-width here.
        q = theta_moments(zl, rng_rad, 2, 2, params, tol=2.5e-4)
        m = theta_moments(zl, rng_rad, 2, 2, params, method="monte_carlo", n_samples=args.mc_moments, seed=args.seed)
        mom[fig] = (q, m)
        save(f"{fig}b", plots.plot_moments(q, m, f"Fig. {fig[3:]}b  mean and std of theta, {label}, "
                                                 f"theta0 in [0, {rng_deg:g}] deg"))
        inside_m = (q.mean >= m.mean_ci[:, 0]) & (q.mean <= m.mean_ci[:, 1])
        inside_s = (q.std >= m.std_ci[:, 0]) & (q.std <= m.std_ci[:, 1])
        results[f"moments_{fig}"] = {
            "theta0_range_deg": [0.0, rng_deg], "rule": q.rule, "nodes": q.n_nodes,
            "trajectories": q.n_trajectories, "converged": q.converged,
            "error_estimate_rad": q.error, "n_failed_quadrature": int(q.n_failed.max()),
            "n_failed_mc": int(m.n_failed.max()), "mc_samples": m.n_samples,
            "fraction_inside_mc_ci": {"mean": float(inside_m.mean()), "std": float(inside_s.mean())},
            "final_mean_deg": float(np.rad2deg(q.mean[-1])), "final_std_deg": float(np.rad2deg(q.std[-1])),
            "max_std_deg": float(np.rad2deg(q.std.max())),
        }
        progress(f"Fig. {fig[3:]}: moments by quadrature ({q.rule}, {q.n_trajectories} trajectories) and Monte Carlo")

    sweep = wind_sweep(np.linspace(0.05, 2.5, args.n_omega), small, 2, 2, stable)
    save("fig7d_sweep", plots.plot_sweep(sweep, "Wind sweep (Sec. V): response near the ground vs Omega_z"))
    peak = int(np.argmax(sweep.response_std))
    results["wind_sweep"] = {"omega": sweep.omega.tolist(), "max_abs_mean_deg": np.rad2deg(sweep.response_mean).tolist(),
                             "max_std_deg": np.rad2deg(sweep.response_std).tolist(),
                             "descent_rate": float(np.mean(sweep.descent_rate)),
                             "peak_std_omega": float(sweep.omega[peak]),
                             "peak_std_forcing": float(sweep.forcing[peak]),
                             "peak_mean_omega": float(sweep.omega[int(np.argmax(sweep.response_mean))]),
                             "characteristic": sweep.characteristic.tolist(), "n_failed": sweep.n_failed.tolist()}
    progress(f"wind sweep over {args.n_omega} values of Omega_z")

    # Sec. VI: the group drop.
    drop = group.GroupDrop(half_width_y=args.group_half_width, mean_z=args.group_mean_z,
                           half_width_z=args.group_half_width)
    from parachute_env.wind import ShearWind

    gwind = ShearWind(scale=args.group_wind_scale)
    gres = group.group_drop(drop, gwind, seed=np.random.default_rng(args.seed), n_samples=args.mc_group)
    save("fig8a", group.plot_fig8a(drop))
    save("fig8b", group.plot_fig8b(gres))
    save("fig8c", group.plot_fig8c(gres))
    results["group"] = gres.to_dict()
    lit = descend(initial_state(0.0, stable), stable, ShearWind())
    results["group"]["paper_shear_from_z0"] = {"status": int(lit.status[0]), "t": float(lit.t_land[0])}
    progress(f"Sec. VI: group drop (Figs. 8a-c), {args.mc_group} Monte Carlo drops per case")

    # Beyond the paper: the paper's drop in Dryden turbulence of rising intensity.
    spread = turbulence_spread(args.mc_turbulence, seed=args.seed, height=args.turbulence_height)
    save("fig9_turbulence", plot_turbulence_spread(spread))
    results["turbulence"] = spread.to_dict()
    progress(f"turbulence footprints, {args.mc_turbulence} drops per case")

    outputs.path(out / "results.json", summary=True).write_text(json.dumps(results, indent=2, default=float))
    outputs.path(out / "report.md", summary=True).write_text(report(results, figures))
    outputs.commit()
    progress(f"wrote {out / 'results.json'} and {out / 'report.md'}")
    return results


def report(r: dict, figures: dict) -> str:
    m = r["model"]
    L = ["# ParachuteGlide: the paper's results", "",
         "Generated by `parachute-glide reproduce` with settings " + json.dumps(r["settings"]) + ".", "",
         "## Model (Sec. IV-V)", "", "| result | paper | measured |", "|---|---|---|",
         f"| stability boundary C_Nalpha | > 0.352 | {m['stability_boundary_CNalpha']['measured']:.5f} |",
         f"| characteristic frequencies | 0.1942, 0.4817 | "
         f"{', '.join(f'{f:.4f}' for f in m['characteristic_frequencies']['measured'])} |",
         "| eigenvalues at C_Nalpha = 0.552 | -0.4997 +/- 0.1942i, -0.0565 +/- 0.4817i | "
         + ", ".join(f"{a:.4f} +/- {b:.4f}i" for a, b in m["stable_eigenvalues_CNalpha_0.552"]["measured"]) + " |",
         f"| C_Nalpha = 0.152 | unstable oscillation | max Re = {m['unstable_eigenvalues_CNalpha_0.152']['max_real_part']:.4f} |",
         f"| lateral pendulum | +/- 0.178i | +/- {m['lateral_pendulum_frequency']['measured']:.4f}i |",
         f"| steady-glide landing x1 | (60 - e) tan(alpha0) = {m['steady_glide_landing_x1']['closed_form']:.6f} | "
         f"{m['steady_glide_landing_x1']['measured']:.6f} |", ""]
    sp = r["sphere"]
    L += ["## The falling sphere (Sec. III, Figs. 2-3)", "",
          "The paper's Liouville density P0 J and the exact one-dimensional change of variables coincide for the "
          "sphere (J = 1/(d xi'/d xi0')), and both match a Monte Carlo histogram:", "",
          "| figure | t | TV Liouville | TV exact | TV expected from MC noise | speed of max. probability |",
          "|---|---|---|---|---|---|"]
    for name in ("fig2a", "fig2b"):
        f = sp[name]
        for i, t in enumerate(f["times"]):
            L.append(f"| {name} | {t:g} | {f['tv_liouville_mc'][i]:.4f} | {f['tv_exact_mc'][i]:.4f} | "
                     f"{f['tv_noise'][i]:.4f} | {f['mode_speed'][i]:.3f} |")
    f3 = sp["fig3a"]
    L += ["", f"Paper (Fig. 2): the speed of maximum probability moves towards the limit speed 1 — measured above. "
          f"Fig. 3: the trajectories switch to the higher drag between t = {f3['t_q_min']:.4f} and "
          f"{f3['t_q_max']:.4f}; the map xi0' -> xi'(t) is not one-to-one exactly inside that window and one-to-one "
          "(reversed) after it, so the paper's 'for t > t_q' holds only while the switches happen. "
          f"Fig. 3b: mean {sp['fig3b']['mean'][-1]:.6f} and std {sp['fig3b']['std'][-1]:.2e} at t = "
          f"{sp['fig3b']['t'][-1]:g} (paper: mean -> 0.5, std -> 0); quadrature converged: {sp['fig3b']['converged']}.",
          ""]
    L += ["## Densities of theta at altitude (Figs. 4b, 4c, 7b)", "",
          "Each method against a Monte Carlo of "
          f"{r['settings']['mc']} draws on the same bins: total variation (TV) and Kolmogorov-Smirnov (KS). "
          "Figs. 4b and 4c share one Monte Carlo of uniform theta0, importance-weighted by each beta law "
          "(effective sample sizes below); Fig. 7b has its own.", ""]
    for name, d in r["densities"].items():
        L += [f"### {name}", "", f"Folded levels (theta(z1; theta0) not monotone): {d['folded_levels'] or 'none'}; "
              f"failed trajectories: {d['n_failed']}; Monte Carlo effective samples {d['mc_effective_samples']:.0f}.", "",
              "| z1 | folded | TV exact | KS exact | TV Liouville (paper) | KS Liouville |", "|---|---|---|---|---|---|"]
        rows = {(row["method"], row["z1"]): row for row in d["table"]}
        for z in r["levels"]:
            e, li = rows[("exact", z)], rows[("liouville", z)]
            L.append(f"| {z:g} | {'yes' if e['folded'] else ''} | {e['tv']:.4f} | {e['ks']:.4f} | {li['tv']:.4f} | {li['ks']:.4f} |")
        L.append("")
    worst_exact = max(row["tv"] for d in r["densities"].values() for row in d["table"] if row["method"] == "exact")
    worst_li = max(row["tv"] for d in r["densities"].values() for row in d["table"] if row["method"] == "liouville")
    L += [f"**Verdict.** The exact one-dimensional change of variables stays within TV {worst_exact:.4f} of Monte Carlo "
          "at every plotted level, folded or not (the bin masses sum over the branches). The paper's Liouville method, "
          f"whose J is the Jacobian of the full 11-state flow rather than 1/|d theta/d theta0|, is off by up to TV "
          f"{worst_li:.3f}: for the parachute it does not give the density of theta. (For the falling sphere the two "
          "coincide.)", ""]
    L += ["## Mean and standard deviation (Figs. 5b, 6b)", "", "| case | rule | nodes | trajectories | converged | "
          "error est. [rad] | failed | quadrature inside MC 95% CI (mean, std) | final std [deg] |",
          "|---|---|---|---|---|---|---|---|---|"]
    for fig in ("fig5", "fig6"):
        q = r[f"moments_{fig}"]
        L.append(f"| {fig} theta0 in {q['theta0_range_deg']} deg | {q['rule']} | {q['nodes']} | {q['trajectories']} | "
                 f"{q['converged']} | "
                 f"{q['error_estimate_rad']:.1e} | {q['n_failed_quadrature']} / {q['n_failed_mc']} | "
                 f"{q['fraction_inside_mc_ci']['mean']:.2f}, {q['fraction_inside_mc_ci']['std']:.2f} | {q['final_std_deg']:.3f} |")
    s = r["wind_sweep"]
    L += ["", "## Resonance with the wind (Sec. V)", "",
          f"The parachute descends at dz1/dt = {s['descent_rate']:.4f}, so it feels the altitude-periodic wind at the "
          f"frequency Omega_z x {s['descent_rate']:.4f}. The largest spread of theta near the ground is at Omega_z = "
          f"{s['peak_std_omega']:.3f} (forcing {s['peak_std_forcing']:.3f}), the largest mean response at Omega_z = "
          f"{s['peak_mean_omega']:.3f}: resonance with the 0.4817 mode when the forcing frequency, not Omega_z itself, "
          "matches it. The heavily damped 0.1942 mode shows no peak.", ""]
    g = r["group"]
    c, w = g["calm"], g["windy"]
    L += ["## The group drop (Sec. VI, Figs. 8a-c)", "",
          f"Drop points on the plane x1(0) = 0.5 y1(0) with y1(0) and z1(0) beta-distributed (a = b = 2, "
          f"half-width {g['drop']['half_width_y']:g}) around y1 = {g['drop']['mean_y']:g}, z1 = {g['drop']['mean_z']:g}; "
          "theta0 = 0; landing at z1f = 60. Ground density by the exact 2-D Jacobian of (y1(0), z1(0)) -> (x1f, y1f) "
          "and by Monte Carlo.", "",
          "| case | TV exact vs MC (MC noise floor) | mean x1f | CEP50 | CEP90 | 1/2/3-sigma coverage | failed |",
          "|---|---|---|---|---|---|---|"]
    for label, case in (("calm (8b)", c), ("shear wind (8c)", w)):
        st = case["stats"]
        cov = "/".join(f"{100 * st[f'ellipse{k}_coverage']:.1f}" for k in (1, 2, 3))
        L.append(f"| {label} | {case['tv_exact_vs_mc']:.4f} ({case['tv_mc_noise_floor']:.4f}) | {st['mean_x']:.2f} | "
                 f"{st['cep50']:.2f} | {st['cep90']:.2f} | {cov} % | {case['n_failed_mc']} |")
    L += ["", f"Paper (8b): in calm air the ground density keeps the functional form of P0 — measured: it is the affine "
          f"image of P0 exactly (x1f = x1(0) + (60 - z1(0)) tan alpha0). Paper (8c): the wind spreads the landings along "
          f"x1f and makes shorter landings more probable — measured with the wind {w['wind']}: spread x "
          f"{g['spreading_x']:.2f}, fraction of landings short of the calm mean {g['p_short_of_calm_mean']:.2f}.", "",
          "The law as printed, 0.23 (1 + 0.03 x1) (60 - z1)^0.7 along +x1, is a tailwind of up to 4 times the glide "
          "speed: it can only lengthen the landings, and from z1 = 0 the steady glide ends "
          f"{_status_phrase(g['paper_shear_from_z0']['status'])} at t = {g['paper_shear_from_z0']['t']:.1f}. "
          "Only the same law blowing against the glide gives both of the paper's claims, so that is the default "
          "here (`--group-wind-scale 0.23` runs the printed sign).", ""]
    L += turbulence_report(r["turbulence"])
    L += ["## Figures", ""] + [f"![{k}]({v})" for k, v in figures.items()] + [""]
    return "\n".join(L)


def turbulence_report(t: dict) -> list[str]:
    """The report's section on the footprint in turbulence (results.json's "turbulence")."""
    L = ["## Beyond the paper: the footprint in turbulence", ""]
    rows = t["rows"]
    alone = next(r for r in rows if r["intensity"] == "none")
    L += [f"The paper's drop (theta0 ~ beta(2, 2) on [0, 10 deg], the Sec. V wind 1 + 0.1 sin(0.1 z1), "
          f"C_Nalpha = 0.552, from z1 = 0 to the ground at z1 = 60), uncontrolled, {t['n_samples']} drops per case, "
          f"in the low-altitude Dryden turbulence of MIL-F-8785C Sec. 3.7.2 for W20 = 15, 30 and 45 kt (light, "
          f"moderate, severe), at {t['height']:g} L above the ground (L = {t['length_scale_m']:g} m, V0* = "
          f"{t['speed_scale_mps']:g} m/s: {t['height'] * t['length_scale_m']:g} m). The descent spans 0 to "
          f"{60 * t['length_scale_m']:g} m above the ground, inside the low-altitude model's 10 to 1000 ft, so its "
          "intensities (sigma_w = 0.1 W20) and scales apply, not the medium/high-altitude ones; one stationary field "
          "per drop stands for the whole descent, at the mid-descent height. Every case flies the same random "
          "numbers (the same theta0 draws, the same gust seed per drop: the three intensities fly one gust field "
          "scaled 1 : 2 : 3). Spreads about each case's mean landing point:", "",
          "| case | sigma (u, v, w) [V0*] | L (u, v, w) [L] | mean x1f | std x1f | std y1f | CEP50 | CEP90 | "
          "CEP90 / theta0 alone | failed |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        sig = "-" if r["sigma"] is None else ", ".join(f"{v:.3f}" for v in r["sigma"])
        lng = "-" if r["length"] is None else ", ".join(f"{v:.1f}" for v in r["length"])
        failed = r["n_samples"] - r["counts"]["LANDED"]
        L.append(f"| {r['case']} | {sig} | {lng} | {r['mean'][0]:.2f} | {r['std'][0]:.3f} | {r['std'][1]:.3f} | "
                 f"{r['cep50']:.3f} | {r['cep90']:.3f} | {r['cep90'] / alone['cep90']:.0f} | {failed} |")
    turbulent = [r for r in rows if r["theta0_random"] and r["intensity"] != "none"]
    L += [""]
    if turbulent:
        planar = "along x1f only (the drop is planar)" if alone["std"][1] == 0.0 else "about the mean"
        growth = ", ".join(f"{r['intensity']} {r['cep90']:.2f} L" for r in turbulent)
        shift = ", ".join(f"{r['mean'][0] - alone['mean'][0]:+.2f} L ({r['intensity']})" for r in turbulent)
        pairs = [(r, next((q for q in rows if q["intensity"] == r["intensity"] and not q["theta0_random"]), None))
                 for r in turbulent]
        share = [q["cep90"] / r["cep90"] for r, q in pairs if q is not None]
        L += [f"**Verdict.** The random theta0 alone spreads the landings by CEP90 {alone['cep90']:.3f} L, {planar}; "
              f"the turbulence spreads them in both directions, CEP90 {growth}: "
              f"{turbulent[0]['cep90'] / alone['cep90']:.0f} to {turbulent[-1]['cep90'] / alone['cep90']:.0f} times "
              "the theta0 spread."
              + (f" With theta0 = 0 (the turbulence alone) the CEP90 is {min(share):.2f} to {max(share):.2f} of "
                 "that with the random theta0: the turbulence, not theta0, sets the footprint." if share else "")
              + f" The mean landing point moves by {shift} along x1f.", ""]
    return L


def main(argv=None) -> int:
    run(argv)
    return 0
