import numpy as np
import pytest

from esojax.design import Design


def test_the_default_is_the_papers_protocol():
    d = Design()
    assert (d.n_steps, d.decimation, d.n_samples, d.steps_per_second) == (10_000, 10, 1000, 1000)
    assert d.zoh_squarings == 0
    np.testing.assert_array_equal(d.grid_axis(), np.linspace(-80, -1, 20))
    assert Design.from_dict(d.to_dict()) == d


def test_a_coarser_design_needs_squarings_and_sizes_follow():
    d = Design(dt=5e-4, horizon=5.0, lambda_bounds=(-200.0, -5.0))
    assert (d.n_steps, d.decimation, d.n_samples) == (10_000, 20, 500)
    assert d.zoh_squarings == 1
    assert Design(dt=1e-2, record_rate=10.0, horizon=20.0).zoh_squarings == 4


@pytest.mark.parametrize(
    "fields, message",
    [
        (dict(dt=4e-3, record_rate=100.0), "record_rate"),
        (dict(horizon=10.0005), "horizon / dt"),
        (dict(lambda_bounds=(-1.0, -80.0)), "lambda_bounds"),
        (dict(lambda_bounds=(-80.0, 1.0)), "lambda_bounds"),
        (dict(k=0.0), "k must be"),
        (dict(grid_points=1), "grid_points"),
    ],
)
def test_bad_designs_are_refused_by_field(fields, message):
    with pytest.raises(ValueError, match=message):
        Design(**fields)


def test_require_same_names_every_field_that_differs():
    with pytest.raises(ValueError, match=r"dt is 0.0005, not 0.001; horizon is 5.0, not 10.0"):
        Design().require_same(Design(dt=5e-4, horizon=5.0), "the estimator at X", "plant 'p'")
    Design().require_same(Design(), "a", "b")
    with pytest.raises(ValueError, match="unknown fields"):
        Design.from_dict({"dt": 1e-3, "speed": 2})
