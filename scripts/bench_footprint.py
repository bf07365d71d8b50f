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
* the projected time of 10^8 landings on K machines like this one (assumption printed).

Every Dask row is preceded by a small warm-up run, so the workers' one-time import of the cached
numba kernels is not counted.
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import time
import tracemalloc
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from stochastic.footprint import landing_footprint, local_cluster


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


def _streaming(client, n: int, chunk: int, seed: int) -> dict:
    tracemalloc.start()
    tracemalloc.reset_peak()
    t0 = time.perf_counter()
    fp = landing_footprint(n, seed=seed, client=client, chunk_size=chunk, streaming=True)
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
    a = p.parse_args(argv)
    cores = os.cpu_count() or 1
    print(f"{cores} cores; n = {a.n}, chunk_size = {a.chunk_size}, seed = {a.seed}")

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
    return base, rows, stream


if __name__ == "__main__":
    main()
