"""Landing footprint of a random drop ensemble, in-process or on Dask (stochastic.footprint).

    parachute-glide footprint --n-samples 100000 --seed 1 --out results/footprint
    parachute-glide footprint --n-samples 1000000 --seed 1 --scheduler local:2 --streaming
    parachute-glide footprint --n-samples 100000000 --seed 1 --scheduler tcp://scheduler-host:8786 --streaming \\
        --theta0-deg 0 10 --omega 0.4817 --cnalpha-normal 0.552 0.03
    parachute-glide footprint --n-samples 100000 --seed 1 --controller guidance --compare
    parachute-glide footprint --n-samples 100000 --seed 1 --controller ParachuteGlide-v0   # its shipped policy

--controller steers every drop (stochastic.steered): ``none`` (the default), ``guidance``,
``planner`` (agents.planner.OraclePlanner, an oracle: it reads the true state and wind), ``predictor``
(agents.predictor.PredictorCorrector), or a policy folder; misses are measured from --target X Y (default: the nominal drift
point, the centre of the region a steered parachute can reach) and printed as CEP50, CEP90 and the
99th percentile with 95 % order-statistic intervals. --compare also flies the same drops
uncontrolled and writes OUT.compare.png: both footprints about the target with their CEP circles,
and the steered CEP90 with its interval against the number of drops.

Writes OUT.npz (landings unless --streaming, counts, histogram, summary, chunk metadata), OUT.png
(the ground density, CEP circles and 1-2-3 sigma ellipses) and OUT.csv (the summary: counts by
outcome, mean, covariance, CEP50/90, ellipses); the suffixes are appended to OUT (``--out run.a``
writes run.a.npz, ...). They are written under temporary names and renamed into place at the end,
the summary OUT.csv last (an older OUT.csv is removed first): an OUT.csv stands beside a complete
set of its run, and an interrupted run leaves the previous outputs as they were. An --out any of
whose files cannot be written (an existing folder OUT.npz, a folder that takes no file) is refused
before the computation, and so are settings that would ask for more than the bounds of
parachute_env.simulate (MAX_STEPS steps per descent; a histogram, or the landings without
--streaming, over MAX_ARRAY_BYTES).

--scheduler: ``none`` (this process, the default), ``local:K`` (a LocalCluster of K single-threaded
worker processes started here), or the address of a running Dask scheduler, whose workers must
have this package importable.

Per-drop uncertainty of the uncontrolled drops (stochastic.footprint.FootprintInputs):
--param-range FIELD LO HI (repeatable) draws a GlideParams field per drop, uniform on [LO, HI]
(CNalpha, CT0, CTalpha, alpha0, i, k, R1, R2; LO == HI: that value); --turbulence-sigma SU SV SW
with --turbulence-length LU LV LW (V0*, L), or --turbulence-low-altitude HEIGHT W20 (the handbook's
low-altitude model at HEIGHT L, W20 in V0* or light | moderate | severe = 15 | 30 | 45 kt), fly
every drop in its own seeded Dryden gusts (--gust-spacing, default 0.5 L):

    parachute-glide footprint --n-samples 100000 --seed 1 --turbulence-low-altitude 30 moderate \
        --param-range CT0 0.63 0.77 --param-range CNalpha 0.5 0.6
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from pathlib import Path

from parachute_env._outputs import OutputSet, writable_or_error
from parachute_env import GlideParams
from parachute_env.simulate import MAX_STEPS, default_max_time
from parachute_env.validate import finite_real, whole_number
from parachute_env.wind import MAX_PHASE
from parachute_glide._args import add_alias
from stochastic.beta import BetaLaw
from stochastic.footprint.ensemble import check_memory
from stochastic.footprint import (Fixed, FootprintInputs, Normal, Uniform, check_params_ranges, check_turbulence,
                                  landing_footprint, local_cluster, plot_footprint, plot_steered)

#: The --controller values stochastic builds itself; the others come from agents (registered when it is imported).
BUILT_IN = ("none", "guidance")


def _dist(fixed, uniform=None, normal=None):
    if normal is not None:
        return Normal(*normal)
    if uniform is not None:
        return Uniform(*uniform)
    return Fixed(fixed)


def param_ranges(a: argparse.Namespace) -> dict | None:
    """The --param-range FIELD LO HI flags as {field: (lo, hi)} (None without any); ValueError naming
    the flag for a repeated field or a bound that is not a number."""
    if not a.param_range:
        return None
    out = {}
    for field, lo, hi in a.param_range:
        if field in out:
            raise ValueError(f"--param-range {field} is given twice")
        try:
            out[field] = (float(lo), float(hi))
        except ValueError:
            raise ValueError(f"--param-range {field} LO HI needs two numbers, got {lo!r} {hi!r}") from None
    return out


def turbulence_spec(a: argparse.Namespace) -> dict | None:
    """The turbulence flags as FootprintInputs.turbulence takes them (None without any)."""
    if a.turbulence_low_altitude is not None:
        height, w20 = a.turbulence_low_altitude
        try:
            w20 = float(w20)
        except ValueError:
            pass  # a name: light | moderate | severe (checked by check_turbulence)
        try:
            height = float(height)
        except ValueError:
            raise ValueError(f"--turbulence-low-altitude HEIGHT W20 needs a number HEIGHT, got {height!r}") from None
        return {"height": height, "w20": w20}
    if a.turbulence_sigma is None and a.turbulence_length is None:
        return None
    if a.turbulence_sigma is None or a.turbulence_length is None:
        raise ValueError("--turbulence-sigma and --turbulence-length go together (or use --turbulence-low-altitude)")
    return {"sigma": tuple(a.turbulence_sigma), "length": tuple(a.turbulence_length)}


def build_inputs(a: argparse.Namespace) -> FootprintInputs:
    lo, hi = (math.radians(v) for v in a.theta0_deg)
    theta0 = BetaLaw(a.theta0_beta[0], a.theta0_beta[1], lo, hi) if lo != hi else Fixed(lo)
    return FootprintInputs(theta0=theta0, x0=_dist(0.0, a.x0_uniform, a.x0_normal),
                           y0=_dist(0.0, a.y0_uniform, a.y0_normal),
                           wind_mean=_dist(a.wind_mean, a.wind_mean_uniform),
                           wind_amplitude=_dist(a.amplitude, a.amplitude_uniform),
                           wind_omega=_dist(a.omega, a.omega_uniform), wind_phase=_dist(a.phase, a.phase_uniform),
                           CNalpha=_dist(a.cnalpha, a.cnalpha_uniform, a.cnalpha_normal), z_ground=a.z_ground,
                           dt=a.dt, max_time=a.max_time, params_ranges=param_ranges(a),
                           turbulence=turbulence_spec(a), gust_spacing=a.gust_spacing)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="parachute-glide footprint", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--n-samples", type=int, help="drops (required)")
    add_alias(p, "--samples", "--n-samples", dest="n_samples", type=int)
    p.add_argument("--seed", type=int, required=True)
    p.add_argument("--scheduler", default="none", help="none | local:K | ADDRESS (default none)")
    p.add_argument("--chunk-size", type=int, default=50_000)
    p.add_argument("--streaming", action="store_true", help="histogram + moments per chunk, no per-drop arrays")
    p.add_argument("--bins", type=int, default=200)
    p.add_argument("--extent", type=float, nargs=4, metavar=("XLO", "XHI", "YLO", "YHI"))
    p.add_argument("--theta0-deg", type=float, nargs=2, default=(0.0, 10.0), metavar=("LO", "HI"),
                   help="theta0 ~ BetaLaw(a, b, LO, HI) in degrees (LO == HI: fixed); default 0 10")
    p.add_argument("--theta0-beta", type=float, nargs=2, default=(2.0, 2.0), metavar=("A", "B"))
    for name in ("x0", "y0"):
        law = p.add_mutually_exclusive_group()  # one law per input: two would leave one unused
        law.add_argument(f"--{name}-uniform", type=float, nargs=2, metavar=("LO", "HI"))
        law.add_argument(f"--{name}-normal", type=float, nargs=2, metavar=("MEAN", "STD"))
    p.add_argument("--wind-mean", type=float, default=1.0)
    p.add_argument("--wind-mean-uniform", type=float, nargs=2, metavar=("LO", "HI"))
    p.add_argument("--amplitude", type=float, default=0.1)
    p.add_argument("--amplitude-uniform", type=float, nargs=2, metavar=("LO", "HI"))
    p.add_argument("--omega", type=float, default=0.1, help="Omega_z of the altitude-periodic wind")
    p.add_argument("--omega-uniform", type=float, nargs=2, metavar=("LO", "HI"))
    p.add_argument("--phase", type=float, default=0.0)
    p.add_argument("--phase-uniform", type=float, nargs=2, metavar=("LO", "HI"))
    p.add_argument("--cnalpha", type=float, default=0.552)
    law = p.add_mutually_exclusive_group()
    law.add_argument("--cnalpha-uniform", type=float, nargs=2, metavar=("LO", "HI"))
    law.add_argument("--cnalpha-normal", type=float, nargs=2, metavar=("MEAN", "STD"))
    p.add_argument("--param-range", nargs=3, action="append", metavar=("FIELD", "LO", "HI"),
                   help="draw GlideParams field FIELD per drop, uniform on [LO, HI] (repeatable)")
    turb = p.add_mutually_exclusive_group()
    turb.add_argument("--turbulence-sigma", type=float, nargs=3, metavar=("SU", "SV", "SW"),
                      help="Dryden intensities (V0*), with --turbulence-length")
    turb.add_argument("--turbulence-low-altitude", nargs=2, metavar=("HEIGHT", "W20"),
                      help="the handbook's low-altitude Dryden model at HEIGHT (L) for the 20-ft wind W20 "
                           "(V0*, or light | moderate | severe)")
    p.add_argument("--turbulence-length", type=float, nargs=3, metavar=("LU", "LV", "LW"),
                   help="Dryden scale lengths (L), with --turbulence-sigma")
    p.add_argument("--gust-spacing", type=float, default=0.5, help="node spacing of the gust tables (L)")
    p.add_argument("--z-ground", type=float, default=60.0)
    p.add_argument("--dt", type=float, default=0.05)
    p.add_argument("--max-time", type=float)
    p.add_argument("--controller", default="none",
                   metavar="NAME_OR_FOLDER",
                   help="none | guidance | planner | predictor | POLICY_FOLDER: what steers every drop (default none)")
    p.add_argument("--target", type=float, nargs=2, metavar=("X", "Y"),
                   help="the point misses are measured from (default: the nominal drift point)")
    p.add_argument("--allow-config-mismatch", action="store_true",
                   help="fly a policy trained on another task than the inputs imply")
    p.add_argument("--compare", action="store_true",
                   help="with --controller: also fly the drops uncontrolled and write OUT.compare.png")
    p.add_argument("--out", default="footprint", help="output stem: OUT.npz, OUT.csv, OUT.png")
    p.add_argument("--no-progress", action="store_true")
    return p


def parse(argv=None) -> argparse.Namespace:
    p = build_parser()
    a = p.parse_args(argv)
    if a.n_samples is None:
        p.error("the following arguments are required: --n-samples")
    # Bad values are argparse errors naming the option, before any computation.
    try:
        whole_number("--n-samples", a.n_samples, 1)
        whole_number("--chunk-size", a.chunk_size, 1)
        whole_number("--bins", a.bins, 1)
        check_memory(a.n_samples, a.bins, a.bins, a.streaming, names=("--n-samples", "--bins"))
        check_flags(a)
        inputs = build_inputs(a)
        if a.controller != "none" and (a.param_range or inputs.turbulence is not None):
            raise ValueError(f"--param-range and the turbulence flags are for uncontrolled drops (--controller none), "
                             f"got --controller {a.controller}")
        if a.controller != "none":
            if a.controller not in BUILT_IN:
                import agents  # noqa: F401  (registers "planner", "predictor" and policy folders with stochastic)
            from stochastic.steered import check_controller

            check_controller(a.controller, inputs, a.allow_config_mismatch)
    except ValueError as exc:
        p.error(str(exc))
    if a.compare and a.controller == "none":
        p.error("--compare needs --controller")
    if a.compare and a.streaming:
        p.error("--compare plots the drops themselves: leave out --streaming")
    paths = output_paths(a.out)
    if not a.compare:
        del paths["compare"]
    for target in paths.values():  # every file of the run, not only the summary
        writable_or_error(p, "--out", target)
    return a


def scheduler_workers(scheduler: str) -> int | None:
    """K of ``--scheduler local:K`` (None for ``none`` or an address); ValueError naming the flag."""
    if not scheduler.startswith("local:"):
        return None
    k = scheduler.split(":", 1)[1]
    if not (k.isdigit() and int(k) >= 1):
        raise ValueError(f"--scheduler local:K needs a whole number K >= 1, got {scheduler!r}")
    return int(k)


def check_flags(a: argparse.Namespace) -> None:
    """The checks of the settings every drop shares, naming the flag (ValueError): the extent, the
    wind phase, the step, the time limit, the ground level and the scheduler. FootprintInputs and
    landing_footprint check the same, by their own names."""
    if a.extent is not None:
        lo_x, hi_x, lo_y, hi_y = (finite_real("--extent", v) for v in a.extent)
        if not (lo_x < hi_x and lo_y < hi_y):
            raise ValueError(f"--extent XLO XHI YLO YHI needs XLO < XHI and YLO < YHI, got {' '.join(map(str, a.extent))}")
    for flag, values in (("--phase", [a.phase]), ("--phase-uniform", a.phase_uniform or [])):
        for v in values:
            if abs(finite_real(flag, v)) > MAX_PHASE:
                raise ValueError(f"{flag} must lie within +/- MAX_PHASE = {MAX_PHASE:g} rad (reduce it modulo 2 pi), "
                                 f"got {v}")
    dt = finite_real("--dt", a.dt, positive=True)
    z_ground = finite_real("--z-ground", a.z_ground)
    if a.max_time is not None:
        max_time, flag, note = finite_real("--max-time", a.max_time, positive=True), "--max-time", ""
    else:
        params = GlideParams()
        if not z_ground > params.e:
            raise ValueError(f"--z-ground must lie below every start (> e = {params.e}), got {z_ground}")
        max_time = default_max_time(0.0, z_ground, params)
        flag, note = "--z-ground", f": its default --max-time {max_time:g} follows --z-ground"
    if not max_time / dt <= MAX_STEPS:
        raise ValueError(f"{flag} {a.max_time if a.max_time is not None else z_ground:g} with --dt {dt:g}: "
                         f"{max_time / dt:.3g} steps per descent, more than MAX_STEPS = {MAX_STEPS:.0e}{note}; "
                         "raise --dt or lower " + ("--max-time" if a.max_time is not None else "--z-ground (or give --max-time)"))
    scheduler_workers(a.scheduler)
    nominal = GlideParams(CNalpha=finite_real("--cnalpha", a.cnalpha))
    check_params_ranges(param_ranges(a), nominal, "--param-range")
    flag = "--turbulence-low-altitude" if a.turbulence_low_altitude is not None else "--turbulence-sigma/--turbulence-length"
    check_turbulence(turbulence_spec(a), flag)
    finite_real("--gust-spacing", a.gust_spacing, positive=True)


def output_paths(out) -> dict:
    """The files of output stem ``out``: its name with .npz, .png, .csv appended (not substituted, so
    that stems differing only after a dot do not share files)."""
    paths = {ext: Path(f"{out}.{ext}") for ext in ("npz", "png", "csv")}
    paths["compare"] = Path(f"{out}.compare.png")
    return paths


def write_outputs(fp, out, free=None) -> dict:
    """OUT.npz, OUT.png (and OUT.compare.png with the uncontrolled ensemble ``free``), then the
    summary OUT.csv, each appearing whole (parachute_env._outputs)."""
    paths = output_paths(out)
    with OutputSet() as outputs:
        fp.save_npz(outputs.path(paths["npz"]))
        plot_footprint(fp).savefig(outputs.path(paths["png"]), dpi=120)
        if free is not None:
            plot_steered(free, fp).savefig(outputs.path(paths["compare"]), dpi=120)
        write_csv(fp, outputs.path(paths["csv"], summary=True))
        outputs.commit()
    return paths


def _client(scheduler: str):
    """(client, cluster) for --scheduler; (None, None) for in-process."""
    if scheduler == "none":
        return None, None
    from distributed import Client

    k = scheduler_workers(scheduler)
    if k is not None:
        cluster, client = local_cluster(k)  # the workers' numba pools share the cores
        return client, cluster
    return Client(scheduler), None


def _progress(total: int, enabled: bool):
    if not enabled:
        return None, None
    try:
        from tqdm import tqdm
    except ImportError:
        def report(done, n):
            print(f"\r{done}/{n} drops", end="", file=sys.stderr, flush=True)
        return report, None
    bar = tqdm(total=total, unit="drop", unit_scale=True)
    last = [0]

    def report(done, n):
        bar.update(done - last[0])
        last[0] = done
    return report, bar


def write_csv(fp, path: Path) -> None:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["key", "value"])
        w.writerow(["n_samples", fp.n_samples])
        w.writerow(["seed", fp.seed])
        w.writerow(["chunks", fp.n_chunks])
        w.writerow(["wall_s", f"{fp.wall_s:.3f}"])
        for k, v in fp.counts.items():
            w.writerow([k, v])
        w.writerow(["hist_outside", fp.hist_outside])
        w.writerow(["controller", fp.controller])
        w.writerow(["params_ranges", fp.inputs.ranges or "none"])
        w.writerow(["turbulence", fp.inputs.turbulence or "none"])
        for k, v in fp.summary.to_dict().items():
            w.writerow([k, v])
        if fp.miss is not None:
            for k, v in fp.miss.to_dict().items():
                w.writerow([k, v])


def run(argv=None):
    """The command; returns the footprint (stochastic.footprint.Footprint)."""
    a = parse(argv)
    inputs = build_inputs(a)
    extent = None if a.extent is None else ((a.extent[0], a.extent[1]), (a.extent[2], a.extent[3]))
    client, cluster = _client(a.scheduler)
    progress, bar = _progress(a.n_samples, not a.no_progress)
    try:
        steer = dict(controller=None if a.controller == "none" else a.controller, target=a.target,
                     allow_config_mismatch=a.allow_config_mismatch)
        fp = landing_footprint(a.n_samples, seed=a.seed, client=client, chunk_size=a.chunk_size, inputs=inputs,
                               streaming=a.streaming, bins=a.bins, extent=extent, progress=progress, **steer)
        free = None
        if a.compare:
            free = landing_footprint(a.n_samples, seed=a.seed, client=client, chunk_size=a.chunk_size, inputs=inputs,
                                     bins=a.bins, extent=extent, target=fp.target)
    finally:
        if bar is not None:
            bar.close()
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    paths = write_outputs(fp, a.out, free)
    s = fp.summary
    print(f"{fp.n_samples} drops in {fp.wall_s:.1f} s ({fp.n_samples / fp.wall_s:.0f}/s): {fp.counts}")
    print(f"mean ({s.mean[0]:.4f}, {s.mean[1]:.4f})  std ({s.std[0]:.4f}, {s.std[1]:.4f})  "
          f"CEP50 {s.cep50:.4f}  CEP90 {s.cep90:.4f}  (+/- {s.cep_resolution:.2g})")
    if fp.miss is not None:
        m = fp.miss
        print(f"controller {fp.controller}: misses from the target ({m.target[0]:.3f}, {m.target[1]:.3f}) of the "
              f"{m.n_landed} landed drops, {100 * m.confidence:.0f} % order-statistic intervals"
              + (f", histogram resolution {m.resolution:.2g}" if m.resolution else "") + ":")
        for name, label in (("cep50", "CEP50"), ("cep90", "CEP90"), ("p99", "99th percentile")):
            lo, hi = getattr(m, f"{name}_ci")
            print(f"  {label:>15}: {getattr(m, name):.4f} L  [{lo:.4f}, {hi:.4f}]")
    print(f"wrote {paths['npz']}, .png, .csv" + (", .compare.png" if free is not None else ""))
    return fp


def main(argv=None) -> int:
    run(argv)
    return 0
