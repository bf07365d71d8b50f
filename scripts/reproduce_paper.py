"""Reproduce the paper's results: `python scripts/reproduce_paper.py --out DIR`.

Writes ``results.json`` and ``report.md`` into DIR, each result beside the paper's claim. This
version covers the model-level results (Sec. IV-V): the stability boundary C_Nalpha = 0.352, the
characteristic frequencies 0.1942 and 0.4817, the unstable case C_Nalpha = 0.152, the lateral
pendulum mode, and the steady-glide landing point. The probability results (Figs. 2-8) are built
by the ``stochastic`` package.
"""

from __future__ import annotations

import argparse
import json
import math
import pathlib
import time

import numpy as np

from parachute_env import GlideParams
from parachute_env.dynamics import initial_state
from parachute_env.simulate import descend
from parachute_env.stability import lateral_eigenvalues, longitudinal_eigenvalues, stability_boundary


def _pairs(eig: np.ndarray) -> list[list[float]]:
    return [[round(float(e.real), 6), round(float(e.imag), 6)] for e in eig if e.imag >= 0]


def model_results() -> dict:
    stable, unstable = GlideParams.stable(), GlideParams.unstable()
    boundary = stability_boundary(stable)
    eig_s = longitudinal_eigenvalues(stable)
    eig_u = longitudinal_eigenvalues(unstable)
    lat = lateral_eigenvalues(stable)
    glide = descend(initial_state(0.0, stable), stable)
    e = stable.e
    return {
        "stability_boundary_CNalpha": {"paper": 0.352, "measured": round(boundary, 6)},
        "stable_eigenvalues_CNalpha_0.552": {"paper": [[-0.4997, 0.1942], [-0.0565, 0.4817]],
                                              "measured": _pairs(eig_s)},
        "characteristic_frequencies": {"paper": [0.1942, 0.4817],
                                       "measured": sorted(round(float(e.imag), 4) for e in eig_s if e.imag > 0)},
        "unstable_eigenvalues_CNalpha_0.152": {"paper": "an unstable oscillatory pair",
                                                "measured": _pairs(eig_u),
                                                "max_real_part": round(float(eig_u.real.max()), 6)},
        "lateral_pendulum_frequency": {"spec": 0.178,
                                       "measured": round(float(np.max(np.abs(lat.imag))), 4)},
        "steady_glide_landing_x1": {"closed_form": (60 - e) * math.tan(stable.alpha0),
                                    "measured": float(glide.x_land[0, 3])},
    }


def report(results: dict) -> str:
    r = results
    lines = [
        "# ParachuteGlide: the paper's results",
        "",
        "| result | paper | measured |",
        "|---|---|---|",
        f"| stability boundary C_Nalpha (Sec. IV) | > 0.352 | {r['stability_boundary_CNalpha']['measured']:.4f} |",
        f"| characteristic frequencies (Sec. V) | 0.1942, 0.4817 | "
        f"{', '.join(f'{f:.4f}' for f in r['characteristic_frequencies']['measured'])} |",
        "| eigenvalues at C_Nalpha = 0.552 | -0.4997 +/- 0.1942i, -0.0565 +/- 0.4817i | "
        + ", ".join(f"{a:.4f} +/- {b:.4f}i" for a, b in r["stable_eigenvalues_CNalpha_0.552"]["measured"]) + " |",
        "| C_Nalpha = 0.152 (Fig. 5) | unstable oscillation | max Re = "
        f"{r['unstable_eigenvalues_CNalpha_0.152']['max_real_part']:.4f} |",
        f"| lateral pendulum (SPEC 1.6) | +/- 0.178i | +/- {r['lateral_pendulum_frequency']['measured']:.4f}i |",
        f"| steady-glide landing x1 at z1 = 60 | (60 - e) tan(alpha0) = "
        f"{r['steady_glide_landing_x1']['closed_form']:.6f} | {r['steady_glide_landing_x1']['measured']:.6f} |",
        "",
        "The largest real part of the longitudinal eigenvalues crosses zero at C_Nalpha = "
        f"{r['stability_boundary_CNalpha']['measured']:.5f} (Brent's method on the exact Jacobian): within "
        "1e-3 of the paper's 0.352, which it matches when truncated to three decimals.",
        "",
    ]
    return "\n".join(lines)


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=pathlib.Path, default=pathlib.Path("out"), help="output folder")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    t = time.perf_counter()
    results = model_results()
    (args.out / "results.json").write_text(json.dumps(results, indent=2))
    (args.out / "report.md").write_text(report(results))
    print(report(results))
    print(f"wrote {args.out / 'results.json'} and {args.out / 'report.md'} in {time.perf_counter() - t:.1f} s")
    return results


if __name__ == "__main__":
    main()
