"""Steering controllers, their training and their evaluation on the ParachuteGlide tasks.

* :mod:`agents.heuristic`: the guidance baseline and its identified-wind variant;
* :mod:`agents.wind_id`: identification of an altitude-periodic wind from the observations;
* :mod:`agents.planner`: a model-predictive planner that knows the true model and wind, the
  achievable-miss yardstick;
* :mod:`agents.predictor`: the predictor-corrector guidance, the guidance's aim point corrected by
  one model rollout per step in the identified wind;
* :mod:`agents.wrappers`: Gymnasium wrappers that make an action a correction of the guidance;
* :mod:`agents.training`: Stable-Baselines3 PPO/SAC on the batched physics, policy folders;
* :mod:`agents.dispatch`: one policy of specialists, each flying the parachutes of its slice of the
  identified wind;
* :class:`agents.vec_adapter.NativeVecEnvAdapter`: SB3's ``VecEnv`` over the native Gymnasium
  vector env, so SB3 trains on the batched physics;
* :mod:`agents.evaluation`: landing-miss statistics on seeded episodes, and the guidance calibrated on them;
* :mod:`agents.stats`: interquartile mean and bootstrap interval over training runs.
"""

import importlib as _importlib

#: The submodules (imported on first use: ``agents.training`` loads Stable-Baselines3 and torch).
__all__ = ["heuristic", "wind_id", "planner", "predictor", "wrappers", "training", "vec_adapter", "evaluation", "stats", "distill",
           "dispatch"]


def __getattr__(name: str):
    if name in __all__:
        return _importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
