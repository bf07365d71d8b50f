"""``--conf-file agents.hyperparams.ppo``: the entries of ppo.yml, for rl-zoo3 (see the package)."""

from . import load

hyperparams = load("ppo")
