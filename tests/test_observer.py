import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import esojax
from esojax.observer import bandwidth, h_matrix, observer_gains, zoh_integral
from tests.reference import discretise_ref, discretise_ref_order1

eigenvalue = st.floats(-80.0, -1.0)
triple = st.tuples(eigenvalue, eigenvalue, eigenvalue)
pair = st.tuples(eigenvalue, eigenvalue)


@given(triple, st.permutations([0, 1, 2]))
@settings(max_examples=50, deadline=None)
def test_gains_are_invariant_to_permuting_lambdas(lambdas, order):
    lambdas = np.array(lambdas)
    np.testing.assert_allclose(
        esojax.observer_gains(lambdas[list(order)]), esojax.observer_gains(lambdas), rtol=1e-6
    )


@given(st.floats(1.0, 80.0))
@settings(max_examples=30, deadline=None)
def test_bandwidth_gains(omega):
    gains = esojax.observer_gains(esojax.bandwidth(omega, order=2))
    np.testing.assert_allclose(gains, [3 * omega, 3 * omega**2, omega**3], rtol=1e-6)


def test_bandwidth_broadcasts():
    assert esojax.bandwidth(np.array([1.0, 2.0]), order=2).shape == (2, 3)
    np.testing.assert_array_equal(esojax.bandwidth(25.0, order=2), [-25.0, -25.0, -25.0])


@given(triple)
@settings(max_examples=50, deadline=None)
def test_eigenvalues_of_h_are_lambdas(lambdas):
    h = np.asarray(h_matrix(esojax.observer_gains(np.array(lambdas, np.float32))), np.float64)
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(h).real), np.sort(lambdas), rtol=2e-2)


@pytest.mark.parametrize(
    "lambdas", [(-80.0, -80.0, -80.0), (-1.0, -1.0, -1.0), (-80.0, -1.0, -1.0), (-3.0, -40.0, -77.0)]
)
def test_zoh_increment_reproduces_exact_discretisation(lambdas):
    # The increment form Ψ·ż must equal the exact ZOH map Φ, Γu, Γy of docs/method.md §1.4:
    # Φ = I + ΨH, Γu = Ψb, Γy = Ψl.
    g_hat = -20.0
    phi, gamma_u, gamma_y = discretise_ref(np.array(lambdas), g_hat)
    psi = np.asarray(zoh_integral(np.array(lambdas, np.float32), 1e-3), np.float64)
    gains = np.asarray(esojax.observer_gains(np.array(lambdas)), np.float64)
    h = np.asarray(h_matrix(gains), np.float64)
    np.testing.assert_allclose(np.eye(3) + psi @ h, phi, atol=1e-5 * np.abs(phi).max())
    np.testing.assert_allclose(psi @ np.array([0, g_hat, 0]), gamma_u, rtol=1e-4)
    np.testing.assert_allclose(psi @ gains, gamma_y, rtol=1e-4)


@pytest.mark.parametrize(
    "lambdas, problem",
    [
        ([1.0, -2.0, -3.0], "must all be < 0"),
        ([np.nan, -2.0, -3.0], "NaN or inf"),
        ([-1.0], r"shape \(\.\.\., 3\) or \(\.\.\., 2\)"),
        ([-1.0, -2.0, -3.0, -4.0], "or"),
        (np.zeros((0, 3)), "empty"),
        ("fast", "numeric"),
    ],
)
def test_observer_gains_refuses_what_is_not_a_stable_observer(lambdas, problem):
    with pytest.raises(ValueError, match=problem) as info:
        observer_gains(lambdas)
    assert "lambdas" in str(info.value)


@pytest.mark.parametrize(
    "omega0, problem",
    [
        (-5.0, "must be > 0"),
        (0.0, "must be > 0"),
        (np.nan, "NaN or inf"),
        ([], "empty"),
    ],
)
def test_bandwidth_refuses_what_is_not_a_bandwidth(omega0, problem):
    with pytest.raises(ValueError, match=problem) as info:
        bandwidth(omega0, order=2)
    assert "omega0" in str(info.value)


def test_public_gains_are_float64_whatever_jax_computes_in():
    gains = observer_gains([-25.3, -25.3, -25.3])
    assert isinstance(gains, np.ndarray) and gains.dtype == np.float64
    np.testing.assert_allclose(gains, [3 * 25.3, 3 * 25.3**2, 25.3**3], rtol=1e-15)


# --------------------------------------------------------------------------- the two-state ESO of order 1


@given(pair)
@settings(max_examples=50, deadline=None)
def test_order_one_gains_place_both_eigenvalues(lambdas):
    gains = esojax.observer_gains(np.array(lambdas))
    np.testing.assert_allclose(gains, [-(lambdas[0] + lambdas[1]), lambdas[0] * lambdas[1]], rtol=1e-12)
    h = np.asarray(h_matrix(gains), np.float64)
    assert h.shape == (2, 2)
    # det(sI - H) = (s - λ1)(s - λ2): compared as polynomials, which stay well conditioned where
    # near-double eigenvalues do not
    np.testing.assert_allclose(np.poly(h), np.poly(lambdas), rtol=1e-6)  # H is built in float32


def test_order_one_bandwidth():
    np.testing.assert_array_equal(bandwidth(25.0, order=1), [-25.0, -25.0])
    np.testing.assert_allclose(
        observer_gains(bandwidth(np.array([3.0, 7.0]), order=1)), [[6.0, 9.0], [14.0, 49.0]]
    )
    with pytest.raises(ValueError, match="order must be one of"):
        bandwidth(25.0, order=3)


@pytest.mark.parametrize(
    "lambdas, dt, squarings",
    [
        ((-80.0, -80.0), 1e-3, 0),
        ((-1.0, -1.0), 1e-3, 0),
        ((-200.0, -5.0), 1e-3, 2),
        ((-4.0, -0.1), 0.02, 0),
    ],
)
def test_order_one_zoh_increment_reproduces_exact_discretisation(lambdas, dt, squarings):
    g_hat = 100.0
    phi, gamma_u, gamma_y = discretise_ref_order1(np.array(lambdas), g_hat, dt)
    psi = np.asarray(zoh_integral(np.array(lambdas, np.float32), dt, squarings), np.float64)
    gains = observer_gains(np.array(lambdas))
    h = np.asarray(h_matrix(gains), np.float64)
    np.testing.assert_allclose(np.eye(2) + psi @ h, phi, atol=1e-5 * np.abs(phi).max())
    np.testing.assert_allclose(psi @ np.array([g_hat, 0.0]), gamma_u, rtol=1e-4)
    np.testing.assert_allclose(psi @ gains, gamma_y, rtol=1e-4)
