"""Cost of the sensor model: env steps with the sensors on against the same env without them, side by side.

    python scripts/bench_sensors.py                    # vector env N = 512 and the single env, 5 rounds
    python scripts/bench_sensors.py --vec-n 4096 --rounds 9
    python scripts/bench_sensors.py --stagger          # steady state: staggered episodes, autoresets included

Configs: ``ParachuteGlide-v0`` (the baseline), with every ``sensor_noise`` group on (true wind
columns), the same with ``wind_columns="estimated"``, and a drawn wind direction with a forecast
error (a wind with a direction takes the directed physics, so it is the baseline of the last
config), the same with the full sensor model. Each config's time per step is the minimum over the
rounds of the CPU time (``time.process_time``, all threads) of ``--steps`` steps of a zero action,
the configs interleaved round by round, so that a machine shared with other work gives fair
ratios. Without ``--stagger`` each round restarts every episode (untimed) and times running
episodes only; with it, the vector env's episodes are staggered first (a slice reset at each
warm-up step) and the timed steps include the autoresets, as in training.
"""

from __future__ import annotations

import argparse
import json
import time

import gymnasium as gym
import numpy as np

import parachute_env  # noqa: F401  (registers the ids)

FULL_NOISE = {"attitude": (0.01, 0.02, 0.03), "air_velocity": 0.02, "rates": (0.005, 0.01), "position": (0.3, 0.5),
              "height": 0.2, "wind": (0.05, 0.01), "position_bias": 0.01, "ground_velocity": 0.05}
DIRECTED = {"wind_direction_range": (0.0, 2.0 * np.pi), "wind_forecast_error": {"mean": 0.1, "direction": 0.2}}
#: name -> (config, the name of its baseline)
CONFIGS = {
    "v0": ({}, "v0"),
    "noise": ({"sensor_noise": FULL_NOISE}, "v0"),
    "noise+estimated": ({"sensor_noise": FULL_NOISE, "wind_columns": "estimated"}, "v0"),
    "direction+forecast": (DIRECTED, "v0"),
    "direction+forecast+sensors": ({**DIRECTED, "sensor_noise": FULL_NOISE, "wind_columns": "estimated"},
                                   "direction+forecast"),
}


def _vector(cfg: dict, n: int, steps: int, stagger: bool):
    env = gym.make_vec("ParachuteGlide-v0", num_envs=n, vectorization_mode="vector_entry_point", config=cfg)
    env.reset(seed=0)
    a = np.zeros((n, 2), np.float32)
    env.step(a)
    if stagger:
        for k in range(128):
            env.step(a)
            mask = np.zeros(n, bool)
            mask[k * n // 128:(k + 1) * n // 128] = True
            env.reset(options={"reset_mask": mask})

    def run() -> float:
        if not stagger:
            env.reset(seed=1)
        t = time.process_time()
        for _ in range(steps):
            env.step(a)
        return (time.process_time() - t) / steps
    return run


def _single(cfg: dict, steps: int, stagger: bool):
    env = gym.make("ParachuteGlide-v0", config=cfg).unwrapped
    a = np.zeros(2, np.float32)
    env.reset(seed=0)
    env.step(a)

    def run() -> float:
        if not stagger:
            env.reset(seed=1)
        t = time.process_time()
        for _ in range(steps):
            _, _, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                env.reset()
        return (time.process_time() - t) / steps
    return run


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--vec-n", type=int, default=512, help="parachutes of the vector env (default 512)")
    ap.add_argument("--rounds", type=int, default=5, help="interleaved rounds (the single env: 20 times as many); "
                    "each config's minimum is kept")
    ap.add_argument("--steps", type=int, default=100, help="timed steps per round (default 100; max 120 "
                    "without --stagger, so that no episode ends)")
    ap.add_argument("--stagger", action="store_true", help="staggered episodes, autoresets included")
    ap.add_argument("--json", action="store_true", help="print the results as JSON")
    args = ap.parse_args(argv)
    if not args.stagger and args.steps > 120:
        ap.error("--steps above 120 would end episodes: give --stagger to time autoresets too")
    out: dict = {}
    for label, make, rounds in (("vector", lambda c: _vector(c, args.vec_n, args.steps, args.stagger), args.rounds),
                                ("single", lambda c: _single(c, args.steps, args.stagger), 20 * args.rounds)):
        runners = {name: make(cfg) for name, (cfg, _) in CONFIGS.items()}
        best = dict.fromkeys(runners, np.inf)
        for _ in range(rounds):
            for name, run in runners.items():
                best[name] = min(best[name], run())
        out[label] = {name: {"us_per_step": 1e6 * best[name], "baseline": CONFIGS[name][1],
                             "ratio": best[name] / best[CONFIGS[name][1]]} for name in runners}
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        for label, rows in out.items():
            print(f"{label} env" + (f" (N = {args.vec_n})" if label == "vector" else "")
                  + (", staggered episodes" if args.stagger else ", running episodes"))
            for name, r in rows.items():
                print(f"  {name:28s} {r['us_per_step']:9.1f} us/step   {r['ratio']:.3f} x {r['baseline']}")
    return out


if __name__ == "__main__":
    main()
