"""The constant-aim oracle of a task, and how well a network learns its correction from the observations.

    python scripts/aim_oracle.py --env-id ParachuteGlideGusty-v0 --episodes 200 --seed 50000
    python scripts/aim_oracle.py --env-id ParachuteGlideGusty-v0 --episodes 200 --seed 50000 \\
        --fit-episodes 60000 --fit-seed 340000 --moments 6

First (:func:`agents.oracle.constant_aim_oracle`): on ``--episodes`` episodes from ``--seed``, the
aim correction, constant over each episode, that the fixed-point iteration finds for the guidance
law (``--law wind_id``, the law of the Gusty recipe, or ``default``) in ``--iterations`` flights of
each episode; printed per flight, the iterate's and the best-so-far's median miss / CEP90 (flight 0:
the law itself), then the median and 90th percentile of the size of the correction. It knows each
episode's outcome: a yardstick, not a controller.

Then, with ``--fit-episodes M``: the oracle on M episodes from ``--fit-seed`` (in chunks of
``--chunk``) labels ``--per-episode`` states of each settled episode (miss <= 0.05 L) with its aim;
a network (:func:`agents.oracle.fit_aim_regressor`) is fitted on all chunks but the last, whose
samples measure its error on unseen episodes (median and 90th percentile of |predicted - oracle aim|,
L, beside those of predicting no correction, |oracle aim|); finally the fit flies the evaluation episodes as a controller (:class:`agents.oracle.RegressedAim`).
``--moments K`` adds K Legendre moments of the identified wind over the remaining height to what the
network sees. ``--fit-inputs params`` fits the same network from each episode's own parameters
(:data:`agents.oracle.PARAM_NAMES`: theta0, target, wind omega, amplitude and phase, everything the
task draws) instead of the observations: a bound on what any controller could learn of the
correction at that network size and data, and no controller itself, so it is not flown.
``--save-samples F.npz`` keeps the labelled samples; ``--load-samples F.npz`` fits on them again
(another ``--fit-steps``, ``--width`` or ``--fit-inputs``) without labelling, the file's episodes
and settings taking the place of the ones given; ``--fit-chunks K`` fits on the first K chunks only.
Seeds: the fit's episodes (``--fit-seed``, 340000-399999 and 2000000-2159999 in the README) are
training data; they must not overlap the evaluation episodes (the README's Seeds paragraph lists
every range).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import time

import gymnasium as gym
import numpy as np

from agents.evaluation import evaluate
from agents.oracle import LAWS, RegressedAim, aim_samples, constant_aim_oracle, fit_aim_regressor
from agents.training import check_env_id
from parachute_env.validate import whole_number

#: What a saved sample file must agree on with the run that loads it.
SAMPLE_KEYS = ("env_id", "law", "iterations", "per_episode", "moments", "fit_seed", "fit_episodes", "chunk")


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env-id", default="ParachuteGlideGusty-v0")
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--seed", type=int, default=50000)
    ap.add_argument("--iterations", type=int, default=8, help="fixed-point iterations per episode")
    ap.add_argument("--law", choices=LAWS, default="wind_id")
    ap.add_argument("--fit-episodes", type=int, default=0, help="episodes labelled for the fit (0: no fit)")
    ap.add_argument("--fit-seed", type=int, default=340000)
    ap.add_argument("--chunk", type=int, default=4000, help="episodes per labelling batch; the last is held out")
    ap.add_argument("--per-episode", type=int, default=8, help="labelled states per settled episode")
    ap.add_argument("--moments", type=int, default=0, help="wind moments added to the network's input")
    ap.add_argument("--fit-steps", type=int, default=4000)
    ap.add_argument("--width", type=int, default=256)
    ap.add_argument("--fit-inputs", choices=("obs", "params"), default="obs",
                    help="what the network reads: the policy's observations, or each episode's drawn parameters")
    ap.add_argument("--fit-chunks", type=int, default=0,
                    help="fit on the first K chunks only (0: all but the held-out last one), for a scaling curve")
    ap.add_argument("--save-samples", type=pathlib.Path, help="write the labelled samples to this .npz")
    ap.add_argument("--load-samples", type=pathlib.Path, help="fit on the samples of this .npz instead of labelling")
    ap.add_argument("--json", type=pathlib.Path)
    args = ap.parse_args(argv)
    try:
        check_env_id(args.env_id)
        whole_number("--seed", args.seed, 0)
        whole_number("--fit-seed", args.fit_seed, 0)
        whole_number("--episodes", args.episodes, 1)
        whole_number("--iterations", args.iterations, 1)
        whole_number("--fit-episodes", args.fit_episodes, 0)
        whole_number("--chunk", args.chunk, 1)
        whole_number("--per-episode", args.per_episode, 1)
        whole_number("--moments", args.moments, 0)
        whole_number("--fit-steps", args.fit_steps, 1)
        whole_number("--width", args.width, 1)
        whole_number("--fit-chunks", args.fit_chunks, 0)
        if args.fit_episodes and args.fit_chunks >= args.fit_episodes // args.chunk:
            raise ValueError(f"--fit-chunks {args.fit_chunks} leaves no held-out chunk of the "
                             f"{args.fit_episodes // args.chunk}")
        if args.fit_episodes and (args.fit_episodes < 2 * args.chunk or args.fit_episodes % args.chunk):
            raise ValueError(f"--fit-episodes must be a multiple of --chunk {args.chunk}, at least two chunks (one to "
                             f"fit, one held out), got {args.fit_episodes}")
        if args.fit_episodes:
            _check_apart(args, f"--fit-seed {args.fit_seed} (episodes")
    except ValueError as exc:
        ap.error(str(exc))
    for path in (args.json, args.save_samples):
        if path is not None and not path.parent.is_dir():
            ap.error(f"cannot write {path}: no folder {path.parent}")
    if args.load_samples is not None and args.save_samples is not None:
        ap.error("--save-samples with --load-samples would write the samples it read: give one of them")
    if not args.fit_episodes and args.load_samples is None:
        fit_only = (("fit_inputs", "--fit-inputs"), ("fit_chunks", "--fit-chunks"), ("save_samples", "--save-samples"))
        for dest, flag in fit_only:
            if dest in _given(ap, sys.argv[1:] if argv is None else argv):
                ap.error(f"{flag} needs a fit: give --fit-episodes or --load-samples")
    saved = None
    if args.load_samples is not None:
        saved = _load_samples(ap, args, sys.argv[1:] if argv is None else argv)

    t0 = time.perf_counter()
    oracle = constant_aim_oracle(args.env_id, args.episodes, args.seed, iterations=args.iterations, law=args.law)
    print(f"{args.env_id}, law {args.law}, {args.episodes} episodes from seed {args.seed}: median / CEP90 (L)")
    for k, row in enumerate(oracle["history"]):
        it, best = row["iterate"], row["best"]
        print(f"  flight {k}: {it['median_miss']:.3f} / {it['cep90']:.3f}   best so far {best['median_miss']:.3f} / "
              f"{best['cep90']:.3f}   failed {best['failure_rate']:.1%}")
    size = np.hypot(*oracle["aim"].T)
    out: dict = {"env_id": args.env_id, "law": args.law, "episodes": args.episodes, "seed": args.seed,
                 "oracle": oracle["history"], "oracle_aim_median": float(np.median(size)),
                 "oracle_aim_p90": float(np.quantile(size, 0.9))}
    print(f"  |aim| median / p90 {out['oracle_aim_median']:.3f} / {out['oracle_aim_p90']:.3f} L "
          f"({time.perf_counter() - t0:.0f} s)", flush=True)

    if args.fit_episodes:
        if saved is not None:
            chunks, settled = saved
        else:
            rng = np.random.default_rng(args.fit_seed)
            chunks, settled = [], []
            for start in range(0, args.fit_episodes, args.chunk):
                n = args.chunk  # --fit-episodes is a whole number of chunks
                s = aim_samples(args.env_id, n, args.fit_seed + start, iterations=args.iterations, law=args.law,
                                per_episode=args.per_episode, moments=args.moments, rng=rng)
                chunks.append(s)
                settled.append(s["settled"])
                print(f"  labelled episodes {args.fit_seed + start}-{args.fit_seed + start + n - 1}: "
                      f"{s['settled']:.1%} settled, {len(s['x'])} samples", flush=True)
            if args.save_samples is not None:
                _save_samples(args, chunks, settled)
        key = "x" if args.fit_inputs == "obs" else "params"
        if args.fit_chunks >= len(chunks):
            ap.error(f"--fit-chunks {args.fit_chunks} leaves no held-out chunk of the {len(chunks)}")
        fit_on = chunks[:args.fit_chunks or len(chunks) - 1]
        x = np.concatenate([c[key] for c in fit_on])
        y = np.concatenate([c["y"] for c in fit_on])
        if not len(x) or not len(chunks[-1]["x"]):
            ap.error("no settled episode to fit on or to hold out: give more --fit-episodes or --iterations")
        t1 = time.perf_counter()
        predict = fit_aim_regressor(x, y, steps=args.fit_steps, width=args.width, seed=args.fit_seed)

        def error(c):
            e = np.hypot(*(predict(c[key]) - c["y"]).T)
            return {"median": float(np.median(e)), "p90": float(np.quantile(e, 0.9))}

        zero = np.hypot(*chunks[-1]["y"].T)
        fit = {"samples": len(x), "episodes": len(fit_on) * args.chunk, "held_out_samples": len(chunks[-1]["x"]),
               "settled": float(np.mean(settled)),
               # "fitted": on the first 50,000 of the samples fitted (enough for a median and a p90)
               "inputs": args.fit_inputs,
               "fitted": error({key: x[:50000], "y": y[:50000]}), "held_out": error(chunks[-1]),
               "held_out_zero": {"median": float(np.median(zero)), "p90": float(np.quantile(zero, 0.9))},
               "fit_s": time.perf_counter() - t1}
        flown = None
        if args.fit_inputs == "obs":  # a fit from the episode's parameters is a bound, not a controller
            full = gym.make(args.env_id).unwrapped.config
            flown = evaluate(RegressedAim(full, predict, args.law, args.moments), args.episodes, args.seed,
                             env_id=args.env_id).to_dict()
            fit["flown"] = {k: flown[k] for k in ("median_miss", "cep90", "failure_rate")}
        out["fit"] = fit
        print(f"  fit from the {args.fit_inputs} on {fit['samples']} samples ({fit['fit_s']:.0f} s): "
              f"|aim error| median / p90 fitted "
              f"{fit['fitted']['median']:.3f} / {fit['fitted']['p90']:.3f}, held-out episodes "
              f"{fit['held_out']['median']:.3f} / {fit['held_out']['p90']:.3f} L ({fit['held_out_samples']} samples; "
              f"no correction: {fit['held_out_zero']['median']:.3f} / {fit['held_out_zero']['p90']:.3f} L)")
        if flown is not None:
            print(f"  flown on the evaluation episodes: {flown['median_miss']:.3f} / {flown['cep90']:.3f} L, "
                  f"failed {flown['failure_rate']:.1%}")
    if args.json is not None:
        args.json.write_text(json.dumps(out, indent=1) + "\n")
    return out


def _save_samples(args, chunks: list, settled: list) -> None:
    meta = {k: getattr(args, k) for k in SAMPLE_KEYS}
    arrays = {f"{name}_{i}": c[name] for i, c in enumerate(chunks) for name in ("x", "y", "episode", "params", "step")}
    np.savez_compressed(args.save_samples, meta=json.dumps(meta), settled=np.asarray(settled), **arrays)
    print(f"  samples saved to {args.save_samples}")


def _check_apart(args, what: str, verb: str = "overlaps") -> None:
    """ValueError where the fit's episodes overlap the evaluation episodes (``what`` names the former)."""
    if args.fit_seed < args.seed + args.episodes and args.seed < args.fit_seed + args.fit_episodes:
        raise ValueError(f"{what} {args.fit_seed}-{args.fit_seed + args.fit_episodes - 1}) {verb} the "
                         f"evaluation episodes {args.seed}-{args.seed + args.episodes - 1}")


_UNSET = object()


def _given(ap, argv) -> set:
    """The ``dest`` of every option given in ``argv`` (whatever its value: a default typed out counts):
    ``argv`` parsed again by a copy of ``ap`` whose every default is a marker no value can equal."""
    import copy

    probe = copy.deepcopy(ap)
    probe.set_defaults(**{dest: _UNSET for dest in vars(ap.parse_args(argv))})
    return {dest for dest, value in vars(probe.parse_args(argv)).items() if value is not _UNSET}


def _load_samples(ap, args, argv):
    """The chunks of a ``--save-samples`` file; its episodes and labelling settings replace the
    ones given, each of which, where given, must agree with the file's."""
    if not args.load_samples.is_file():
        ap.error(f"--load-samples {args.load_samples}: no such file")
    with np.load(args.load_samples) as f:
        meta = json.loads(str(f["meta"]))
        if set(meta) != set(SAMPLE_KEYS):
            ap.error(f"--load-samples {args.load_samples} is not a sample file of this script (keys {sorted(meta)})")
        given = _given(ap, argv)
        for k in SAMPLE_KEYS:
            if k in given and getattr(args, k) != meta[k]:
                ap.error(f"--{k.replace('_', '-')} {getattr(args, k)} differs from the {meta[k]!r} of "
                         f"--load-samples {args.load_samples}")
            setattr(args, k, meta[k])
        n = int(args.fit_episodes) // int(args.chunk)
        chunks = [{name: f[f"{name}_{i}"] for name in ("x", "y", "episode", "params", "step")} for i in range(n)]
        settled = [float(v) for v in f["settled"]]
    try:
        _check_apart(args, "the samples (episodes", "overlap")
    except ValueError as exc:
        ap.error(str(exc))
    print(f"  loaded {sum(len(c['x']) for c in chunks)} samples of episodes {args.fit_seed}-"
          f"{args.fit_seed + args.fit_episodes - 1} from {args.load_samples}")
    return chunks, settled


if __name__ == "__main__":
    main()
