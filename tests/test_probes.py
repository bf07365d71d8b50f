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
