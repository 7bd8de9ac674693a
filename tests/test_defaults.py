"""Fixed eigenvalues for a loop that runs no experiment (docs/method.md §7.4)."""

import numpy as np
import pytest

import esojax
from esojax import defaults
from esojax.tuning import PAPER_WEIGHTINGS


@pytest.mark.parametrize("order", [1, 2])
def test_the_shipped_table_covers_the_canonical_grid(order):
    t = defaults.table(order)
    grid = esojax.tuning.candidates(None, esojax.units.CANONICAL, order + 1)
    np.testing.assert_array_equal(t["candidates"], grid)
    assert t["criteria"].shape == (t["systems"], len(grid), 4) and t["systems"] >= 100
    assert np.isfinite(t["criteria"]).mean() > 0.99 and (t["criteria"] > 0).all()


@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("weights", PAPER_WEIGHTINGS[:4], ids=str)
def test_the_default_is_the_lowest_mean_regret_in_the_loops_time_unit(order, weights):
    t = defaults.table(order)
    # The mean regret, system by system, as docs/method.md §7.4 defines it.
    some = t["criteria"][:, ::37]
    alpha = np.array([weights.get(name, 0.0) for name in esojax.CRITERIA])
    regrets = []
    for system in some:
        j = np.array([sum(a * c for a, c in zip(alpha, row, strict=True) if a) for row in system])
        regrets.append(j / j.min() - 1)
    np.testing.assert_allclose(defaults.mean_regret_on(some, weights), np.mean(regrets, axis=0), rtol=1e-9)
    best = t["candidates"][np.argmin(defaults.mean_regret(order, weights))]
    for k in (4.0, 10.0, 0.02):
        lambdas = esojax.default_lambdas(order, k, weights)
        assert lambdas.shape == (order + 1,) and (lambdas < 0).all()
        np.testing.assert_allclose(lambdas, best * k / 4.0, rtol=1e-12)


def test_a_bad_order_or_k_is_named():
    with pytest.raises(ValueError, match="order must be 1 or 2, got 3"):
        esojax.default_lambdas(3, 4.0, {"IAE": 1.0})
    with pytest.raises(ValueError, match="k must be > 0, got 0"):
        esojax.default_lambdas(2, 0.0, {"IAE": 1.0})
    with pytest.raises(ValueError, match="weights: unknown criterion 'ISE'"):
        esojax.default_lambdas(2, 4.0, {"ISE": 1.0})
    with pytest.raises(ValueError, match="order must be 1 or 2, got 3"):
        defaults.mean_regret(3, {"IAE": 1.0})
    np.testing.assert_array_equal(
        esojax.default_lambdas(2.0, 4.0, {"IAE": 1.0}), esojax.default_lambdas(2, 4.0, {"IAE": 1.0})
    )
