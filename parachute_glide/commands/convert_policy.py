"""Convert policy folders of the older, pickle-based format to the safe one.

    parachute-glide convert-policy agents/policies/*/ agents/policies/runs/*/

For each folder that holds ``vecnormalize.pkl`` (an SB3 VecNormalize pickle): loads it, trusted,
writes its statistics, the algorithm and the spaces as numbers into ``policy.json``, checks that the
folder now loads without the pickle to a policy whose actions on a batch of observations are
identical to the pickle-based one's, and only then deletes the pickle. A folder already converted is
left as it is; one whose check fails keeps its pickle (and loses the new policy.json).

Run it only on folders you trust: reading the pickle runs whatever code it holds.

    parachute-glide convert-policy --checkpoint RUN 4000000 --out OUT [--like DIR]

writes the checkpoint of the training run RUN at 4000000 steps (``RUN/checkpoints/ALGO_4000000_steps.zip``
and ``ALGO_vecnormalize_4000000_steps.pkl``, as ``parachute-glide train --checkpoint-freq`` writes them)
as the policy folder OUT in the safe format, with the residual set-up (``residual.json``)
and ``train_args.json`` of DIR (default RUN). A run that was killed before it finished keeps its
checkpoints in its hidden staging folder ``.OUT.partial-*`` beside OUT (one stopped by an exception
or Ctrl-C removes it): give that as RUN and a finished run of the same command as DIR, whose
algorithm, task and residual set-up must match RUN's where RUN records them. OUT is built beside
itself and put in place whole; it may not be RUN or DIR, or lie inside or around them. For PPO, SB3
saves the checkpoint "at N steps" at the step where its count reaches N, inside a rollout: its
weights are those of the last update before it and its observation statistics those of the steps
so far. Where N ends a rollout, its weights are, to the bit, those of the same command run for one
rollout less (N - n_envs x n_steps steps), and its statistics those of the run to N (tested).
"""

from __future__ import annotations

import argparse
import json
import pathlib

import gymnasium as gym
import numpy as np

from parachute_env._outputs import write_text

#: The policy folder's files (agents.training's names; that module, which loads torch, is imported
#: only when a folder is converted).
MODEL_FILE, POLICY_FILE, LEGACY_NORM_FILE = "model.zip", "policy.json", "vecnormalize.pkl"


def probe_observations(space, n: int = 512, seed: int = 0) -> np.ndarray:
    """Observations spread over the whole (finite) observation space, its corners and zero."""
    rng = np.random.default_rng(seed)
    low, high = np.asarray(space.low, np.float64), np.asarray(space.high, np.float64)
    obs = rng.uniform(low, high, (n, low.size))
    obs[0], obs[1], obs[2] = low, high, 0.0
    return obs.astype(np.float32)


def convert(folder) -> str:
    """Convert one folder; returns what was done ("converted" or "already converted")."""
    from agents.training import _load_model_trusted, load_policy, policy_record, policy_task

    import pickle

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
    with open(folder / LEGACY_NORM_FILE, "rb") as f:  # VecNormalize.load without an env to attach (trusted)
        vecnorm = pickle.load(f)
    write_record(folder, policy_record(model, vecnorm))
    try:
        # the env's own observations: a residual policy builds the rest of what its model reads from them
        obs = probe_observations(gym.make(env_id, config=cfg).observation_space)
        safe = load_policy(folder, config=cfg, env_id=env_id)
        if not np.array_equal(safe(obs), legacy(obs)):
            raise RuntimeError(f"{folder}: the converted policy acts differently from the pickle-based one; "
                               f"{LEGACY_NORM_FILE} kept")
    except BaseException:
        if (folder / LEGACY_NORM_FILE).is_file():  # else a concurrent run converted it: its policy.json stays
            (folder / POLICY_FILE).unlink(missing_ok=True)
        raise
    (folder / LEGACY_NORM_FILE).unlink(missing_ok=True)
    return "converted"


def write_record(folder, record: dict) -> pathlib.Path:
    """Write ``record`` as ``folder``'s policy.json whole, under a temporary name of this process's
    own (parachute_env._outputs.write_text), so that concurrent runs never share one."""
    return write_text(pathlib.Path(folder) / POLICY_FILE, json.dumps(record, indent=1))


#: What a checkpoint's --like folder must share with the run that wrote it (train_args.json keys).
SETUP_KEYS = ("algo", "env_id", "env_config", "residual_scale", "residual_mode", "wind_features", "guidance_gains",
              "predictor", "predictor_gain", "predictor_every", "predictor_outside", "predictor_fade", "recipe")
#: What a record without a key of SETUP_KEYS had (runs from before the key existed).
SETUP_DEFAULTS = {"predictor": "False", "predictor_gain": "0.5", "predictor_every": "1",
                  "predictor_outside": "False", "predictor_fade": "0.0"}


def from_checkpoint(run, steps: int, out, like=None) -> pathlib.Path:
    """Write the checkpoint of the training-run folder ``run`` at ``steps`` as the policy folder
    ``out`` (safe format, checked by :func:`convert`), with the residual set-up and
    ``train_args.json`` of ``like`` (default ``run``); ``train_args.json`` gains ``checkpoint``
    (the run folder and the steps). The folder is built beside ``out`` and replaces it whole, so a
    failure leaves ``out`` as it was. ValueError naming what is missing or does not match."""
    import shutil

    from agents.training import check_policy_out, replace_folder, staging_folder

    run, out = pathlib.Path(run), pathlib.Path(out)
    like = run if like is None else pathlib.Path(like)
    steps = int(steps)
    for name, other in (("RUN", run), ("--like", like)):
        a, b = out.resolve(), other.resolve()
        if a == b or a in b.parents or b in a.parents:
            raise ValueError(f"--out {out} must lie apart from {name} {other}")
    models = sorted(p for p in (run / "checkpoints").glob(f"*_{steps}_steps.zip") if "vecnormalize" not in p.name)
    if len(models) != 1:
        raise ValueError(f"{run / 'checkpoints'} holds {len(models)} checkpoints at {steps} steps, not one")
    prefix = models[0].name[: -len(f"_{steps}_steps.zip")]
    norm = run / "checkpoints" / f"{prefix}_vecnormalize_{steps}_steps.pkl"
    if not norm.is_file():
        raise ValueError(f"{norm} is missing: the run was not written with parachute-glide train --checkpoint-freq")
    args_file = like / "train_args.json"
    if not args_file.is_file():
        raise ValueError(f"{like} has no train_args.json: give --like a finished run of the same command")
    record = json.loads(args_file.read_text())
    if (run / "train_args.json").is_file() and like != run:
        own = json.loads((run / "train_args.json").read_text())
        differ = [k for k in SETUP_KEYS if own.get(k, SETUP_DEFAULTS.get(k)) != record.get(k, SETUP_DEFAULTS.get(k))]
        if differ:
            raise ValueError(f"--like {like} was trained with other {differ} than {run}")
    check_policy_out(out)
    staging = staging_folder(out)
    try:
        shutil.copy(models[0], staging / MODEL_FILE)
        shutil.copy(norm, staging / LEGACY_NORM_FILE)
        if (like / "residual.json").is_file():
            shutil.copy(like / "residual.json", staging / "residual.json")
        record["checkpoint"] = {"run": str(run), "steps": steps}
        (staging / "train_args.json").write_text(json.dumps(record, indent=1))
        convert(staging)
        replace_folder(staging, out)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return out


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="parachute-glide convert-policy", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("folders", nargs="*", type=pathlib.Path, metavar="DIR", help="policy folders (trusted)")
    ap.add_argument("--checkpoint", nargs=2, metavar=("RUN", "STEPS"),
                    help="write RUN's checkpoint at STEPS as the policy folder --out (trusted)")
    ap.add_argument("--out", type=pathlib.Path)
    ap.add_argument("--like", type=pathlib.Path, help="take the residual set-up and train_args.json from here")
    return ap


def run(argv=None) -> dict:
    """The command; returns {folder: what was done}."""
    ap = build_parser()
    args = ap.parse_args(argv)
    if args.checkpoint is not None:
        if args.folders or args.out is None:
            ap.error("--checkpoint RUN STEPS takes --out OUT and no folders")
        run, steps = args.checkpoint
        if not steps.isdigit():
            ap.error(f"--checkpoint: STEPS must be a whole number, got {steps!r}")
        try:
            out = from_checkpoint(run, int(steps), args.out, args.like)
        except ValueError as exc:
            ap.error(str(exc))
        print(f"{out}: written from {run} at {steps} steps")
        return {str(out): "written"}
    if args.out is not None or args.like is not None:
        ap.error("--out and --like go with --checkpoint RUN STEPS")
    if not args.folders:
        ap.error("give policy folders, or --checkpoint RUN STEPS --out OUT")
    for folder in args.folders:
        if not (folder / MODEL_FILE).is_file():
            ap.error(f"{folder} is not a policy folder: it has no {MODEL_FILE}")
    done = {}
    for folder in args.folders:
        done[str(folder)] = convert(folder)
        print(f"{folder}: {done[str(folder)]}")
    return done


def main(argv=None) -> int:
    run(argv)
    return 0
