# The field recipe's set-up (an aim residual on the guidance baseline, in the told wind's axes, with
# the filtered wind departure: observation only, no model rollouts) trained with SAC: the second
# algorithm of the Field preset's learning comparison.
name: field-sac
description: "An aim residual on the guidance baseline across the Field preset's randomised world, in the told wind's axes, SAC."
env_id: ParachuteGlideField-v0
total_timesteps: 300000
algo: sac
n_envs: 32
reward: {kind: landing, effort_cost: 0.001}
hyperparams: {learning_rate: 3.0e-4, gamma: 0.995, batch_size: 256, buffer_size: 300000, learning_starts: 10000,
              ent_coef: auto_0.001, n_steps: 8, train_freq: 1, gradient_steps: 4}
eval_freq: 100000
n_eval_episodes: 64
residual: {scale: 10.0, mode: aim, frame: forecast, wind_estimate: true, residual_cost: 0.002}
policy_kwargs: {log_std_init: -1.5}
