# A half-scale aim residual on the joint filter's predictor-corrector (agents.kalman.EKFPredictorCorrector:
# one extended Kalman filter of the state, the wind's departure and six model parameters, with the
# field controller's Smith predictor and delay identification) whose aim is planned by a model
# rollout in the identified parameters every fifth control step: the agent, seeing the observation,
# the controller's offset and last predicted error and the filtered wind departure in the told
# wind's axes, corrects the aim between and on top of the rollouts. Deployable. PPO.
name: field-ekf-residual
description: "An aim residual on the joint filter's predictor-corrector (a rollout every fifth step) across the Field preset's randomised world, in the told wind's axes, PPO."
env_id: ParachuteGlideField-v0
total_timesteps: 1000000
algo: ppo
n_envs: 256
reward: {kind: landing, effort_cost: 0.001}
hyperparams: {learning_rate: 3.0e-4, gamma: 0.999, batch_size: 8192, n_steps: 256, n_epochs: 10}
eval_freq: 250000
n_eval_episodes: 64
residual:
  scale: 5.0
  mode: aim
  frame: forecast
  wind_estimate: true
  residual_cost: 0.1
  predictor: {gain: 0.5, every: 5, max_offset: 50.0, deployable: true, estimating: true, ekf: true}
policy_kwargs: {log_std_init: -2.5}
