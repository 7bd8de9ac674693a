import jax.numpy as jnp
import numpy as np
import pytest

import esojax
from esojax.normalisation import FIT_MARGIN, CriteriaNormaliser


@pytest.mark.parametrize("plant", ["m1d", "ns"])
def test_normalisation_round_trip(plant):
    rng = np.random.default_rng(1)
    if plant == "m1d":
        c = rng.uniform([0.1, 0.1, 1, 0.1], [7.9, 9.9, 3999, 99], (100, 4))
    else:
        c = rng.uniform([0.1, 0.1, 25, 0.1], [3.6, 79, 4 + np.exp(10.9), 49], (100, 4))
    y = esojax.get_plant(plant).criteria_normaliser.normalise(c)
    assert ((y >= 0) & (y <= 1)).all()
    np.testing.assert_allclose(esojax.get_plant(plant).criteria_normaliser.denormalise(y), c, rtol=2e-4)


def test_ns_iacd_below_the_log_floor_maps_to_zero_and_back_consistently():
    y = esojax.NS.criteria_normaliser.normalise(jnp.array([[1.0, 1.0, 3.0, 1.0], [1.0, 1.0, 4.0, 1.0]]))
    assert np.isfinite(y).all() and (y[:, 2] == 0).all()
    np.testing.assert_allclose(esojax.NS.criteria_normaliser.denormalise(y)[:, 2], 4 + np.exp(3.0), rtol=1e-6)


def test_declared_normalisers_are_the_papers():
    c = jnp.asarray([[4.0, 5.0, 2000.0, 50.0]])
    np.testing.assert_allclose(esojax.M1D.criteria_normaliser.normalise(c), [[0.5, 0.5, 0.5, 0.5]])
    y = esojax.NS.criteria_normaliser.normalise(jnp.asarray([[1.85, 40.0, 4 + np.exp(7.0), 25.0]]))
    np.testing.assert_allclose(y, [[0.5, 0.5, 0.5, 0.5]], rtol=1e-6)


def test_fitted_normaliser_spans_the_labels_in_log_with_its_margin():
    rng = np.random.default_rng(0)
    c = np.exp(rng.uniform([-3, 0, 2, -1], [1, 3, 8, 4], (500, 2, 4)))  # grouped labels too
    c[0, 0, 3] = np.inf  # a diverged label is ignored
    n = CriteriaNormaliser.fit(c)
    finite = np.where(np.isfinite(c), c, np.nan).reshape(-1, 4)
    y = np.asarray(n.normalise(finite[np.isfinite(finite).all(axis=1)]))
    assert (y > 0).all() and (y < 1).all()
    low = np.nanmin(np.log(finite), axis=0) - FIT_MARGIN
    np.testing.assert_allclose([m.shift for m in n.maps], low, rtol=1e-12)
    np.testing.assert_allclose(n.denormalise(n.normalise(c[1:])), c[1:], rtol=1e-5)
    assert CriteriaNormaliser.from_dict(n.to_dict()) == n


def test_fit_refuses_a_criterion_without_positive_labels():
    c = np.ones((10, 4))
    c[:, 2] = 0.0
    with pytest.raises(ValueError, match="criterion 2"):
        CriteriaNormaliser.fit(c)


def test_a_rescaled_normaliser_maps_the_scaled_criteria_as_the_original_maps_its_own():
    rng = np.random.default_rng(2)
    factors = np.array([0.05, 30.0, 2e3, 7.0])
    for normaliser in (esojax.M1D.criteria_normaliser, esojax.NS.criteria_normaliser):  # linear, log
        c = rng.uniform([0.1, 0.1, 30, 0.1], [3.6, 9.9, 3999, 49], (50, 4))
        scaled = normaliser.rescaled(factors)
        np.testing.assert_allclose(
            scaled.normalise(c * factors), normaliser.normalise(c), rtol=1e-5, atol=1e-6
        )
        y = normaliser.normalise(c)
        np.testing.assert_allclose(scaled.denormalise(y), normaliser.denormalise(y) * factors, rtol=1e-5)
