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


# --- the wind vector (issue 31 item 3) -----------------------------------------------------------------

def _random_states(n=7, seed=4):
    rng = np.random.default_rng(seed)
    x = np.zeros((n, N_STATES))
    x[:, 0], x[:, 1], x[:, 2] = rng.uniform(-0.6, 0.6, n), rng.uniform(-0.5, 0.5, n), rng.uniform(-3, 3, n)
    x[:, 3:6] = rng.uniform(0, 40, (n, 3))
    x[:, 6:9] = rng.uniform(-0.5, 0.5, (n, 3)) + [0.4, 0.0, 0.9]
    x[:, 9:11] = rng.uniform(-0.2, 0.2, (n, 2))
    return x


def _rhs(x, params, **wind):
    from parachute_env.dynamics import rhs

    c = x.T
    base = dict(Vw=0.0, dVw_dx1=0.0, dVw_dz1=0.0, dVw_dt=0.0)
    base.update({k: wind.pop(k) for k in list(wind) if k in base})
    wind.setdefault("vector", bool(wind))
    return np.stack(np.broadcast_arrays(*rhs(c[0], c[1], c[2], c[6], c[7], c[8], c[9], c[10], base["Vw"],
                                             base["dVw_dx1"], base["dVw_dz1"], base["dVw_dt"], 0.0, 0.0,
                                             *params.as_array(), **wind)), axis=-1)


def test_a_uniform_steady_wind_vector_only_adds_to_the_ground_velocity(params):
    """Galilean invariance: a wind constant in space and time (any direction, cross and vertical
    components included) leaves the motion relative to the air as in calm air."""
    x = _random_states()
    calm = _rhs(x, params)
    chi, Vw, Wc, Wz = 0.9, 0.7, -0.3, 0.2
    cw, sw = np.cos(chi), np.sin(chi)
    f = _rhs(x, params, Vw=Vw, cw=cw, sw=sw, Wc=Wc, Wz=Wz)
    np.testing.assert_allclose(np.delete(f, [3, 4, 5], axis=1), np.delete(calm, [3, 4, 5], axis=1), rtol=0, atol=1e-15)
    W = np.array([Vw * cw - Wc * sw, Vw * sw + Wc * cw, Wz])
    np.testing.assert_allclose(f[:, 3:6] - calm[:, 3:6], np.broadcast_to(W, (len(x), 3)), atol=1e-15)


@pytest.mark.parametrize("which", ["along", "cross", "vertical"])
def test_an_accelerating_air_mass_adds_minus_its_acceleration_to_the_air_relative_motion(params, which):
    """In earth axes, L^T (du, dv, dw) changes by -DW/Dt (the frame of the air accelerates; the
    inertial force acts at the mass centre O, so p and q do not change): checked with the
    independent direction-cosine matrix, for the along-wind, cross-wind and vertical parts."""
    x = _random_states()
    chi, a = -1.3, 0.37
    cw, sw = np.cos(chi), np.sin(chi)
    kw = {"along": dict(dVw_dt=a), "cross": dict(DWc_Dt=a), "vertical": dict(DWz_Dt=a)}[which]
    A = {"along": [a * cw, a * sw, 0.0], "cross": [-a * sw, a * cw, 0.0], "vertical": [0.0, 0.0, a]}[which]
    calm, f = _rhs(x, params, cw=cw, sw=sw), _rhs(x, params, cw=cw, sw=sw, **kw)
    L = dcm(x[:, 0], x[:, 1], x[:, 2])
    d_earth = np.einsum("nji,nj->ni", L, f[:, 6:9] - calm[:, 6:9])  # L^T (body change)
    np.testing.assert_allclose(d_earth, -np.broadcast_to(A, (len(x), 3)), atol=1e-15)
    np.testing.assert_array_equal(np.delete(f, [6, 7, 8], axis=1), np.delete(calm, [6, 7, 8], axis=1))


def test_cross_wind_is_the_along_wind_a_quarter_turn_on(params):
    x = _random_states()
    chi, V, a = 0.4, 0.8, 0.25
    cross = _rhs(x, params, cw=np.cos(chi), sw=np.sin(chi), Wc=V, DWc_Dt=a)
    along = _rhs(x, params, Vw=V, dVw_dt=a, cw=np.cos(chi + np.pi / 2), sw=np.sin(chi + np.pi / 2))
    np.testing.assert_allclose(cross, along, atol=1e-14)


def test_rhs_is_invariant_under_rotation_about_the_vertical(params):
    """A sheared, altitude- and time-varying wind along chi, seen from axes turned by chi: the
    derivative of the rotated state is the rotated derivative."""
    x = _random_states()
    args = dict(Vw=0.9, dVw_dx1=0.02, dVw_dz1=-0.05, dVw_dt=0.03, Wc=0.1, Wz=0.05, DWc_Dt=-0.02, DWz_Dt=0.04)
    f = _rhs(x, params, **args)
    for chi in (0.3, 2.5, -1.0):
        c, s = np.cos(chi), np.sin(chi)
        y = x.copy()
        y[:, 2] += chi
        y[:, 3], y[:, 4] = c * x[:, 3] - s * x[:, 4], s * x[:, 3] + c * x[:, 4]
        g = _rhs(y, params, cw=c, sw=s, **args)
        rot = f.copy()
        rot[:, 3], rot[:, 4] = c * f[:, 3] - s * f[:, 4], s * f[:, 3] + c * f[:, 4]
        np.testing.assert_allclose(g, rot, atol=1e-13)


def test_vector_wind_along_x1_is_the_paper_wind_bit_for_bit(params):
    """rhs's general wind vector with chi = 0 and no cross or vertical part gives the paper's
    wind-along-x1 arithmetic to the last bit (what the kernels rely on when they mix the two)."""
    x = _random_states(n=50, seed=9)
    wind = dict(Vw=0.9, dVw_dx1=0.02, dVw_dz1=-0.05, dVw_dt=0.03)
    np.testing.assert_array_equal(_rhs(x, params, vector=True, cw=1.0, sw=0.0, **wind),
                                  _rhs(x, params, vector=False, **wind))
