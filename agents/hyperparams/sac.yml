# rl-zoo3 hyperparameters (python -m rl_zoo3.train --algo sac --gym-packages parachute_env --conf-file THIS_FILE)
# for every registered id (parachute_env.ENV_IDS): the set-up of run A of the README's SAC section
# (python scripts/train_agent.py --env-id ParachuteGlideCalm-v0 --algo sac --steps 300000 --n-envs 16
# --residual-scale 1.0 --residual-mode aim --reward landing --reward-effort-cost 0.001
# --learning-starts 10000 --gamma 0.99), tuned on the calm preset only and far behind PPO there:
# a starting point, not a recipe. The task is the PPO file's: the aim-point residual (env_wrapper),
# the landing objective (env_kwargs) and VecNormalize of observations and rewards (normalize); the
# rest keeps Stable-Baselines3's SAC defaults, as train_agent.py does.
ParachuteGlide-v0: &setup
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
  n_envs: 16
  n_timesteps: !!float 3e5
  policy: MlpPolicy
  learning_starts: 10000
  gamma: 0.99

ParachuteGlideCalm-v0: *setup

ParachuteGlideGusty-v0:
  <<: *setup
  env_wrapper:
    - agents.wrappers.ResidualGuidance:
        scale: 1.0
        mode: aim
        wind_features: true
        base_policy: agents/policies/pilots/GustyDAgger-s310000

ParachuteGlideLargeTilt-v0: *setup

ParachuteGlideUnstable-v0: *setup
