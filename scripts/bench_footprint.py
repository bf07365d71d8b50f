"""Throughput of stochastic.landing_footprint in-process and on Dask, and a streaming run's memory.

    python scripts/bench_footprint.py                       # n = 10^5, chunks of 10^4, streaming 10^6
    python scripts/bench_footprint.py --n 20000 --stream-n 100000 --chunk-size 5000

Workload: the default FootprintInputs (theta0 ~ BetaLaw(2, 2, 0, 10 deg), the paper's wind
1 + 0.1 sin(0.1 z1), C_Nalpha 0.552, dt 0.05, ground at z1 = 60), the same seed and size for every
row. Printed:

* landings/s in this process (the numba kernel's own thread pool over all cores), and on a
  LocalCluster of 1 and of 2 single-threaded worker processes (each worker's numba pool gets
  cores / K threads, so the cluster uses the machine's cores once), with the ratio to in-process;
* the per-chunk overhead: (wall time x workers - time inside the chunk functions) / chunks, i.e.
  what scheduling, pickling and transfer add to each chunk on top of its compute;
* a streaming run of --stream-n landings on the 2-worker cluster: time, the client's peak Python
  heap (tracemalloc) and peak RSS (ru_maxrss; the client process also hosts the scheduler), each
  worker's peak RSS, against the same at --stream-n / 10 (memory must not grow with n);
* the projected time of 10^8 landings on K machines like this one (assumption printed);
* closed loop (``--controllers``, default: none, the guidance baseline and the shipped policy of
  ParachuteGlide-v0): steered landings/s on --steered-n drops in this process and on the 2-worker
  LocalCluster, against the uncontrolled kernel on the same drops (the ratio is the cost of
  steering), and --steered-stream-n steered landings (``--steered-stream-controller``) streamed on
  the 2-worker cluster with their wall time, peak memory and miss quantiles with intervals.

    python scripts/bench_footprint.py --n 0 --stream-n 0 --steered-stream-n 1000000   # closed loop only

* random against fixed inputs (``--inputs-n``, default 5 x 10^4 in chunks of 10^4; 0: none): the
  in-process landings/s of the default inputs and of the same drops with a random wind (amplitude,
  Omega_z and phase uniform, centred on the fixed values) and a random C_Nalpha (normal about
  0.552), and of those random drops flown the former way, a GlideParams and a wind object per
  drop (checked to land on the same bits). The modes alternate for ``--inputs-repeats`` rounds and
  the best round of each counts (the least disturbed by other load); printed with the ratios to
  the fixed inputs, and the time a chunk spends building its inputs (draw, arrays or objects).

    python scripts/bench_footprint.py --n 0 --stream-n 0 --controllers   # random against fixed inputs only

Every Dask row is preceded by a small warm-up run, so the workers' one-time import of the cached
numba kernels is not counted.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import resource
import sys
import time
import tracemalloc
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np

from agents.training import DEFAULT_POLICY
from parachute_env.dynamics import X1, Y1, initial_state
from parachute_env.simulate import descend
from parachute_env.wind import AltitudePeriodicWind
from stochastic.footprint import FootprintInputs, Normal, Uniform, landing_footprint, local_cluster

#: The random laws of the inputs rows: centred on the default inputs' fixed values.
RANDOM_INPUTS = {"wind_amplitude": Uniform(0.05, 0.15), "wind_omega": Uniform(0.05, 0.15),
                 "wind_phase": Uniform(0.0, 2.0 * math.pi), "CNalpha": Normal(0.552, 0.02)}


@dataclasses.dataclass(frozen=True)
class PerDropObjects(FootprintInputs):
    """FootprintInputs flown the former way: a GlideParams and an AltitudePeriodicWind per drop."""

    def descend(self, drawn):
        x0 = initial_state(drawn["theta0"], self.params)
        x0[:, X1] += drawn["x0"]
        x0[:, Y1] += drawn["y0"]
        return descend(x0, *self.objects(drawn), z_ground=self.z_ground, dt=self.dt, max_time=self.resolved_max_time)

    def objects(self, drawn):
        params = [self.params.replace(CNalpha=c) for c in drawn["CNalpha"].tolist()]
        winds = [AltitudePeriodicWind(*v) for v in zip(*(drawn[f].tolist() for f in self.WIND_FIELDS))]
        return params, winds


def _maxrss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: KiB


def _row(name: str, fp, k: int, base_rate: float | None) -> dict:
    rate = fp.n_samples / fp.wall_s
    compute = float(fp.chunk_wall_s.sum())
    overhead = (fp.wall_s * k - compute) / fp.n_chunks
    ratio = "" if base_rate is None else f"  x{rate / base_rate:.2f} vs in-process"
    print(f"{name:<22} {fp.n_samples:>9} drops {fp.wall_s:8.2f} s {rate:10.0f} landings/s{ratio}   "
          f"chunk compute {compute / fp.n_chunks * 1e3:7.1f} ms, overhead {overhead * 1e3:7.1f} ms/chunk")
    return {"rate": rate, "overhead_s": overhead, "compute_s": compute / fp.n_chunks}


def _streaming(client, n: int, chunk: int, seed: int, controller=None) -> dict:
    tracemalloc.start()
    tracemalloc.reset_peak()
    t0 = time.perf_counter()
    fp = landing_footprint(n, seed=seed, client=client, chunk_size=chunk, streaming=True, controller=controller)
    wall = time.perf_counter() - t0
    _, heap_peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    workers = client.run(lambda: __import__("resource").getrusage(__import__("resource").RUSAGE_SELF).ru_maxrss / 1024)
    assert sum(fp.counts.values()) == n
    return {"n": n, "wall": wall, "heap_mib": heap_peak / 2**20, "rss_mib": _maxrss_mib(),
            "worker_rss_mib": sorted(workers.values()), "fp": fp}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--n", type=int, default=100_000)
    p.add_argument("--chunk-size", type=int, default=10_000)
    p.add_argument("--stream-n", type=int, default=1_000_000)
    p.add_argument("--stream-chunk-size", type=int, default=50_000)
    p.add_argument("--seed", type=int, default=2024)
    p.add_argument("--controllers", nargs="*", default=["none", "guidance", str(DEFAULT_POLICY)],
                   help="closed-loop rows: none | guidance | planner | POLICY_FOLDER (nothing: no rows)")
    p.add_argument("--steered-n", type=int, default=20_000)
    p.add_argument("--steered-chunk-size", type=int, default=5_000)
    p.add_argument("--steered-stream-n", type=int, default=0, help="steered landings streamed on 2 workers (0: none)")
    p.add_argument("--steered-stream-controller", default="guidance")
    p.add_argument("--inputs-n", type=int, default=50_000, help="random against fixed inputs rows (0: none)")
    p.add_argument("--inputs-chunk-size", type=int, default=10_000)
    p.add_argument("--inputs-repeats", type=int, default=3)
    a = p.parse_args(argv)
    cores = os.cpu_count() or 1
    print(f"{cores} cores; n = {a.n}, chunk_size = {a.chunk_size}, seed = {a.seed}")

    if a.inputs_n:
        _random_inputs(a)

    steered = _closed_loop(a, cores) if a.controllers or a.steered_stream_n else {}
    if not a.n:
        return None, {}, {}, steered
    landing_footprint(1000, seed=0, chunk_size=1000)  # warm-up: load the cached kernels
    base = _row("in-process", landing_footprint(a.n, seed=a.seed, chunk_size=a.chunk_size), 1, None)
    rows = {}
    stream = {}
    for k in (1, 2):
        cluster, client = local_cluster(k, cores)
        try:
            landing_footprint(200 * k, seed=0, chunk_size=200, client=client)  # warm-up on every worker
            fp = landing_footprint(a.n, seed=a.seed, chunk_size=a.chunk_size, client=client)
            rows[k] = _row(f"LocalCluster {k} worker{'s' if k > 1 else ''}", fp, k, base["rate"])
            if k == 2 and a.stream_n > 0:
                for n in (a.stream_n // 10, a.stream_n):
                    stream[n] = _streaming(client, n, a.stream_chunk_size, a.seed)
        finally:
            client.close()
            cluster.close()

    if stream:
        print(f"\nstreaming on LocalCluster 2 workers, chunk_size = {a.stream_chunk_size}, 200 x 200 bins:")
        for n, s in stream.items():
            fp = s["fp"]
            print(f"  {n:>9} landings  {s['wall']:8.1f} s  {n / s['wall']:8.0f} landings/s  client heap peak "
                  f"{s['heap_mib']:6.2f} MiB, client RSS peak {s['rss_mib']:6.0f} MiB, worker RSS peaks "
                  f"{', '.join(f'{r:.0f}' for r in s['worker_rss_mib'])} MiB; counts {fp.counts}")
        n_big = max(stream)
        fp = stream[n_big]["fp"]
        print(f"  summary at {n_big}: mean {fp.summary.mean.round(4).tolist()}, std {fp.summary.std.round(4).tolist()},"
              f" CEP50 {fp.summary.cep50:.4f}, CEP90 {fp.summary.cep90:.4f} (+/- {fp.summary.cep_resolution:.1e}),"
              f" outside the extent {fp.hist_outside}")
        rate = n_big / stream[n_big]["wall"]
        n_chunks = -(-10**8 // a.stream_chunk_size)
        print(f"\nprojection for 10^8 landings, chunk_size {a.stream_chunk_size} ({n_chunks} chunks), assuming K "
              f"machines like this one ({cores} cores, 2 workers each) at the measured streaming rate "
              f"{rate:.0f} landings/s each, linear scaling (chunks are independent; the client merges "
              f"{n_chunks} histograms of 320 kB, and the scheduler handles {n_chunks} tasks):")
        for k in (1, 10, 100):
            t = 1e8 / (k * rate)
            print(f"  K = {k:>3}: {t / 3600:7.2f} h  ({t:.0f} s)")
    return base, rows, stream, steered


def _random_inputs(a) -> dict:
    """In-process landings/s of fixed inputs, random inputs (arrays) and random inputs (objects)."""
    modes = {"fixed inputs": FootprintInputs(), "random inputs": FootprintInputs(**RANDOM_INPUTS),
             "random, per-drop objects": PerDropObjects(**RANDOM_INPUTS)}
    kw = dict(seed=a.seed, chunk_size=a.inputs_chunk_size)
    print(f"\nrandom against fixed inputs: {a.inputs_n} drops in chunks of {a.inputs_chunk_size}, in-process, seed "
          f"{a.seed}, best of {a.inputs_repeats} alternating rounds; random: "
          + ", ".join(f"{k} {v}" for k, v in RANDOM_INPUTS.items()))
    for inputs in modes.values():
        landing_footprint(1000, seed=0, chunk_size=1000, inputs=inputs)  # warm-up
    walls: dict[str, list[float]] = {name: [] for name in modes}
    runs = {}
    for _ in range(a.inputs_repeats):
        for name, inputs in modes.items():
            runs[name] = fp = landing_footprint(a.inputs_n, inputs=inputs, **kw)
            walls[name].append(fp.wall_s)
    same = all(np.array_equal(getattr(runs["random inputs"], f), getattr(runs["random, per-drop objects"], f),
                              equal_nan=f != "status") for f in ("x", "y", "status"))
    # What one chunk spends building its inputs for the integrator, outside the integration.
    drawn = modes["random inputs"].draw(a.inputs_chunk_size, np.random.default_rng(0))
    build = {name: (lambda inputs=inputs: (inputs.params_batch(drawn), inputs.wind_batch(drawn)))
             for name, inputs in modes.items()}
    build["random, per-drop objects"] = lambda: modes["random, per-drop objects"].objects(drawn)
    base = min(walls["fixed inputs"])
    out = {}
    for name in modes:
        best = min(walls[name])
        t0 = time.perf_counter()
        build[name]()
        prep = time.perf_counter() - t0
        print(f"  {name:<26} {a.inputs_n / best:9.0f} landings/s (best {best:6.2f} s of "
              f"{', '.join(f'{w:.2f}' for w in walls[name])})  x{base / best:.3f} of fixed   "
              f"inputs built in {prep * 1e3:7.2f} ms per chunk")
        out[name] = {"rate": a.inputs_n / best, "walls": walls[name], "build_s": prep}
    ratio = base / min(walls["random inputs"])
    print(f"  random / fixed landings/s ratio: {ratio:.3f} ({'within' if ratio >= 0.95 else 'NOT within'} 5 %); "
          f"arrays and per-drop objects land on the same bits: {same}")
    return out


def _controller(name: str):
    return None if name == "none" else name


def _closed_loop(a, cores: int) -> dict:
    """Steered landings/s in-process and on 2 workers, and a streamed steered ensemble."""
    out: dict = {"rows": {}, "stream": None}
    print(f"\nclosed loop: {a.steered_n} drops of the default inputs in chunks of {a.steered_chunk_size}, "
          f"seed {a.seed} (the uncontrolled row flies the same drops on descend)")
    kw = dict(seed=a.seed, chunk_size=a.steered_chunk_size)
    for name in a.controllers:
        landing_footprint(200, seed=0, chunk_size=200, controller=_controller(name))  # warm-up
    cluster, client = local_cluster(2, cores)
    try:
        for name in a.controllers:
            landing_footprint(400, seed=0, chunk_size=200, controller=_controller(name), client=client)
        base = {}
        for where, c in (("in-process", None), ("LocalCluster 2 workers", client)):
            for name in a.controllers:
                fp = landing_footprint(a.steered_n, controller=_controller(name), client=c, **kw)
                rate = fp.n_samples / fp.wall_s
                base.setdefault(where, rate)
                label = Path(name).name if name not in ("none", "guidance", "planner") else name
                first = a.controllers[0] if a.controllers[0] != "none" else "uncontrolled"
                print(f"  {where:<22} {label:<18} {fp.wall_s:8.2f} s {rate:9.0f} landings/s  "
                      f"x{rate / base[where]:.3f} of {Path(first).name}   miss CEP90 {fp.miss.cep90:.3f} L, "
                      f"failed {fp.n_failed}")
                out["rows"][(where, name)] = {"rate": rate, "wall_s": fp.wall_s, "cep90": fp.miss.cep90}
        if a.steered_stream_n:
            s = _streaming(client, a.steered_stream_n, a.stream_chunk_size, a.seed,
                           _controller(a.steered_stream_controller))
            m = s["fp"].miss
            print(f"\n  {a.steered_stream_n} landings steered by {a.steered_stream_controller}, streamed on the 2-worker "
                  f"LocalCluster, chunk_size {a.stream_chunk_size}: {s['wall']:.1f} s "
                  f"({a.steered_stream_n / s['wall']:.0f} landings/s), client heap peak {s['heap_mib']:.2f} MiB, client "
                  f"RSS peak {s['rss_mib']:.0f} MiB, worker RSS peaks {', '.join(f'{r:.0f}' for r in s['worker_rss_mib'])} "
                  f"MiB; counts {s['fp'].counts}")
            for nm in ("cep50", "cep90", "p99"):
                lo, hi = getattr(m, f"{nm}_ci")
                print(f"    miss {nm}: {getattr(m, nm):.4f} L [{lo:.4f}, {hi:.4f}] (resolution {m.resolution:.1e})")
            out["stream"] = s
    finally:
        client.close()
        cluster.close()
    return out



if __name__ == "__main__":
    main()
