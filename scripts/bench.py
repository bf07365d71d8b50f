"""Throughput of the batch integrator and of the environments, each against a baseline run beside it.

    python scripts/bench.py                 # everything: descents at N = 10^5, memory at N = 10^6, envs
    python scripts/bench.py --n 20000 --memory-n 0
    python scripts/bench.py --only env      # the environments alone

The workload (issue 2): theta0 = 10 deg * s, s ~ Beta(3, 3) (the paper's a = b = 2), Eq. 22
starts, ground at z1 = 60, dt = 0.05, altitude-periodic wind at Omega_z = 0.4817. Printed:
descents per second for

* ``descend`` (numba backend) over the batch,
* (a) ``scipy.integrate.solve_ivp`` (RK45 with a terminal ground event) looping over a subset of
  the trajectories, at tolerances chosen to match the RK4 landing accuracy (both are printed
  against a DOP853 reference at rtol = atol = 1e-12),
* (b) the plain numpy-vectorised RK4 over the same batch (``descend(..., backend="numpy")``),

the ratios, and the peak memory of ``descend`` at ``--memory-n`` (measured in a fresh process).

The uncertain world (``--only uncertain``), each beside its baseline in the same run, the two
timed alternately (best of ``--repeats``): ``descend`` with the Turbulent preset's Dryden
turbulence (gust tables built beforehand, and with their building counted) against ``descend``
without; the vector env on ``ParachuteGlideField-v0`` against ``ParachuteGlide-v0`` (env-steps per
second, ``--field-vec-n`` parachutes, resets included); the single env's step on both. With
``--field-breakdown``, the vector env also on the Field preset with its parts taken away one after
another (probes and per-episode winds, hidden parameters, sensors, actuator, turbulence).

Environments: the time of one ``ParachuteGlide-v0`` step (``gym.make``, zero action, resets
included) against Gymnasium's own ``CartPole-v1`` in the same run, and the env-steps per second of
the native vector env with ``--vec-n`` (4096) parachutes against the single env.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp

from parachute_env import GlideParams
from parachute_env.dynamics import initial_state, state_derivative
from parachute_env.simulate import descend
from parachute_env.wind import AltitudePeriodicWind

Z_GROUND = 60.0
DT = 0.05


def workload(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return initial_state(np.deg2rad(10.0) * rng.beta(3.0, 3.0, n), GlideParams())


def ivp_landing(x0, params, wind, rtol, atol):
    def ground(t, y):
        return y[5] - Z_GROUND
    ground.terminal = True
    sol = solve_ivp(lambda t, y: state_derivative(t, y, params, wind), (0.0, 1e3), x0, method="RK45" if rtol > 1e-10
                    else "DOP853", rtol=rtol, atol=atol, events=ground)
    return sol.y_events[0][0]


def memory_probe(n: int, seed: int) -> dict:
    """Peak memory of one descend() call, in this (fresh) process."""
    import resource
    import tracemalloc

    params, wind = GlideParams(), AltitudePeriodicWind(omega=0.4817)
    descend(workload(10, seed), params, wind)  # compile / load the kernel before measuring
    x0 = workload(n, seed)
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    tracemalloc.start()
    t = time.perf_counter()
    r = descend(x0, params, wind, z_ground=Z_GROUND, dt=DT)
    elapsed = time.perf_counter() - t
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return {"n": n, "seconds": elapsed, "descents_per_s": n / elapsed, "n_failed": r.n_failed,
            "tracemalloc_peak_MiB": peak / 2**20, "input_MiB": x0.nbytes / 2**20,
            "max_rss_MiB": rss1 / 1024, "rss_growth_MiB": (rss1 - rss0) / 1024}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=100_000, help="batch size for descend and the numpy baseline")
    ap.add_argument("--numpy-n", type=int, default=None, help="batch for the numpy baseline (default: --n)")
    ap.add_argument("--ivp-n", type=int, default=20, help="trajectories for the solve_ivp loop")
    ap.add_argument("--ivp-rtol", type=float, default=1e-8)
    ap.add_argument("--ivp-atol", type=float, default=1e-10)
    ap.add_argument("--memory-n", type=int, default=1_000_000, help="0 skips the memory probe")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", type=str, default=None, help="write the figures to this file")
    ap.add_argument("--only", choices=["descend", "env", "uncertain"], default=None,
                    help="run one part of the benchmark")
    ap.add_argument("--turbulence-n", type=int, default=20_000, help="batch for descend with and without turbulence")
    ap.add_argument("--field-vec-n", type=int, default=512, help="parachutes in the Field-vs-v0 vector env runs")
    ap.add_argument("--field-breakdown", action="store_true",
                    help="also time the Field preset's vector env with its parts taken away one after another")
    ap.add_argument("--repeats", type=int, default=3, help="alternating timings per side (best kept)")
    ap.add_argument("--env-steps", type=int, default=20_000, help="single-env steps timed")
    ap.add_argument("--vec-n", type=int, default=4096, help="parachutes in the vector env")
    ap.add_argument("--vec-steps", type=int, default=300, help="vector-env steps timed")
    ap.add_argument("--_memory-probe", type=int, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args._memory_probe is not None:
        print(json.dumps(memory_probe(args._memory_probe, args.seed)))
        return {}

    import numba

    out: dict = {"threads": numba.get_num_threads()}
    if args.only in (None, "descend"):
        out.update(bench_descend(args))
    if args.only in (None, "env"):
        out["env"] = bench_env(args)
    if args.only in (None, "uncertain"):
        out["uncertain"] = bench_uncertain(args)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=2)
    return out


def time_steps(env, action, n: int, seed: int) -> float:
    """Seconds per step over n steps of a single env, resets included."""
    env.reset(seed=seed)
    t = time.perf_counter()
    for _ in range(n):
        _, _, term, trunc, _ = env.step(action)
        if term or trunc:
            env.reset()
    return (time.perf_counter() - t) / n


def bench_env(args) -> dict:
    import gymnasium as gym

    import parachute_env  # noqa: F401  (registers ParachuteGlide-v0)

    out: dict = {}
    glide = gym.make("ParachuteGlide-v0")
    zero = np.zeros(2, dtype=np.float32)
    time_steps(glide, zero, 200, args.seed)  # compile / load the kernels
    cart = gym.make("CartPole-v1")
    out["cartpole_step_us"] = 1e6 * time_steps(cart, 0, args.env_steps, args.seed)
    out["glide_step_us"] = 1e6 * time_steps(glide, zero, args.env_steps, args.seed)
    out["glide_over_cartpole"] = out["glide_step_us"] / out["cartpole_step_us"]
    print(f"single env step: ParachuteGlide-v0 {out['glide_step_us']:.1f} us, CartPole-v1 "
          f"{out['cartpole_step_us']:.1f} us  -> {out['glide_over_cartpole']:.2f}x CartPole "
          f"(each step: {int(round(0.5 / 0.05))} RK4 steps of the 11-state model)")

    envs = gym.make_vec("ParachuteGlide-v0", num_envs=args.vec_n, vectorization_mode="vector_entry_point")
    actions = np.zeros((args.vec_n, 2), dtype=np.float32)
    envs.reset(seed=args.seed)
    for _ in range(5):
        envs.step(actions)
    t = time.perf_counter()
    for _ in range(args.vec_steps):
        envs.step(actions)
    elapsed = time.perf_counter() - t
    out["vec_n"] = args.vec_n
    out["vec_env_steps_per_s"] = args.vec_n * args.vec_steps / elapsed
    out["single_env_steps_per_s"] = 1e6 / out["glide_step_us"]
    out["vec_over_single"] = out["vec_env_steps_per_s"] / out["single_env_steps_per_s"]
    print(f"vector env, {args.vec_n} parachutes: {out['vec_env_steps_per_s']:.0f} env-steps/s against "
          f"{out['single_env_steps_per_s']:.0f} for the single env -> {out['vec_over_single']:.1f}x")
    return out


def _best_alternating(runs: dict, repeats: int) -> dict:
    """Each callable's best time over ``repeats`` rounds, the callables run in turn in every round."""
    best = {k: float("inf") for k in runs}
    for _ in range(repeats):
        for k, f in runs.items():
            t = time.perf_counter()
            f()
            best[k] = min(best[k], time.perf_counter() - t)
    return best


#: ``--field-breakdown``: the Field preset with its parts taken away one after another (each entry
#: takes away what the one before it did, and one part more): where its env-steps go.
_FIXED_WIND = {"target_reachable": False, "wind_omega_range": None, "wind_amplitude_range": None,
               "wind_phase_range": None, "wind_direction_range": None, "wind_forecast_error": None}
_TAKEN_AWAY = (("Field, no probes, one wind", _FIXED_WIND), ("... and no hidden parameters", {"params_ranges": None}),
               ("... and no sensor noise", {"sensor_noise": None, "wind_columns": "true"}),
               ("... and no actuator", {"actuator": None}), ("... and no turbulence (v0)", {"turbulence": None}))
FIELD_BREAKDOWN: dict = {}
_taken: dict = {}
for _name, _part in _TAKEN_AWAY:
    _taken = FIELD_BREAKDOWN[_name] = {**_taken, **_part}


def bench_uncertain(args) -> dict:
    import gymnasium as gym

    import parachute_env  # noqa: F401  (registers the ids)
    from parachute_env.envs.presets import TURBULENCE
    from parachute_env.simulate import default_max_time
    from parachute_env.turbulence import Dryden

    out: dict = {}
    params, wind = GlideParams(), AltitudePeriodicWind()
    n = args.turbulence_n
    x0 = workload(n, args.seed)
    dryden = Dryden(**TURBULENCE)
    duration = default_max_time(x0[:, 5], Z_GROUND, params)
    seeds = np.random.SeedSequence(args.seed).spawn(n)
    table = dryden.gust_table(duration, seeds)
    descend(x0[:64], params, wind, gusts=table.rows(slice(0, 64)))  # compile outside the timing
    descend(x0[:64], params, wind)
    t = _best_alternating({
        "calm": lambda: descend(x0, params, wind),
        "gusts": lambda: descend(x0, params, wind, gusts=table),
        "table": lambda: dryden.gust_table(duration, seeds),
    }, args.repeats)
    out["descend_per_s"] = n / t["calm"]
    out["descend_turbulent_per_s"] = n / t["gusts"]
    out["descend_turbulent_with_tables_per_s"] = n / (t["gusts"] + t["table"])
    out["descend_turbulent_ratio"] = out["descend_turbulent_per_s"] / out["descend_per_s"]
    out["descend_turbulent_with_tables_ratio"] = out["descend_turbulent_with_tables_per_s"] / out["descend_per_s"]
    print(f"descend N={n}: {out['descend_per_s']:.0f} descents/s without turbulence, "
          f"{out['descend_turbulent_per_s']:.0f} with (gust tables built beforehand) -> "
          f"{out['descend_turbulent_ratio']:.2f}; building the tables too "
          f"{out['descend_turbulent_with_tables_per_s']:.0f} -> {out['descend_turbulent_with_tables_ratio']:.2f}")

    m = args.field_vec_n
    # The Field preset as shipped, and without its per-reset target probes (target_reachable off:
    # targets in the disc about the wind drift point, as ParachuteGlide-v0's), and the Gusty
    # preset, whose resets probe too (in numpy).
    kinds = {"ParachuteGlide-v0": ("ParachuteGlide-v0", {}), "ParachuteGlideField-v0": ("ParachuteGlideField-v0", {}),
             "Field, no probes": ("ParachuteGlideField-v0", {"target_reachable": False}),
             "ParachuteGlideGusty-v0": ("ParachuteGlideGusty-v0", {})}
    base = dict(kinds)
    if args.field_breakdown:
        kinds.update({k: ("ParachuteGlideField-v0", c) for k, c in FIELD_BREAKDOWN.items()})
    vecs = {k: gym.make_vec(e, num_envs=m, vectorization_mode="vector_entry_point", config=c)
            for k, (e, c) in kinds.items()}
    zeros = np.zeros((m, 2), dtype=np.float32)
    for e, v in vecs.items():
        v.reset(seed=args.seed)
        for _ in range(20):
            v.step(zeros)
    t = _best_alternating({e: (lambda v=v: [v.step(zeros) for _ in range(args.vec_steps)]) for e, v in vecs.items()},
                          args.repeats)
    rates = {k: m * args.vec_steps / t[k] for k in vecs}
    v0 = rates["ParachuteGlide-v0"]
    out.update(vec_n=m, vec_env_steps_per_s=rates, vec_field_ratio=rates["ParachuteGlideField-v0"] / v0)
    print(f"vector env, {m} parachutes (resets included), env-steps/s and ratio to ParachuteGlide-v0: " +
          ", ".join(f"{k} {r:.0f} ({r / v0:.2f})" for k, r in rates.items()))

    singles = {k: gym.make(e, config=c) for k, (e, c) in base.items()}
    zero = np.zeros(2, dtype=np.float32)
    for e, env in singles.items():
        time_steps(env, zero, 200, args.seed)
    k = max(args.env_steps // args.repeats, 1000)
    t = _best_alternating({e: (lambda env=env: time_steps(env, zero, k, args.seed)) for e, env in singles.items()},
                          args.repeats)
    us = {e: 1e6 * t[e] / k for e in singles}
    s0 = us["ParachuteGlide-v0"]
    out.update(single_step_us=us, single_field_ratio=us["ParachuteGlideField-v0"] / s0)
    print("single env step (resets included), us and ratio to ParachuteGlide-v0: " +
          ", ".join(f"{e} {u:.1f} ({u / s0:.2f}x)" for e, u in us.items()))
    return out


def bench_descend(args) -> dict:
    params, wind = GlideParams(), AltitudePeriodicWind(omega=0.4817)
    x0 = workload(args.n, args.seed)
    out: dict = {"n": args.n, "dt": DT}
    descend(x0[:10], params, wind)  # compile (or load the cached kernel) outside the timing

    t = time.perf_counter()
    fast = descend(x0, params, wind, z_ground=Z_GROUND, dt=DT)
    out["numba_s"] = time.perf_counter() - t
    out["numba_per_s"] = args.n / out["numba_s"]
    print(f"descend (numba)                N={args.n:>8}: {out['numba_s']:8.2f} s  "
          f"{out['numba_per_s']:10.0f} descents/s  failed={fast.n_failed}")

    n_np = args.numpy_n or args.n
    t = time.perf_counter()
    slow = descend(x0[:n_np], params, wind, z_ground=Z_GROUND, dt=DT, backend="numpy")
    out["numpy_s"] = time.perf_counter() - t
    out["numpy_per_s"] = n_np / out["numpy_s"]
    out["numpy_max_diff"] = float(np.max(np.abs(slow.x_land - fast.x_land[:n_np])))
    print(f"(b) numpy-vectorised RK4        N={n_np:>8}: {out['numpy_s']:8.2f} s  "
          f"{out['numpy_per_s']:10.0f} descents/s  (max |difference| {out['numpy_max_diff']:.1e})")

    sub = x0[: args.ivp_n]
    t = time.perf_counter()
    ivp = np.array([ivp_landing(x, params, wind, args.ivp_rtol, args.ivp_atol) for x in sub])
    out["ivp_s"] = time.perf_counter() - t
    out["ivp_per_s"] = args.ivp_n / out["ivp_s"]
    ref = np.array([ivp_landing(x, params, wind, 1e-12, 1e-12) for x in sub])
    out["ivp_landing_error"] = float(np.max(np.abs(ivp - ref)))
    out["rk4_landing_error"] = float(np.max(np.abs(fast.x_land[: args.ivp_n] - ref)))
    print(f"(a) solve_ivp RK45 loop         N={args.ivp_n:>8}: {out['ivp_s']:8.2f} s  "
          f"{out['ivp_per_s']:10.1f} descents/s  (rtol={args.ivp_rtol:g}, atol={args.ivp_atol:g})")
    print(f"    landing-state error against DOP853 at 1e-12: RK4 dt={DT} {out['rk4_landing_error']:.1e}, "
          f"solve_ivp {out['ivp_landing_error']:.1e}")

    out["speedup_vs_ivp"] = out["numba_per_s"] / out["ivp_per_s"]
    out["speedup_vs_numpy"] = out["numba_per_s"] / out["numpy_per_s"]
    print(f"speed-up: {out['speedup_vs_ivp']:.0f}x solve_ivp loop, {out['speedup_vs_numpy']:.1f}x numpy RK4")

    if args.memory_n:
        res = subprocess.run([sys.executable, __file__, "--_memory-probe", str(args.memory_n),
                              "--seed", str(args.seed)], capture_output=True, text=True, check=True)
        mem = json.loads(res.stdout.strip().splitlines()[-1])
        out["memory"] = mem
        print(f"memory of descend at N={mem['n']}: tracemalloc peak {mem['tracemalloc_peak_MiB']:.0f} MiB "
              f"(input states {mem['input_MiB']:.0f} MiB), process max RSS {mem['max_rss_MiB']:.0f} MiB; "
              f"{mem['descents_per_s']:.0f} descents/s")
    return out


if __name__ == "__main__":
    main()
