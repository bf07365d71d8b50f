"""Steering controllers and Stable-Baselines3 training on top of the ParachuteGlide environments.

* :class:`agents.vec_adapter.NativeVecEnvAdapter`: SB3's ``VecEnv`` over the native Gymnasium
  vector env, so SB3 trains on the batched physics.
"""
