import numpy as np
import pytest

from parachute_env import GlideParams
from parachute_env.dynamics import state_derivative
from parachute_env.stability import (full_eigenvalues, jacobian, lateral_eigenvalues, longitudinal_eigenvalues,
                                     stability_boundary, trim_state)


def test_stable_case_eigenvalues_are_the_papers():
    eig = longitudinal_eigenvalues(GlideParams.stable())
    # Paper Sec. V: characteristic frequencies 0.1942 and 0.4817 (real parts from the exact Jacobian).
    expected = np.array([-0.4997 - 0.1942j, -0.4997 + 0.1942j, -0.0565 - 0.4817j, -0.0565 + 0.4817j])
    np.testing.assert_allclose(eig.real, expected.real, atol=5e-5)
    np.testing.assert_allclose(eig.imag, expected.imag, atol=5e-5)


def test_stability_boundary_is_0352():
    # Paper Sec. IV: "the criterion for stability is C_Nalpha > 0.352".
    assert stability_boundary() == pytest.approx(0.352, abs=1e-3)
    cna = stability_boundary()
    assert np.max(longitudinal_eigenvalues(GlideParams(CNalpha=cna - 1e-3)).real) > 0
    assert np.max(longitudinal_eigenvalues(GlideParams(CNalpha=cna + 1e-3)).real) < 0


def test_unstable_case_has_a_growing_oscillation():
    eig = longitudinal_eigenvalues(GlideParams.unstable())
    growing = eig[eig.real > 0]
    assert growing.size == 2 and np.all(np.abs(growing.imag) > 0.1)
    assert growing[0] == np.conj(growing[1])


def test_lateral_pendulum_is_neutral():
    eig = lateral_eigenvalues()
    np.testing.assert_allclose(np.sort(np.abs(eig.imag)), [0.0, 0.178, 0.178], atol=5e-4)
    np.testing.assert_allclose(eig.real, 0.0, atol=1e-12)
    full = full_eigenvalues()
    assert full.shape == (11,)
    # psi, x1, y1, z1 and phi-v-p give zeros; no eigenvalue has a positive real part.
    assert np.max(full.real) < 1e-12


def test_complex_step_jacobian_matches_finite_differences(params):
    x = trim_state(params)
    x[0], x[1], x[9] = 0.1, 0.2, 0.03
    A = jacobian(x, params)
    h = 1e-6
    fd = np.column_stack([(state_derivative(0.0, x + h * e, params) - state_derivative(0.0, x - h * e, params))
                          / (2 * h) for e in np.eye(11)])
    np.testing.assert_allclose(A, fd, atol=1e-7)


def test_bracket_without_change_is_an_error():
    with pytest.raises(ValueError, match="holds no stability change"):
        stability_boundary(bracket=(0.5, 1.0))
