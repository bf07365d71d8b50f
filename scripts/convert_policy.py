"""Convert policy folders of the older, pickle-based format to the safe one.

    python scripts/convert_policy.py agents/policies/*

For each folder that holds ``vecnormalize.pkl`` (an SB3 VecNormalize pickle): loads it, trusted,
writes its statistics, the algorithm and the spaces as numbers into ``policy.json``, checks that the
folder now loads without the pickle to a policy whose actions on a batch of observations are
identical to the pickle-based one's, and only then deletes the pickle. A folder already converted is
left as it is; one whose check fails keeps its pickle (and loses the new policy.json).

Run it only on folders you trust: reading the pickle runs whatever code it holds.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import sys

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from agents.training import (LEGACY_NORM_FILE, MODEL_FILE, POLICY_FILE, _load_model_trusted,  # noqa: E402
                             load_policy, policy_record, policy_task)


def probe_observations(space, n: int = 512, seed: int = 0) -> np.ndarray:
    """Observations spread over the whole (finite) observation space, its corners and zero."""
    rng = np.random.default_rng(seed)
    low, high = np.asarray(space.low, np.float64), np.asarray(space.high, np.float64)
    obs = rng.uniform(low, high, (n, low.size))
    obs[0], obs[1], obs[2] = low, high, 0.0
    return obs.astype(np.float32)


def convert(folder) -> str:
    """Convert one folder; returns what was done ("converted" or "already converted")."""
    from stable_baselines3.common.vec_env import VecNormalize

    from agents.training import make_vec_env

    folder = pathlib.Path(folder)
    if not (folder / MODEL_FILE).is_file():
        raise ValueError(f"{folder} is not a policy folder: it has no {MODEL_FILE}")
    if not (folder / LEGACY_NORM_FILE).is_file():
        if (folder / POLICY_FILE).is_file():
            return "already converted"
        raise ValueError(f"{folder} has neither {LEGACY_NORM_FILE} nor {POLICY_FILE}")
    env_id, cfg = policy_task(folder)
    legacy = load_policy(folder, config=cfg, env_id=env_id, trusted=True)
    model = _load_model_trusted(folder / MODEL_FILE)
    env = make_vec_env(1, 0, cfg, env_id=env_id, training=False)
    vecnorm = VecNormalize.load(str(folder / LEGACY_NORM_FILE), env.venv)
    record = policy_record(model, vecnorm)
    tmp = folder / f".{POLICY_FILE}.partial"
    tmp.write_text(json.dumps(record, indent=1))
    os.replace(tmp, folder / POLICY_FILE)
    try:
        obs = probe_observations(model.observation_space)
        safe = load_policy(folder, config=cfg, env_id=env_id)
        if not np.array_equal(safe(obs), legacy(obs)):
            raise RuntimeError(f"{folder}: the converted policy acts differently from the pickle-based one; "
                               f"{LEGACY_NORM_FILE} kept")
    except BaseException:
        (folder / POLICY_FILE).unlink(missing_ok=True)
        raise
    (folder / LEGACY_NORM_FILE).unlink()
    return "converted"


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folders", nargs="+", type=pathlib.Path, metavar="DIR", help="policy folders (trusted)")
    args = ap.parse_args(argv)
    for folder in args.folders:
        if not (folder / MODEL_FILE).is_file():
            ap.error(f"{folder} is not a policy folder: it has no {MODEL_FILE}")
    done = {}
    for folder in args.folders:
        done[str(folder)] = convert(folder)
        print(f"{folder}: {done[str(folder)]}")
    return done


if __name__ == "__main__":
    main()
