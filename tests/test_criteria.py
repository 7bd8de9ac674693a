import numpy as np
import pytest

from esojax.criteria import CRITERIA, N_CRITERIA, cost, finite_cost, weight_vector, weighted_sum


def test_cost_is_weighted_sum():
    criteria = {
        "IAE": np.array([1.0, 2.0]),
        "IAC": np.array([3.0, 4.0]),
        "IACD": np.array([5.0, 6.0]),
        "IADEE": np.array([7.0, 8.0]),
    }
    np.testing.assert_allclose(cost(criteria, {"IAE": 1.0, "IADEE": 0.5}), [4.5, 6.0])


def test_cost_of_diverged_loop_is_inf_not_nan():
    stacked = np.array([[np.inf, np.inf, np.inf, np.inf]])
    assert np.isposinf(cost(stacked, {"IAE": 1.0})).all()


@pytest.mark.parametrize(
    "weights", [{"ITAE": 1.0}, {"IAE": -1.0}, {"IAE": float("nan")}, {"IAE": 0.0}, [1, 2]]
)
def test_bad_weights_are_rejected(weights):
    with pytest.raises(ValueError, match="weights"):
        weight_vector(weights)


def test_order():
    assert CRITERIA == ("IAE", "IAC", "IACD", "IADEE")
    np.testing.assert_array_equal(weight_vector({"IACD": 2.0}), [0, 0, 2.0, 0])


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_finite_cost_is_the_weighted_sum_bit_for_bit_and_inf_where_a_loop_diverged(dtype):
    # The column-by-column sum must choose what the (..., C) sum chose: same bits, same dtype.
    rng = np.random.default_rng(1)
    shape = (20, 30, N_CRITERIA)
    criteria = (rng.random(shape) * 10.0 ** rng.uniform(-3, 3, shape)).astype(dtype)
    criteria[0, 0, 2], criteria[1, 3, 0], criteria[2, 5] = np.inf, np.nan, np.inf
    for alpha in ([1.0, 1.0, 0.0, 0.0], [0.9, 0.0998, 0.0002, 0.0], [0.0, 0.0, 0.0, 1.0]):
        alpha = np.array(alpha, dtype)
        expected = np.where(np.isfinite(criteria).all(axis=-1), weighted_sum(criteria, alpha), np.inf)
        cost = finite_cost(criteria, alpha)
        assert cost.dtype == expected.dtype and np.array_equal(cost, expected)
        assert np.isinf(cost[[0, 1, 2], [0, 3, 5]]).all()  # an unweighted inf criterion too
