"""The SB3 VecEnv adapter over the native vector env: SB3's contract, checked against single envs."""

import gymnasium as gym
import numpy as np
import pytest

import parachute_env  # noqa: F401
from agents.vec_adapter import NativeVecEnvAdapter


def make(n, **cfg):
    return NativeVecEnvAdapter(gym.make_vec("ParachuteGlide-v0", num_envs=n, vectorization_mode="vector_entry_point",
                                            **cfg))


def test_same_step_autoreset_matches_single_envs():
    n, seed, limit = 3, 40, 60
    cfg = {"max_episode_steps": limit}
    env = make(n, **cfg)
    env.seed(seed)
    obs = env.reset()
    singles = [gym.make("ParachuteGlide-v0", config=cfg) for _ in range(n)]
    ref = np.array([s.reset(seed=seed + i)[0] for i, s in enumerate(singles)])
    np.testing.assert_array_equal(obs, ref)
    rng = np.random.default_rng(1)
    ends = {"landed": 0, "time_limit": 0}
    for _ in range(400):
        a = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
        obs, rew, done, infos = env.step(a)
        for i, s in enumerate(singles):
            o, r, te, tr, info = s.step(a[i])
            assert rew[i] == pytest.approx(r, abs=1e-6) and done[i] == (te or tr)
            if te or tr:
                # SB3's contract: the last observation in the info, the next episode's first in obs.
                np.testing.assert_array_equal(infos[i]["terminal_observation"], o)
                assert infos[i]["TimeLimit.truncated"] == (tr and not te)
                assert infos[i]["termination_reason"] == info["termination_reason"]
                np.testing.assert_array_equal(infos[i]["landing_point"], info["landing_point"])
                assert infos[i]["is_success"] == info["is_success"]
                ends[info["termination_reason"]] = ends.get(info["termination_reason"], 0) + 1
                o, _ = s.reset()
            np.testing.assert_array_equal(obs[i], o)
    assert ends["time_limit"] > 0  # 60 steps are shorter than a descent: every episode truncates


def test_landing_is_not_a_truncation():
    env = make(2)
    env.seed(0)
    env.reset()
    while True:
        _, _, done, infos = env.step(np.zeros((2, 2), np.float32))
        if done.any():
            i = int(np.flatnonzero(done)[0])
            assert infos[i]["termination_reason"] == "landed" and infos[i]["TimeLimit.truncated"] is False
            break


def test_vecenv_interface_and_sb3_training_smoke():
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    env = make(8)
    assert env.env_is_wrapped(gym.Wrapper) == [False] * 8
    assert env.get_attr("num_envs") == [8] * 8
    assert env.env_method("render") == [None] * 8  # one call on the native env (no render mode: no frame)
    venv = VecNormalize(VecMonitor(env), norm_obs=True, norm_reward=True)
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=128, n_epochs=2, seed=0, device="cpu")
    model.learn(1024)
    obs = venv.reset()
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (8, 2) and np.all(np.isfinite(action))


def test_refuses_a_same_step_vector_env():
    venv = gym.make_vec("CartPole-v1", num_envs=2, vectorization_mode="sync",
                        vector_kwargs={"autoreset_mode": gym.vector.AutoresetMode.SAME_STEP})
    with pytest.raises(ValueError, match="NEXT_STEP"):
        NativeVecEnvAdapter(venv)


def test_refuses_the_native_env_in_another_autoreset_mode():
    from parachute_env.envs import ParachuteGlideVectorEnv

    for mode in (gym.vector.AutoresetMode.SAME_STEP, gym.vector.AutoresetMode.DISABLED):
        with pytest.raises(ValueError, match="NEXT_STEP"):
            NativeVecEnvAdapter(ParachuteGlideVectorEnv(num_envs=2, autoreset_mode=mode))
    NativeVecEnvAdapter(ParachuteGlideVectorEnv(num_envs=2))


def test_vec_monitor_logs_the_success_rate():
    # theta0 = 0 in calm air lands at ((60 - e) tan(alpha0), 0): a target there is a success, one
    # 1 L aside is not (SUCCESS_RADIUS = 0.5 L). SB3's Monitor reads info["is_success"] at done.
    from stable_baselines3.common.vec_env import VecMonitor

    from parachute_env import GlideParams

    p = GlideParams()
    x = (60.0 - p.e) * np.tan(p.alpha0)
    env = make(2, config={"wind": None, "theta0_range": (0.0, 0.0)})
    env.set_options({"target": (x, 0.0)})
    env.reset()
    successes = []
    while not successes:
        _, _, done, infos = env.step(np.zeros((2, 2), np.float32))
        successes = [bool(infos[i]["is_success"]) for i in np.flatnonzero(done)]
    assert successes == [True, True]
    venv = VecMonitor(make(1, config={"wind": None, "theta0_range": (0.0, 0.0)}), info_keywords=("is_success",))
    venv.set_options({"target": (x, 1.0)})
    venv.reset()
    while True:
        _, _, done, infos = venv.step(np.zeros((1, 2), np.float32))
        if done[0]:
            assert infos[0]["episode"]["is_success"] == np.False_ and infos[0]["termination_reason"] == "landed"
            break


def test_per_env_reset_options_match_single_envs():
    """set_options gives each parachute its own options (the adapter used to apply env 0's to all)."""
    n, seed = 4, 70
    opts = [{"theta0": 0.05}, None, {"target": (3.0, -2.0)}, {"theta0": 0.05}]
    env = make(n)
    env.seed(seed)
    env.set_options(opts)
    obs = env.reset()
    for i, o in enumerate(opts):
        single = gym.make("ParachuteGlide-v0")
        ref, info = single.reset(seed=seed + i, options=o)
        np.testing.assert_array_equal(obs[i], ref)
        assert env.reset_infos[i]["distance"] == info["distance"]
    assert obs[0][0] == pytest.approx(0.05) and obs[1][0] != pytest.approx(0.05)


def test_the_native_env_renders_its_first_parachute_and_sb3_records_it(tmp_path):
    pytest.importorskip("moviepy")
    from stable_baselines3.common.vec_env import VecVideoRecorder

    venv = gym.make_vec("ParachuteGlide-v0", num_envs=3, vectorization_mode="vector_entry_point",
                        render_mode="rgb_array")
    single = gym.make("ParachuteGlide-v0", render_mode="rgb_array")
    venv.reset(seed=4)
    single.reset(seed=4)
    for _ in range(3):
        venv.step(np.zeros((3, 2), np.float32))
        single.step(np.zeros(2, np.float32))
    frame = venv.render()
    assert frame.shape == (480, 960, 3) and frame.dtype == np.uint8
    np.testing.assert_array_equal(frame, single.render())  # sub-env 0 is the single env with the same seed
    env = VecVideoRecorder(NativeVecEnvAdapter(venv), str(tmp_path), record_video_trigger=lambda step: step == 0,
                           video_length=5)
    env.reset()
    for _ in range(6):
        env.step(np.zeros((3, 2), np.float32))
    env.close()
    videos = list(tmp_path.glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000
    with pytest.raises(ValueError, match="render_mode must be 'rgb_array'"):
        gym.make_vec("ParachuteGlide-v0", num_envs=2, vectorization_mode="vector_entry_point", render_mode="human")


def test_env_method_and_set_attr_work_or_raise():
    venv = gym.make_vec("ParachuteGlide-v0", num_envs=2, vectorization_mode="vector_entry_point")
    env = NativeVecEnvAdapter(venv)
    env.reset()
    env.set_attr("max_episode_steps", 3)
    assert env.get_attr("max_episode_steps") == [3, 3]
    for _ in range(3):
        _, _, dones, infos = env.step(np.zeros((2, 2), np.float32))
    assert dones.all() and [i["termination_reason"] for i in infos] == ["time_limit", "time_limit"]
    with pytest.raises(AttributeError, match=r"set_attr\('config'\): the native vector env takes only"):
        env.set_attr("config", {})
    with pytest.raises(ValueError, match="max_episode_steps must be"):
        env.set_attr("max_episode_steps", 0)
    with pytest.raises(ValueError, match="cannot be set apart"):
        env.set_attr("max_episode_steps", 5, indices=[0])
    assert env.env_method("render") == [None, None]  # no render mode: nothing drawn
    with pytest.raises(AttributeError, match=r"env_method\('no_such'\)"):
        env.env_method("no_such")
    with pytest.raises(AttributeError):
        env.env_method("_start")
