# An aim residual on the turn-around guidance (parachute_env.guidance.TURN_AROUND_GAINS) in calm air: the shipped policy of ParachuteGlideCalm-v0.
# Recorded in agents/policies/runs/CalmTurn-ppo-s1*000/train_args.json.
name: calm-turn
description: "An aim residual on the turn-around guidance (parachute_env.guidance.TURN_AROUND_GAINS) in calm air: the shipped policy of ParachuteGlideCalm-v0."
env_id: ParachuteGlideCalm-v0
total_timesteps: 4000000
algo: ppo
n_envs: 64
reward: {kind: landing, effort_cost: 0.001}
hyperparams: {learning_rate: 3.0e-4, gamma: 0.999, batch_size: 4096, n_steps: 256, n_epochs: 10}
eval_freq: 2000000
n_eval_episodes: 64
residual: {scale: 1.0, mode: aim, guidance_gains: {k_turn: 0.2, turn_error: 1.0}}
policy_kwargs: {log_std_init: -1.5}
