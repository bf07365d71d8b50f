"""What several test modules share: the pinned flight of ParachuteGlide-v0, and a vector env
flown in lockstep with the single envs it replays."""

import gymnasium as gym
import numpy as np

import parachute_env  # noqa: F401  (registers the ids)
from parachute_env.envs.glide import INFO_KEYS

# Recorded on main at e0a30e3, before the keys existed: ParachuteGlide-v0, reset(seed=12345), 40
# steps of actions uniform on [-1, 1]^2 from default_rng(7); the observations at reset and after
# steps 10 and 40, the rewards of steps 1, 10 and 40, the distance after step 40.
PINNED_OBS = [
    [0.06824158132076263, 0.0, 0.0, 1.0, 0.3598347008228302, 0.0, 0.9330160617828369, 0.0, 0.0,
     -62.00208282470703, -7.590822696685791, 59.9093017578125, 1.0009069442749023, 0.009999589063227177],
    [-0.008231431245803833, -0.006125367246568203, -1.862239878391847e-05, 1.0, 0.37653031945228577,
     0.005929517559707165, 0.9102639555931091, 0.011213965713977814, -0.00944371148943901, -54.948848724365234,
     -7.54763126373291, 55.368072509765625, 1.0446807146072388, 0.008946304209530354],
    [0.17221292853355408, 0.025335825979709625, -0.03665918484330177, 0.9993278384208679, -0.15976093709468842,
     -0.39868658781051636, 0.9452207684516907, 0.07595651596784592, -0.013865474611520767, -34.01932144165039,
     -9.848763465881348, 41.42095947265625, 1.0959067344665527, -0.0028317938558757305]]
PINNED_REWARDS = [0.018287994818999363, 0.01482231364489843, 0.011593836044412307]
PINNED_DISTANCE = 35.416274495188226


def vec_env(config, n, **kw):
    """The native vector env of ParachuteGlide-v0 with ``n`` parachutes on ``config``."""
    return gym.make_vec("ParachuteGlide-v0", num_envs=n, vectorization_mode="vector_entry_point", config=config, **kw)


def assert_flies_the_pins(env):
    """``env`` (a single ParachuteGlide-v0) reset with seed 12345 and flown 40 steps of the pins'
    actions observes, is rewarded and ends at the pinned numbers, bit for bit, with the default
    info keys."""
    obs, info = env.reset(seed=12345)
    assert tuple(info) == INFO_KEYS
    rng = np.random.default_rng(7)
    seen, rewards = [obs], []
    for t in range(40):
        obs, r, _, _, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        if t in (9, 39):
            seen.append(obs)
        rewards.append(r)
    assert tuple(info) == INFO_KEYS
    assert np.array_equal(np.array(seen), np.array(PINNED_OBS, dtype=np.float32))
    assert [rewards[0], rewards[9], rewards[39]] == PINNED_REWARDS
    assert float(info["distance"]) == PINNED_DISTANCE


def fly_in_lockstep(config, n, mode, seed, steps, *, at_reset=None, at_step=None, after=None):
    """Fly the vector env of ``n`` parachutes on ``config`` (autoreset ``mode``) reset with ``seed``
    and n single envs reset with seed + i, the same uniform random actions (default_rng(1)) for
    ``steps`` steps, a single env reset where its episode ended (at once with "SameStep", at the
    next step with "NextStep"), asserting that sub-env i observes and is rewarded as single env i
    at reset and after every step. Returns how many episodes ended.

    ``at_reset(i, info, vinfo)`` checks more of the first reset's infos; ``at_step(i, info, src)``
    of a single env's step (not a reset), ``src`` the vector info holding that step's row
    (``vinfo["final_info"]`` where the episode ended with "SameStep", else ``vinfo``), before the
    single env's autoreset; ``after(i, info, vinfo)`` of sub-env i's info after the step, with the
    info of the single env's step or reset."""
    venv = vec_env(config, n, autoreset_mode=mode)
    envs = [gym.make("ParachuteGlide-v0", config=config) for _ in range(n)]
    vobs, vinfo = venv.reset(seed=seed)
    for i, env in enumerate(envs):
        obs, info = env.reset(seed=seed + i)
        assert np.array_equal(obs, vobs[i])
        if at_reset is not None:
            at_reset(i, info, vinfo)
    infos = [None] * n
    rng = np.random.default_rng(1)
    done, ends = [False] * n, 0
    for _ in range(steps):
        a = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
        vobs, vrew, vterm, vtrunc, vinfo = venv.step(a)
        for i, env in enumerate(envs):
            if done[i] and mode == "NextStep":
                obs, infos[i] = env.reset()
                rew, term, trunc = 0.0, False, False
            else:
                obs, rew, term, trunc, info = env.step(a[i])
                infos[i] = info
                ended = term or trunc
                if at_step is not None:
                    at_step(i, info, vinfo["final_info"] if ended and mode == "SameStep" else vinfo)
                if ended:
                    ends += 1
                    if mode == "SameStep":
                        assert np.array_equal(obs, vinfo["final_obs"][i])
                        obs, infos[i] = env.reset()
            done[i] = term or trunc
            assert np.array_equal(obs, vobs[i])
            assert rew == vrew[i]
            if after is not None:
                after(i, infos[i], vinfo)
    return ends
