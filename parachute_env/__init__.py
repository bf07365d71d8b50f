"""ParachuteGlide: the 5-DOF gliding-parachute model of de Matteis and de Socio, its winds, a fast
batch integrator, stability analysis, and Gymnasium environments.

Importing the package registers ``ParachuteGlide-v0`` and its presets (``ENV_IDS``; their configs
are documented in :mod:`parachute_env.envs.presets`): ``gymnasium.make("ParachuteGlide-v0")``;
``gymnasium.make("parachute_env:ParachuteGlideGusty-v0")`` imports the package on the fly.
"""

import os as _os

import numba as _numba

#: Numba's threading layer, unless the user chose one (``NUMBA_THREADING_LAYER``, or
#: ``numba.config.THREADING_LAYER`` set before this import): "forksafe" (TBB when installed, else
#: numba's own workqueue; never GNU OpenMP, which kills a fork()ed child, as SB3's SubprocVecEnv
#: or a multiprocessing "fork" pool makes, that runs a parallel kernel after its parent did). The
#: workqueue layer is not thread-safe: two threads running the parallel kernels (a batch of 64 or
#: more parachutes) at once abort; processes are safe. Set NUMBA_THREADING_LAYER=omp (or install
#: tbb) for threads.
if "NUMBA_THREADING_LAYER" not in _os.environ and _numba.config.THREADING_LAYER == "default":
    _numba.config.THREADING_LAYER = "forksafe"

from .params import GlideParams, check_params  # noqa: E402

__all__ = ["GlideParams", "check_params", "register_envs", "ENV_IDS", "MAX_EPISODE_STEPS",
           # the modules: the model, its winds, the integrators, stability, the guidance baseline, the
           # environments, the result convention and the argument checks
           "dynamics", "params", "wind", "simulate", "stability", "guidance", "envs", "results", "validate"]
__version__ = "0.1.0"

#: The registered ids: the paper's task and its presets (parachute_env.envs.presets.PRESETS).
ENV_IDS = ("ParachuteGlide-v0", "ParachuteGlideCalm-v0", "ParachuteGlideGusty-v0", "ParachuteGlideLargeTilt-v0",
           "ParachuteGlideUnstable-v0", "ParachuteGlideTurbulent-v0", "ParachuteGlideField-v0")


#: The registered step limit of every id (``gym.spec(id).max_episode_steps``), equal to the default
#: ``config["max_episode_steps"]``.
MAX_EPISODE_STEPS = 400


def register_envs() -> None:
    """Register the environments with Gymnasium (idempotent: safe to call again)."""
    import gymnasium as gym

    for env_id in ENV_IDS:
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point="parachute_env.envs.glide:ParachuteGlideEnv",
                vector_entry_point="parachute_env.envs.glide_vector:ParachuteGlideVectorEnv",
                kwargs={} if env_id == "ParachuteGlide-v0" else {"preset": env_id},
                # gym.make adds a TimeLimit wrapper with this limit (or its own max_episode_steps=N);
                # the env truncates itself on the same step, so the final info says "time_limit".
                max_episode_steps=MAX_EPISODE_STEPS,
            )


register_envs()

from . import envs  # noqa: E402  (parachute_env.envs without an explicit import)
from . import dynamics, guidance, params, results, simulate, stability, validate, wind  # noqa: E402,F401
