# rl-zoo3 hyperparameters (python -m rl_zoo3.train --algo sac --gym-packages parachute_env --conf-file THIS_FILE)
# for every registered id (parachute_env.ENV_IDS): the set-up of run I of the README's SAC section
# (python scripts/train_agent.py --env-id ParachuteGlideCalm-v0 --algo sac --steps 300000 --n-envs 16
# --residual-scale 0.3 --residual-mode aim --reward landing --reward-effort-cost 0.001
# --learning-starts 10000 --ent-coef auto_0.001 --n-step-returns 8 --gamma 0.995 --action-repeat 4
# --residual-cost 0.002), tuned on the calm preset only and still behind the guidance baseline there:
# a starting point, not a recipe. The task is the PPO file's: the aim-point residual (env_wrapper,
# here with its residual cost and each action held 4 control steps), the landing objective
# (env_kwargs) and VecNormalize of observations and rewards (normalize); the rest keeps
# Stable-Baselines3's SAC defaults, as train_agent.py does.
ParachuteGlide-v0: &setup
  env_wrapper:
    - agents.wrappers.ResidualGuidance:
        scale: 0.3
        mode: aim
        residual_cost: 0.002
    - agents.wrappers.ActionRepeat:
        repeat: 4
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
        base_policy: agents/policies/pilots/GustyDAgger-s310000
    - agents.wrappers.ActionRepeat:
        repeat: 4

ParachuteGlideLargeTilt-v0: *setup

ParachuteGlideUnstable-v0: *setup
