# The v0 recipe's run fine-tuned on wider targets (0.9 R, drawn by radius): the shipped policy of ParachuteGlide-v0.
# Recorded in agents/policies/runs/v0Wide-ppo-s1*000/train_args.json.
name: v0-wide
description: "The v0 recipe's run fine-tuned on wider targets (0.9 R, drawn by radius): the shipped policy of ParachuteGlide-v0."
env_id: ParachuteGlide-v0
total_timesteps: 4000000
algo: ppo
n_envs: 64
reward: {kind: landing, effort_cost: 0.001}
hyperparams: {learning_rate: 3.0e-4, gamma: 0.999, batch_size: 4096, n_steps: 256, n_epochs: 10}
eval_freq: 2000000
n_eval_episodes: 64
residual: {scale: 1.0, mode: aim}
policy_kwargs: {log_std_init: -2.5}
env_config: {target_radius: 0.9, target_density: radius}
init: v0
