# An aim residual on the guidance baseline, landing reward, 8 million steps: the shipped policy of ParachuteGlideLargeTilt-v0 (its seed runs runs/LargeTilt-ppo-s* are this recipe at --total-timesteps 4000000).
# Recorded in agents/policies/ppo-largetilt and, at 4000000 steps, runs/LargeTilt-ppo-s1*000/train_args.json.
name: largetilt
description: "An aim residual on the guidance baseline, landing reward, 8 million steps: the shipped policy of ParachuteGlideLargeTilt-v0 (its seed runs runs/LargeTilt-ppo-s* are this recipe at --total-timesteps 4000000)."
env_id: ParachuteGlideLargeTilt-v0
total_timesteps: 8000000
algo: ppo
n_envs: 64
reward: {kind: landing, effort_cost: 0.001}
hyperparams: {learning_rate: 3.0e-4, gamma: 0.999, batch_size: 4096, n_steps: 256, n_epochs: 10}
eval_freq: 2000000
n_eval_episodes: 64
residual: {scale: 1.0, mode: aim}
policy_kwargs: {log_std_init: -1.5}
