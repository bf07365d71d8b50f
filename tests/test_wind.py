import numpy as np
import pytest

from parachute_env.dynamics import evaluate_wind
from parachute_env.wind import AltitudePeriodicWind, ShearWind, TimePeriodicWind


def test_paper_defaults():
    z = np.array([0.0, 10.0, 35.0])
    V = AltitudePeriodicWind()(np.zeros(3), z, 0.0)[0]
    np.testing.assert_allclose(V, 1 + 0.1 * np.sin(0.1 * z), rtol=1e-15)
    V = ShearWind()(np.array([0.0, 10.0]), np.array([20.0, 50.0]), 0.0)[0]
    np.testing.assert_allclose(V, 0.23 * (1 + 0.03 * np.array([0.0, 10.0])) * (60 - np.array([20.0, 50.0])) ** 0.7)


@pytest.mark.parametrize("wind", [AltitudePeriodicWind(omega=0.4817, phase=0.3), TimePeriodicWind(omega=2.0),
                                  ShearWind()])
def test_partial_derivatives_match_finite_differences(wind):
    rng = np.random.default_rng(2)
    x1, z1, t = rng.uniform(-5, 30, 20), rng.uniform(1, 55, 20), 3.7
    V, dx, dz, dt = wind(x1, z1, t)
    h = 1e-6
    np.testing.assert_allclose(dx, (wind(x1 + h, z1, t)[0] - wind(x1 - h, z1, t)[0]) / (2 * h), atol=1e-7)
    np.testing.assert_allclose(dz, (wind(x1, z1 + h, t)[0] - wind(x1, z1 - h, t)[0]) / (2 * h), atol=1e-7)
    np.testing.assert_allclose(dt, (wind(x1, z1, t + h)[0] - wind(x1, z1, t - h)[0]) / (2 * h), atol=1e-7)


def test_shear_is_zero_at_and_below_ground_and_finite_above():
    w = ShearWind()
    out = w(np.array([0.0, 3.0, 3.0]), np.array([60.0, 61.0, 60.0 - 1e-12]), 0.0)
    assert all(np.all(np.isfinite(o)) for o in out)
    assert np.all(np.array(out)[:, :2] == 0.0)
    assert out[2][2] < -1e2  # gradient grows like (60 - z1)^-0.3 near the ground


def test_outputs_broadcast_like_x1():
    for w in (AltitudePeriodicWind(), TimePeriodicWind(), ShearWind()):
        out = w(np.zeros((3, 4)), np.full((3, 4), 5.0), 1.0)
        assert all(o.shape == (3, 4) for o in out)


@pytest.mark.parametrize("cls,kw,name", [
    (AltitudePeriodicWind, {"omega": np.nan}, "omega must be finite"),
    (TimePeriodicWind, {"mean": np.inf}, "mean must be finite"),
    (ShearWind, {"exponent": 0.0}, "exponent must be > 0"),
    (ShearWind, {"scale": "x"}, "scale must be a real number"),
])
def test_bad_parameters(cls, kw, name):
    with pytest.raises(ValueError, match=name):
        cls(**kw)


def test_custom_wind_returning_nan_is_caught():
    def bad(x1, z1, t):
        return np.full_like(x1, np.nan), 0.0, 0.0, 0.0
    with pytest.raises(ValueError, match="non-finite V_w"):
        evaluate_wind(bad, np.zeros(3), np.zeros(3), 0.0)
    with pytest.raises(ValueError, match="must return"):
        evaluate_wind(lambda x1, z1, t: 1.0, np.zeros(3), np.zeros(3), 0.0)
    # A wrong shape or dtype is named, not a numpy broadcasting error or a silent cast.
    with pytest.raises(ValueError, match=r"dV_w/dz1 of shape \(2,\), which does not broadcast to the positions' shape \(3,\)"):
        evaluate_wind(lambda x1, z1, t: (x1, 0.0, np.zeros(2), 0.0), np.zeros(3), np.zeros(3), 0.0)
    with pytest.raises(ValueError, match="V_w of dtype complex128, not real numbers"):
        evaluate_wind(lambda x1, z1, t: (x1 + 1j, 0.0, 0.0, 0.0), np.zeros(3), np.zeros(3), 0.0)
    with pytest.raises(ValueError, match="dV_w/dt of dtype <U1"):
        evaluate_wind(lambda x1, z1, t: (x1, 0.0, 0.0, "a"), np.zeros(3), np.zeros(3), 0.0)


@pytest.mark.parametrize("cls", [AltitudePeriodicWind, TimePeriodicWind])
def test_phase_beyond_the_compiled_sine_range_is_refused(cls):
    from parachute_env.wind import MAX_PHASE

    assert MAX_PHASE == 1e6
    for phase in (1e20, -2e6):
        with pytest.raises(ValueError, match=r"\|phase\| must be <= MAX_PHASE"):
            cls(phase=phase)
    assert cls(phase=-1e6).phase == -1e6  # the bound itself is allowed


# --- the wind vector (issue 31 item 3) -----------------------------------------------------------------

# Recorded on the code before the wind had a direction (commit 21c5c6c) with the calls of
# _pinned_run below: ParachuteGlide-v0's observations (steps 0, 1, 20, 60) and rewards (steps 1, 20,
# 60) under seeded random actions, descents on both backends (float.hex of x_land, then t_land) and
# one state derivative.
PINS = {'AltitudePeriodicWind-numba': ['-0x1.343a217185b00p-4', '0x0.0p+0', '0x0.0p+0', '0x1.0048b6033cc8ap+6', '0x0.0p+0',
                                '0x1.e000000000000p+5', '-0x1.b8b5580f17fa0p-5', '0x0.0p+0', '0x1.eab742a2663cap-1',
                                '0x0.0p+0', '0x1.87a4ff47a5b6fp-4', '-0x1.eca1f3f4b0151p-2', '0x1.2ed6a424e0c2ep-2',
                                '0x1.9e795f906e1dcp+0', '0x1.204c5959e9f12p+6', '0x1.5576787290197p+1',
                                '0x1.e000000000000p+5', '0x1.578672b6ee434p-1', '-0x1.603713d407115p-4',
                                '0x1.d4a75761ddb72p-1', '0x1.140e4f7f03fbap-2', '0x1.3272d5dd24ccdp-3',
                                '-0x1.1f77b2e96eb40p-1', '-0x1.6103f39f9b48ep-2', '0x1.0e9ce3361e84ep+1',
                                '0x1.10c49de5a2c5fp+6', '-0x1.93b5fc1a653b9p+1', '0x1.e000000000000p+5',
                                '0x1.90158d8843f8ep-2', '-0x1.40d684b0c86ebp-1', '0x1.b072069b02770p-1',
                                '0x1.4af3a597d646dp-2', '-0x1.1cd356db143f5p-3', '0x1.04725f35e3861p+6',
                                '0x1.efcc74b61097bp+5', '0x1.eb9ade8cd15b7p+5'],
 'AltitudePeriodicWind-numpy': ['-0x1.343a2171859efp-4', '0x0.0p+0', '0x0.0p+0', '0x1.0048b6033cc8ap+6', '0x0.0p+0',
                                '0x1.e000000000000p+5', '-0x1.b8b5580f18321p-5', '0x0.0p+0', '0x1.eab742a2663c6p-1',
                                '0x0.0p+0', '0x1.87a4ff47a5becp-4', '-0x1.eca1f3f4b0144p-2', '0x1.2ed6a424e0c3bp-2',
                                '0x1.9e795f906e1d8p+0', '0x1.204c5959e9f12p+6', '0x1.55767872901b0p+1',
                                '0x1.e000000000000p+5', '0x1.578672b6ee436p-1', '-0x1.603713d4070cap-4',
                                '0x1.d4a75761ddb74p-1', '0x1.140e4f7f03fb8p-2', '0x1.3272d5dd24cd6p-3',
                                '-0x1.1f77b2e96eb58p-1', '-0x1.6103f39f9b440p-2', '0x1.0e9ce3361e853p+1',
                                '0x1.10c49de5a2c5cp+6', '-0x1.93b5fc1a653c2p+1', '0x1.e000000000000p+5',
                                '0x1.90158d8843fd3p-2', '-0x1.40d684b0c86d2p-1', '0x1.b072069b02778p-1',
                                '0x1.4af3a597d647cp-2', '-0x1.1cd356db143bdp-3', '0x1.04725f35e3861p+6',
                                '0x1.efcc74b61097ap+5', '0x1.eb9ade8cd15b6p+5'],
 'ShearWind-numba': ['-0x1.8da267f2a2bd0p+0', '0x0.0p+0', '0x0.0p+0', '0x1.cb64ea778211ep+10', '0x0.0p+0',
                     '-0x1.2757936e154f1p+5', '-0x1.6aa527ad018bep+2', '0x0.0p+0', '0x1.8408a1e9919dfp+3',
                     '0x0.0p+0', '-0x1.fc64856aa6aabp-10', '0x1.cebffec5c7da4p-2', '-0x1.71db80eb36440p+2',
                     '0x1.e38a2d03a433ep+3', '0x1.75f1aa804f02cp+13', '-0x1.723878d035d3ap+4',
                     '0x1.1f5f1aeca82e3p+5', '0x1.fe3e828911ba2p+2', '0x1.8f25e124ed643p+4',
                     '-0x1.81e69ae0dec6fp+3', '0x1.2ce98d2dcb66cp+3', '0x1.123c904f17d22p+3',
                     '-0x1.7f2d7d9f387fcp+0', '-0x1.20b3edfab2b07p-3', '-0x1.6188729a073f7p+2',
                     '0x1.3243bddb108cep+10', '-0x1.7eb643bc44c50p-1', '0x1.24685809ed06ep+4',
                     '-0x1.a38d80509f517p+0', '0x1.e6f25881324ffp+1', '0x1.33f64219b75c7p+2',
                     '-0x1.ea3c3ace9d17fp-4', '-0x1.a0d47ebf52cb9p+0', '0x1.2066666666673p+5',
                     '0x1.0b99999999925p+6', '0x1.346666666665fp+5'],
 'ShearWind-numpy': ['-0x1.8da267f2a2bcfp+0', '0x0.0p+0', '0x0.0p+0', '0x1.cb64ea7782125p+10', '0x0.0p+0',
                     '-0x1.2757936e154f5p+5', '-0x1.6aa527ad018c4p+2', '0x0.0p+0', '0x1.8408a1e9919e3p+3',
                     '0x0.0p+0', '-0x1.fc64856aa6cd0p-10', '0x1.cebffec5c7ec6p-2', '-0x1.71db80eb3645cp+2',
                     '0x1.e38a2d03a433cp+3', '0x1.75f1aa804f02ep+13', '-0x1.723878d035d32p+4',
                     '0x1.1f5f1aeca82eap+5', '0x1.fe3e828911940p+2', '0x1.8f25e124ed7eap+4',
                     '-0x1.81e69ae0ded4ap+3', '0x1.2ce98d2dcb7c0p+3', '0x1.123c904f17f2fp+3',
                     '-0x1.7f2d7d9f3876ep+0', '-0x1.20b3edfab2ddcp-3', '-0x1.6188729a073dfp+2',
                     '0x1.3243bddb108cep+10', '-0x1.7eb643bc44a28p-1', '0x1.24685809ed083p+4',
                     '-0x1.a38d80509f73ap+0', '0x1.e6f258813246fp+1', '0x1.33f64219b75a8p+2',
                     '-0x1.ea3c3ace9c3fep-4', '-0x1.a0d47ebf52cadp+0', '0x1.2066666666673p+5',
                     '0x1.0b99999999925p+6', '0x1.346666666665fp+5'],
 'TimePeriodicWind-numba': ['-0x1.b17e0a5aa5c48p-3', '0x0.0p+0', '0x0.0p+0', '0x1.765ae96029272p+6', '0x0.0p+0',
                            '0x1.e000000000000p+5', '0x1.e74a197d765f0p-2', '0x0.0p+0', '0x1.c59accc1ed2e1p-1',
                            '0x0.0p+0', '0x1.90ad0b6e12a41p-7', '0x1.d8e18b8e97df1p-4', '0x1.6954b51f53ddep-1',
                            '-0x1.f9a3c49e5c260p+0', '0x1.0c5375b218e25p+6', '0x1.b2e7b068d9d3fp-1',
                            '0x1.e000000000000p+5', '-0x1.8091e0964c06fp-2', '0x1.18c54f75fe5f1p-1',
                            '0x1.a9e039ce78c71p-1', '0x1.e06e181c5638cp-4', '-0x1.21aed18dbf20cp-2',
                            '-0x1.e749bf2d81f7dp-2', '0x1.1822eadb41a73p-1', '-0x1.adf62bb9328fbp+1',
                            '0x1.0af6dc07a44dfp+6', '-0x1.c87e8fe98cf46p-1', '0x1.e000000000000p+5',
                            '0x1.3fb1f50a3579dp-2', '0x1.4ebe5737cc00ep-1', '0x1.81a15cc7279a7p-1',
                            '-0x1.beac0f2589b82p-3', '-0x1.480aba8759360p-3', '0x1.08a9f4e0212fcp+6',
                            '0x1.ef12bcc78e229p+5', '0x1.e5f1efb4cb299p+5'],
 'TimePeriodicWind-numpy': ['-0x1.b17e0a5aa5c45p-3', '0x0.0p+0', '0x0.0p+0', '0x1.765ae96029272p+6', '0x0.0p+0',
                            '0x1.e000000000000p+5', '0x1.e74a197d765f3p-2', '0x0.0p+0', '0x1.c59accc1ed2e2p-1',
                            '0x0.0p+0', '0x1.90ad0b6e12a9ep-7', '0x1.d8e18b8e97e99p-4', '0x1.6954b51f53dd9p-1',
                            '-0x1.f9a3c49e5c24cp+0', '0x1.0c5375b218e25p+6', '0x1.b2e7b068d9d33p-1',
                            '0x1.e000000000000p+5', '-0x1.8091e0964c099p-2', '0x1.18c54f75fe5e3p-1',
                            '0x1.a9e039ce78c73p-1', '0x1.e06e181c563f0p-4', '-0x1.21aed18dbf20ap-2',
                            '-0x1.e749bf2d81f48p-2', '0x1.1822eadb41a94p-1', '-0x1.adf62bb9328f7p+1',
                            '0x1.0af6dc07a44ddp+6', '-0x1.c87e8fe98cf17p-1', '0x1.e000000000000p+5',
                            '0x1.3fb1f50a35744p-2', '0x1.4ebe5737cc01fp-1', '0x1.81a15cc7279a7p-1',
                            '-0x1.beac0f2589b41p-3', '-0x1.480aba87593a8p-3', '0x1.08a9f4e0212fdp+6',
                            '0x1.ef12bcc78e228p+5', '0x1.e5f1efb4cb297p+5'],
 'env_obs': [[0.06824158132076263, 0.0, 0.0, 1.0, 0.3598347008228302, 0.0, 0.9330160617828369, 0.0, 0.0,
              -62.00208282470703, -7.590822696685791, 59.9093017578125, 1.0009069442749023, 0.009999589063227177],
             [0.06337570399045944, 0.0017214377876371145, -4.175155481789261e-06, 1.0, 0.35554239153862,
              0.001773693598806858, 0.9289525151252747, 0.0069040656089782715, -0.019244706258177757,
              -61.29185104370117, -7.590954780578613, 59.4565544128418, 1.0054317712783813, 0.009985236451029778],
             [0.10565149039030075, 0.19430312514305115, 0.03537001460790634, 0.999374270439148, 0.2355654537677765,
              0.41811680793762207, 0.9114028215408325, 0.011753018945455551, 0.08973656594753265,
              -47.80587387084961, -7.013490200042725, 50.73835754394531, 1.0799320936203003, 0.006009043660014868],
             [0.14537537097930908, 0.5486498475074768, 0.6008049845695496, 0.7993956208229065, 0.11391513794660568,
              0.6785206198692322, 0.8128113746643066, -0.0839153528213501, 0.09840193390846252, -25.80348014831543,
              -6.160867214202881, 30.928112030029297, 1.0232263803482056, -0.009726529940962791]],
 'env_rew': [0.022323903476300123, 0.017468340813175394, 0.009374658002958837],
 'sd': ['0x0.0p+0', '0x1.47ae147ae147bp-6', '0x0.0p+0', '0x1.1d16469fd81f3p+2', '0x1.4c128edf13fe3p-4',
        '0x1.d016ab5c54753p-1', '-0x1.f0da8a35db00ep-2', '0x1.97b5b841ce7cep-3', '-0x1.0affeea095de2p-4',
        '0x1.4a7745b7aacaap-7', '-0x1.4016b9185d281p-5']}


def _pinned_run():
    import gymnasium as gym

    from parachute_env import GlideParams
    from parachute_env.dynamics import initial_state, state_derivative
    from parachute_env.simulate import descend

    out = {}
    env = gym.make("ParachuteGlide-v0")
    obs, _ = env.reset(seed=12345)
    rng = np.random.default_rng(0)
    o, rews = [obs.tolist()], []
    for _ in range(60):
        obs, r, term, trunc, _ = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        rews.append(float(r))
        o.append(obs.tolist())
    out["env_obs"] = [o[k] for k in (0, 1, 20, 60)]
    out["env_rew"] = [rews[k - 1] for k in (1, 20, 60)]
    x0 = initial_state(np.deg2rad([0.0, 4.0, 9.0]))
    x0[1, 2] = 0.4
    x0[2, 1] = 0.05
    for w in (AltitudePeriodicWind(omega=0.4817), ShearWind(), TimePeriodicWind(amplitude=0.2, omega=0.3)):
        for b in ("numpy", "numba"):
            d = descend(x0, GlideParams(), w, backend=b)
            out[f"{type(w).__name__}-{b}"] = [float(v).hex() for v in
                                              np.concatenate([np.asarray(d.x_land).ravel(), np.asarray(d.t_land)])]
    x = initial_state(np.deg2rad(5.0))
    x[1], x[2], x[7], x[9] = 0.1, 0.3, 0.05, 0.02
    out["sd"] = [float(v).hex() for v in state_derivative(0.7, x, GlideParams(), ShearWind(), control=[0.01, -0.02])]
    return out


def test_wind_along_x1_is_todays_physics_bit_for_bit():
    """ParachuteGlide-v0 (same seed, same actions), descend on both backends and state_derivative
    give the values recorded before the wind had a direction, to the last bit."""
    now = _pinned_run()
    assert now.keys() == PINS.keys()
    for key in PINS:
        assert now[key] == PINS[key], key


def _rotate(x, chi):
    """The state x rotated by chi about the vertical: psi + chi and (x1, y1) rotated."""
    c, s = np.cos(chi), np.sin(chi)
    y = np.array(x, dtype=float)
    y[..., 2] = x[..., 2] + chi
    y[..., 3] = c * x[..., 3] - s * x[..., 4]
    y[..., 4] = s * x[..., 3] + c * x[..., 4]
    return y


def _assert_the_rotated_landing(ref, rot, chi):
    """Descents ``rot`` of the problem ``ref`` rotated by ``chi`` about the vertical: every one
    landed, at the same times, in the rotated landing states."""
    from parachute_env.simulate import Status

    assert (ref.status == Status.LANDED).all() and (rot.status == Status.LANDED).all()
    np.testing.assert_allclose(rot.t_land, ref.t_land, rtol=1e-11)
    np.testing.assert_allclose(rot.x_land, _rotate(ref.x_land, chi), rtol=1e-9, atol=1e-9)


def _lateral_starts():
    from parachute_env.dynamics import initial_state

    x0 = initial_state(np.deg2rad([2.0, 6.0, 9.0]))
    x0[:, 1] = [0.05, -0.1, 0.2]      # roll
    x0[:, 2] = [0.3, -0.7, 1.2]       # heading
    x0[:, 7] = [0.02, -0.05, 0.1]     # side-slip
    x0[:, 9] = [0.01, 0.03, -0.02]    # roll rate
    x0[:, 3] += [0.0, 3.0, -4.0]
    x0[:, 4] += [0.0, -2.0, 5.0]
    return x0


ROTATED_WINDS = [ShearWind(scale=0.05), AltitudePeriodicWind(omega=0.4817, amplitude=0.2),
                 TimePeriodicWind(amplitude=0.2, omega=0.3)]


@pytest.mark.parametrize("chi", [0.7, -2.0, np.pi / 2])
@pytest.mark.parametrize("wind", ROTATED_WINDS, ids=lambda w: type(w).__name__)
def test_rotated_problem_gives_the_rotated_trajectory_numba(wind, chi):
    """Wind and start rotated by chi about the vertical: the landing state is the rotated landing
    state (positions rotated, heading + chi, body quantities unchanged) and the landing time the same."""
    import dataclasses

    from parachute_env.simulate import descend

    x0 = _lateral_starts()
    ref = descend(x0, None, wind, backend="numba")
    rot = descend(_rotate(x0, chi), None, dataclasses.replace(wind, direction=chi), backend="numba")
    _assert_the_rotated_landing(ref, rot, chi)
    # Not the unrotated wind: the check has teeth (the wind drifts the parachute tens of L).
    wrong = descend(_rotate(x0, chi), None, wind, backend="numba")
    assert np.max(np.abs(wrong.x_land[:, 3:5] - rot.x_land[:, 3:5])) > 1.0


@pytest.mark.parametrize("wind", ROTATED_WINDS, ids=lambda w: type(w).__name__)
def test_rotated_problem_gives_the_rotated_trajectory_numpy(wind):
    """The same on the numpy side (dynamics.state_derivative, the physics of every backend),
    integrated by a plain RK4 here: the whole trajectory is the rotated one."""
    import dataclasses

    from parachute_env.dynamics import state_derivative

    chi = 2.4
    rwind = dataclasses.replace(wind, direction=chi)
    x, y = _lateral_starts(), _rotate(_lateral_starts(), chi)
    dt, t = 0.05, 0.0
    for _ in range(400):
        for state, w in ((x, wind), (y, rwind)):
            k1 = state_derivative(t, state, None, w)
            k2 = state_derivative(t + dt / 2, state + dt / 2 * k1, None, w)
            k3 = state_derivative(t + dt / 2, state + dt / 2 * k2, None, w)
            k4 = state_derivative(t + dt, state + dt * k3, None, w)
            state += dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += dt
    np.testing.assert_allclose(y, _rotate(x, chi), rtol=1e-10, atol=1e-10)
    assert np.ptp(x[:, 3]) > 1.0  # it moved


def test_direction_zero_row_and_four_column_params_are_the_wind_along_x1():
    from parachute_env.wind import N_WIND_PARAMS, WindBatch

    b4 = WindBatch(np.int64(1), np.array([1.0, 0.1, 0.4817, 0.0]))
    assert b4.params.shape == (1, N_WIND_PARAMS) and b4.params[0, -1] == 0.0
    assert b4[0] == AltitudePeriodicWind(omega=0.4817) and repr(b4[0]) == repr(AltitudePeriodicWind(omega=0.4817))
    b = WindBatch.shear(direction=[0.0, 0.5])
    assert b[1] == ShearWind(direction=0.5) and "direction=0.5" in repr(b[1])
    assert "direction" not in repr(b[0])


def test_a_directed_wind_is_refused_where_it_cannot_be_honoured():
    from parachute_env.dynamics import initial_state
    from parachute_env.simulate import descend
    from parachute_env.wind import WindBatch

    w = ShearWind(direction=0.3)
    with pytest.raises(ValueError, match=r"ShearWind\(direction=0.3\) blows along \(cos chi, sin chi\)"):
        w(np.zeros(2), np.zeros(2), 0.0)
    with pytest.raises(ValueError, match="ShearWind"):
        descend(initial_state(0.0), None, w, backend="numpy")
    with pytest.raises(ValueError, match=r"row 1 has direction 0.5 != 0"):
        descend(initial_state(np.zeros(2)), None, WindBatch.shear(direction=[0.0, 0.5]), backend="numpy")
    with pytest.raises(ValueError, match=r"direction\[1\] must be finite"):
        WindBatch.shear(direction=[0.0, np.nan])
    with pytest.raises(ValueError, match="direction must be finite"):
        AltitudePeriodicWind(direction=np.inf)
    # Its along-wind speed is the formula at s.
    np.testing.assert_array_equal(w.along(np.array([2.0]), np.array([10.0]), 0.0)[0],
                                  ShearWind()(np.array([2.0]), np.array([10.0]), 0.0)[0])


def test_undirected_rows_in_a_block_with_a_directed_wind_keep_their_bits():
    """The kernels fly a block of lanes with a directed wind in some lane through the wind-vector
    arithmetic; its lanes whose wind blows along +x1 give the bits of a block without one."""
    from parachute_env.dynamics import initial_state
    from parachute_env.simulate import descend
    from parachute_env.wind import WindBatch

    n = 100  # above simulate.SERIAL_BELOW: the lane blocks
    x0 = initial_state(np.deg2rad(np.linspace(0.0, 9.0, n)))
    x0[:, 2] = np.linspace(-1.0, 1.0, n)
    chi = np.zeros(n)
    chi[::7] = 0.8
    mixed = descend(x0, None, WindBatch.shear(scale=0.05, direction=chi), backend="numba")
    plain = descend(x0, None, WindBatch.shear(scale=0.05), backend="numba")
    along = chi == 0.0
    np.testing.assert_array_equal(mixed.x_land[along], plain.x_land[along])
    np.testing.assert_array_equal(mixed.t_land[along], plain.t_land[along])
    assert not np.allclose(mixed.x_land[~along], plain.x_land[~along])


def test_rotated_problem_in_the_lane_blocks():
    """The rotated problem through the lane-block kernels (a batch above simulate.SERIAL_BELOW;
    the tests above, with 3 trajectories, fly the one-at-a-time kernel)."""
    from parachute_env.simulate import SERIAL_BELOW, descend

    x0 = np.tile(_lateral_starts(), (30, 1))
    x0[:, 0] += np.linspace(0.0, 0.05, len(x0))
    assert len(x0) > SERIAL_BELOW
    chi, wind = 1.1, AltitudePeriodicWind(omega=0.4817, amplitude=0.2)
    ref = descend(x0, None, wind, backend="numba")
    rot = descend(_rotate(x0, chi), None, AltitudePeriodicWind(omega=0.4817, amplitude=0.2, direction=chi),
                  backend="numba")
    _assert_the_rotated_landing(ref, rot, chi)
