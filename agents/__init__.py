"""Steering controllers, their training and their evaluation on the ParachuteGlide tasks.

* :mod:`agents.guidance`: the guidance baseline and its identified-wind variant;
* :mod:`agents.wind_id`: identification of an altitude-periodic wind from the observations;
* :mod:`agents.planner`: a model-predictive planner that knows the true model and wind, the
  achievable-miss yardstick (an oracle);
* :mod:`agents.predictor`: the predictor-corrector guidance, the guidance's aim point corrected by
  one model rollout per step in the identified wind: deployable (``PredictorCorrector``, its
  nominal model rolled out from the observation) and an oracle (``OraclePredictorCorrector``, from
  the simulator's true state);
* :mod:`agents.estimation`: the field controller, the predictor-corrector on a position and wind
  Kalman filter, delay-compensated (``EstimatingPredictorCorrector``);
* :mod:`agents.kalman`: the predictor-corrector on one extended Kalman filter over the state, the
  wind and six model parameters (``EKFPredictorCorrector``);
* :mod:`agents.rollouts`: what the planner and the predictor-corrector share (binding, rollouts);
* :mod:`agents.wrappers`: Gymnasium wrappers that make an action a correction of the guidance;
* :mod:`agents.policy_folder`: reading a policy folder (its task, its residual), the shipped policies;
* :mod:`agents.training`: Stable-Baselines3 PPO/SAC on the batched physics, saving and loading policies;
* :class:`agents.vec_adapter.NativeVecEnvAdapter`: SB3's ``VecEnv`` over the native Gymnasium
  vector env, so SB3 trains on the batched physics;
* :mod:`agents.evaluation`: landing-miss statistics on seeded episodes, and the guidance calibrated on them;
* :mod:`agents.steering`: the controllers of a closed-loop landing footprint (registered with
  :mod:`stochastic.steered` on ``import agents``);
* :mod:`agents.stats`: interquartile mean and bootstrap interval over training runs;
* :mod:`agents.recipes`: the training recipes (YAML files) and :func:`agents.recipes.train_recipe`;
* :func:`agents.load_policy` (:mod:`agents.loading`): one protocol for a controller trained by any
  client (a policy folder, an SB3 zip, an rl-zoo3 run, a CleanRL checkpoint, ``module:function``);
* :mod:`agents.clients`: what other RL libraries need around the env (:class:`agents.clients.NumericInfo`).

A controller is *deployable* (it reads only the observation, a nominal model given at
construction and its own memory: the guidance family, ``PredictorCorrector``,
``EstimatingPredictorCorrector``, ``EKFPredictorCorrector``, a policy without a predictor) or an *oracle* (it reads the simulator's truth and says so, ``privileged = True``:
``OraclePlanner``, ``OraclePredictorCorrector``, a policy that carries a predictor);
:func:`agents.evaluation.is_privileged` tells them apart.

``agents.heuristic`` is the deprecated old name of :mod:`agents.guidance`.
"""

import importlib as _importlib

from . import steering  # registers the footprint controllers with stochastic.steered (light: no torch)

#: The submodules (imported on first use: ``agents.training`` loads Stable-Baselines3 and torch).
__all__ = ["guidance", "wind_id", "planner", "predictor", "estimation", "kalman", "rollouts", "wrappers", "policy_folder", "training",
           "vec_adapter", "evaluation", "steering", "stats", "recipes", "loading", "clients", "load_policy",
           "policy_format"]
#: Functions re-exported from a submodule, imported on first use (agents.loading loads torch).
_FUNCTIONS = {"load_policy": "loading", "policy_format": "loading"}


def __getattr__(name: str):
    if name in _FUNCTIONS:
        return getattr(_importlib.import_module(f".{_FUNCTIONS[name]}", __name__), name)
    if name == "heuristic":  # the deprecated alias: its warning points at the caller, whatever the filters
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)  # the module's own points into importlib
            module = _importlib.import_module(".heuristic", __name__)
        warnings.warn("agents.heuristic is deprecated: import agents.guidance instead", DeprecationWarning, stacklevel=2)
        return module
    if name in __all__:
        return _importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
