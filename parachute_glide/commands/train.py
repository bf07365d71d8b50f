"""Train a policy from a recipe (agents/recipes/*.yml; `parachute-glide recipes` lists them):

    parachute-glide train --recipe gusty-pred --seed 100000 --out policies/gusty
    parachute-glide train --recipe v0 --seed 0 --out runs/v0 --total-timesteps 200000 --set hyperparams.gamma=0.99
    parachute-glide train --recipe v0-wide --seed 0 --out runs/v0-wide --init-policy runs/v0

Writes OUT/model.zip and OUT/policy.json (load with agents.training.load_policy), residual.json,
the evaluation log (OUT/evaluations.npz, the best model), checkpoints and OUT/train_args.json (the
recipe and the keywords of agents.training.train it ran). The run writes into a hidden folder
beside OUT, which replaces OUT whole at the end: an interrupted run leaves OUT as it was.
An OUT in the package's shipped policies (agents/policies) is refused unless --replace-shipped.
A recipe with ``init`` fine-tunes that recipe's run at the same seed: give its folder as
--init-policy. A recipe is a file: --recipe also takes the path of a .yml file, and --set changes
one field (dotted into the nested ones: total_timesteps, hyperparams.gamma, residual.scale, ...).
"""

from __future__ import annotations

import argparse
import pathlib
import shlex
import sys

from parachute_glide._args import add_alias


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="parachute-glide train", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--recipe", help="a shipped recipe's name (--list) or the path of a recipe .yml file")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=pathlib.Path, default=pathlib.Path("policies/latest"), help="the policy folder")
    ap.add_argument("--total-timesteps", type=int, help="environment steps (default: the recipe's)")
    add_alias(ap, "--steps", "--total-timesteps", dest="total_timesteps", type=int)
    ap.add_argument("--n-envs", type=int, help="parachutes per rollout, one batched physics call (default: the recipe's)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="override a recipe field (VALUE read as YAML), e.g. hyperparams.learning_rate=1.0e-4; repeatable")
    ap.add_argument("--init-policy", type=pathlib.Path,
                    help="start from this policy folder's weights (the run of the recipe's init at this seed)")
    ap.add_argument("--eval-freq", type=int, help="environment steps between evaluations (0: off; default: the recipe's)")
    ap.add_argument("--n-eval-episodes", type=int, help="episodes per evaluation (default: the recipe's)")
    add_alias(ap, "--eval-episodes", "--n-eval-episodes", dest="n_eval_episodes", type=int)
    ap.add_argument("--checkpoint-freq", type=int, default=0, help="environment steps between checkpoints (0: off)")
    ap.add_argument("--tensorboard", help="TensorBoard log folder")
    ap.add_argument("--no-progress", action="store_true")
    ap.add_argument("--list", action="store_true", help="list the shipped recipes and exit")
    ap.add_argument("--replace-shipped", action="store_true",
                    help="let --out be a folder of the shipped policies (agents/policies), which it replaces")
    return ap


def parse_set(items) -> dict:
    """``KEY=VALUE`` strings as a dict, each VALUE read as YAML (``1e-4`` stays text: write ``1.0e-4``)."""
    import yaml

    out = {}
    for item in items:
        key, eq, value = item.partition("=")
        if not eq or not key:
            raise ValueError(f"--set takes KEY=VALUE, got {item!r}")
        out[key.strip()] = yaml.safe_load(value)
    return out


def resolve(ap, args):
    """The recipe and the run options of parsed ``args`` (argparse errors for bad ones), before
    anything is computed."""
    from agents.recipes import RecipeError, load_recipe

    if args.recipe is None:
        ap.error("give --recipe NAME (--list lists them) or the path of a recipe file")
    try:
        recipe = load_recipe(args.recipe)
        changes = parse_set(args.set)
        if args.total_timesteps is not None:
            changes["total_timesteps"] = args.total_timesteps
        if args.n_envs is not None:
            changes["n_envs"] = args.n_envs
        if changes:
            recipe = recipe.override(changes)
        options = {"checkpoint_freq": args.checkpoint_freq, "tensorboard": args.tensorboard,
                   "progress_bar": not args.no_progress}
        for key in ("eval_freq", "n_eval_episodes", "init_policy"):
            if getattr(args, key) is not None:
                options[key] = getattr(args, key)
        if args.checkpoint_freq < 0:
            raise ValueError(f"--checkpoint-freq must be >= 0, got {args.checkpoint_freq}")
        if args.eval_freq is not None and args.eval_freq < 0:
            raise ValueError(f"--eval-freq must be >= 0, got {args.eval_freq}")
        if args.n_eval_episodes is not None and args.n_eval_episodes < 1:
            raise ValueError(f"--n-eval-episodes must be >= 1, got {args.n_eval_episodes}")
        if args.init_policy is not None and not (args.init_policy / "model.zip").is_file():
            raise ValueError(f"--init-policy {args.init_policy}: no model.zip there")
        recipe.train_kwargs(seed=args.seed, **options)  # a fine-tuning recipe without --init-policy, a bad seed
    except (RecipeError, ValueError) as err:
        ap.error(str(err))
    from agents.training import check_policy_out

    shipped = shipped_folder(args.out)
    if shipped is not None and not args.replace_shipped:
        ap.error(f"--out {args.out} is the shipped policy folder {shipped} (or lies in it): training there would "
                 "replace what the package ships; choose another --out, or give --replace-shipped")
    try:
        check_policy_out(args.out)
    except ValueError as exc:
        ap.error(f"--out: {exc}")
    return recipe, options


def shipped_folder(out) -> pathlib.Path | None:
    """The folder of the package's shipped policies (agents/policies) that ``out`` is, lies in, or
    holds; None if none."""
    import agents

    root = (pathlib.Path(agents.__file__).resolve().parent / "policies")
    out = pathlib.Path(out).resolve()
    if out == root or root in out.parents or out in root.parents:
        return root
    return None


def run(argv=None):
    """The command; returns the trained model (None for --list)."""
    ap = build_parser()
    args = ap.parse_args(argv)
    if args.list:
        from parachute_glide.commands.recipes import main as list_recipes

        list_recipes([])
        return None
    recipe, options = resolve(ap, args)
    from agents.recipes import train_recipe

    command = shlex.join(["parachute-glide", "train", *(sys.argv[1:] if argv is None else argv)])
    model, out = train_recipe(recipe, seed=args.seed, out_dir=args.out, command=command, **options)
    print(f"saved {out / 'model.zip'} and {out / 'policy.json'}")
    return model


def main(argv=None) -> int:
    run(argv)
    return 0
