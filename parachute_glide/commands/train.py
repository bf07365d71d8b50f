"""Train a PPO or SAC policy on ParachuteGlide-v0 over the batched physics.

    python scripts/train_agent.py --algo ppo --steps 2000000 --n-envs 64 --seed 0 --out policies/ppo
    python scripts/train_agent.py --algo sac --steps 300000 --n-envs 16 --tensorboard runs/

Writes OUT/model.zip and OUT/policy.json (load with agents.training.load_policy), evaluation
logs (OUT/evaluations.npz, the best model), checkpoints and OUT/train_args.json. The run writes into
a hidden folder beside OUT, which replaces OUT whole at the end: an interrupted run leaves OUT as it
was, and nothing of an older run in OUT survives a new one. Every hyper-parameter is a flag; the
ones not given keep Stable-Baselines3's defaults.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import shlex
import shutil
import sys
import time

import parachute_env
from parachute_env.validate import finite_real, whole_number
from agents.training import ALGOS, check_policy_out, save_policy, staging_folder, train
from agents.wrappers import check_base_smoothing, check_guidance_gains, check_predictor


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--algo", choices=ALGOS, default="ppo")
    ap.add_argument("--env-id", choices=parachute_env.ENV_IDS, default="ParachuteGlide-v0",
                    help="the task (a registered preset); --env-config updates its config")
    ap.add_argument("--steps", type=int, default=1_000_000, help="total environment steps")
    ap.add_argument("--n-envs", type=int, default=64, help="parachutes per rollout (one batched physics call)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=pathlib.Path, default=pathlib.Path("policies/latest"))
    ap.add_argument("--eval-freq", type=int, default=100_000, help="environment steps between evaluations (0: off)")
    ap.add_argument("--eval-episodes", type=int, default=64)
    ap.add_argument("--checkpoint-freq", type=int, default=0, help="environment steps between checkpoints (0: off)")
    ap.add_argument("--tensorboard", type=str, default=None, help="TensorBoard log folder")
    ap.add_argument("--no-progress", action="store_true")
    ap.add_argument("--learning-rate", type=float)
    ap.add_argument("--lr-schedule", choices=("constant", "linear"), default="constant",
                    help="linear: the learning rate falls linearly from --learning-rate (SB3's default if not given) "
                         "to 0 at the last step (SB3's progress_remaining; rl-zoo3's lin_X)")
    ap.add_argument("--gamma", type=float)
    ap.add_argument("--batch-size", type=int)
    ap.add_argument("--n-steps", type=int, help="PPO: steps per env per rollout")
    ap.add_argument("--n-epochs", type=int, help="PPO")
    ap.add_argument("--ent-coef", type=str,
                    help="PPO: the entropy bonus (a number); SAC: the entropy coefficient, a number (fixed) or "
                         "'auto' / 'auto_X' (learned, starting from X; SB3's default 'auto' starts at 1)")
    ap.add_argument("--clip-range", type=float, help="PPO")
    ap.add_argument("--gae-lambda", type=float, help="PPO")
    ap.add_argument("--buffer-size", type=int, help="SAC")
    ap.add_argument("--learning-starts", type=int, help="SAC")
    ap.add_argument("--tau", type=float, help="SAC")
    ap.add_argument("--train-freq", type=int, help="SAC: vector steps between updates")
    ap.add_argument("--gradient-steps", type=int, help="SAC: gradient steps per update")
    ap.add_argument("--target-entropy", type=float,
                    help="SAC: the entropy the learned coefficient steers to (SB3 default: minus the action dimension)")
    ap.add_argument("--n-step-returns", type=int,
                    help="SAC: bootstrap from n-step returns (SB3's n_steps; default 1), which carries a terminal "
                         "landing reward back n steps per update")
    ap.add_argument("--action-repeat", type=int, default=1,
                    help="hold each action this many control steps (agents.wrappers.ActionRepeat; --steps then counts "
                         "the agent's steps); > 1 trains on SB3's DummyVecEnv of single envs")
    ap.add_argument("--residual-cost", type=float, default=0.0,
                    help="(residual only) training reward minus this times the agent's squared action per control "
                         "step: a correction the return does not pay for decays to the baseline's flight")
    ap.add_argument("--net-arch", type=int, nargs="+", help="hidden layer sizes, e.g. 256 256")
    ap.add_argument("--log-std-init", type=float,
                    help="initial log standard deviation of the Gaussian policy (SB3 default 0 for PPO, -3 for SAC): "
                         "exploration in units of the action, so of --residual-scale L for an aim residual")
    ap.add_argument("--use-sde", action="store_true",
                    help="generalised state-dependent exploration (SB3's use_sde; Raffin et al. 2021): the noise is a "
                         "linear function of the policy's last hidden layer whose weights are drawn anew only every "
                         "--sde-sample-freq steps, so it explores a correction held over many steps, not one drawn "
                         "afresh each step; --log-std-init then sets the log spread of those weights")
    ap.add_argument("--sde-sample-freq", type=int, default=-1,
                    help="(with --use-sde) steps between draws of the exploration weights; -1: once per rollout")
    ap.add_argument("--residual-scale", type=float, default=0.0,
                    help="> 0: learn a correction of the guidance baseline (see --residual-mode); 0: learn the moments alone")
    ap.add_argument("--wind-features", action="store_true",
                    help="(residual only) identify the episode's altitude-periodic wind from the observations so "
                         "far: the guidance reads the predicted wind ahead and the agent sees the identified "
                         "wind (agents.wind_id)")
    ap.add_argument("--guidance-gains", type=json.loads, default=None,
                    help='(residual only) gains of the guidance the residual corrects, as JSON overrides of '
                         'parachute_env.guidance.GuidanceGains, e.g. the turn-around law of the calm policy, '
                         '\'{"k_turn": 0.2, "turn_error": 1.0}\' (recorded in OUT/residual.json)')
    ap.add_argument("--residual-mode", choices=("action", "aim"), default="action",
                    help="what the residual corrects: the guidance's steering moments (action, scale in units of "
                         "the action) or its aim point (aim, scale in L)")
    ap.add_argument("--reward", choices=("env", "landing"), default="env",
                    help="training reward: the env's (progress toward the target, minus the miss at the end, in "
                         "units of the reach) or landing (minus the miss in L at the end, minus 10 for a failed end: "
                         "the env's reward='landing' mode)")
    ap.add_argument("--reward-effort-cost", type=float, default=0.0,
                    help="landing reward: cost per step of |action|^2 (the env's action, guidance included)")
    ap.add_argument("--wind-moments", type=int, default=0,
                    help="with --wind-features: the agent also sees this many Legendre moments of the identified wind "
                         "over the remaining height (agents.wrappers.identified; a --base-policy reads without them)")
    ap.add_argument("--shaping", choices=["hold"], default=None,
                    help="potential-based reward shaping (an aim residual on --reward landing): the potential is minus "
                         "the miss of landing from the present state with the aim offset just flown held, one "
                         "closed-loop rollout per parachute on the batch integrator in the true wind "
                         "(agents.wrappers.HoldPotential); every episode's return stays the task's")
    ap.add_argument("--shaping-every", type=int, default=1,
                    help="with --shaping: find the potential anew every this many steps (all parachutes at once), "
                         "holding it in between (rollout cost / this)")
    ap.add_argument("--init-policy", type=pathlib.Path, default=None,
                    help="start from this policy folder's weights and observation statistics (fine-tuning, e.g. a "
                         "DAgger student of scripts/distill_agent.py; same algorithm, --net-arch and residual flags)")
    ap.add_argument("--base-policy", type=pathlib.Path, default=None,
                    help="correct this frozen policy folder (an aim residual, e.g. a DAgger student) instead of the "
                         "bare guidance: the aim point moves by its offset plus --residual-scale L per unit of the "
                         "agent's action, and the agent sees its action (needs --residual-mode aim and the base's "
                         "--wind-features); a copy is kept in OUT/base")
    ap.add_argument("--base-smoothing", type=float, default=0.0,
                    help="with --base-policy: fly and show the base's proposals averaged along each descent, weight "
                         "this on the past per control step, in [0, 1) (agents.wrappers.SmoothedBase; 0: the base "
                         "as it is)")
    ap.add_argument("--predictor", action="store_true",
                    help="with --wind-features and --residual-mode aim: correct the predictor-corrector guidance "
                         "(agents.predictor.PredictorCorrector: its aim offset corrected by one model rollout in the "
                         "identified wind every --predictor-every steps) instead of the plain guidance")
    ap.add_argument("--predictor-gain", type=float, default=0.5, help="with --predictor: its gain, in (0, 2)")
    ap.add_argument("--predictor-every", type=int, default=1, help="with --predictor: control steps between its rollouts")
    ap.add_argument("--predictor-fade", type=float, default=0.0,
                    help="with --predictor: fade the agent's correction over the last this many L of height "
                         "(times min(1, h / H); 0: no fade)")
    ap.add_argument("--predictor-outside", action="store_true",
                    help="with --predictor: its rollouts hold its own offset only, and the agent's correction lands "
                         "on top (default: they hold the agent's correction too, which the predictor then corrects)")
    ap.add_argument("--env-config", type=json.loads, default=None,
                    help='training-env config overrides as JSON, e.g. \'{"effort_cost": 0.002}\', or the wider target '
                         'draw the fine-tuned shipped policies train on, \'{"target_radius": 0.9, "target_density": '
                         '"radius"}\' (a policy trained on wider targets is fit for the task\'s own, '
                         "agents.training.covers_targets; other task keys make it a policy of another task, refused "
                         "there unless --allow-config-mismatch)")
    args = ap.parse_args(argv)
    try:  # numeric flags: an argparse message naming the flag, not a traceback from deep inside
        whole_number("--steps", args.steps, 1)
        whole_number("--n-envs", args.n_envs, 1)
        whole_number("--eval-episodes", args.eval_episodes, 1)
        whole_number("--eval-freq", args.eval_freq, 0)
        whole_number("--checkpoint-freq", args.checkpoint_freq, 0)
        whole_number("--action-repeat", args.action_repeat, 1)
        whole_number("--shaping-every", args.shaping_every, 1)
        whole_number("--wind-moments", args.wind_moments, 0)
        finite_real("--residual-cost", args.residual_cost, nonneg=True)
        check_base_smoothing(args.base_smoothing, "--base-smoothing")
        finite_real("--residual-scale", args.residual_scale, nonneg=True)
        finite_real("--reward-effort-cost", args.reward_effort_cost, nonneg=True)
        for flag in ("learning_rate", "gamma", "tau", "clip_range"):
            if getattr(args, flag) is not None:
                finite_real("--" + flag.replace("_", "-"), getattr(args, flag), positive=True)
        if args.gamma is not None and args.gamma > 1.0:
            raise ValueError(f"--gamma must be at most 1, got {args.gamma}")
        args.ent_coef = _ent_coef(args.algo, args.ent_coef)
        if args.n_step_returns is not None:
            whole_number("--n-step-returns", args.n_step_returns, 1)
        if args.target_entropy is not None:
            finite_real("--target-entropy", args.target_entropy)
        if args.sde_sample_freq != -1:
            if not args.use_sde:
                raise ValueError("--sde-sample-freq needs --use-sde")
            if args.sde_sample_freq < 1:
                raise ValueError(f"--sde-sample-freq must be -1 (once per rollout) or an integer >= 1, got {args.sde_sample_freq}")
            whole_number("--sde-sample-freq", args.sde_sample_freq, 1)
        if args.algo != "sac" and (args.n_step_returns is not None or args.target_entropy is not None):
            raise ValueError("--n-step-returns and --target-entropy are SAC settings: give --algo sac")
    except ValueError as exc:
        ap.error(str(exc))
    if args.env_config is not None and not isinstance(args.env_config, dict):
        ap.error(f"--env-config must be a JSON object, got {args.env_config!r}")
    if args.residual_mode != "action" and not args.residual_scale:
        ap.error(f"--residual-mode {args.residual_mode} needs --residual-scale > 0")
    if args.wind_features and not args.residual_scale:
        ap.error("--wind-features needs --residual-scale > 0")
    if args.residual_cost and not args.residual_scale:
        ap.error("--residual-cost needs --residual-scale > 0")
    try:
        args.guidance_gains = check_guidance_gains(args.guidance_gains) or None  # None: the default law
    except ValueError as exc:
        ap.error(f"--guidance-gains: {exc}")
    if args.guidance_gains and not args.residual_scale:
        ap.error("--guidance-gains needs --residual-scale > 0")
    if args.shaping is not None and (args.residual_mode != "aim" or not args.residual_scale or args.reward != "landing"):
        ap.error(f"--shaping {args.shaping} needs --residual-mode aim, --residual-scale > 0 and --reward landing")
    if args.wind_moments and not args.wind_features:
        ap.error("--wind-moments needs --wind-features")
    if args.shaping_every != 1 and args.shaping is None:
        ap.error("--shaping-every needs --shaping")
    if args.base_policy is not None and args.residual_mode != "aim":
        ap.error("--base-policy needs --residual-mode aim and --residual-scale > 0")
    if args.base_smoothing and args.base_policy is None:
        ap.error("--base-smoothing smooths a base policy's proposals: give --base-policy")
    predictor = None
    if args.predictor:
        if not args.wind_features or args.residual_mode != "aim" or args.base_policy is not None or args.wind_moments \
                or args.shaping is not None:
            ap.error("--predictor needs --wind-features and --residual-mode aim, without --base-policy, --wind-moments "
                     "or --shaping")
        try:
            predictor = check_predictor({"gain": args.predictor_gain, "every": args.predictor_every,
                                         "agent_in_rollouts": not args.predictor_outside,
                                         "agent_fade": args.predictor_fade})
        except ValueError as exc:
            ap.error(f"--predictor: {exc}")
    elif args.predictor_gain != 0.5 or args.predictor_every != 1 or args.predictor_outside or args.predictor_fade:
        ap.error("--predictor-gain, --predictor-every, --predictor-fade and --predictor-outside set the predictor: "
                 "give --predictor")
    if args.reward == "env" and args.reward_effort_cost:
        ap.error("--reward-effort-cost shapes the landing reward: give --reward landing")
    try:
        check_policy_out(args.out)
    except ValueError as exc:
        ap.error(f"--out: {exc}")
    names = ["learning_rate", "gamma", "batch_size", "n_steps", "n_epochs", "ent_coef", "clip_range", "gae_lambda",
             "buffer_size", "learning_starts", "tau", "train_freq", "gradient_steps"]
    hp = {k: getattr(args, k) for k in names if getattr(args, k) is not None}
    if args.lr_schedule == "linear":
        try:
            from stable_baselines3.common.utils import LinearSchedule as linear
        except ImportError:  # stable-baselines3 before 2.6
            from stable_baselines3.common.utils import get_linear_fn as linear

        start_lr = args.learning_rate if args.learning_rate is not None else 3e-4  # SB3's default, PPO's and SAC's
        hp["learning_rate"] = linear(float(start_lr), 0.0, 1.0)
    if args.target_entropy is not None:
        hp["target_entropy"] = float(args.target_entropy)
    if args.n_step_returns is not None:
        hp["n_steps"] = int(args.n_step_returns)
    if args.net_arch:
        hp.setdefault("policy_kwargs", {})["net_arch"] = list(args.net_arch)
    if args.use_sde:
        hp["use_sde"], hp["sde_sample_freq"] = True, int(args.sde_sample_freq)
    if args.log_std_init is not None:
        hp.setdefault("policy_kwargs", {})["log_std_init"] = float(args.log_std_init)
    start = time.perf_counter()
    logs = staging_folder(args.out)  # the evaluation log and checkpoints, moved into OUT with the policy
    try:
        model, vecnorm = train(args.algo, args.steps, n_envs=args.n_envs, seed=args.seed, env_id=args.env_id,
                               hyperparams=hp, out_dir=logs, config=args.env_config,
                               residual_scale=args.residual_scale, residual_mode=args.residual_mode,
                               reward=args.reward, reward_effort_cost=args.reward_effort_cost,
                               wind_features=args.wind_features, eval_freq=args.eval_freq, eval_episodes=args.eval_episodes,
                               checkpoint_freq=args.checkpoint_freq, tensorboard=args.tensorboard,
                               progress_bar=not args.no_progress, init_policy=args.init_policy,
                               base_policy=args.base_policy, action_repeat=args.action_repeat,
                               residual_cost=args.residual_cost, guidance_gains=args.guidance_gains,
                               shaping=args.shaping, shaping_every=args.shaping_every, wind_moments=args.wind_moments,
                               base_smoothing=args.base_smoothing, predictor=predictor)
        record = {k: str(v) for k, v in vars(args).items()}
        record["env_config"] = args.env_config  # as JSON, so that evaluate_agent can compare it
        record["guidance_gains"] = args.guidance_gains
        record["command"] = shlex.join(["python", "scripts/train_agent.py", *(sys.argv[1:] if argv is None else argv)])
        record["wall_time_s"] = f"{time.perf_counter() - start:.0f}"
        # torch's intra-op threads round its sums differently: two runs of one command with other
        # counts part at the first update
        import torch

        record["torch_threads"] = torch.get_num_threads()
        save_policy(model, vecnorm, args.out, residual_scale=args.residual_scale, residual_mode=args.residual_mode,
                    logs=logs, train_args=record, wind_features=args.wind_features, base_policy=args.base_policy,
                    action_repeat=args.action_repeat, guidance_gains=args.guidance_gains, wind_moments=args.wind_moments,
                    base_smoothing=args.base_smoothing, predictor=predictor)
    finally:
        shutil.rmtree(logs, ignore_errors=True)
    print(f"saved {args.out / 'model.zip'} and {args.out / 'policy.json'}")
    return model


def _ent_coef(algo: str, text: str | None):
    """The --ent-coef flag as the algorithm takes it: a finite number for PPO; for SAC a number >= 0
    or 'auto' / 'auto_X' with X > 0. ValueError naming the flag otherwise."""
    if text is None:
        return None
    if algo == "sac" and (text == "auto" or text.startswith("auto_")):
        if text != "auto":
            try:
                start = float(text[5:])
            except ValueError:
                raise ValueError(f"--ent-coef must be a number, 'auto' or 'auto_X', got {text!r}") from None
            finite_real("--ent-coef's starting value", start, positive=True)
        return text
    try:
        value = float(text)
    except ValueError:
        kinds = "a number, 'auto' or 'auto_X'" if algo == "sac" else "a number for PPO"
        raise ValueError(f"--ent-coef must be {kinds}, got {text!r}") from None
    finite_real("--ent-coef", value, nonneg=True)
    return value


if __name__ == "__main__":
    main()
