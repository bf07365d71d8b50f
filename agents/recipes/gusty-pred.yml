# A half-scale aim residual on the predictor-corrector guidance (agents.predictor), which reads the
# identified wind (agents.wind_id), with a cost on the residual: the shipped policy of ParachuteGlideGusty-v0.
# Recorded in agents/policies/runs/GustyPred-ppo-s1*000/train_args.json.
name: gusty-pred
description: "A half-scale aim residual on the predictor-corrector guidance in the identified wind, its correction charged and faded over the last 40 L: the shipped policy of ParachuteGlideGusty-v0."
env_id: ParachuteGlideGusty-v0
total_timesteps: 1000000
algo: ppo
n_envs: 256
reward: {kind: landing, effort_cost: 0.001}
hyperparams: {learning_rate: 3.0e-4, gamma: 0.999, batch_size: 8192, n_steps: 256, n_epochs: 10}
eval_freq: 1000000
n_eval_episodes: 64
residual:
  scale: 0.5
  mode: aim
  wind_features: true
  residual_cost: 0.1
  predictor: {gain: 0.5, every: 1, agent_in_rollouts: true, agent_fade: 40.0}
policy_kwargs: {log_std_init: -2.5}
