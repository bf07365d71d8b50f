# An aim residual on the guidance baseline over the Field preset's whole distribution (turbulence,
# random wind direction, forecast error, sensor noise, actuator lag and delay, hidden parameters),
# seeing and aiming in the told wind's axes and reading a Kalman estimate of the wind's departure from
# the forecast: observation only (its filter has no model of the parachute), no model rollouts. PPO.
name: field
description: "An aim residual on the guidance baseline across the Field preset's randomised world, in the told wind's axes, PPO (not shipped: the Field task ships field-ekf-residual)."
env_id: ParachuteGlideField-v0
total_timesteps: 2000000
algo: ppo
n_envs: 256
reward: {kind: landing, effort_cost: 0.001}
hyperparams: {learning_rate: 3.0e-4, gamma: 0.999, batch_size: 8192, n_steps: 256, n_epochs: 10}
eval_freq: 500000
n_eval_episodes: 64
residual: {scale: 10.0, mode: aim, frame: forecast, wind_estimate: true}
policy_kwargs: {log_std_init: -1.5}
