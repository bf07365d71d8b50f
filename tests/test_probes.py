"""config["target_probe"] = "compiled": the guidance law compiled for the target probes
(parachute_env.envs._probe_kernels) against the numpy law it transcribes."""

import numpy as np
import gymnasium as gym
import pytest

import parachute_env  # noqa: F401  (registers the ids)
from parachute_env.envs import _probe_kernels as pk
from parachute_env.guidance import GuidanceController


def _observations(n, seed):
    rng = np.random.default_rng(seed)
    obs = rng.uniform(-0.3, 0.3, (n, 14)).astype(np.float32)
    obs[:, 9:11] *= 100
    obs[:, 11] = rng.uniform(0, 60, n)
    obs[:, 12] += 1.0
    obs[:, 6] += 0.9
    psi = rng.uniform(-3, 3, n)
    obs[:, 2], obs[:, 3] = np.sin(psi), np.cos(psi)
    return obs


@pytest.mark.parametrize("gains", [{}, {"k_turn": 0.2, "turn_error": 1.0, "turn_rate_gate": 0.3, "k_speed": 0.5,
                                        "wind_shear_horizon": 10.0, "aim_x": 0.3}])
@pytest.mark.parametrize("chi", [0.0, 0.7])
def test_the_compiled_law_is_the_numpy_law(gains, chi):
    obs = _observations(500, 1)
    ctrl = GuidanceController(**gains)
    ctrl.set_wind_direction(chi)
    want = ctrl(obs).astype(np.float64)
    g = np.array([getattr(ctrl.gains, k) for k in pk.GAIN_ORDER])
    got = np.array([pk.guidance_action(o, g, ctrl.g, ctrl.v_trim, ctrl.authority, chi) for o in obs])
    # float32 actions: the libm and numpy's elementary functions differ in the last bits, which
    # can flip a float32 rounding (6e-8 relative) or, through the arc geometry, a little more
    np.testing.assert_allclose(got, want, atol=5e-5)
    assert np.mean(got == want) > 0.5


def test_compiled_probes_place_the_numpy_probes_targets():
    targets = {}
    for probe in ("numpy", "compiled"):
        env = gym.make("ParachuteGlideGusty-v0", config={"target_probe": probe})
        targets[probe] = np.array([(env.reset(seed=s), env.unwrapped._task.target[0].copy())[1] for s in range(40)])
    drawn = gym.make("ParachuteGlideGusty-v0", config={"target_reachable": False})
    moved = np.array([(drawn.reset(seed=s), drawn.unwrapped._task.target[0].copy())[1] for s in range(40)])
    np.testing.assert_allclose(targets["compiled"], targets["numpy"], atol=1e-3)
    assert np.abs(targets["numpy"] - moved).max() > 0.1  # the probes do move the targets (the test can fail)


def test_target_probe_is_checked():
    with pytest.raises(ValueError, match=r"config\['target_probe'\] must be one of"):
        gym.make("ParachuteGlide-v0", config={"target_probe": "fast"})


def _probe_flights(rows_of, compiled=True):
    """End reasons and points of the guidance law flown from the starts of a Field vector env's
    first 40 episodes on a probe task (the one its reset uses), for the batches ``rows_of``: with
    the compiled probe (fly_guidance_blocks) or stepped in numpy (GlideTask.fly, the law's numpy
    form on the serial step kernel: the "numpy" probes)."""
    from parachute_env.envs.task import GlideTask, probe_config

    envs = gym.make_vec("ParachuteGlideField-v0", num_envs=40, vectorization_mode="vector_entry_point",
                        config={"target_reachable": False})
    envs.reset(seed=321)
    src = envs.unwrapped._task if hasattr(envs, "unwrapped") else envs._task
    out = []
    for rows in rows_of:
        probe = GlideTask(probe_config(src.cfg), len(rows))
        probe.copy_rows(src, np.asarray(rows))
        ctrl = GuidanceController(probe.cfg)
        chi = probe.wp[:, -1].copy()
        if compiled:
            out.append(probe._fly_compiled(ctrl, chi, 400))
        else:
            ctrl.set_wind_direction(chi)
            out.append(probe.fly(ctrl, 400)[:2])
    return out


def test_lane_probes_land_as_the_numpy_probes_and_do_not_depend_on_their_batch():
    """The compiled probes fly in lanes (fly_guidance_blocks): each row lands where the law stepped
    in numpy lands (to the law's float32 round-off, as the Gusty preset's targets), and a row's bits
    are the same alone, in a batch of 40 and in a batch of 7 (the single env, the vector env, a
    batch drawn ahead)."""
    (r_all, p_all), = _probe_flights([range(40)], compiled=False)
    (b_all, q_all), *parts = _probe_flights([range(40), [5], [33], range(11, 18)])
    np.testing.assert_array_equal(b_all, r_all)
    assert (r_all == 0).all()  # every probe landed
    np.testing.assert_allclose(q_all, p_all, rtol=0, atol=1e-3)
    assert np.abs(p_all - p_all.mean(axis=0)).max() > 1.0  # the probes land apart (the comparison can fail)
    for rows, (reason, point) in zip([[5], [33], range(11, 18)], parts):
        np.testing.assert_array_equal(point, q_all[list(rows)])
        np.testing.assert_array_equal(reason, b_all[list(rows)])
