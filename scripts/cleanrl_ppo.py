"""PPO in one file, CleanRL style, on the native vector env of a ParachuteGlide id.

    python scripts/cleanrl_ppo.py --env-id ParachuteGlide-v0 --total-timesteps 4000000 --seed 0 --save ppo.pt

The task of the shipped policies: the agent corrects the guidance baseline's aim point
(agents.wrappers.ResidualGuidanceVector, 1 L per unit action) under the landing objective
(agents.training.landing_config(0.001)). The defaults are their recipe's numbers: 64 parachutes x
256 steps per rollout, minibatches of 4096, 10 epochs, gamma 0.999, learning rate 3e-4 (constant),
an initial log standard deviation of -1.5, 64-64 tanh networks. All parachutes step in one compiled
call (``gym.make_vec(..., vectorization_mode="vector_entry_point")``) in SAME_STEP autoreset, so the
observation after an episode's last step is the next episode's first, as this loop expects (the
done flag of step t marks the boundary; under the landing reward a time-limit truncation carries
the failure's cost, so it is not bootstrapped either). Observations and rewards are normalised from
running statistics and clipped at 10, as Stable-Baselines3's VecNormalize does. Seeded: the envs (sub-env i from seed + i), torch (initial weights and action
sampling) and a numpy Generator (minibatches). Each iteration prints the episodes that ended in it,
their success rate (within 0.5 L) and median miss; ``--save`` writes the networks and the
observation statistics, with all that flying it needs (the env id, the task config, the residual
scale and mode, the clip and epsilon of the normalisation: ``torch.load(path, weights_only=True)``
reads them back), so that ``parachute-glide evaluate --controller ppo.pt`` scores it;
:func:`evaluate` is the script's own evaluation of a checkpoint.
"""

from __future__ import annotations

import argparse
import pathlib
import time

import gymnasium as gym
import numpy as np
import torch
from gymnasium.wrappers.utils import RunningMeanStd
from torch import nn

import parachute_env
from agents.training import landing_config
from agents.wrappers import ResidualGuidanceVector
from parachute_env.validate import finite_real, whole_number

CLIP = 10.0  # normalised observations and rewards are clipped to [-CLIP, CLIP]
EPSILON = 1e-8  # added to the variances before the square root


def make_envs(env_id: str, num_envs: int, effort_cost: float = 0.001, residual_scale: float = 1.0,
              autoreset=gym.vector.AutoresetMode.SAME_STEP):
    """The native vector env, SAME_STEP autoreset, under the landing objective and the aim residual."""
    envs = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point",
                        config=landing_config(effort_cost), autoreset_mode=autoreset)
    return ResidualGuidanceVector(envs, scale=residual_scale, mode="aim")


class Normalizer:
    """SB3 VecNormalize's statistics in the loop (Gymnasium's vector normalisation wrappers refuse
    SAME_STEP autoreset): observations by their running mean and spread, rewards by the spread of
    the discounted return, both clipped to [-CLIP, CLIP]."""

    def __init__(self, n_obs: int, num_envs: int, gamma: float):
        self.obs_rms, self.ret_rms = RunningMeanStd(shape=(n_obs,)), RunningMeanStd(shape=())
        self.ret, self.gamma = np.zeros(num_envs), gamma

    def obs(self, obs: np.ndarray) -> torch.Tensor:
        self.obs_rms.update(obs)
        z = (obs - self.obs_rms.mean) / np.sqrt(self.obs_rms.var + EPSILON)
        return torch.as_tensor(np.clip(z, -CLIP, CLIP), dtype=torch.float32)

    def reward(self, reward: np.ndarray, done: np.ndarray) -> torch.Tensor:
        self.ret = self.ret * self.gamma + reward
        self.ret_rms.update(self.ret)
        self.ret[done] = 0.0
        z = reward / np.sqrt(self.ret_rms.var + 1e-8)
        return torch.as_tensor(np.clip(z, -CLIP, CLIP), dtype=torch.float32)


def layer(n_in: int, n_out: int, std: float = np.sqrt(2)) -> nn.Linear:
    lin = nn.Linear(n_in, n_out)
    nn.init.orthogonal_(lin.weight, std)
    nn.init.zeros_(lin.bias)
    return lin


class Agent(nn.Module):
    def __init__(self, n_obs: int, n_act: int, hidden: int = 64, log_std_init: float = -1.5):
        super().__init__()
        self.critic = nn.Sequential(layer(n_obs, hidden), nn.Tanh(), layer(hidden, hidden), nn.Tanh(),
                                    layer(hidden, 1, 1.0))
        self.actor_mean = nn.Sequential(layer(n_obs, hidden), nn.Tanh(), layer(hidden, hidden), nn.Tanh(),
                                        layer(hidden, n_act, 0.01))
        self.actor_logstd = nn.Parameter(torch.full((1, n_act), float(log_std_init)))

    def value(self, obs):
        return self.critic(obs).squeeze(-1)

    def act(self, obs, action=None):
        mean = self.actor_mean(obs)
        dist = torch.distributions.Normal(mean, self.actor_logstd.expand_as(mean).exp())
        if action is None:
            action = dist.sample()
        return action, dist.log_prob(action).sum(-1), dist.entropy().sum(-1), self.value(obs)


#: What a checkpoint says it is (agents.load_policy reads this format).
FORMAT = "parachute-glide/cleanrl-ppo/1"


def checkpoint(agent: Agent, norm: Normalizer, args) -> dict:
    """What ``--save`` writes, all that flying the agent needs: the networks, the env id and the
    task config it trained on, its residual (agents.wrappers.ResidualGuidanceVector's scale and
    mode, as a policy folder's residual.json), the observation statistics with their epsilon and
    clip, and the run's arguments (plain numbers and strings: ``torch.load(weights_only=True)``)."""
    return {"format": FORMAT, "agent": agent.state_dict(), "env_id": args.env_id,
            "config": landing_config(args.effort_cost),
            "residual": {"residual_scale": float(args.residual_scale), "residual_mode": "aim"},
            "obs_mean": torch.as_tensor(norm.obs_rms.mean), "obs_var": torch.as_tensor(norm.obs_rms.var),
            "clip_obs": CLIP, "epsilon": EPSILON,
            "args": {k: (str(v) if isinstance(v, pathlib.Path) else v) for k, v in vars(args).items()}}


def evaluate(path, n_episodes: int = 100, seed: int = 1000) -> dict:
    """This script's own evaluation of a checkpoint: the deterministic agent (the actor's mean)
    flies ``n_episodes`` descents of its task in its wrapper, sub-env i reset with ``seed + i`` (the
    episodes ``agents.evaluation.evaluate`` flies), with the saved statistics frozen; returns the
    median miss (L) and success rate of the episodes, each ended once."""
    saved = torch.load(path, weights_only=True)
    a = saved["args"]
    envs = make_envs(saved["env_id"], n_episodes, a["effort_cost"], a["residual_scale"],
                     autoreset=gym.vector.AutoresetMode.NEXT_STEP)
    n_obs, n_act = envs.single_observation_space.shape[0], envs.single_action_space.shape[0]
    agent = Agent(n_obs, n_act, a["hidden"], a["log_std_init"])
    agent.load_state_dict(saved["agent"])
    mean, var = saved["obs_mean"].numpy(), saved["obs_var"].numpy()
    obs, _ = envs.reset(seed=seed)
    miss, success = np.full(n_episodes, np.nan), np.zeros(n_episodes, bool)
    running = np.ones(n_episodes, bool)
    while running.any():
        z = np.clip((obs - mean) / np.sqrt(var + saved["epsilon"]), -saved["clip_obs"], saved["clip_obs"])
        with torch.no_grad():
            action = agent.actor_mean(torch.as_tensor(z, dtype=torch.float32)).numpy()
        obs, _, terminated, truncated, info = envs.step(action)
        ended = running & (terminated | truncated)
        miss[ended], success[ended] = info["miss_distance"][ended], info["is_success"][ended]
        running &= ~ended
    envs.close()
    return {"median_miss": float(np.median(miss)), "success_rate": float(success.mean())}


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env-id", choices=parachute_env.ENV_IDS, default="ParachuteGlide-v0")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--total-timesteps", type=int, default=4_000_000)
    ap.add_argument("--num-envs", type=int, default=64)
    ap.add_argument("--num-steps", type=int, default=256, help="steps per env per rollout")
    ap.add_argument("--minibatch-size", type=int, default=4096)
    ap.add_argument("--update-epochs", type=int, default=10)
    ap.add_argument("--learning-rate", type=float, default=3e-4)
    ap.add_argument("--gamma", type=float, default=0.999)
    ap.add_argument("--gae-lambda", type=float, default=0.95)
    ap.add_argument("--clip-coef", type=float, default=0.2)
    ap.add_argument("--vf-coef", type=float, default=0.5)
    ap.add_argument("--ent-coef", type=float, default=0.0)
    ap.add_argument("--max-grad-norm", type=float, default=0.5)
    ap.add_argument("--log-std-init", type=float, default=-1.5)
    ap.add_argument("--residual-scale", type=float, default=1.0, help="L of aim offset per unit action")
    ap.add_argument("--effort-cost", type=float, default=0.001, help="the landing objective's cost per |action|^2")
    ap.add_argument("--hidden", type=int, default=64, help="units of each of the two hidden layers")
    ap.add_argument("--torch-threads", type=int, default=1,
                    help="torch's CPU threads (networks this small run fastest on one, leaving the cores to the physics)")
    ap.add_argument("--save", type=pathlib.Path, help="write the networks and observation statistics here")
    args = ap.parse_args(argv)
    try:
        for name in ("num_envs", "num_steps", "minibatch_size", "update_epochs", "hidden", "torch_threads"):
            whole_number("--" + name.replace("_", "-"), getattr(args, name), 1)
        whole_number("--total-timesteps", args.total_timesteps, args.num_envs * args.num_steps)
        for name in ("learning_rate", "gamma", "clip_coef", "max_grad_norm"):
            finite_real("--" + name.replace("_", "-"), getattr(args, name), positive=True)
        for name in ("gae_lambda", "vf_coef", "ent_coef"):
            finite_real("--" + name.replace("_", "-"), getattr(args, name), nonneg=True)
        finite_real("--log-std-init", args.log_std_init)
        finite_real("--residual-scale", args.residual_scale, positive=True)
        finite_real("--effort-cost", args.effort_cost, nonneg=True)
        if args.gamma > 1.0 or args.gae_lambda > 1.0:
            raise ValueError(f"--gamma and --gae-lambda must be at most 1, got {args.gamma} and {args.gae_lambda}")
        if args.minibatch_size > args.num_envs * args.num_steps:
            raise ValueError(f"--minibatch-size {args.minibatch_size} is larger than a rollout "
                             f"({args.num_envs} x {args.num_steps})")
    except ValueError as exc:
        ap.error(str(exc))
    return args


def main(argv=None) -> dict:
    """Train; returns the per-iteration log (a list of dicts) under "log"."""
    args = parse_args(argv)
    torch.set_num_threads(args.torch_threads)
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)
    envs = make_envs(args.env_id, args.num_envs, args.effort_cost, args.residual_scale)
    n_obs, n_act = envs.single_observation_space.shape[0], envs.single_action_space.shape[0]
    norm = Normalizer(n_obs, args.num_envs, args.gamma)
    agent = Agent(n_obs, n_act, args.hidden, args.log_std_init)
    optim = torch.optim.Adam(agent.parameters(), lr=args.learning_rate, eps=1e-5)

    T, N = args.num_steps, args.num_envs
    obs = torch.zeros((T, N, n_obs))
    actions = torch.zeros((T, N, n_act))
    logprobs, rewards, dones, values = (torch.zeros((T, N)) for _ in range(4))
    next_obs = norm.obs(envs.reset(seed=args.seed)[0])
    next_done = torch.zeros(N)
    log = []
    start = time.perf_counter()
    for iteration in range(1, args.total_timesteps // (N * T) + 1):
        successes, misses = [], []
        for t in range(T):
            obs[t], dones[t] = next_obs, next_done
            with torch.no_grad():
                action, logprob, _, value = agent.act(next_obs)
            actions[t], logprobs[t], values[t] = action, logprob, value
            raw_obs, reward, terminated, truncated, info = envs.step(action.numpy())
            done = terminated | truncated
            next_obs, rewards[t] = norm.obs(raw_obs), norm.reward(reward, done)
            next_done = torch.as_tensor(done, dtype=torch.float32)
            if "final_info" in info:  # SAME_STEP: the ended episodes' last info
                ended, final = info["_final_info"], info["final_info"]
                successes += final["is_success"][ended].tolist()
                misses += final["miss_distance"][ended].tolist()
        with torch.no_grad():  # GAE; dones[t] says obs[t] starts a new episode
            advantages = torch.zeros((T, N))
            last, next_value = torch.zeros(N), agent.value(next_obs)
            for t in reversed(range(T)):
                nonterminal = 1.0 - (next_done if t == T - 1 else dones[t + 1])
                v_next = next_value if t == T - 1 else values[t + 1]
                delta = rewards[t] + args.gamma * v_next * nonterminal - values[t]
                advantages[t] = last = delta + args.gamma * args.gae_lambda * nonterminal * last
            returns = advantages + values
        b_obs, b_act = obs.reshape(-1, n_obs), actions.reshape(-1, n_act)
        b_logp, b_adv, b_ret, b_val = (x.reshape(-1) for x in (logprobs, advantages, returns, values))
        for _ in range(args.update_epochs):
            order = rng.permutation(N * T)
            for lo in range(0, N * T, args.minibatch_size):
                mb = torch.as_tensor(order[lo:lo + args.minibatch_size])
                _, newlogp, entropy, newvalue = agent.act(b_obs[mb], b_act[mb])
                ratio = (newlogp - b_logp[mb]).exp()
                adv = b_adv[mb]
                adv = (adv - adv.mean()) / (adv.std() + 1e-8)
                pg_loss = torch.max(-adv * ratio, -adv * ratio.clamp(1 - args.clip_coef, 1 + args.clip_coef)).mean()
                v_loss = 0.5 * ((newvalue - b_ret[mb]) ** 2).mean()
                loss = pg_loss + args.vf_coef * v_loss - args.ent_coef * entropy.mean()
                optim.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(agent.parameters(), args.max_grad_norm)
                optim.step()
        entry = {"iteration": iteration, "env_steps": iteration * N * T, "episodes": len(misses),
                 "success_rate": float(np.mean(successes)) if successes else float("nan"),
                 "median_miss": float(np.median(misses)) if misses else float("nan"),
                 "policy_loss": pg_loss.item(), "value_loss": v_loss.item(),
                 "steps_per_s": iteration * N * T / (time.perf_counter() - start)}
        log.append(entry)
        print(f"iteration {iteration}: {entry['env_steps']} env-steps, {entry['episodes']} episodes, "
              f"success {entry['success_rate']:.3f}, median miss {entry['median_miss']:.3f} L, "
              f"policy loss {entry['policy_loss']:.4f}, value loss {entry['value_loss']:.4f}, "
              f"{entry['steps_per_s']:.0f} env-steps/s", flush=True)
    envs.close()
    if args.save is not None:
        torch.save(checkpoint(agent, norm, args), args.save)
        print(f"saved {args.save}")
    return {"log": log}


if __name__ == "__main__":
    main()
