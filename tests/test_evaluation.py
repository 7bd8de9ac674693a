"""esojax.evaluation: the regret's summary figures."""

import numpy as np
import pytest

from esojax import evaluation


def study_of(regret: np.ndarray) -> dict:
    shares = np.zeros_like(regret, bool)
    return {
        "regret": regret,
        "beats_random": shares,
        "beats_basic": shares,
        "ideal_beats_random": shares,
        "basic_regret": regret,
    }


def test_a_percentile_between_two_diverged_choices_is_infinite_not_nan():
    # 3 of 20 diverged: the 90th percentile falls between the 18th and 19th sorted values, both inf.
    regret = np.array([0.01 * i for i in range(17)] + [np.inf] * 3).reshape(4, 5)
    with np.errstate(invalid="ignore"):
        assert np.isnan(np.percentile(regret, 90))  # what numpy's interpolation gives
    summary = evaluation.tuning_summary(study_of(regret))
    assert summary["regret_p90"] == np.inf
    assert summary["regret_median"] == pytest.approx(100 * np.median(regret))


def test_a_percentile_of_finite_regrets_is_numpys():
    regret = np.random.default_rng(0).exponential(0.05, size=(30, 7))
    summary = evaluation.tuning_summary(study_of(regret))
    assert summary["regret_p90"] == pytest.approx(100 * np.percentile(regret, 90), rel=1e-12)
    assert summary["regret_median"] == pytest.approx(100 * np.median(regret), rel=1e-12)


def test_a_percentile_next_to_a_diverged_choice_is_its_limit():
    # Falling on a finite value: that value (numpy: a + 0 * inf = nan).
    assert evaluation.regret_percentile(np.array([0.0, 1.0, np.inf]), 50) == 1.0
    odd = np.array([0.01] * 17 + [0.02] + [np.inf] * 17)
    assert evaluation.regret_percentile(odd, 50) == 0.02 == np.median(odd)
    # Falling short of an infinite value: inf (numpy gives nan here too, at weight 0.8).
    with np.errstate(invalid="ignore"):
        assert np.isnan(np.percentile([0.0, 0.1, np.inf], 90))
    assert evaluation.regret_percentile(np.array([0.0, 0.1, np.inf]), 90) == np.inf
    # Between two finite values below the diverged ones: numpy's interpolation.
    assert evaluation.regret_percentile(np.array([0.0, 0.1, 0.3, np.inf]), 50) == pytest.approx(0.2)


def test_a_missing_regret_stays_nan():
    assert np.isnan(evaluation.regret_percentile(np.array([0.0, np.nan, 0.2]), 50))
