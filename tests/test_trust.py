"""Intervals at the choice and familiarity (docs/method.md §8): esojax.trust and tune's fields."""

import dataclasses
import json
import warnings

import numpy as np
import pytest

import esojax
from benchmarks.plants.heater import HEATER
from esojax import trust
from esojax.estimator import read_estimator
from esojax.systems import draw_systems
from esojax.tuning import TrustUnavailable

WEIGHTS = {"IAE": 1.0, "IAC": 1.0}


def _basic(plant, system, seed):
    lam = esojax.bandwidth(plant.design.basic_omega0, plant.order)
    return esojax.simulate(plant, system.params, lam, system.x_test0, sigma_n=system.sigma_n, seed=seed).z_hat


def test_the_intervals_of_a_tiny_estimator_hold_the_truth_at_their_rate_on_fresh_systems(first_order_run):
    # first_order_run's train calibrated it on 60 systems; 80 more it never saw, each tuned and run.
    estimator = first_order_run[1]
    assert estimator.calibration is not None and estimator.calibration.systems == 60
    inside, criteria_inside = [], []
    for i, s in enumerate(draw_systems(HEATER, 80, 4242)):
        result = esojax.tune(
            estimator, _basic(HEATER, s, 10 + i), s.x_test0, s.x0, WEIGHTS, sigma_n=s.sigma_n
        )
        final = esojax.simulate(HEATER, s.params, result.lambdas, s.x0, sigma_n=s.sigma_n, seed=500 + i)
        true_j = float(esojax.cost(final.criteria, WEIGHTS))
        low, high = result.J_interval
        assert low <= result.J <= high and result.level == 0.9
        inside.append(low <= true_j <= high)
        criteria_inside.append([a <= float(final.criteria[n]) <= b for n, (a, b) in result.interval.items()])
    # Conformal: at least 0.9 in expectation, at most 0.9 + 1/61; 80 draws put 3 sd at ±0.10.
    assert 0.8 <= np.mean(inside) <= 1.0
    assert np.all((0.75 <= np.mean(criteria_inside, axis=0)) & (np.mean(criteria_inside, axis=0) <= 1.0))


def test_a_lower_level_gives_a_narrower_interval_and_a_bad_level_is_named(first_order_run):
    estimator = first_order_run[1]
    s = draw_systems(HEATER, 1, 5)[0]
    args = (_basic(HEATER, s, 1), s.x_test0, s.x0, WEIGHTS)
    wide = esojax.tune(estimator, *args, sigma_n=s.sigma_n, level=0.95).J_interval
    narrow = esojax.tune(estimator, *args, sigma_n=s.sigma_n, level=0.5).J_interval
    assert wide[0] <= narrow[0] <= narrow[1] <= wide[1]
    for level in (0.0, 1.0, float("nan"), "high", True):
        with pytest.raises(ValueError, match=r"^level must be a number in \(0, 1\), got "):
            esojax.tune(estimator, *args, sigma_n=s.sigma_n, level=level)


def test_the_familys_own_recordings_are_familiar_and_another_familys_are_not(first_order_run):
    estimator = first_order_run[1]
    calibration = estimator.calibration
    # The threshold is the 98th percentile of the family's held-out scores.
    assert np.mean(calibration.held_out > calibration.threshold) == pytest.approx(0.02, abs=0.005)
    own = [esojax.tune(estimator, _basic(HEATER, s, i), s.x_test0, s.x0, WEIGHTS, sigma_n=s.sigma_n)
           for i, s in enumerate(draw_systems(HEATER, 40, 77))]  # fmt: skip
    assert np.mean([r.familiar for r in own]) >= 0.9
    motor = dataclasses.replace(esojax.MOTOR_SPEED, design=HEATER.design)  # another first-order family
    other = [esojax.tune(estimator, _basic(motor, s, i), s.x_test0, s.x0, WEIGHTS, sigma_n=s.sigma_n)
             for i, s in enumerate(draw_systems(motor, 40, 78))]  # fmt: skip
    assert np.mean([not r.familiar for r in other]) >= 0.9
    assert all(r.novelty > r.novelty_threshold for r in other if not r.familiar)


def test_an_estimator_without_a_calibration_tunes_and_says_its_intervals_are_unavailable(
    tiny_run, tiny_dataset
):
    estimator = tiny_run[1]
    assert estimator.calibration is None
    d = esojax.data.load(tiny_dataset, "test")
    with pytest.warns(TrustUnavailable, match=r"the estimator of 'm1d' carries no calibration: no intervals"):
        result = esojax.tune(
            estimator, d["z_hat_test"][0], d["x_test0"][0], d["x0"][0], WEIGHTS, sigma_n=0.01
        )
    assert result.interval is result.J_interval is result.novelty is result.familiar is None
    assert np.all(result.lambdas < 0)


def test_a_calibration_round_trips_with_its_estimator_and_a_damaged_one_is_named(first_order_run, tmp_path):
    estimator = first_order_run[1]
    estimator.save(tmp_path / "e")
    back = read_estimator(tmp_path / "e")
    assert estimator.calibration.reference is not None
    for field in ("predicted", "log_ratio", "mean", "held_out", "reference"):
        np.testing.assert_array_equal(getattr(back.calibration, field), getattr(estimator.calibration, field))
    np.testing.assert_allclose(back.calibration.whitening, estimator.calibration.whitening, rtol=1e-6)
    assert back.calibration.threshold == estimator.calibration.threshold
    (tmp_path / "e" / trust.FILE).write_bytes(b"not a zip")
    with pytest.raises(ValueError, match=r"calibration.npz is corrupt or truncated"):
        read_estimator(tmp_path / "e")
    (tmp_path / "e" / trust.FILE).unlink()
    with pytest.raises(ValueError, match=r"calibration.npz is missing: estimator.json records a calibration"):
        read_estimator(tmp_path / "e")
    record = json.loads((tmp_path / "e" / "estimator.json").read_text())
    del record["calibration"]["threshold"]
    (tmp_path / "e" / "estimator.json").write_text(json.dumps(record))
    with pytest.raises(ValueError, match=r"its calibration record lacks \['threshold'\]"):
        read_estimator(tmp_path / "e")


def test_a_calibration_written_before_the_nearest_recording_score_is_read_as_it_was_made(
    first_order_run, tmp_path
):
    # Without a reference it scores the whitened distance to the mean, which its threshold was
    # set for; with one, the distance to the nearest reference recording.
    estimator = first_order_run[1]
    legacy = dataclasses.replace(estimator.calibration, reference=None)
    legacy.save(tmp_path)
    with np.load(tmp_path / trust.FILE) as f:
        assert "reference" not in f.files
    back = trust.Calibration.read(tmp_path, legacy.record())
    assert back.reference is None
    s = draw_systems(HEATER, 3, 9)
    z, sigma, x_test0, x0 = trust.basic_experiments(HEATER, s, 9)
    features = trust.recording_features(estimator, z, sigma, x_test0, x0)
    white = (features - back.mean) @ back.whitening
    np.testing.assert_allclose(back.novelty(features), np.mean(white**2, -1), rtol=1e-12)
    nearest = estimator.calibration.novelty(features)
    reference = estimator.calibration.reference.astype(np.float64)
    expected = [np.min(np.mean((w - reference) ** 2, -1)) for w in white]
    np.testing.assert_allclose(nearest, expected, rtol=1e-6)


def test_conformal_bounds_are_the_order_statistics_of_the_split_conformal_interval():
    scores = np.arange(1.0, 20.0)[:, None]  # 19 scores: (19 + 1) · 0.05 = 1st and 19th at level 0.9
    low, high = trust.conformal_bounds(scores, 0.9)
    assert (low[0], high[0]) == (1.0, 19.0)
    low, high = trust.conformal_bounds(scores, 0.5)  # the 5th and the 15th
    assert (low[0], high[0]) == (5.0, 15.0)
    low, high = trust.conformal_bounds(scores[:5], 0.9)  # too few for either side
    assert low[0] == -np.inf and high[0] == np.inf


def test_the_familiarity_score_shrinks_less_the_more_recordings_it_has_and_sees_off_their_plane():
    # 40 features that move along 3 directions only, as an embedding's do: with many recordings
    # the likelihood asks for little shrinkage, with few for more; a recording off the plane the
    # family's lie in is novel although each of its features is in range.
    rng = np.random.default_rng(0)
    mixing = rng.normal(size=(3, 40))

    def recordings(n):
        return rng.normal(size=(n, 3)) @ mixing + 0.3 * rng.normal(size=(n, 40))

    many = trust.novelty_model(recordings(2000), recordings(2000))
    few = trust.novelty_model(recordings(30), recordings(2000))
    assert many.shrinkage < few.shrinkage
    assert np.mean(many.held_out > many.threshold) == pytest.approx(trust.FALSE_ALARM, abs=0.005)
    off = recordings(200)
    off[:, :20] = off[:, 20:]  # every value seen before, the pattern not
    assert np.mean(many.novelty(off) > many.threshold) > 0.95


def test_a_recording_between_the_familys_clusters_is_novel_though_near_their_mean():
    # A family whose recordings fall in two clusters (a switch on or off, say); another family's
    # sit midway, at the family's mean, so the distance to the mean finds them typical and the
    # distance to the nearest recording does not.
    rng = np.random.default_rng(1)

    def family(n):
        x = 0.3 * rng.normal(size=(n, 3))
        x[:, 0] += 3.0 * rng.choice([-1.0, 1.0], n)
        return x

    familiar = trust.novelty_model(family(2000), family(2000))
    assert np.mean(familiar.held_out > familiar.threshold) == pytest.approx(trust.FALSE_ALARM, abs=0.005)
    between = 0.3 * rng.normal(size=(200, 3))
    to_mean = lambda x: trust.novelty_scores(x, familiar.mean, familiar.whitening)  # noqa: E731
    assert np.mean(to_mean(between) > np.quantile(to_mean(family(2000)), 0.98)) < 0.05
    assert np.mean(familiar.novelty(between) > familiar.threshold) > 0.95
    assert np.mean(familiar.novelty(family(500)) > familiar.threshold) < 0.05
    diverged = family(2)
    diverged[0, 2] = np.nan
    assert familiar.novelty(diverged)[0] == np.inf and np.isfinite(familiar.novelty(diverged)[1])


def test_the_interval_of_a_choice_is_replayed_on_the_calibration_with_the_same_rule():
    # Two systems, two candidates: the predictions choose candidate 1 for the first system and
    # candidate 0 for the second; the scores are the log ratios at those choices only.
    predicted = np.array([[[2.0, 1, 1, 1], [1.0, 1, 1, 1]], [[1.0, 1, 1, 1], [3.0, 1, 1, 1]]], np.float32)
    true = predicted * np.exp(np.array([[[9.0], [0.5]], [[-0.25], [9.0]]]))
    familiar = trust.Familiarity(np.zeros(2), np.eye(2), 1.0, np.zeros(4), 0.1)
    calibration = trust.from_arrays(predicted, true, familiar)
    cands = np.array([[-2.0, -1.0], [-1.0, -1.0]])
    chosen = esojax.tuning.choose(predicted, cands, {"IAE": 1.0})
    np.testing.assert_array_equal(chosen, [1, 0])
    scores = trust.choice_scores(calibration, chosen, np.array([1.0, 0, 0, 0]))
    np.testing.assert_allclose(scores[:, 0], [0.5, -0.25], atol=1e-3)  # float16 log ratios
    np.testing.assert_allclose(scores[:, 4], [0.5, -0.25], atol=1e-3)  # J = IAE here


def test_calibrate_refuses_another_design_and_a_bad_count(first_order_run):
    estimator = first_order_run[1]
    with pytest.raises(ValueError, match="the estimator of 'heater' was made with another experiment design"):
        trust.calibrate(estimator, esojax.MOTOR_SPEED, systems=2)
    with pytest.raises(ValueError, match="systems must be an integer >= 2, got 1"):
        trust.calibrate(estimator, HEATER, systems=1)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ValueError, match="novelty_systems must be an integer >= 2, got 0"):
            trust.calibrate(estimator, HEATER, systems=2, novelty_systems=0)


def test_attach_calibration_leaves_the_weights_and_predictions_as_they_were(tiny_run, tiny_dataset, tmp_path):
    import shutil

    from esojax.estimator import attach_calibration

    shutil.copytree(tiny_run[0] / "estimator", tmp_path / "e")
    weights = (tmp_path / "e" / "params.msgpack").read_bytes()
    before = read_estimator(tmp_path / "e")
    calibration = trust.calibrate(before, "m1d", systems=2, novelty_systems=3, seed=1)
    attach_calibration(tmp_path / "e", calibration)
    after = read_estimator(tmp_path / "e")
    assert (tmp_path / "e" / "params.msgpack").read_bytes() == weights
    assert after.calibration.systems == 2 and after.calibration.threshold == calibration.threshold
    d = esojax.data.load(tiny_dataset, "test")
    args = (d["z_hat_test"][0], d["lambdas"][:5], d["sigma_n"][0], d["x_test0"][0], d["x0"][0])
    for name, value in before.predict(*args).items():
        np.testing.assert_array_equal(after.predict(*args)[name], value)
    with pytest.raises(ValueError, match="nowhere is incomplete: .*nowhere/estimator.json is missing"):
        attach_calibration(tmp_path / "nowhere", calibration)
    (tmp_path / "half").mkdir()
    (tmp_path / "half" / "estimator.json").write_text('{"plant": "m1d"}')
    with pytest.raises(ValueError, match="half/estimator.json is not an esojax estimator record"):
        attach_calibration(tmp_path / "half", calibration)
    assert not (tmp_path / "half" / "calibration.npz").exists()  # refused before anything is written


def test_a_risk_aware_choice_weighs_each_candidate_by_its_quantile_of_underestimation(first_order_run):
    estimator = first_order_run[1]
    s = draw_systems(HEATER, 1, 6)[0]
    args = (_basic(HEATER, s, 2), s.x_test0, s.x0, WEIGHTS)
    result = esojax.tune(estimator, *args, sigma_n=s.sigma_n, risk=0.9)
    alpha = np.array([1.0, 1.0, 0.0, 0.0])
    factors = trust.risk_factors(estimator.calibration, alpha, 0.9)
    # By hand: the predicted landscape times each candidate's factor, its arg-min (no blur here).
    assert estimator.smooth == 0.0
    best = int(np.argmin(result.landscape * factors))
    np.testing.assert_array_equal(result.lambdas, np.sort(result.candidates[best]))
    assert result.J == pytest.approx(result.landscape[best])  # the prediction, not the risk
    ratio = estimator.calibration.predicted[:, best] * np.exp(
        estimator.calibration.log_ratio[:, best].astype(float)
    )
    by_hand = np.quantile(
        (ratio @ alpha) / (estimator.calibration.predicted[:, best] @ alpha), 0.9, method="inverted_cdf"
    )
    assert factors[best] == pytest.approx(by_hand, rel=1e-6)
    with pytest.raises(ValueError, match=r"^risk must be a number in \(0, 1\), got 2"):
        esojax.tune(estimator, *args, sigma_n=s.sigma_n, risk=2)


def test_a_risk_rule_that_leaves_no_candidate_says_so_instead_of_choosing_the_last(first_order_run):
    estimator = first_order_run[1]
    diverged = dataclasses.replace(
        estimator.calibration, log_ratio=np.full_like(estimator.calibration.log_ratio, np.inf)
    )
    s = draw_systems(HEATER, 1, 6)[0]
    args = (_basic(HEATER, s, 2), s.x_test0, s.x0, WEIGHTS)
    with pytest.raises(ValueError, match=r"^risk=0\.9: at every feasible candidate"):
        esojax.tune(dataclasses.replace(estimator, calibration=diverged), *args, sigma_n=s.sigma_n, risk=0.9)
    assert esojax.tune(estimator, *args, sigma_n=s.sigma_n, risk=0.9).J > 0  # the real calibration chooses


def test_risk_needs_a_calibrated_estimator(tiny_run, tiny_dataset):
    d = esojax.data.load(tiny_dataset, "test")
    with pytest.raises(ValueError, match="risk= needs an estimator with a calibration"):
        esojax.tune(
            tiny_run[1], d["z_hat_test"][0], d["x_test0"][0], d["x0"][0], WEIGHTS, sigma_n=0.01, risk=0.9
        )


def test_esojax_tune_warns_in_one_line_for_a_recording_of_another_family(tmp_path):
    import json
    import subprocess

    from esojax import recording
    from tests.script import esojax_command, user_env

    # The case: an NS basic experiment handed to the shipped M1D estimator.
    s = draw_systems(esojax.NS, 1, 12)[0]
    recording.write_csv(
        tmp_path / "ns.csv",
        _basic(esojax.NS, s, 3),
        period=0.01,
        sigma_n=s.sigma_n,
        x_test0=s.x_test0,
        x0=s.x0,
    )
    proc = subprocess.run(
        esojax_command() + ["tune", "plant=m1d", "experiment=ns.csv", "weights.IAE=1", "plot=null"],
        cwd=tmp_path,
        env=user_env(),
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    warnings_ = [line for line in proc.stderr.splitlines() if "warning" in line]
    unlike = "ns.csv: the basic experiment is unlike those the estimator of 'm1d' was trained on"
    assert len(warnings_) == 1 and unlike in warnings_[0]
    result = json.loads((tmp_path / "tune_result.json").read_text())
    assert result["familiar"] is False and result["novelty"] > result["novelty_threshold"]


def test_the_slow_corner_is_every_eigenvalue_but_at_most_one_at_the_grids_slowest_value():
    cands = -np.array([[80.0, 80, 80], [80, 40, 1], [80, 1, 1], [40, 1, 1], [1, 1, 1]])
    np.testing.assert_array_equal(trust.slow_corner(cands), [False, False, True, True, True])
    np.testing.assert_array_equal(trust.slow_corner(cands[:, 1:]), [False, True, True, True, True])  # order 1
    for size in (3, 2):  # the design grid: the corner and each other value with the rest at the corner
        axis, index = esojax.Design(grid_points=4).grid(size)
        assert trust.slow_corner(axis[index]).sum() == 4


def _slow_and_fast(n_slow: int, n_fast: int, seed: int = 0):
    """Conformity scores of ``n_slow`` choices in the slow corner (spread 2) and ``n_fast``
    elsewhere (spread 0.1), with the choices ``(S,)`` (a system with none feasible between them)
    and the grid they came from."""
    cands = np.array([[-2.0, -2.0, -2.0], [-2.0, -1.0, -1.0], [-1.0, -1.0, -1.0]])
    rng = np.random.default_rng(seed)
    chosen = np.concatenate([np.full(n_slow, 2), [-1], np.zeros(n_fast, int)])
    scores = np.concatenate([2.0 * rng.normal(size=(n_slow, 5)), 0.1 * rng.normal(size=(n_fast, 5))])
    return scores, chosen, cands


def test_a_choice_in_the_slow_corner_takes_the_scores_of_the_calibrations_choices_there():
    scores, chosen, cands = _slow_and_fast(60, 300)
    np.testing.assert_array_equal(trust.class_scores(scores, chosen, cands, 2, 0.9), scores[:60])
    np.testing.assert_array_equal(trust.class_scores(scores, chosen, cands, 1, 0.9), scores[:60])
    # Elsewhere, every choice's: as wide as the pooled interval, never narrower.
    np.testing.assert_array_equal(trust.class_scores(scores, chosen, cands, 0, 0.9), scores)
    # MIN_CLASS of them make a class; one fewer, or too few to bound the interval at the level: pooled.
    exact, chosen_exact, _ = _slow_and_fast(trust.MIN_CLASS, 300)
    at_least = trust.class_scores(exact, chosen_exact, cands, 2, 0.9)
    np.testing.assert_array_equal(at_least, exact[: trust.MIN_CLASS])
    few, chosen_few, _ = _slow_and_fast(trust.MIN_CLASS - 1, 300)
    np.testing.assert_array_equal(trust.class_scores(few, chosen_few, cands, 2, 0.9), few)
    assert not trust.bounded(60, 0.99)
    np.testing.assert_array_equal(trust.class_scores(scores, chosen, cands, 2, 0.99), scores)


def _off_in_the_corner(n: int, rng):
    """``n`` systems of two candidates, the second the slow corner: each system's predictions choose
    it with probability 0.3, and its truth is off by a factor of about e² there, 10 % elsewhere.
    ``(predicted (n, 2, 4), true (n, 2, 4), slow (n,))``."""
    predicted = np.ones((n, 2, 4), np.float32)
    slow = rng.random(n) < 0.3
    predicted[slow, 0] = predicted[~slow, 1] = 2.0
    spread = np.where(slow, 2.0, 0.1)[:, None, None]
    return predicted, predicted * np.exp(spread * rng.normal(size=(n, 2, 4))), slow


def test_an_interval_in_the_slow_corner_holds_the_truth_at_its_rate_there():
    # The pooled interval covers the slow choices of fresh systems far less than 90 %, the class's
    # does, and the others' intervals are the pooled ones.
    from esojax import evaluation

    rng = np.random.default_rng(3)
    cands = np.array([[-2.0, -2.0, -2.0], [-1.0, -1.0, -1.0]])
    familiar = trust.Familiarity(np.zeros(2), np.eye(2), 1.0, np.zeros(4), 0.1)
    calibration = trust.from_arrays(*_off_in_the_corner(1000, rng)[:2], familiar)
    predicted, true, slow = _off_in_the_corner(4000, rng)
    weightings = [{"IAE": 1.0}]
    tuned, pooled = (
        evaluation.interval_coverage(calibration, predicted, true, cands, weightings, levels=(0.9,), pooled=p)
        for p in (False, True)
    )
    for c in (tuned, pooled):
        np.testing.assert_array_equal(c["slow"][:, 0], slow)
        np.testing.assert_allclose(c["coverage"], c["inside"].mean(axis=1))
    assert 0.85 <= tuned["inside"][0, slow, 0].mean() <= 0.96
    assert pooled["inside"][0, slow, 0].mean() < 0.8
    np.testing.assert_array_equal(tuned["inside"][0, ~slow, 0], pooled["inside"][0, ~slow, 0])
    assert tuned["width"][0] == pytest.approx(pooled["width"][0])  # the median: a fast choice's
    # By hand: the class's bounds are the conformal bounds of the calibration's slow choices.
    chosen = esojax.tuning.choose(calibration.predicted, cands, weightings[0])
    scores = trust.choice_scores(calibration, chosen, np.array([1.0, 0, 0, 0]))
    by_hand = trust.conformal_bounds(scores[chosen == 1], 0.9)
    made = esojax.tuning.interval_bounds(calibration, cands, weightings[0], at=1)
    np.testing.assert_allclose(made, by_hand)


def test_tune_makes_its_interval_from_the_class_of_its_own_choice(first_order_run, monkeypatch):
    estimator = first_order_run[1]
    s = draw_systems(HEATER, 1, 7)[0]
    args = (_basic(HEATER, s, 3), s.x_test0, s.x0, WEIGHTS)
    seen = []
    class_scores = trust.class_scores
    monkeypatch.setattr(trust, "class_scores", lambda *a: seen.append(a[3]) or class_scores(*a))
    for risk in (None, 0.9):
        result = esojax.tune(estimator, *args, sigma_n=s.sigma_n, risk=risk)
        best = seen[-1]
        np.testing.assert_array_equal(np.sort(result.candidates[best]), result.lambdas)
        low, high = np.exp(
            esojax.tuning.interval_bounds(
                estimator.calibration, result.candidates, WEIGHTS, smooth=estimator.smooth, risk=risk, at=best
            )
        )
        assert result.J_interval == pytest.approx((result.J * low[-1], result.J * high[-1]))
    assert len(seen) == 4  # each tune once, each interval_bounds above once
