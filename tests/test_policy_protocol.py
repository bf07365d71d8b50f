"""agents.load_policy, the one policy protocol: the formats it tells apart, the same flight from
each record of one model, and the named errors of tampered or incomplete inputs, each raised before
any model is built (issue 33 item 1, issue 34 item 4)."""

from __future__ import annotations

import json
import pathlib
import pickle
import shutil
import subprocess
import sys
import time
import zipfile

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import agents  # noqa: E402
import agents.training as training  # noqa: E402
from agents.loading import policy_format, read_vecnormalize  # noqa: E402
from agents.policy_folder import DEFAULT_POLICY  # noqa: E402

CALM = training.SHIPPED_POLICIES["ParachuteGlideCalm-v0"]


def _obs(n=16, seed=0, env_id="ParachuteGlide-v0"):
    import gymnasium as gym

    envs = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point")
    obs, _ = envs.reset(seed=seed)
    for _ in range(20):
        obs = envs.step(np.zeros((n, 2), np.float32))[0]
    envs.close()
    return obs


@pytest.fixture
def folder(tmp_path):
    out = tmp_path / "policy"
    shutil.copytree(DEFAULT_POLICY, out)
    return out


@pytest.fixture
def no_build(monkeypatch):
    """Building a model fails the test: every refusal must come before."""
    class Refuse:
        @staticmethod
        def load(*args, **kwargs):
            raise AssertionError("a model was built")

    for name in ("PPO", "SAC"):
        monkeypatch.setattr(training, name, Refuse)


def test_import_agents_loads_no_torch():
    code = "import sys, agents; agents.policy_folder; assert 'torch' not in sys.modules, 'torch'"
    subprocess.run([sys.executable, "-c", code], check=True)
    assert agents.load_policy is agents.loading.load_policy


def _edit(file: pathlib.Path, fn):
    record = json.loads(file.read_text())
    fn(record)
    file.write_text(json.dumps(record))


def _set_zip_data(zip_file: pathlib.Path, fn):
    with zipfile.ZipFile(zip_file) as z:
        members = {n: z.read(n) for n in z.namelist()}
    data = json.loads(members["data"])
    fn(data)
    members["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(zip_file, "w") as z:
        for n, b in members.items():
            z.writestr(n, b)


TAMPERED = {
    "empty policy.json": (lambda f: (f / "policy.json").write_text(""), r"policy.json: not valid JSON"),
    "residual.json holding {": (lambda f: (f / "residual.json").write_text("{"), r"residual.json: not valid JSON"),
    "a list in policy.json": (lambda f: (f / "policy.json").write_text("[1, 2]"), r"policy.json: holds a JSON list"),
    "algo sac with a PPO zip": (lambda f: _edit(f / "policy.json", lambda r: r.update(algo="sac")),
                                r"policy.json: algo is 'sac' but .*model.zip holds a ppo model"),
    "no normalization": (lambda f: _edit(f / "policy.json", lambda r: r.pop("normalization")),
                         r"policy.json: no normalization field"),
    "no residual_scale": (lambda f: _edit(f / "residual.json", lambda r: r.pop("residual_scale")),
                          r"residual.json: no residual_scale field"),
    "negative obs_var": (lambda f: _edit(f / "policy.json", lambda r: r["normalization"]["obs_var"].__setitem__(3, -1.0)),
                         r"policy.json: normalization.obs_var must be >= 0"),
    "NaN obs_mean": (lambda f: _edit(f / "policy.json", lambda r: r["normalization"]["obs_mean"].__setitem__(0, float("nan"))),
                     r"policy.json: normalization.obs_mean must be a list of finite numbers"),
    "negative clip_obs": (lambda f: _edit(f / "policy.json", lambda r: r["normalization"].update(clip_obs=-10.0)),
                          r"policy.json: normalization.clip_obs must be a finite number > 0"),
    "residual_scale a string": (lambda f: _edit(f / "residual.json", lambda r: r.update(residual_scale="1.0")),
                                r"residual.json: residual_scale must be a finite number >= 0, got '1.0'"),
    "no residual.json (a converted run)": (lambda f: [(f / "residual.json").unlink(), (f / "train_args.json").unlink()],
                                           r"has no residual.json .*cannot be told"),
    "net_arch 6000-6000": (lambda f: _set_zip_data(f / "model.zip", lambda d: d["policy_kwargs"].update(
        net_arch=[6000, 6000])), r"model.zip: data: policy_kwargs.net_arch builds pi layers \[6000, 6000\], its "
                                 r"weights \(policy.pth, mlp_extractor.policy_net\) have \[64, 64\]"),
    "a SAC zip's net_arch on a PPO": (lambda f: _set_zip_data(f / "model.zip", lambda d: d["policy_kwargs"].update(
        net_arch={"pi": [64, 64], "vf": [256]})), r"builds vf layers \[256\]"),
}


@pytest.mark.parametrize("case", sorted(TAMPERED))
def test_a_tampered_folder_is_a_named_error_before_any_model_is_built(folder, no_build, case):
    tamper, message = TAMPERED[case]
    tamper(folder)
    start = time.perf_counter()
    with pytest.raises(ValueError, match=message):
        agents.load_policy(folder)
    assert time.perf_counter() - start < 5.0


def test_a_symlinked_member_leading_out_of_the_folder_is_refused(folder, tmp_path, no_build):
    elsewhere = tmp_path / "elsewhere.json"
    shutil.move(folder / "residual.json", elsewhere)
    (folder / "residual.json").symlink_to(elsewhere)
    with pytest.raises(ValueError, match=r"residual.json: a symbolic link to .*elsewhere.json, outside the policy"):
        agents.load_policy(folder)
    (folder / "residual.json").unlink()
    shutil.move(elsewhere, folder / "inner.json")
    (folder / "residual.json").symlink_to("inner.json")  # inside: allowed
    policy_format(folder)
    training.residual_spec(folder)


def test_an_untampered_copy_flies_as_the_shipped_folder(folder):
    obs = _obs()
    want = training.load_policy(DEFAULT_POLICY)(obs)
    np.testing.assert_array_equal(agents.load_policy(folder)(obs), want)
    # Its model.zip given alone is the folder (its statistics are in policy.json, not beside as a pickle).
    assert policy_format(folder / "model.zip") == "folder"
    np.testing.assert_array_equal(agents.load_policy(folder / "model.zip")(obs), want)
    shutil.copy(folder / "model.zip", folder / "other.zip")
    with pytest.raises(ValueError, match="other.zip: a zip in the policy folder"):
        agents.load_policy(folder / "other.zip")


def _vecnormalize_beside(folder: pathlib.Path, out: pathlib.Path, env_id="ParachuteGlide-v0"):
    """SB3's own vecnormalize.pkl holding the statistics of the policy folder's policy.json."""
    record = json.loads((folder / "policy.json").read_text())["normalization"]
    scale, mode, wf = training.residual_spec(folder)
    venv = training.make_vec_env(1, 0, env_id=env_id, training=False, residual_scale=scale, residual_mode=mode,
                                 wind_features=wf)
    venv.obs_rms.mean, venv.obs_rms.var = np.array(record["obs_mean"]), np.array(record["obs_var"])
    venv.save(str(out / "vecnormalize.pkl"))
    venv.close()


def test_a_plain_sb3_zip_needs_its_wrapper_record_and_then_flies_as_the_folder(tmp_path):
    plain = tmp_path / "plain"
    plain.mkdir()
    shutil.copy(CALM / "model.zip", plain / "calm.zip")
    with pytest.raises(ValueError, match=r"calm.zip: a plain SB3 zip without a wrapper record"):
        agents.load_policy(plain / "calm.zip", env_id="ParachuteGlideCalm-v0")
    _vecnormalize_beside(CALM, plain, "ParachuteGlideCalm-v0")
    assert read_vecnormalize(plain / "vecnormalize.pkl")["obs_mean"] == json.loads(
        (CALM / "policy.json").read_text())["normalization"]["obs_mean"]
    shutil.copy(CALM / "residual.json", plain / "residual.json")
    assert policy_format(plain / "calm.zip") == "zip"
    obs = _obs(env_id="ParachuteGlideCalm-v0")
    want = training.load_policy(CALM, env_id="ParachuteGlideCalm-v0")(obs)
    np.testing.assert_allclose(agents.load_policy(plain / "calm.zip", env_id="ParachuteGlideCalm-v0")(obs), want,
                               atol=1e-6)
    # Flown bare (as the converted rl-zoo3 run was), it would fly something else entirely.
    (plain / "residual.json").unlink()
    bare = agents.load_policy(plain / "calm.zip", env_id="ParachuteGlideCalm-v0", residual={"residual_scale": 0})
    assert np.abs(bare(obs) - want).max() > 0.1
    with pytest.raises(ValueError, match=r"residual_mode must be one of"):
        agents.load_policy(plain / "calm.zip", residual={"residual_scale": 1.0, "residual_mode": "moments"})


def test_a_zip_whose_spaces_do_not_fit_is_refused(tmp_path, no_build):
    shutil.copy(DEFAULT_POLICY / "model.zip", tmp_path / "m.zip")
    # Its wrapper record asks for the identified wind's columns: 17 observations, the zip's 14.
    (tmp_path / "residual.json").write_text(json.dumps({"residual_scale": 1.0, "residual_mode": "aim",
                                                        "wind_features": True}))
    with pytest.raises(ValueError, match=r"m.zip: its observation_space has shape \[14\]; .* has \[17\]"):
        agents.load_policy(tmp_path / "m.zip", env_id="ParachuteGlideGusty-v0")


def test_vecnormalize_statistics_are_read_without_running_the_pickle(tmp_path):
    class Evil:
        def __reduce__(self):
            return (subprocess.call, (["touch", str(tmp_path / "ran")],))

    (tmp_path / "vecnormalize.pkl").write_bytes(pickle.dumps(Evil()))
    with pytest.raises(ValueError, match=r"vecnormalize.pkl: not SB3 VecNormalize statistics .*refused to build "
                                         r"subprocess.call"):
        read_vecnormalize(tmp_path / "vecnormalize.pkl")
    assert not (tmp_path / "ran").exists()


def bad_shape(obs):
    return np.zeros((len(obs), 3))


def guidance_controller(obs):
    from agents.guidance import GuidanceController

    return GuidanceController()(obs)


def test_module_function_controllers(monkeypatch):
    monkeypatch.syspath_prepend(str(pathlib.Path(__file__).parent))
    obs = _obs()
    from agents.guidance import GuidanceController

    policy = agents.load_policy("test_policy_protocol:guidance_controller")
    np.testing.assert_array_equal(policy(obs), GuidanceController()(obs))
    with pytest.raises(ValueError, match=r"test_policy_protocol:bad_shape: returned \(2, 3\) actions"):
        agents.load_policy("test_policy_protocol:bad_shape")
    with pytest.raises(ValueError, match=r"no_such_module:f: cannot import it \(ModuleNotFoundError"):
        agents.load_policy("no_such_module:f")
    with pytest.raises(ValueError, match=r"test_policy_protocol:nothing_here: cannot import it \(AttributeError"):
        agents.load_policy("test_policy_protocol:nothing_here")
    with pytest.raises(ValueError, match=r"test_policy_protocol:CALM: PosixPath is not callable"):
        agents.load_policy("test_policy_protocol:CALM")


def test_unknown_formats_are_named(tmp_path):
    (tmp_path / "policy.txt").write_text("hello")
    with pytest.raises(ValueError, match=r"policy.txt: unknown format"):
        agents.load_policy(tmp_path / "policy.txt")
    (tmp_path / "ppo.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match=r"ppo.pt: not a checkpoint of scripts/cleanrl_ppo.py"):
        agents.load_policy(tmp_path / "ppo.pt")
    with pytest.raises(FileNotFoundError, match=r"no such file or folder"):
        agents.load_policy(tmp_path / "missing.zip")
    with pytest.raises(FileNotFoundError, match=r"has no model.zip"):
        agents.load_policy(tmp_path)  # an empty folder: a policy folder without its model
    with pytest.raises(ValueError, match=r"a policy folder records its residual"):
        agents.load_policy(DEFAULT_POLICY, residual={"residual_scale": 0})
