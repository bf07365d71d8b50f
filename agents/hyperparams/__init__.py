"""rl-zoo3 hyperparameters for every registered id (``parachute_env.ENV_IDS``), one YAML file per
algorithm: ``ppo.yml``, the recipe of the shipped PPO policies, and ``sac.yml``, the SAC set-up of the
README's SAC run I (behind the guidance baseline there, a starting point). Give rl-zoo3 the file from a checkout,
``--conf-file agents/hyperparams/ppo.yml``, or the module of the same name from wherever the
package is installed, ``--conf-file agents.hyperparams.ppo`` (rl-zoo3 reads its ``hyperparams``).

>>> import parachute_env
>>> from agents.hyperparams import load
>>> sorted(load("ppo")) == sorted(parachute_env.ENV_IDS)
True
"""

from __future__ import annotations

import pathlib

__all__ = ["ALGOS", "conf_file", "load"]

ALGOS = ("ppo", "sac")
_HERE = pathlib.Path(__file__).resolve().parent


def conf_file(algo: str) -> pathlib.Path:
    """The YAML file of ``algo`` (one of ALGOS), for rl-zoo3's ``--conf-file``."""
    if algo not in ALGOS:
        raise ValueError(f"algo must be one of {ALGOS}, got {algo!r}")
    return _HERE / f"{algo}.yml"


def load(algo: str) -> dict:
    """The hyperparameters of ``algo`` by env id, as rl-zoo3 reads them (``yaml.safe_load``)."""
    import yaml

    with open(conf_file(algo)) as f:
        return yaml.safe_load(f)
