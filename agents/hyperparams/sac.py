"""``--conf-file agents.hyperparams.sac``: the entries of sac.yml, for rl-zoo3 (see the package)."""

from . import load

hyperparams = load("sac")
