"""Other RL libraries on the ParachuteGlide envs, each for a few hundred steps: the commands and
snippets of the README's "Using it with other RL libraries" (rl-zoo3 train, enjoy and
record_video; torchrl's spec check and rollouts, the vector env in both autoreset modes torchrl
takes; a tianshou collector and a PPO update; the CleanRL-style script). The libraries come with
the "clients" extra: without it these tests skip, except under CI (CI=true), which installs it,
where a missing library fails."""

from __future__ import annotations

import importlib
import importlib.util
import json
import math
import os
import pathlib
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

import parachute_env
from agents.hyperparams import conf_file
from agents.training import SHIPPED_POLICIES, landing_config
from agents.clients import NumericInfo
from agents.wrappers import ResidualGuidance, ResidualGuidanceVector
from parachute_env.envs.task import INFO_KEYS, REASONS

ROOT = pathlib.Path(__file__).resolve().parents[1]
LANDING = landing_config(0.001)
CONTROL_DT = gym.make("ParachuteGlide-v0").unwrapped.config["control_dt"]
# Subprocesses: one thread each for numba and torch (2-core CI machines), no display.
SUB_ENV = {**os.environ, "NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg"}


def client(name: str, python: tuple = (3, 10)):
    """The module ``name``; a skip where it is not installed, a failure under CI (CI=true)."""
    if sys.version_info < python:
        pytest.skip(f"{name} needs Python {python[0]}.{python[1]} or later")
    if os.environ.get("CI") == "true":
        return importlib.import_module(name)
    return pytest.importorskip(name)


def run(args: list, cwd, timeout: float = 240) -> subprocess.CompletedProcess:
    out = subprocess.run([sys.executable, *args], cwd=cwd, env=SUB_ENV, capture_output=True, text=True,
                         timeout=timeout)
    assert out.returncode == 0, f"{args[:3]} failed:\n{out.stdout[-3000:]}\n{out.stderr[-3000:]}"
    return out


# torch runs with one thread in every test (conftest.py).


# --- rl-zoo3 -------------------------------------------------------------------------------------

def _py(text: str):
    """rl-zoo3's string-valued entries are Python expressions (it evals them)."""
    return eval(text, {"dict": dict})  # noqa: S307  (our own file's entries)


def _check_zoo_entry(hp: dict, recipe: dict, env_id: str) -> None:
    """The rl-zoo3 entry ``hp`` trains what the recorded recipe fields of a shipped run trained."""
    assert recipe["env_id"] == env_id and recipe["algo"] == "ppo" and recipe["env_config"] is None
    h = recipe["hyperparams"]
    assert (hp["n_envs"], hp["n_timesteps"], hp["n_steps"], hp["batch_size"], hp["n_epochs"]) == (
        recipe["n_envs"], recipe["total_timesteps"], h["n_steps"], h["batch_size"], h["n_epochs"])
    assert (hp["gamma"], hp["learning_rate"]) == (h["gamma"], h["learning_rate"])
    assert _py(hp["policy_kwargs"]) == recipe["policy_kwargs"]
    (wrapper, kwargs), = hp["env_wrapper"][0].items()
    assert wrapper == "agents.wrappers.ResidualGuidance"
    res = recipe["residual"]
    defaults = {"wind_features": False, "guidance_gains": None, "predictor": None, "residual_cost": 0.0,
                "frame": "earth", "wind_estimate": False}
    assert kwargs == {k: v for k, v in res.items() if k not in defaults or v != defaults[k]}
    assert recipe["reward"]["kind"] == "landing"
    assert hp["env_kwargs"] == {"config": landing_config(recipe["reward"]["effort_cost"])}


def test_zoo_hyperparams_are_the_shipped_recipe():
    yaml = client("yaml")
    ppo, sac = (yaml.safe_load(conf_file(a).read_text()) for a in ("ppo", "sac"))
    assert list(ppo) == list(parachute_env.ENV_IDS) and list(sac) == list(parachute_env.ENV_IDS)
    for env_id in parachute_env.ENV_IDS:
        hp = ppo[env_id]
        if env_id not in SHIPPED_POLICIES:  # no policy shipped: the v0 recipe, as a starting point
            assert hp == ppo["ParachuteGlide-v0"] and sac[env_id] == sac["ParachuteGlide-v0"]
            continue
        rec = json.loads((SHIPPED_POLICIES[env_id] / "train_args.json").read_text())
        if "recipe_fields" in rec:  # a run of `parachute-glide train --recipe`: the recipe it records
            _check_zoo_entry(hp, rec["recipe_fields"], env_id)
            if env_id == "ParachuteGlideField-v0":  # the SAC entry: the field-sac recipe
                from agents.recipes import load_recipe

                r = load_recipe("field-sac")
                s = sac[env_id]
                assert (s["n_envs"], s["n_timesteps"]) == (r.n_envs, r.total_timesteps)
                assert {k: s[k] for k in r.hyperparams} == r.hyperparams
                assert _py(s["policy_kwargs"]) == r.policy_kwargs
                (_, s_kwargs), = s["env_wrapper"][0].items()
                assert s_kwargs == {"scale": r.residual.scale, "mode": r.residual.mode, "frame": r.residual.frame,
                                    "wind_estimate": r.residual.wind_estimate,
                                    "residual_cost": r.residual.residual_cost}
            continue
        if rec.get("init_policy") not in (None, "None"):
            # A policy fine-tuned on wider targets: the entry is its first stage (not shipped), the same
            # recipe on the default targets with the first stage's spread.
            assert rec["env_config"] == {"target_radius": 0.9, "target_density": "radius"}
            rec = {**rec, "env_config": None, "log_std_init": "-1.5"}
        assert rec["algo"] == "ppo" and rec["env_id"] == env_id and rec["env_config"] in (None, "None")
        assert (hp["n_envs"], hp["n_timesteps"], hp["n_steps"], hp["batch_size"], hp["n_epochs"]) == tuple(
            int(rec[k]) for k in ("n_envs", "steps", "n_steps", "batch_size", "n_epochs"))
        assert (hp["gamma"], hp["learning_rate"]) == (float(rec["gamma"]), float(rec["learning_rate"]))
        assert _py(hp["policy_kwargs"]) == {"log_std_init": float(rec["log_std_init"])}  # net_arch: SB3's default
        assert rec["net_arch"] == "None" and hp["policy"] == "MlpPolicy" and hp["normalize"] is True
        (wrapper, kwargs), = hp["env_wrapper"][0].items()
        assert wrapper == "agents.wrappers.ResidualGuidance"
        want = {"scale": float(rec["residual_scale"]), "mode": rec["residual_mode"]}
        if rec.get("wind_features") == "True":
            want["wind_features"] = True
        if rec.get("guidance_gains") not in (None, "None"):
            want["guidance_gains"] = rec["guidance_gains"]
        if float(rec.get("residual_cost", 0.0)):
            want["residual_cost"] = float(rec["residual_cost"])
        if rec.get("predictor") == "True":
            want["predictor"] = {"gain": float(rec["predictor_gain"]), "every": int(rec["predictor_every"]),
                                 "agent_fade": float(rec["predictor_fade"])}
            if rec["predictor_outside"] == "True":
                want["predictor"]["agent_in_rollouts"] = False
        assert kwargs == want
        assert rec["reward"] == "landing" and hp["env_kwargs"] == {"config": landing_config(float(rec["reward_effort_cost"]))}
        assert _py(hp["monitor_kwargs"])["info_keywords"][0] in INFO_KEYS
        # rl-zoo3 builds this env: make(id, **env_kwargs), then the wrapper with its kwargs.
        module, name = wrapper.rsplit(".", 1)
        env = getattr(importlib.import_module(module), name)(gym.make(env_id, **hp["env_kwargs"]), **kwargs)
        assert env.unwrapped.config["reward"] == "landing" and env.mode == "aim"
        # SAC: the same task and objective; a finer residual (0.3 L per unit, a residual cost) over the
        # PPO entry's mode and wind features, on the default guidance without the predictor.
        want.pop("guidance_gains", None)
        want.pop("predictor", None)
        want.pop("residual_cost", None)
        assert {k: sac[env_id][k] for k in ("env_kwargs", "normalize")} == {k: hp[k] for k in ("env_kwargs", "normalize")}
        (s_wrapper, s_kwargs), = (next(iter(w.items())) for w in sac[env_id]["env_wrapper"])
        assert s_wrapper == wrapper and s_kwargs == {**want, "scale": 0.3, "residual_cost": 0.002}
        env = getattr(importlib.import_module(module), name)(gym.make(env_id, **hp["env_kwargs"]), **s_kwargs)
        assert env.residual_cost == 0.002
        for entry in (hp, sac[env_id]):  # no path a working folder would have to resolve
            assert not any(isinstance(v, str) and "/" in v for w in entry["env_wrapper"] for v in next(iter(w.values())).values())
    with pytest.raises(ValueError, match="algo must be one of"):
        conf_file("td3")
    assert importlib.import_module("agents.hyperparams.ppo").hyperparams == ppo  # --conf-file agents.hyperparams.ppo


ZOO_ENV = "ParachuteGlide-v0"
EVAL_LANDING = "config:dict(reward='landing', effort_cost=0.001, failure_penalty=10.0)"


@pytest.fixture(scope="module")
def zoo_run(tmp_path_factory):
    """A 512-step rl-zoo3 PPO run from the shipped file, small rollouts, two evaluations."""
    client("rl_zoo3")
    logs = tmp_path_factory.mktemp("zoo")
    out = run(["-m", "rl_zoo3.train", "--algo", "ppo", "--env", ZOO_ENV, "--gym-packages", "parachute_env",
               "--conf-file", str(conf_file("ppo")), "-n", "512", "--seed", "0", "--log-folder", str(logs),
               "--device", "cpu", "--num-threads", "1", "--eval-freq", "256", "--eval-episodes", "2",
               "--eval-env-kwargs", EVAL_LANDING,
               "--hyperparams", "n_envs:2", "n_steps:128", "batch_size:64", "n_epochs:1"], cwd=logs)
    return logs, logs / "ppo" / f"{ZOO_ENV}_1", out.stdout


@pytest.mark.slow
def test_zoo_train_uses_the_task_and_logs_episode_ends(zoo_run):
    yaml = client("yaml")
    _, run_dir, stdout = zoo_run
    assert (run_dir / f"{ZOO_ENV}.zip").is_file() and (run_dir / ZOO_ENV / "vecnormalize.pkl").is_file()
    assert "Using 'default' hyperparameters" not in stdout
    saved = dict(yaml.load((run_dir / ZOO_ENV / "config.yml").read_text(), Loader=yaml.UnsafeLoader))
    assert saved["env_kwargs"] == {"config": LANDING} and saved["n_steps"] == 128
    # The monitor files carry the episode-end info keys of the yml's monitor_kwargs.
    ends = 0
    for csv in run_dir.glob("*.monitor.csv"):
        lines = csv.read_text().splitlines()
        header = lines[1].split(",")
        assert header[-3:] == ["is_success", "miss_distance", "termination_reason"]
        for row in lines[2:]:
            fields = row.split(",")
            assert fields[-1] in REASONS and fields[-3] in ("True", "False") and float(fields[-2]) >= 0
            assert float(fields[0]) <= 0  # landing reward: minus the miss and the effort
            ends += 1
    assert ends >= 2
    # --eval-env-kwargs gives the evaluations the landing objective too (rl-zoo3 does not pass the
    # yml's env_kwargs to its evaluation env): minus the miss, never the progress reward's positive sums.
    ev = np.load(run_dir / "evaluations.npz")
    assert ev["timesteps"].tolist() == [256, 512] and (ev["results"] < 0).all()


@pytest.mark.slow
def test_zoo_enjoy_loads_the_model_and_flies_it(zoo_run):
    client("requests")  # rl_zoo3.enjoy imports it (for the hub download) and rl-zoo3 does not install it
    logs, run_dir, _ = zoo_run
    out = run(["-m", "rl_zoo3.enjoy", "--algo", "ppo", "--env", ZOO_ENV, "--gym-packages", "parachute_env",
               "-f", str(logs), "--no-render", "-n", "300", "--deterministic", "--num-threads", "1"], cwd=logs)
    assert f"Loading {run_dir / ZOO_ENV}.zip" in out.stdout and "Loading running average" in out.stdout
    rewards = [float(line.split(":")[1]) for line in out.stdout.splitlines() if line.startswith("Episode Reward")]
    assert len(rewards) >= 2 and all(r < 0 for r in rewards)  # two descents, under the landing reward
    assert "Success rate" in out.stdout


@pytest.mark.slow
def test_zoo_record_video_through_the_documented_workaround(zoo_run):
    client("moviepy")
    logs, run_dir, _ = zoo_run
    # rl_zoo3.record_video has no --gym-packages: import the package, then run it as __main__.
    run(["-c", "import parachute_env, runpy; runpy.run_module('rl_zoo3.record_video', run_name='__main__')",
         "--algo", "ppo", "--env", ZOO_ENV, "-f", str(logs), "-n", "5", "-o", str(logs / "videos")], cwd=logs)
    videos = list((logs / "videos").glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000


@pytest.mark.slow
def test_zoo_sac_from_the_module_conf(tmp_path):
    client("rl_zoo3")
    run(["-m", "rl_zoo3.train", "--algo", "sac", "--env", "ParachuteGlideCalm-v0", "--gym-packages", "parachute_env",
         "--conf-file", "agents.hyperparams.sac", "-n", "300", "--seed", "0", "--log-folder", str(tmp_path),
         "--device", "cpu", "--num-threads", "1", "--eval-freq", "-1",
         "--hyperparams", "n_envs:1", "learning_starts:200", "batch_size:32"], cwd=tmp_path)
    assert (tmp_path / "sac" / "ParachuteGlideCalm-v0_1" / "ParachuteGlideCalm-v0.zip").is_file()


# --- torchrl -------------------------------------------------------------------------------------

def _info_reader(torch, batch: tuple = ()):
    from torchrl.data import Categorical, Unbounded
    from torchrl.envs.libs.gym import default_info_dict_reader

    return default_info_dict_reader(["is_success", "miss_distance", "flight_time"],
                                    spec=[Categorical(2, shape=batch, dtype=torch.bool),
                                          Unbounded(batch, dtype=torch.float64), Unbounded(batch, dtype=torch.float64)])


def _check_ends(td, n_envs: int):
    """Episodes ended (>= 2 per env in 300 steps; a descent is ~130) with their final info, and the
    step after each end is the first of a fresh descent."""
    nxt = td["next"]
    done = nxt["done"].squeeze(-1)
    assert (done == (nxt["terminated"] | nxt["truncated"]).squeeze(-1)).all()
    assert done.reshape(n_envs, -1).sum(-1).min() >= 2
    assert (nxt["flight_time"][done] > 10.0).all() and (nxt["miss_distance"][done] >= 0).all()
    assert (nxt["reward"].squeeze(-1)[done] < 0).all()  # landing reward: minus the miss (and a failure's 10)
    after = done.clone()
    after[..., 1:], after[..., 0] = done[..., :-1], False
    assert after.any() and np.allclose(nxt["flight_time"][after].numpy(), CONTROL_DT)


def test_torchrl_single_env_specs_and_rollout():
    torch = client("torch")
    client("torchrl")
    from torchrl.envs import GymEnv, GymWrapper
    from torchrl.envs.utils import check_env_specs

    plain = GymEnv("ParachuteGlide-v0")
    gym_env = gym.make("ParachuteGlide-v0")
    assert plain.observation_spec["observation"].shape == gym_env.observation_space.shape == (14,)
    assert plain.action_spec.shape == (2,) and plain.reward_spec.shape == (1,)
    np.testing.assert_array_equal(plain.action_spec.space.low.numpy(), gym_env.action_space.low)
    check_env_specs(plain)
    env = GymWrapper(ResidualGuidance(gym.make("ParachuteGlide-v0", config=LANDING)))
    env.set_info_dict_reader(_info_reader(torch))
    check_env_specs(env)
    env.set_seed(0)
    torch.manual_seed(0)
    td = env.rollout(300, break_when_any_done=False)
    assert td.shape == (300,) and td["observation"].dtype == torch.float32
    _check_ends(td.unsqueeze(0), 1)


@pytest.mark.parametrize("mode", ["DISABLED", "SAME_STEP"])
def test_torchrl_vector_env(mode):
    """torchrl's GymWrapper takes a Gymnasium vector env in DISABLED (it resets ended parachutes
    itself, through reset_mask) or SAME_STEP autoreset; it refuses NEXT_STEP. In SAME_STEP it
    tensorises every info key, so the string termination_reason must go."""
    torch = client("torch")
    client("torchrl")
    from torchrl.envs import GymWrapper
    from torchrl.envs.utils import check_env_specs

    n = 8
    venv = ResidualGuidanceVector(gym.make_vec("ParachuteGlide-v0", num_envs=n, vectorization_mode="vector_entry_point",
                                               autoreset_mode=gym.vector.AutoresetMode[mode], config=LANDING))
    if mode == "SAME_STEP":
        env = GymWrapper(NumericInfo(venv))
    else:
        env = GymWrapper(venv)
        env.set_info_dict_reader(_info_reader(torch, (n,)))
    assert env.batch_size == (n,)
    check_env_specs(env)
    env.set_seed(0)
    torch.manual_seed(0)
    td = env.rollout(300, break_when_any_done=False)
    assert td.shape == (n, 300)
    assert set(td["next"].keys()) >= {"is_success", "miss_distance", "flight_time"}
    _check_ends(td, n)


def test_torchrl_gymenv_batched_passes_check_env_specs():
    """torchrl's own batched constructor (worker processes, every info entry a tensor): the env's
    ``numeric_info=True``, the id with its package (imported in the workers)."""
    torch = client("torch")
    client("torchrl")
    from torchrl.envs import GymEnv
    from torchrl.envs.utils import check_env_specs

    env = GymEnv("parachute_env:ParachuteGlide-v0", num_envs=4, numeric_info=True)
    try:
        check_env_specs(env)
        env.set_seed(0)
        torch.manual_seed(0)
        td = env.rollout(300, break_when_any_done=False)
    finally:
        env.close()
    nxt = td["next"]
    done = nxt["done"].squeeze(-1)
    assert td.shape == (4, 300) and done.sum(-1).min() >= 2
    codes = nxt["termination_code"][done]
    assert set(codes.tolist()) <= set(range(len(REASONS))) and (nxt["termination_code"][~done] == -1).all()


def test_numeric_info_drops_only_the_string():
    from agents.clients import NumericInfo, NumericInfoSingle, REASON_CODES

    envs = NumericInfo(gym.make_vec("ParachuteGlide-v0", num_envs=3, vectorization_mode="vector_entry_point",
                                    autoreset_mode=gym.vector.AutoresetMode.SAME_STEP))
    plain = gym.make_vec("ParachuteGlide-v0", num_envs=3, vectorization_mode="vector_entry_point",
                         autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)
    for e in (envs, plain):
        e.reset(seed=0)
    for _ in range(200):
        *_, info = envs.step(np.zeros((3, 2), np.float32))
        *_, want = plain.step(np.zeros((3, 2), np.float32))
        if "final_info" in want:
            break
    assert "final_info" in info and "termination_reason" not in info["final_info"]
    ended = want["_final_info"]
    assert info["final_info"]["termination_code"][ended].tolist() == [
        REASON_CODES[r] for r in want["final_info"]["termination_reason"][ended]]
    np.testing.assert_array_equal(info["final_info"]["miss_distance"], want["final_info"]["miss_distance"])
    single = NumericInfoSingle(gym.make("ParachuteGlide-v0"))
    _, first = single.reset(seed=0)
    assert first["termination_code"] == -1 and "termination_reason" not in first
    made = gym.make("ParachuteGlide-v0", numeric_info=True)
    assert made.reset(seed=0)[1].keys() == first.keys()
    with pytest.raises(ValueError, match="numeric_info must be True or False"):
        gym.make("ParachuteGlide-v0", numeric_info="yes")


# --- tianshou ------------------------------------------------------------------------------------

@pytest.mark.slow
def test_tianshou_collector_and_a_ppo_update():
    torch = client("torch")
    client("tianshou", python=(3, 11))
    from tianshou.algorithm import PPO
    from tianshou.algorithm.algorithm_base import policy_within_training_step
    from tianshou.algorithm.modelfree.reinforce import ProbabilisticActorPolicy
    from tianshou.algorithm.optim import AdamOptimizerFactory
    from tianshou.data import Collector, VectorReplayBuffer
    from tianshou.env import DummyVectorEnv
    from tianshou.utils.net.common import Net
    from tianshou.utils.net.continuous import ContinuousActorProbabilistic, ContinuousCritic

    def make():
        return ResidualGuidance(gym.make("ParachuteGlide-v0", config=LANDING), scale=1.0, mode="aim")

    torch.manual_seed(0)
    envs = DummyVectorEnv([make] * 4)
    envs.seed(0)
    probe = make()
    obs_shape, act_shape = probe.observation_space.shape, probe.action_space.shape
    actor = ContinuousActorProbabilistic(preprocess_net=Net(state_shape=obs_shape, hidden_sizes=(16, 16)),
                                         action_shape=act_shape, unbounded=True)
    torch.nn.init.constant_(actor.sigma_param, -1.5)
    critic = ContinuousCritic(preprocess_net=Net(state_shape=obs_shape, hidden_sizes=(16, 16)))

    def dist(loc_scale):
        return torch.distributions.Independent(torch.distributions.Normal(*loc_scale), 1)

    policy = ProbabilisticActorPolicy(actor=actor, dist_fn=dist, action_space=probe.action_space,
                                      action_scaling=False)
    algo = PPO(policy=policy, critic=critic, optim=AdamOptimizerFactory(lr=3e-4), gamma=0.999)
    buffer = VectorReplayBuffer(2048, len(envs))
    collector = Collector(algo, envs, buffer)
    collector.reset()
    stats = collector.collect(n_step=600)
    assert stats.n_collected_steps == 600 and stats.n_collected_episodes >= 4
    assert (stats.returns < 0).all() and (stats.lens > 100).all()
    batch = buffer.sample(0)[0]
    assert set(INFO_KEYS) <= set(batch.info.keys())
    assert set(batch.info.termination_reason[batch.done]) <= set(REASONS)
    assert batch.info.is_success[batch.done].dtype == bool
    before = [p.detach().clone() for p in algo.parameters()]
    with policy_within_training_step(policy):
        update = algo.update(buffer, batch_size=256, repeat=1)
    assert update.gradient_steps >= 1 and math.isfinite(update.loss.mean)
    assert any(not torch.equal(a, b) for a, b in zip(before, algo.parameters()))


def test_tianshou_high_level_api_imports():
    """tianshou.highlevel imports joblib and rliable (tianshou's "eval" extra): the clients extra has them."""
    client("tianshou", python=(3, 11))
    client("joblib", python=(3, 11))
    client("rliable", python=(3, 11))
    from tianshou.highlevel.experiment import PPOExperimentBuilder  # noqa: F401


# --- RLlib -----------------------------------------------------------------------------------------

@pytest.mark.slow
def test_rllib_trains_on_two_env_runners_and_scores_through_the_protocol(tmp_path):
    """scripts/rllib_ppo.py on a local 2-CPU cluster, 2 env runners stepping the native vector env,
    3 small iterations; its exported actor scores as RLlib's own module does (deterministic, the
    same 30 seeds). ray[rllib] is the "rllib" extra, not "clients" (it pins gymnasium 1.2.2): this
    test skips without it, under CI too."""
    pytest.importorskip("ray.rllib")
    torch = client("torch")
    from ray.rllib.core.rl_module.rl_module import RLModule

    spec = importlib.util.spec_from_file_location("rllib_ppo", ROOT / "scripts" / "rllib_ppo.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = mod.main(["--num-cpus", "2", "--num-env-runners", "2", "--num-envs-per-env-runner", "4",
                    "--rollout-fragment-length", "128", "--iterations", "3", "--train-batch-size", "1024",
                    "--minibatch-size", "256", "--num-epochs", "2", "--save", str(tmp_path / "run")])
    assert [e["env_steps"] for e in out["log"]] == [1024, 2048, 3072] and out["sb3_steps_per_s"] > 0
    module = RLModule.from_checkpoint(next((tmp_path / "run").rglob("default_policy")))
    misses = []
    for seed in range(AGREE_SEED, AGREE_SEED + AGREE_EPISODES):
        env = mod.make_env({})
        obs, _ = env.reset(seed=seed)
        while True:
            dist = module.forward_inference({"obs": torch.as_tensor(obs[None], dtype=torch.float32)})
            obs, _, terminated, truncated, info = env.step(dist["action_dist_inputs"][0, :2].detach().numpy())
            if terminated or truncated:
                misses.append(info["miss_distance"])
                break
    _agree(float(np.median(misses)), _protocol_median(tmp_path / "run" / "policy.pt"))
    with pytest.raises(SystemExit):
        mod.main(["--num-env-runners", "1"])


# --- CleanRL-style script ------------------------------------------------------------------------

@pytest.mark.slow
def test_cleanrl_script_trains_seeded(tmp_path):
    torch = client("torch")
    spec = importlib.util.spec_from_file_location("cleanrl_ppo", ROOT / "scripts" / "cleanrl_ppo.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    tiny = ["--num-envs", "8", "--num-steps", "150", "--total-timesteps", "2400", "--minibatch-size", "300",
            "--update-epochs", "2", "--hidden", "16", "--seed", "3"]
    first = mod.main(tiny + ["--save", str(tmp_path / "ppo.pt")])["log"]
    assert [e["env_steps"] for e in first] == [1200, 2400]
    assert sum(e["episodes"] for e in first) >= 8  # every parachute landed once (a descent is ~130 steps)
    for e in first:
        assert 0.0 <= e["success_rate"] <= 1.0 and e["median_miss"] >= 0
        assert math.isfinite(e["policy_loss"]) and math.isfinite(e["value_loss"])
    saved = torch.load(tmp_path / "ppo.pt", weights_only=True)
    assert saved["env_id"] == "ParachuteGlide-v0" and saved["obs_mean"].shape == (14,)
    assert saved["agent"]["actor_logstd"].shape == (1, 2)
    # Seeded: the same run again gives the same episodes and losses.
    again = mod.main(tiny)["log"]
    drop = lambda log: [{k: v for k, v in e.items() if k != "steps_per_s"} for e in log]  # noqa: E731
    assert drop(again) == drop(first)
    with pytest.raises(SystemExit):
        mod.main(["--minibatch-size", "100000", "--num-envs", "8", "--num-steps", "16", "--total-timesteps", "128"])


# --- one policy protocol: each client's model scored as that client scores it ----------------------

#: The held-out episodes both evaluations fly: seeds SEED, SEED + 1, ... (agents.evaluation.evaluate's
#: sub-env i replays the single env reset with SEED + i).
AGREE_SEED, AGREE_EPISODES = 5000, 30


def _protocol_median(spec, env_id: str = "ParachuteGlide-v0", **kwargs) -> float:
    import agents
    from agents.evaluation import evaluate

    return evaluate(agents.load_policy(spec, env_id=env_id, **kwargs), AGREE_EPISODES, seed=AGREE_SEED,
                    env_id=env_id).to_dict()["median_miss"]


def _own_median(model, venv_for_seed) -> float:
    """The client's own loop: its vec env (with its normalisation), reset with each seed, the model's
    deterministic actions until the episode's end; the median of the ends' miss_distance."""
    misses = []
    for seed in range(AGREE_SEED, AGREE_SEED + AGREE_EPISODES):
        venv = venv_for_seed(seed)
        obs = venv.reset()
        while True:
            action, _ = model.predict(obs, deterministic=True)
            obs, _, done, info = venv.step(action)
            if done[0]:
                misses.append(info[0]["miss_distance"])
                break
        venv.close()
    return float(np.median(misses))


DOCS = ROOT / "docs" / "integrations.md"


def _docs_blocks(lang: str) -> list[str]:
    text = DOCS.read_text()
    return [b.split("\n", 1)[1] for b in text.split("```")[1::2] if b.startswith(lang + "\n")]


def _docs_block(lang: str, containing: str) -> str:
    found = [b for b in _docs_blocks(lang) if containing in b]
    assert len(found) == 1, f"docs/integrations.md: {len(found)} {lang} blocks hold {containing!r}"
    return found[0]


def _docs_evaluate(written: str, actual, cwd=None) -> dict:
    """Run the integrations page's ``parachute-glide evaluate --controller WRITTEN ...`` command on
    ``actual`` (the test's own file), on 5 episodes and without the calibrated baseline (the
    command's other flags as written)."""
    import shlex

    from parachute_glide.commands import evaluate

    line = next(ln for ln in _docs_block("bash", f"--controller {written}").splitlines()
                if f"--controller {written}" in ln)
    argv = shlex.split(line)[2:]
    argv[argv.index(written)] = str(actual)
    if "--n-episodes" in argv:
        argv[argv.index("--n-episodes") + 1] = "5"
    old = os.getcwd()
    try:
        if cwd is not None:
            os.chdir(cwd)
        out = evaluate.run(argv + ["--calibration-episodes", "0", "--no-predictor"])
    finally:
        os.chdir(old)
    assert out["policy"]["failure_rate"] < 1.0
    return out


def _agree(theirs: float, ours: float) -> None:
    print(f"median miss over {AGREE_EPISODES} episodes from seed {AGREE_SEED}: the client's own evaluation "
          f"{theirs:.4f} L, agents.load_policy {ours:.4f} L")
    assert abs(ours - theirs) <= 0.1 * theirs, (theirs, ours)


@pytest.mark.slow
def test_sb3_zip_scores_as_sb3_scores_it(tmp_path):
    client("torch")
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    def make():
        return ResidualGuidance(gym.make("ParachuteGlide-v0", config=LANDING), scale=1.0, mode="aim")

    venv = VecNormalize(DummyVecEnv([make] * 4), gamma=0.999)
    model = PPO("MlpPolicy", venv, n_steps=256, batch_size=256, n_epochs=4, gamma=0.999, seed=0, device="cpu",
                policy_kwargs={"log_std_init": -1.5})
    model.learn(2048)
    model.save(tmp_path / "ppo.zip")
    venv.save(str(tmp_path / "vecnormalize.pkl"))
    (tmp_path / "residual.json").write_text(json.dumps({"residual_scale": 1.0, "residual_mode": "aim"}))

    def own(seed):
        v = VecNormalize.load(str(tmp_path / "vecnormalize.pkl"), DummyVecEnv([make]))
        v.training, v.norm_reward = False, False
        v.seed(seed)
        return v

    _agree(_own_median(PPO.load(tmp_path / "ppo.zip", device="cpu"), own), _protocol_median(tmp_path / "ppo.zip"))
    _docs_evaluate("sb3-run/ppo.zip", tmp_path / "ppo.zip")


@pytest.mark.slow
def test_zoo_run_scores_as_rl_zoo3_scores_it(zoo_run):
    client("rl_zoo3")
    from rl_zoo3.utils import ALGOS, create_test_env, get_saved_hyperparams

    _, run_dir, _ = zoo_run
    hp, stats = get_saved_hyperparams(str(run_dir / ZOO_ENV), norm_reward=False, test_mode=True)
    model = ALGOS["ppo"].load(run_dir / f"{ZOO_ENV}.zip", device="cpu")

    def own(seed):  # rl-zoo3's own test env, as rl_zoo3.enjoy makes it: the saved wrapper and normalisation
        saved = dict(hp)  # create_test_env deletes the wrapper from what it is given
        return create_test_env(ZOO_ENV, n_envs=1, stats_path=stats, seed=seed, should_render=False,
                               hyperparams=saved, env_kwargs=saved.pop("env_kwargs"))

    theirs = _own_median(model, own)
    _agree(theirs, _protocol_median(run_dir))
    _agree(theirs, _protocol_median(run_dir / f"{ZOO_ENV}.zip"))  # the zip inside it: the same run
    _docs_evaluate("logs/ppo/ParachuteGlide-v0_1", run_dir)
    # The conversion, model.zip and vecnormalize.pkl copied into a folder: refused, not flown bare.
    import agents

    bare = run_dir.parent / "converted"
    bare.mkdir()
    for src, dst in ((run_dir / f"{ZOO_ENV}.zip", "model.zip"), (run_dir / ZOO_ENV / "vecnormalize.pkl", "vecnormalize.pkl")):
        bare.joinpath(dst).write_bytes(src.read_bytes())
    with pytest.raises(ValueError, match="has no residual.json"):
        agents.load_policy(bare, trusted=True)


@pytest.mark.slow
def test_cleanrl_checkpoint_scores_as_the_script_scores_it(tmp_path):
    client("torch")
    spec = importlib.util.spec_from_file_location("cleanrl_ppo", ROOT / "scripts" / "cleanrl_ppo.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    mod.main(["--num-envs", "16", "--num-steps", "256", "--total-timesteps", "8192", "--minibatch-size", "1024",
              "--update-epochs", "4", "--seed", "0", "--save", str(tmp_path / "ppo.pt")])
    theirs = mod.evaluate(tmp_path / "ppo.pt", AGREE_EPISODES, AGREE_SEED)["median_miss"]
    _agree(theirs, _protocol_median(tmp_path / "ppo.pt"))
    _docs_evaluate("ppo.pt", tmp_path / "ppo.pt")


def test_docs_module_function_export(tmp_path, monkeypatch):
    """The integrations page's export of a torchrl or tianshou actor: its module, as written, over
    a small network saved as actor.pt, evaluated by the page's command."""
    torch = client("torch")
    torch.save(torch.nn.Sequential(torch.nn.Linear(14, 8), torch.nn.Tanh(), torch.nn.Linear(8, 2)), tmp_path / "actor.pt")
    code = _docs_block("python", "# my_controller.py")
    (tmp_path / "my_controller.py").write_text(code)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.chdir(tmp_path)
    out = _docs_evaluate("my_controller:controller", "my_controller:controller", cwd=tmp_path)
    assert out["policy"]["median_miss"] < 5 * out["guidance"]["median_miss"]  # a small residual on the guidance


def test_docs_torchrl_batched_snippet():
    client("torchrl")
    exec(_docs_block("python", 'GymEnv("parachute_env:ParachuteGlide-v0"'), {})


@pytest.mark.slow
def test_docs_video_of_any_controller(tmp_path, monkeypatch):
    client("moviepy")
    monkeypatch.chdir(tmp_path)
    exec(_docs_block("python", "def record(controller, folder"), {})
    videos = list((tmp_path / "videos").glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000
