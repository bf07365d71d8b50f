# rl-zoo3 hyperparameters (python -m rl_zoo3.train --algo sac --gym-packages parachute_env --conf-file THIS_FILE)
# for every registered id (parachute_env.ENV_IDS): a SAC set-up tuned on the calm preset only and still
# behind the guidance baseline there: a starting point, not a recipe (but for ParachuteGlideField-v0,
# which holds the field-sac recipe). The task is the PPO file's: the
# aim-point residual (env_wrapper, here 0.3 L per unit with a residual cost; on the Gusty task reading
# the identified wind), the landing objective (env_kwargs) and VecNormalize of observations and rewards
# (normalize); the rest keeps Stable-Baselines3's SAC defaults but for the entries below.
ParachuteGlide-v0: &setup
  env_wrapper:
    - agents.wrappers.ResidualGuidance:
        scale: 0.3
        mode: aim
        residual_cost: 0.002
  env_kwargs:
    config:
      reward: landing
      effort_cost: 0.001
      failure_penalty: 10.0
  monitor_kwargs: "dict(info_keywords=('is_success', 'miss_distance', 'termination_reason'))"
  normalize: true
  n_envs: 16
  n_timesteps: !!float 3e5
  policy: MlpPolicy
  learning_starts: 10000
  gamma: 0.995
  ent_coef: auto_0.001
  n_steps: 8

ParachuteGlideCalm-v0: *setup

ParachuteGlideGusty-v0:
  <<: *setup
  env_wrapper:
    - agents.wrappers.ResidualGuidance:
        scale: 0.3
        mode: aim
        residual_cost: 0.002
        wind_features: true

ParachuteGlideLargeTilt-v0: *setup

ParachuteGlideUnstable-v0: *setup

ParachuteGlideTurbulent-v0: *setup

# The Field preset's SAC comparison (recipe field-sac, not shipped): a 10 L aim residual on the
# guidance baseline in the told wind's axes with the filtered wind departure, 32 parachutes, 4
# gradient steps per step, 8-step returns, a spread of e^-1.5.
ParachuteGlideField-v0:
  <<: *setup
  n_envs: 32
  batch_size: 256
  buffer_size: 300000
  learning_rate: !!float 3e-4
  train_freq: 1
  gradient_steps: 4
  policy_kwargs: "dict(log_std_init=-1.5)"
  env_wrapper:
    - agents.wrappers.ResidualGuidance:
        scale: 10.0
        mode: aim
        frame: forecast
        wind_estimate: true
        residual_cost: 0.002
