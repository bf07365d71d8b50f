"""ParachuteGlide: the 5-DOF gliding-parachute model of de Matteis and de Socio, its winds, a fast
batch integrator, stability analysis, and Gymnasium environments.

Importing the package registers ``ParachuteGlide-v0`` (``gymnasium.make("ParachuteGlide-v0")``);
``gymnasium.make("parachute_env:ParachuteGlide-v0")`` imports it on the fly.
"""

from .params import GlideParams

__all__ = ["GlideParams", "register_envs"]
__version__ = "0.1.0"

ENV_IDS = ("ParachuteGlide-v0",)


def register_envs() -> None:
    """Register the environments with Gymnasium (idempotent: safe to call again)."""
    import gymnasium as gym

    if "ParachuteGlide-v0" not in gym.registry:
        gym.register(
            id="ParachuteGlide-v0",
            entry_point="parachute_env.envs.glide:ParachuteGlideEnv",
            vector_entry_point="parachute_env.envs.glide_vector:ParachuteGlideVectorEnv",
            # No TimeLimit wrapper: the envs truncate themselves after config["max_episode_steps"]
            # (400) steps, so that the final info can say "time_limit" like every other ending.
        )


register_envs()
