"""Training recipes as files (agents.recipes): every shipped YAML loads, a bad field is a named
error, and each shipped policy folder's train_args.json is what its recipe trains, key by key."""

import dataclasses
import json
import pathlib

import pytest

from agents.recipes import RECIPE_DIR, RECIPES, Recipe, RecipeError, load_recipe, train_recipe

ROOT = pathlib.Path(__file__).resolve().parents[1]
POLICIES = ROOT / "agents" / "policies"
#: The family of a run folder (FAMILY-ppo-sSEED) -> the recipe that trains it; LargeTilt's seed runs
#: are the largetilt recipe at 4 million steps (the shipped ppo-largetilt is the recipe itself).
FAMILY_RECIPES = {"v0": "v0", "v0Wide": "v0-wide", "CalmTurn": "calm-turn", "GustyPred": "gusty-pred",
                  "LargeTilt": "largetilt", "Unstable": "unstable", "UnstableWide": "unstable-wide",
                  "FieldResidual": "field-residual", "FieldEKFResidual": "field-ekf-residual"}
FAMILY_STEPS = {"LargeTilt": 4_000_000}
#: The run family each fine-tuning recipe starts from.
INIT_FAMILIES = {"v0": "v0", "unstable": "Unstable"}


def _folders():
    out = [("largetilt", POLICIES / "ppo-largetilt", None)]
    for family, recipe in FAMILY_RECIPES.items():
        # the shipped recipes' runs, and those of a recipe the package no longer ships (outside it)
        for runs in (POLICIES / "runs", ROOT / "experiments" / "field-runs"):
            for folder in sorted(runs.glob(f"{family}-ppo-s*")):
                out.append((recipe, folder, FAMILY_STEPS.get(family)))
    return out


SHIPPED = _folders()


def test_every_shipped_recipe_is_a_file_that_loads():
    assert sorted(p.stem for p in RECIPE_DIR.glob("*.yml")) == sorted(RECIPES)
    for name in RECIPES:
        recipe = load_recipe(name)
        assert recipe.name == name and recipe.description
        assert load_recipe(RECIPE_DIR / f"{name}.yml") == recipe  # by path too
        assert Recipe.from_dict(recipe.to_dict()) == recipe  # the file format round-trips
        if recipe.init is not None:  # fine-tunes a run of the same task, algorithm and residual
            start = load_recipe(recipe.init)
            assert (start.env_id, start.algo, start.residual) == (recipe.env_id, recipe.algo, recipe.residual)


def test_recipes_are_found_from_any_working_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert load_recipe("gusty-pred").residual.predictor["agent_fade"] == 40.0


def test_recipes_are_frozen():
    recipe = load_recipe("v0")
    with pytest.raises(dataclasses.FrozenInstanceError):
        recipe.total_timesteps = 1
    assert recipe.replace(total_timesteps=10).total_timesteps == 10 and recipe.total_timesteps == 4_000_000


@pytest.mark.parametrize("change, message", [
    ({"steps": 10}, "unknown key(s) ['steps']"),
    ({"residual": {"scael": 1.0}}, "unknown key(s) ['scael'] in residual"),
    ({"reward": {"kind": "landing", "effort": 0.1}}, "unknown key(s) ['effort'] in reward"),
    ({"hyperparams": {"n_steps": 256, "gama": 0.99}}, "unknown ppo hyper-parameter(s) ['gama']"),
    ({"policy_kwargs": {"log_std": -1}}, "unknown policy_kwargs ['log_std']"),
    ({"hyperparams": {"learning_rate": "3e-4"}}, "write 3.0e-4"),
    ({"hyperparams": {"gamma": 1.5}}, "hyperparams.gamma must be at most 1"),
    ({"hyperparams": {"batch_size": 64.5}}, "hyperparams.batch_size must be a whole number"),
    ({"algo": "dqn"}, "algo must be one of ppo, sac"),
    ({"env_id": "ParachuteGlide-v9"}, "env_id must be a registered task"),
    ({"total_timesteps": 0}, "total_timesteps must be at least 1"),
    ({"n_envs": True}, "n_envs must be a number"),
    ({"reward": {"kind": "env", "effort_cost": 0.1}}, "give reward.kind landing"),
    ({"residual": {"scale": 0.0, "mode": "aim"}}, "residual.mode needs residual.scale > 0"),
    ({"residual": {"scale": 1.0, "mode": "aim", "guidance_gains": {"k_trn": 1}}}, "unknown guidance gain(s) ['k_trn']"),
    ({"residual": {"scale": 1.0, "mode": "aim", "predictor": {"gain": 0.5}}},
     "residual.predictor needs residual.wind_features"),
    ({"residual": {"scale": 1.0, "mode": "aim", "wind_features": True, "predictor": {"gain": 5}}}, "gain"),
    ({"lr_schedule": "cosine"}, "lr_schedule must be one of constant, linear"),
    ({"init": "nope"}, "init must name a shipped recipe"),
    ({"policy_kwargs": {"net_arch": [64, 0]}}, "net_arch must be a list of layer sizes"),
])
def test_a_bad_recipe_is_a_named_error(change, message):
    data = {**load_recipe("v0").to_dict(), **change}
    with pytest.raises(RecipeError, match="recipe v0: ") as err:
        Recipe.from_dict(data)
    assert message in str(err.value)


def test_recipe_files_are_checked_as_they_load(tmp_path):
    bad = tmp_path / "bad.yml"
    bad.write_text("name: bad\nsteps: 10\n")
    with pytest.raises(RecipeError, match=r"recipe .*bad.yml: unknown key\(s\) \['steps'\]"):
        load_recipe(bad)
    with pytest.raises(RecipeError, match="unknown recipe 'nope': the shipped recipes are v0, v0-wide"):
        load_recipe("nope")
    (tmp_path / "broken.yml").write_text("name: [\n")
    with pytest.raises(RecipeError, match="not YAML"):
        load_recipe(tmp_path / "broken.yml")


def test_override_reaches_the_nested_fields():
    recipe = load_recipe("gusty-pred").override({"hyperparams.gamma": 0.99, "residual.scale": 0.25,
                                                 "total_timesteps": 1000, "hyperparams.n_epochs": None})
    assert recipe.hyperparams == {"learning_rate": 3e-4, "gamma": 0.99, "batch_size": 8192, "n_steps": 256}
    assert recipe.residual.scale == 0.25 and recipe.total_timesteps == 1000
    with pytest.raises(RecipeError, match="unknown key 'gama'"):
        recipe.override({"gama": 1})
    with pytest.raises(RecipeError, match="cannot set 'algo.x'"):
        recipe.override({"algo.x": 1})


def test_a_fine_tuning_recipe_needs_the_run_it_starts_from(tmp_path):
    with pytest.raises(RecipeError, match="fine-tunes the v0 recipe's run at the same seed: train that first "
                                          r"\(parachute-glide train --recipe v0 --seed 3 --out DIR\)"):
        train_recipe("v0-wide", seed=3, out_dir=tmp_path / "p")
    assert not (tmp_path / "p").exists()
    with pytest.raises(TypeError, match="unknown run option"):
        load_recipe("v0").train_kwargs(seed=0, steps=3)


def _recorded_train_kwargs(rec: dict) -> dict:
    """The keywords of agents.training.train that scripts/train_agent.py (until 7ada5ea) passed for
    the flags a train_args.json records."""
    from agents.wrappers import check_predictor

    def given(key):
        value = rec.get(key)
        return None if value in (None, "None") else value

    research = {"action_repeat": "1", "base_policy": "None", "wind_moments": "0", "shaping": "None",
                "shaping_every": "1", "base_smoothing": "0.0", "reward_scale": "1.0", "lr_schedule": "constant",
                "target_entropy": "None", "n_step_returns": "None", "use_sde": "False", "sde_sample_freq": "-1",
                "net_arch": "None"}
    for key, default in research.items():  # set-ups no shipped recipe uses: at their defaults
        assert str(rec.get(key, default)) == default, key
    hp = {}
    for key, cast in (("learning_rate", float), ("gamma", float), ("batch_size", int), ("n_steps", int),
                      ("n_epochs", int), ("ent_coef", float), ("clip_range", float), ("gae_lambda", float),
                      ("buffer_size", int), ("learning_starts", int), ("tau", float), ("train_freq", int),
                      ("gradient_steps", int)):
        if given(key) is not None:
            hp[key] = cast(rec[key])
    if given("log_std_init") is not None:
        hp["policy_kwargs"] = {"log_std_init": float(rec["log_std_init"])}
    predictor = None
    if str(rec.get("predictor")) == "True":
        predictor = check_predictor({"gain": float(rec["predictor_gain"]), "every": int(rec["predictor_every"]),
                                     "agent_in_rollouts": str(rec["predictor_outside"]) != "True",
                                     "agent_fade": float(rec["predictor_fade"])})
    config = rec.get("env_config")
    return dict(algo=rec["algo"], total_timesteps=int(rec["steps"]), n_envs=int(rec["n_envs"]), seed=int(rec["seed"]),
                env_id=rec["env_id"], config=config if isinstance(config, dict) else None, hyperparams=hp,
                out_dir=None, eval_freq=int(rec["eval_freq"]), n_eval_episodes=int(rec["eval_episodes"]),
                checkpoint_freq=int(rec["checkpoint_freq"]), tensorboard=given("tensorboard"),
                progress_bar=str(rec["no_progress"]) != "True", verbose=0,
                residual_scale=float(rec["residual_scale"]), residual_mode=rec["residual_mode"], reward=rec["reward"],
                reward_effort_cost=float(rec["reward_effort_cost"]),
                wind_features=str(rec.get("wind_features")) == "True", init_policy=given("init_policy"),
                residual_cost=float(rec.get("residual_cost", 0.0)), guidance_gains=rec.get("guidance_gains") or None,
                predictor=predictor, frame="earth", wind_estimate=False)  # (the two keys came later: their defaults)


#: The folder name of each recipe's runs starts so (FAMILY-ALGO-sSEED).
FOLDER_PREFIX = {"v0-wide": "v0Wide", "calm-turn": "CalmTurn", "gusty-pred": "GustyPred", "largetilt": "",
                 "unstable-wide": "UnstableWide", "v0": "v0", "unstable": "Unstable", "field-residual": "FieldResidual",
                 "field-ekf-residual": "FieldEKFResidual"}


@pytest.mark.parametrize("name, folder, steps", SHIPPED, ids=[f"{n}:{f.name}" for n, f, _ in SHIPPED])
def test_each_shipped_policy_is_what_its_recipe_trains(name, folder, steps):
    """Apart from the seed and the folders (out, init_policy: run options), a shipped policy's
    train_args.json records exactly the train() keywords of its recipe."""
    rec = json.loads((folder / "train_args.json").read_text())
    recipe = load_recipe(name)
    if "recipe_fields" in rec:  # a run of train_recipe: its keywords and the recipe, as it recorded them
        assert rec["recipe"] == name and rec["recipe_fields"] == json.loads(json.dumps(recipe.to_dict()))
        got = recipe.train_kwargs(seed=int(rec["seed"]), progress_bar=rec["progress_bar"])
        for key, value in got.items():
            if key not in ("out_dir", "config"):
                assert rec[key] == json.loads(json.dumps(value)), key
        assert rec["env_config"] == got["config"]
        assert folder.name.startswith(FOLDER_PREFIX[name])
        return
    expected = _recorded_train_kwargs(rec)
    if steps is not None:
        recipe = recipe.override({"total_timesteps": steps})
    init = expected["init_policy"]
    assert (init is None) == (recipe.init is None)
    if init is not None:  # the run of the init recipe at the same seed
        assert pathlib.Path(init).name == f"{INIT_FAMILIES[recipe.init]}-ppo-s{rec['seed']}"
    got = recipe.train_kwargs(seed=int(rec["seed"]), init_policy=init, progress_bar=False)
    assert list(got) == list(expected)
    for key in expected:
        assert got[key] == expected[key], key
    assert folder.name.startswith(FOLDER_PREFIX[name])


def test_every_shipped_policy_has_its_recipe():
    from agents.training import SHIPPED_POLICIES

    shipped = {pathlib.Path(f).resolve() for f in SHIPPED_POLICIES.values()}
    assert shipped <= {f.resolve() for _, f, _ in SHIPPED}


def test_train_takes_a_recipe_and_trains_what_its_keywords_train(tmp_path):
    """``train(recipe, seed=...)`` is ``train(**recipe.train_kwargs(seed=...))``: the same weights
    to the bit (same seed, one torch thread per process as pytest runs it), and a recipe field
    passed beside the recipe is refused by name."""
    import torch

    from agents.training import train

    tiny = load_recipe("v0").override({"total_timesteps": 128, "n_envs": 4, "eval_freq": 0,
                                       "hyperparams.n_steps": 32, "hyperparams.batch_size": 64,
                                       "hyperparams.n_epochs": 1})
    a, _ = train(tiny, seed=7)
    b, _ = train(**tiny.train_kwargs(seed=7))
    for (ka, va), (kb, vb) in zip(a.policy.state_dict().items(), b.policy.state_dict().items()):
        assert ka == kb and torch.equal(va, vb), ka
    c, _ = train(tiny, seed=8)
    assert not all(torch.equal(va, vc) for va, vc in zip(a.policy.state_dict().values(),
                                                         c.policy.state_dict().values()))
    with pytest.raises(TypeError, match=r"\['residual_scale'\] are recipe fields"):
        train(tiny, seed=7, residual_scale=0.3)
