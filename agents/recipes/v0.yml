# An aim residual on the guidance baseline, landing reward, on the paper's task; the start of v0-wide.
# Recorded in agents/policies/runs/v0-ppo-s1*0000 (until 7ada5ea)/train_args.json.
name: v0
description: "An aim residual on the guidance baseline, landing reward, on the paper's task; the start of v0-wide."
env_id: ParachuteGlide-v0
total_timesteps: 4000000
algo: ppo
n_envs: 64
reward: {kind: landing, effort_cost: 0.001}
hyperparams: {learning_rate: 3.0e-4, gamma: 0.999, batch_size: 4096, n_steps: 256, n_epochs: 10}
eval_freq: 2000000
n_eval_episodes: 64
residual: {scale: 1.0, mode: aim}
policy_kwargs: {log_std_init: -1.5}
