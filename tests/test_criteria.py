import numpy as np
import pytest

from esojax.criteria import CRITERIA, cost, weight_vector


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
