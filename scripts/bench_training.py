"""Training throughput (environment steps per second) of PPO on ParachuteGlide-v0 through the
native vector adapter against SB3's DummyVecEnv over single envs, in the same run.

    python scripts/bench_training.py --n-envs 64 --steps 65536

Also times the raw rollout (random actions, no learning) through each, to separate the env from
the learner.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import parachute_env  # noqa: F401
from agents.vec_adapter import NativeVecEnvAdapter


def stacks(n: int):
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor

    native = VecMonitor(NativeVecEnvAdapter(gym.make_vec("ParachuteGlide-v0", num_envs=n,
                                                         vectorization_mode="vector_entry_point")))
    dummy = make_vec_env("ParachuteGlide-v0", n_envs=n, vec_env_cls=DummyVecEnv)
    return {"native adapter": native, "DummyVecEnv": dummy}


def rollout_rate(env, steps: int) -> float:
    env.seed(0)
    env.reset()
    rng = np.random.default_rng(0)
    n = env.num_envs
    t = time.perf_counter()
    for _ in range(max(1, steps // n)):
        env.step(rng.uniform(-1, 1, (n, 2)).astype(np.float32))
    return (steps // n) * n / (time.perf_counter() - t)


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n-envs", type=int, default=64)
    ap.add_argument("--steps", type=int, default=65536)
    args = ap.parse_args(argv)
    from stable_baselines3 import PPO

    out = {}
    for name, env in stacks(args.n_envs).items():
        raw = rollout_rate(env, args.steps)
        model = PPO("MlpPolicy", env, n_steps=128, batch_size=1024, n_epochs=4, seed=0, device="cpu")
        model.learn(2 * 128 * args.n_envs)  # warm-up (kernel load, first rollouts)
        t, done = time.perf_counter(), model.num_timesteps
        model.learn(args.steps, reset_num_timesteps=False)
        # learn() runs whole rollouts (n_steps * n_envs each), which may exceed args.steps: count what ran.
        ran = model.num_timesteps - done
        out[name] = {"rollout_steps_per_s": raw, "training_steps_per_s": ran / (time.perf_counter() - t)}
        print(f"{name:>15}: rollout {raw:10.0f} env-steps/s   PPO training {out[name]['training_steps_per_s']:8.0f} "
              f"env-steps/s")
        env.close()
    a, b = out["native adapter"], out["DummyVecEnv"]
    print(f"native / DummyVecEnv: rollout x{a['rollout_steps_per_s'] / b['rollout_steps_per_s']:.1f}, "
          f"training x{a['training_steps_per_s'] / b['training_steps_per_s']:.2f}")
    return out


if __name__ == "__main__":
    main()
