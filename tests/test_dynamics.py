import numpy as np
import pytest

from parachute_env.dynamics import N_STATES, STATE_NAMES, dcm, initial_state, state_derivative
from parachute_env.wind import AltitudePeriodicWind


def test_state_names():
    assert STATE_NAMES == ("theta", "phi", "psi", "x1", "y1", "z1", "u", "v", "w", "p", "q")
    assert N_STATES == 11


def test_steady_glide_is_an_exact_equilibrium(params):
    x = initial_state(0.0, params)
    f = state_derivative(0.0, x, params)
    a0 = params.alpha0
    expected = np.zeros(11)
    expected[3], expected[5] = np.sin(a0), np.cos(a0)  # glide along the air velocity, speed 1
    np.testing.assert_allclose(f, expected, atol=1e-15)


@pytest.mark.parametrize("theta0", [-0.3, 0.0, 0.1, 0.5])
def test_initial_state_is_eq22(params, theta0):
    x = initial_state(theta0, params)
    L = dcm(theta0, 0.0, 0.0)
    e = params.R1 / (1 + params.R1)
    # payload at L^T (0, 0, e); air velocity (sin a0, 0, cos a0) in earth axes
    np.testing.assert_allclose(x[3:6], L.T @ np.array([0.0, 0.0, e]), atol=1e-15)
    np.testing.assert_allclose(L.T @ x[6:9], [np.sin(params.alpha0), 0.0, np.cos(params.alpha0)], atol=1e-15)
    assert x[0] == theta0 and np.all(x[[1, 2, 9, 10]] == 0)


def test_dcm_is_a_rotation():
    rng = np.random.default_rng(0)
    ang = rng.uniform(-1.2, 1.2, size=(3, 50))
    L = dcm(*ang)
    np.testing.assert_allclose(L @ np.swapaxes(L, -1, -2), np.broadcast_to(np.eye(3), L.shape), atol=1e-14)
    np.testing.assert_allclose(np.linalg.det(L), 1.0, atol=1e-14)


def test_batch_matches_single(params):
    rng = np.random.default_rng(1)
    X = initial_state(rng.uniform(-0.5, 0.5, 7), params)
    X[:, 1] = rng.uniform(-0.3, 0.3, 7)
    X[:, 9] = rng.uniform(-0.1, 0.1, 7)
    wind = AltitudePeriodicWind(omega=0.4817)
    batch = state_derivative(0.3, X, params, wind)
    for k in range(7):
        np.testing.assert_array_equal(batch[k], state_derivative(0.3, X[k], params, wind))


def test_rhs_agrees_with_attitude_kinematics(params):
    # dtheta, dphi, dpsi follow from omega = (p, q, 0) through the 3-2-1 kinematics:
    # d/dt L = -[omega]x L, checked here by finite differences of the DCM.
    x = initial_state(0.2, params)
    x[1], x[2], x[9], x[10] = 0.3, -0.4, 0.05, -0.07
    f = state_derivative(0.0, x, params)
    h = 1e-6
    L0 = dcm(*x[:3])
    Lp = dcm(*(x[:3] + h * f[:3]))
    Lm = dcm(*(x[:3] - h * f[:3]))
    dL = (Lp - Lm) / (2 * h)
    p, q, r = x[9], x[10], 0.0
    omega_x = np.array([[0, -r, q], [r, 0, -p], [-q, p, 0]])
    np.testing.assert_allclose(dL, -omega_x @ L0, atol=1e-8)


def test_payload_velocity_is_rigid_body_kinematics(params):
    # Payload ground velocity = L^T (v_O + omega x (0, 0, e)) + wind.
    x = initial_state(0.1, params)
    x[1], x[7], x[9], x[10] = 0.2, 0.05, 0.1, -0.2
    f = state_derivative(0.0, x, params)
    e = params.e
    omega = np.array([x[9], x[10], 0.0])
    vb = x[6:9] + np.cross(omega, [0.0, 0.0, e])
    np.testing.assert_allclose(f[3:6], dcm(*x[:3]).T @ vb, atol=1e-15)


def test_shapes_are_checked(params):
    with pytest.raises(ValueError, match=r"shape \(11,\) or \(N, 11\)"):
        state_derivative(0.0, np.zeros(10), params)
    with pytest.raises(ValueError, match=r"shape \(11,\) or \(N, 11\)"):
        state_derivative(0.0, np.zeros((2, 3, 11)), params)
    with pytest.raises(ValueError, match="control"):
        state_derivative(0.0, np.zeros((4, 11)), params, control=np.zeros((3, 2)))
    with pytest.raises(ValueError, match="params must be a GlideParams"):
        state_derivative(0.0, np.zeros(11), params={"k": 1})
    with pytest.raises(ValueError, match="theta0 must be finite"):
        initial_state(np.nan)
    with pytest.raises(ValueError, match=r"theta0 must lie in \(-pi/2, pi/2\)"):
        initial_state(2.0)


def test_zero_control_is_the_uncontrolled_parachute(params):
    x = initial_state(np.linspace(-0.2, 0.2, 5), params)
    np.testing.assert_array_equal(state_derivative(0.0, x, params), state_derivative(0.0, x, params,
                                                                                      control=np.zeros((5, 2))))
    f = state_derivative(0.0, x, params, control=np.tile([0.01, -0.02], (5, 1)))
    np.testing.assert_allclose(f[:, 9] - state_derivative(0.0, x, params)[:, 9], 0.01, atol=1e-16)
    np.testing.assert_allclose(f[:, 10] - state_derivative(0.0, x, params)[:, 10], -0.02, atol=1e-16)


def test_dcm_is_the_3_2_1_rotation_product():
    # L_BV = R_x(phi) R_y(theta) R_z(psi), each a frame rotation (earth -> body).
    def rx(a):
        return np.array([[1, 0, 0], [0, np.cos(a), np.sin(a)], [0, -np.sin(a), np.cos(a)]])

    def ry(a):
        return np.array([[np.cos(a), 0, -np.sin(a)], [0, 1, 0], [np.sin(a), 0, np.cos(a)]])

    def rz(a):
        return np.array([[np.cos(a), np.sin(a), 0], [-np.sin(a), np.cos(a), 0], [0, 0, 1]])

    for theta, phi, psi in [(0.3, -0.2, 1.1), (-1.0, 0.7, -2.5), (0.0, 0.0, 0.4)]:
        np.testing.assert_allclose(dcm(theta, phi, psi), rx(phi) @ ry(theta) @ rz(psi), atol=1e-15)
