"""List the shipped training recipes (agents/recipes/*.yml), or print one as YAML:

    parachute-glide recipes
    parachute-glide recipes --show gusty-pred
"""

from __future__ import annotations

import argparse


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="parachute-glide recipes", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--show", metavar="NAME_OR_PATH", help="print this recipe's fields as YAML")
    return ap


def run(argv=None):
    """The command; returns the recipes listed ({name: Recipe})."""
    from agents.recipes import RECIPES, RecipeError, load_recipe

    ap = build_parser()
    args = ap.parse_args(argv)
    if args.show is not None:
        import yaml

        try:
            recipe = load_recipe(args.show)
        except RecipeError as err:
            ap.error(str(err))
        print(yaml.safe_dump(recipe.to_dict(), sort_keys=False), end="")
        return {recipe.name: recipe}
    recipes = {name: load_recipe(name) for name in RECIPES}
    width = max(map(len, recipes))
    for name, r in recipes.items():
        init = f", fine-tunes {r.init}" if r.init else ""
        print(f"{name:<{width}}  {r.env_id}, {r.algo}, {r.total_timesteps:,} steps{init}: {r.description}")
    return recipes


def main(argv=None) -> int:
    run(argv)
    return 0
