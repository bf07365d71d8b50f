# rl-zoo3 hyperparameters (python -m rl_zoo3.train --algo ppo --gym-packages parachute_env --conf-file THIS_FILE)
# for every registered id (parachute_env.ENV_IDS): the recipe of the shipped PPO policies, as in each
# agents/policies/runs/*/train_args.json. The aim-point residual on the guidance baseline (env_wrapper),
# the landing objective (env_kwargs: agents.training.landing_config(0.001)), VecNormalize of observations
# and rewards with the agent's gamma (normalize), and an initial spread of e^-1.5 of the aim offset.
# rl-zoo3 steps single envs in its DummyVecEnv, not the native vector env the SB3 stack uses: the same
# task and numbers, at a fraction of the speed. tests/test_clients.py checks these entries against the
# shipped policies' records. The shipped policies of ParachuteGlide-v0 and ParachuteGlideUnstable-v0 are
# this recipe fine-tuned 4 million steps more on wider targets (train_agent.py --init-policy, --log-std-init
# -2.5, --env-config '{"target_radius": 0.9, "target_density": "radius"}'; rl-zoo3's -i continues a
# trained agent but keeps its spread): these entries are their first stage (not shipped; the recipe of
# the fine-tuned folders' train_args.json but for log_std_init -1.5 and the default targets).
ParachuteGlide-v0: &recipe
  env_wrapper:
    - agents.wrappers.ResidualGuidance:
        scale: 1.0
        mode: aim
  env_kwargs:
    config:
      reward: landing
      effort_cost: 0.001
      failure_penalty: 10.0
  monitor_kwargs: "dict(info_keywords=('is_success', 'miss_distance', 'termination_reason'))"
  normalize: true
  n_envs: 64
  n_timesteps: !!float 4e6
  policy: MlpPolicy
  n_steps: 256
  batch_size: 4096
  n_epochs: 10
  gamma: 0.999
  learning_rate: !!float 3e-4
  policy_kwargs: "dict(log_std_init=-1.5)"

# The shipped calm policy corrects the guidance with the turn-around gains (train_agent.py
# --guidance-gains; parachute_env.guidance.TURN_AROUND_GAINS).
ParachuteGlideCalm-v0:
  <<: *recipe
  env_wrapper:
    - agents.wrappers.ResidualGuidance:
        scale: 1.0
        mode: aim
        guidance_gains: {k_turn: 0.2, turn_error: 1.0}

# The shipped Gusty policy identifies each episode's wind (train_agent.py --wind-features) and corrects
# the predictor-corrector guidance (--predictor: agents.predictor.PredictorCorrector, one model rollout
# per step in the identified wind) with a finer residual (0.5 L per unit, a spread of e^-2.5), a cost on
# it (--residual-cost 0.1) and a fade over the last 40 L of height (--predictor-fade 40), 256 parachutes
# per rollout, for 1 million steps. Its wrapper binds to the env it wraps (the rollouts start there).
ParachuteGlideGusty-v0:
  <<: *recipe
  n_envs: 256
  n_timesteps: !!float 1e6
  batch_size: 8192
  policy_kwargs: "dict(log_std_init=-2.5)"
  env_wrapper:
    - agents.wrappers.ResidualGuidance:
        scale: 0.5
        mode: aim
        wind_features: true
        residual_cost: 0.1
        predictor: {gain: 0.5, every: 1, agent_fade: 40.0}

# The shipped large-perturbation policy trained twice as long (agents/policies/ppo-largetilt).
ParachuteGlideLargeTilt-v0:
  <<: *recipe
  n_timesteps: !!float 8e6

ParachuteGlideUnstable-v0: *recipe

# The Turbulent preset ships no policy: the v0 recipe, as a starting point.
ParachuteGlideTurbulent-v0: *recipe

# The shipped Field policy (recipe field-ekf-residual): a 5 L aim residual, in the told wind's axes
# with the filtered wind departure, on the joint filter's predictor-corrector
# (agents.kalman.EKFPredictorCorrector on the env's public config: deployable) planning a rollout
# every fifth control step;
# 256 parachutes per rollout, 1 million steps, a spread of e^-2.5 and a cost (0.1) on the residual.
ParachuteGlideField-v0:
  <<: *recipe
  n_envs: 256
  n_timesteps: !!float 1e6
  batch_size: 8192
  policy_kwargs: "dict(log_std_init=-2.5)"
  env_wrapper:
    - agents.wrappers.ResidualGuidance:
        scale: 5.0
        mode: aim
        frame: forecast
        wind_estimate: true
        residual_cost: 0.1
        predictor: {gain: 0.5, every: 5, max_offset: 50.0, deployable: true, estimating: true, ekf: true}
