"""PPO with RLlib (``ray[rllib]``, the ``rllib`` extra) on a Ray cluster, local or existing.

    python scripts/rllib_ppo.py --env-id ParachuteGlide-v0 --iterations 200 --num-env-runners 2 --save rllib-run
    python scripts/rllib_ppo.py --address ray://HEAD:10001 --num-env-runners 32 --save /shared/rllib-run

The env is registered with Ray Tune (``ray.tune.registry.register_env``) as ``parachute_glide``:
each env runner builds the native vector env of the id (``gym.make_vec(...,
vectorization_mode="vector_entry_point")``, all its parachutes stepped in one compiled call)
under the shipped task's aim-point residual and landing objective
(:class:`agents.wrappers.ResidualGuidanceVector`, :func:`agents.training.landing_config`), and
RLlib's PPO learns from ``--num-env-runners`` of them (at least 2), each a Ray actor with its
own process. Without ``--address`` the script starts a local cluster on this machine
(``ray.init(num_cpus=...)``); with it, it joins an existing one (``ray start --head`` on one node,
``ray start --address HEAD:6379`` on the others; give ``--address auto`` on a node of it or
``ray://HEAD:10001`` from outside). What a user changes for a cluster: ``--address``, more env
runners (one per free CPU is RLlib's default budget), ``--save`` on a file system every node and
the driver see, and the package installed on every node (the workers import ``parachute_env`` and
``agents``).

``--save DIR`` writes RLlib's checkpoint (``algo.save``, for ``Algorithm.from_checkpoint``) and
beside it ``DIR/policy.pt``, the deterministic actor (RLlib's default tanh MLP and the mean half
of its action head) in the format of ``scripts/cleanrl_ppo.py --save`` with the env id, the task
config and the residual, so that ``parachute-glide evaluate --controller DIR/policy.pt`` scores it
(RLlib does not normalise observations by default: the statistics saved are the identity). Each
iteration prints the env-steps sampled so far and env-steps/s (after the algorithm is built); at the
end the project's SB3 stack trains PPO for as many steps on the same task, batch and network in one
process and its env-steps/s are printed beside RLlib's (``--no-sb3-baseline`` leaves it out).
"""

from __future__ import annotations

import argparse
import pathlib
import time

import gymnasium as gym
import numpy as np

import parachute_env
from parachute_env.validate import finite_real, whole_number

ENV_NAME = "parachute_glide"
#: The format agents.load_policy reads (scripts/cleanrl_ppo.py's FORMAT).
FORMAT = "parachute-glide/cleanrl-ppo/1"


def make_env(ctx):
    """The Tune env creator: the native vector env when RLlib asks for ``num_envs`` (its
    ``vector_entry_point`` mode), the single env otherwise; the residual and landing objective on both."""
    import parachute_env  # noqa: F401  (registers the ids in the worker process)
    from agents.training import landing_config
    from agents.wrappers import ResidualGuidance, ResidualGuidanceVector

    env_id = ctx.get("env_id", "ParachuteGlide-v0")
    cfg = landing_config(float(ctx.get("effort_cost", 0.001)))
    scale = float(ctx.get("residual_scale", 1.0))
    if "num_envs" in ctx:
        venv = gym.make_vec(env_id, num_envs=int(ctx["num_envs"]), vectorization_mode="vector_entry_point", config=cfg)
        return ResidualGuidanceVector(venv, scale=scale, mode="aim")
    return ResidualGuidance(gym.make(env_id, config=cfg), scale=scale, mode="aim")


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env-id", choices=parachute_env.ENV_IDS, default="ParachuteGlide-v0")
    ap.add_argument("--address", default=None, help="an existing Ray cluster (auto, HOST:6379, ray://HOST:10001); "
                    "default: start a local one")
    ap.add_argument("--num-cpus", type=int, default=None, help="CPUs of the local cluster (default: all)")
    ap.add_argument("--num-env-runners", type=int, default=2)
    ap.add_argument("--num-envs-per-env-runner", type=int, default=16, help="parachutes of each runner's vector env")
    ap.add_argument("--rollout-fragment-length", type=int, default=256)
    ap.add_argument("--iterations", type=int, default=100)
    ap.add_argument("--train-batch-size", type=int, default=8192)
    ap.add_argument("--minibatch-size", type=int, default=4096)
    ap.add_argument("--num-epochs", type=int, default=10)
    ap.add_argument("--lr", type=float, default=3e-4)
    ap.add_argument("--gamma", type=float, default=0.999)
    ap.add_argument("--hidden", type=int, default=64, help="units of each of the two hidden layers")
    ap.add_argument("--residual-scale", type=float, default=1.0)
    ap.add_argument("--effort-cost", type=float, default=0.001)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--sample-timeout", type=float, default=600.0,
                    help="seconds RLlib waits for an env runner's samples (the first include its kernels' load)")
    ap.add_argument("--save", type=pathlib.Path, default=None)
    ap.add_argument("--no-sb3-baseline", action="store_true",
                    help="leave out the SB3 stack's run of the same steps (its env-steps/s, printed beside RLlib's)")
    args = ap.parse_args(argv)
    try:
        whole_number("--num-env-runners", args.num_env_runners, 2)
        for name in ("num_envs_per_env_runner", "rollout_fragment_length", "iterations", "train_batch_size",
                     "minibatch_size", "num_epochs", "hidden"):
            whole_number("--" + name.replace("_", "-"), getattr(args, name), 1)
        if args.num_cpus is not None:
            whole_number("--num-cpus", args.num_cpus, 1)
        for name in ("lr", "gamma", "residual_scale"):
            finite_real("--" + name.replace("_", "-"), getattr(args, name), positive=True)
        finite_real("--effort-cost", args.effort_cost, nonneg=True)
        if args.minibatch_size > args.train_batch_size:
            raise ValueError(f"--minibatch-size {args.minibatch_size} is larger than --train-batch-size "
                             f"{args.train_batch_size}")
        if args.address is not None and args.num_cpus is not None:
            raise ValueError("--num-cpus sizes a local cluster: leave it out with --address")
    except ValueError as exc:
        ap.error(str(exc))
    return args


def export_actor(module, args, n_obs: int, n_act: int) -> dict:
    """RLlib's default PPO module as ``scripts/cleanrl_ppo.py``'s checkpoint: the actor encoder's
    tanh layers and the mean rows of the action head as ``actor_mean.0, .2, .4``."""
    import torch

    state = {k: v.detach().cpu() for k, v in module.state_dict().items()}
    # The actor's encoder: its own (encoder.actor_encoder) or the one it shares with the critic.
    base = next((p for p in ("encoder.actor_encoder.net.mlp", "encoder.encoder.net.mlp")
                 if f"{p}.0.weight" in state), None)
    enc = sorted(int(k[len(base) + 1:].split(".")[0]) for k in state
                 if base and k.startswith(base + ".") and k.endswith(".weight"))
    head = sorted(int(k[len("pi.net.mlp."):].split(".")[0]) for k in state
                  if k.startswith("pi.net.mlp.") and k.endswith(".weight"))
    if not enc or len(head) != 1:
        raise RuntimeError(f"not RLlib's default MLP module: {sorted(state)}")
    prefix, hprefix = base, "pi.net.mlp"
    agent = {}
    for n, i in enumerate(enc):
        agent[f"actor_mean.{2 * n}.weight"] = state[f"{prefix}.{i}.weight"]
        agent[f"actor_mean.{2 * n}.bias"] = state[f"{prefix}.{i}.bias"]
    w, b = state[f"{hprefix}.{head[0]}.weight"], state[f"{hprefix}.{head[0]}.bias"]
    agent[f"actor_mean.{2 * len(enc)}.weight"], agent[f"actor_mean.{2 * len(enc)}.bias"] = w[:n_act], b[:n_act]
    from agents.training import landing_config

    return {"format": FORMAT, "agent": agent, "env_id": args.env_id, "config": landing_config(args.effort_cost),
            "residual": {"residual_scale": float(args.residual_scale), "residual_mode": "aim"},
            "obs_mean": torch.zeros(n_obs, dtype=torch.float64), "obs_var": torch.ones(n_obs, dtype=torch.float64),
            "clip_obs": 1e6, "epsilon": 1e-300, "args": {"trainer": "rllib", "hidden": args.hidden}}


def sb3_rate(args, total: int) -> float:
    """Env-steps/s of the project's SB3 stack (agents.training.make_vec_env: the native vector env
    in one process) on the same task, batch and epochs: as many parachutes as all env runners
    together, the same rollout length, ``total`` steps."""
    import torch
    from stable_baselines3 import PPO

    from agents.training import make_vec_env

    torch.set_num_threads(1)
    n = args.num_env_runners * args.num_envs_per_env_runner
    env = make_vec_env(n, args.seed, env_id=args.env_id, residual_scale=args.residual_scale, residual_mode="aim",
                       reward="landing", reward_effort_cost=args.effort_cost, gamma=args.gamma)
    model = PPO("MlpPolicy", env, n_steps=args.rollout_fragment_length, batch_size=args.minibatch_size,
                n_epochs=args.num_epochs, gamma=args.gamma, learning_rate=args.lr, device="cpu", seed=args.seed,
                policy_kwargs={"net_arch": [args.hidden, args.hidden]})
    start = time.perf_counter()
    model.learn(total)
    env.close()
    return model.num_timesteps / (time.perf_counter() - start)


def main(argv=None) -> dict:
    """Train; returns {"log": per-iteration dicts, "checkpoint": the RLlib checkpoint or None}."""
    args = parse_args(argv)
    import ray
    import torch
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
    from ray.tune.registry import register_env

    # Compile the env's kernels here, once, into the numba cache the env runners then load from: a
    # cold compile in every runner at once can outlast RLlib's wait for the first samples.
    env_config = {"env_id": args.env_id, "effort_cost": args.effort_cost, "residual_scale": args.residual_scale}
    warm = make_env({**env_config, "num_envs": args.num_envs_per_env_runner})
    warm.reset(seed=args.seed)
    warm.step(np.zeros(warm.action_space.shape, np.float32))
    warm.close()
    if args.address is None:
        ray.init(num_cpus=args.num_cpus, include_dashboard=False, log_to_driver=False)
    else:
        ray.init(address=args.address, log_to_driver=False)
    try:
        register_env(ENV_NAME, make_env)
        config = (PPOConfig()
                  .environment(ENV_NAME, env_config=env_config)
                  .env_runners(num_env_runners=args.num_env_runners,
                               num_envs_per_env_runner=args.num_envs_per_env_runner,
                               rollout_fragment_length=args.rollout_fragment_length,
                               gym_env_vectorize_mode="vector_entry_point",
                               sample_timeout_s=args.sample_timeout)
                  .training(train_batch_size_per_learner=args.train_batch_size, minibatch_size=args.minibatch_size,
                            num_epochs=args.num_epochs, lr=args.lr, gamma=args.gamma)
                  .rl_module(model_config=DefaultModelConfig(fcnet_hiddens=[args.hidden, args.hidden],
                                                             fcnet_activation="tanh"))
                  .debugging(seed=args.seed))
        algo = config.build_algo()
        log, start = [], time.perf_counter()
        for iteration in range(1, args.iterations + 1):
            result = algo.train()
            steps = int(result["env_runners"]["num_env_steps_sampled_lifetime"])
            ret = result["env_runners"].get("episode_return_mean", float("nan"))
            entry = {"iteration": iteration, "env_steps": steps, "episode_return_mean": float(ret),
                     "steps_per_s": steps / (time.perf_counter() - start)}
            log.append(entry)
            print(f"iteration {iteration}: {steps} env-steps, mean return {entry['episode_return_mean']:.3f}, "
                  f"{entry['steps_per_s']:.0f} env-steps/s", flush=True)
        checkpoint = None
        if args.save is not None:
            args.save.mkdir(parents=True, exist_ok=True)
            checkpoint = algo.save(str(args.save.resolve()))
            probe = make_env(env_config)
            n_obs, n_act = probe.observation_space.shape[0], probe.action_space.shape[0]
            torch.save(export_actor(algo.get_module(), args, n_obs, n_act), args.save / "policy.pt")
            print(f"saved {args.save} (RLlib checkpoint) and {args.save / 'policy.pt'} "
                  f"(parachute-glide evaluate --controller {args.save / 'policy.pt'})")
        algo.stop()
    finally:
        ray.shutdown()
    out = {"log": log, "checkpoint": checkpoint}
    if not args.no_sb3_baseline and log:
        out["sb3_steps_per_s"] = sb3_rate(args, log[-1]["env_steps"])
        print(f"env-steps/s: RLlib {log[-1]['steps_per_s']:.0f} ({args.num_env_runners} env runners x "
              f"{args.num_envs_per_env_runner} parachutes), the SB3 stack {out['sb3_steps_per_s']:.0f} (one process, "
              f"{args.num_env_runners * args.num_envs_per_env_runner} parachutes), {log[-1]['env_steps']} steps each")
    return out


if __name__ == "__main__":
    main()
