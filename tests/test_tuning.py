import itertools
import re
import warnings

import numpy as np
import pytest

import esojax
from esojax import tuning
from esojax.design import PAPER, Design
from esojax.estimator import PerformanceEstimator

M1D_REF = dict(b1=-12.0, b2=-20.0, b3=0.5, b4=0.5, b5=1.0, b6=0.5, b7=1.0)


def test_default_grid_and_deduplication():
    axis = Design().grid_axis()
    assert len(axis) == 20 and axis[0] == -80 and axis[-1] == -1
    for value in (-13.5, -17.6, -25.9, -34.3, -38.4):  # values the paper's table reports
        assert np.min(np.abs(axis - value)) < 0.05
    cands = tuning.candidates(None, PAPER, 3)
    assert cands.shape == (1540, 3)
    assert (np.diff(cands, axis=1) >= 0).all()
    assert len({tuple(c) for c in cands}) == 1540
    ordered = {tuple(sorted(t)) for t in itertools.product(axis, repeat=3)}
    assert ordered == {tuple(c) for c in cands}
    assert tuning.candidates([-1.0, -2.0, -3.0, -4.0], PAPER, 3).shape == (20, 3)
    with pytest.raises(ValueError, match="grid"):
        tuning.candidates([-1.0, 2.0], PAPER, 3)


@pytest.fixture(scope="module")
def experiment(tiny_dataset):
    d = esojax.data.load(tiny_dataset, "test")
    return dict(
        z_hat_test=np.asarray(d["z_hat_test"][3]),
        sigma_n=float(d["sigma_n"][3]),
        x_test0=np.asarray(d["x_test0"][3]),
        x0=np.asarray(d["x0"][3]),
    )


def test_tune_minimises_weighted_cost(tiny_run, experiment):
    _, estimator = tiny_run
    weights = {"IAE": 1.0, "IAC": 0.5}
    result = tuning.tune(estimator, weights=weights, **experiment)
    expected = result.criteria[:, 0] + 0.5 * result.criteria[:, 1]
    np.testing.assert_allclose(result.landscape, expected, rtol=1e-6)
    assert result.J == result.landscape.min()
    assert result.lambdas.shape == (3,) and (np.diff(result.lambdas) >= 0).all()
    np.testing.assert_allclose(result.gains, esojax.observer_gains(result.lambdas), rtol=1e-6)
    assert set(result.predicted) == set(esojax.CRITERIA)


def test_factorised_evaluation_equals_the_full_model(tiny_run, experiment):
    _, estimator = tiny_run
    result = tuning.tune(estimator, weights={"IADEE": 1.0}, **experiment)
    rows = np.random.default_rng(0).choice(len(result.candidates), 25, replace=False)
    s = estimator.scaler
    model: PerformanceEstimator = estimator.model
    z = s.z_hat(experiment["z_hat_test"])[None]
    extras = s.extras(experiment["sigma_n"], experiment["x_test0"], experiment["x0"])[None]
    for r in rows:
        y = model.apply({"params": estimator.params}, z, s.lambdas(result.candidates[r])[None], extras)
        full = np.asarray(estimator.criteria_normaliser.denormalise(y))[0]
        np.testing.assert_allclose(result.criteria[r], full, rtol=1e-5, atol=1e-6)


def test_constraints(tiny_run, experiment):
    _, estimator = tiny_run
    free = tuning.tune(estimator, weights={"IAE": 1.0}, **experiment)
    bound = float(np.median(free.criteria[:, 1]))
    constrained = tuning.tune(estimator, weights={"IAE": 1.0}, constraints={"IAC": bound}, **experiment)
    assert constrained.predicted["IAC"] <= bound
    assert constrained.J >= free.J
    feasible = free.criteria[:, 1] <= bound
    assert constrained.J == free.landscape[feasible].min()
    with pytest.raises(ValueError, match="no candidate"):
        tuning.tune(estimator, weights={"IAE": 1.0}, constraints={"IAC": -1.0}, **experiment)
    with pytest.raises(ValueError, match="unknown criterion"):
        tuning.tune(estimator, weights={"IAE": 1.0}, constraints={"ISE": 1.0}, **experiment)


def test_refinement_never_worsens_and_stays_in_bounds(tiny_run, experiment):
    _, estimator = tiny_run
    grid = tuning.tune(estimator, weights={"IAE": 1.0, "IAC": 1.0}, **experiment)
    refined = tuning.tune(estimator, weights={"IAE": 1.0, "IAC": 1.0}, refine=True, **experiment)
    assert refined.J <= grid.J
    assert (refined.lambdas >= -80).all() and (refined.lambdas <= -1).all()


@pytest.mark.parametrize(
    "change, argument",
    [
        ({"z_hat_test": np.zeros((100, 3))}, "z_hat_test"),
        ({"sigma_n": np.nan}, "sigma_n"),
        ({"x0": [0.0]}, "x0"),
        ({"weights": {"IAE": -1.0}}, "weights"),
        ({"weights": {"IAE": "abc"}}, "weights['IAE'] must be a number, got 'abc'"),
        ({"weights": {"IAE": None}}, "weights['IAE'] must be a number, got None"),
        ({"weights": [1.0, 0.0]}, "weights must be a mapping criterion -> number, got list"),
        ({"constraints": {"IAC": "5"}}, "constraints['IAC'] must be a number, got '5'"),
        ({"refine_steps": -1}, "refine_steps must be >= 1, got -1"),
        ({"refine_steps": "200"}, "refine_steps must be an integer, got '200'"),
        ({"smooth": "a"}, "smooth must be numeric"),
        ({"estimator": "m1d"}, "estimator must be an esojax Estimator .* got str 'm1d'"),
    ],
)
def test_tune_rejects_bad_input(tiny_run, experiment, change, argument):
    _, estimator = tiny_run
    kwargs = {"estimator": estimator} | experiment | {"weights": {"IAE": 1.0}} | change
    with pytest.raises(ValueError, match=argument.replace("[", r"\[").replace("]", r"\]")):
        tuning.tune(**kwargs)


def test_ideal_tune_finds_the_minimum_it_simulated():
    axis = np.linspace(-80, -5, 5)
    weights = {"IAE": 1.0, "IAC": 1.0}
    result = tuning.ideal_tune("m1d", M1D_REF, [0.5, 0.5], weights, sigma_n=0.01, grid=axis, seed=3)
    assert result.candidates.shape == (35, 3)
    assert result.J == result.landscape.min()
    again = esojax.simulate("m1d", M1D_REF, result.lambdas, [0.5, 0.5], sigma_n=0.01, seed=3)
    np.testing.assert_allclose(esojax.cost(again.criteria, weights), result.J, rtol=1e-6)
    bw = tuning.bandwidth_choice(result)
    assert bw.lambdas[0] == bw.lambdas[2] and bw.J >= result.J


def test_full_landscape_is_symmetric():
    axis = np.linspace(-80, -5, 4)
    result = tuning.ideal_tune("m1d", M1D_REF, [0.5, 0.5], {"IAE": 1.0}, sigma_n=0.0, grid=axis)
    cube = tuning.full_landscape(result)
    np.testing.assert_array_equal(cube, cube.transpose(1, 0, 2))
    np.testing.assert_array_equal(cube, cube.transpose(2, 1, 0))


def test_smoothed_landscape_is_a_gaussian_blur_of_log_j():
    cands = tuning.candidates(None, PAPER, 3)
    cube = np.exp(np.random.default_rng(0).normal(size=(20, 20, 20)))
    cube = (
        cube
        + cube.transpose(1, 0, 2)
        + cube.transpose(2, 1, 0)
        + cube.transpose(0, 2, 1)
        + cube.transpose(1, 2, 0)
        + cube.transpose(2, 0, 1)
    ) / 6  # a symmetric landscape
    i, j, k = np.searchsorted(Design().grid_axis(), cands).T
    landscape = cube[i, j, k]
    blurred = tuning.smoothed_landscape(landscape, cands, 1.5)
    np.testing.assert_allclose(tuning.smoothed_landscape(np.full(1540, 3.0), cands, 2.0), np.log(3.0))
    # The distinct candidates' values are the blur of the whole ordered cube (each standing for its
    # permutations), edges extended.
    from scipy.ndimage import gaussian_filter

    expected = gaussian_filter(np.log(cube), 1.5, mode="nearest", truncate=4.0)[i, j, k]
    np.testing.assert_allclose(blurred, expected, rtol=1e-12)
    # Narrow blurs tend to the landscape itself.
    narrow = tuning.smoothed_landscape(landscape, cands, 0.05)
    np.testing.assert_allclose(narrow, np.log(landscape), rtol=1e-9)


def test_smooth_prefers_a_broad_basin_to_an_isolated_dip(tiny_run, experiment, monkeypatch):
    # A predicted landscape with a one-candidate dip far from a broad, slightly higher basin:
    # the plain arg-min takes the dip, a blurred choice the basin's centre.
    _, estimator = tiny_run
    cands = tuning.candidates(None, PAPER, 3)
    centre = np.array([-40.4, -40.4, -40.4])
    basin = 1.0 + 0.02 * np.sum(((cands - centre) / 20.0) ** 2, axis=1)
    dip = int(np.argmin(np.abs(cands - [-80.0, -80.0, -1.0]).sum(axis=1)))
    basin[dip] = 0.99
    criteria = np.zeros((len(cands), 4))
    criteria[:, 0] = basin
    monkeypatch.setattr(type(estimator), "predict_on_grid", lambda self, *a: criteria)
    plain = tuning.tune(estimator, weights={"IAE": 1.0}, **experiment)
    smooth = tuning.tune(estimator, weights={"IAE": 1.0}, smooth=1.0, **experiment)
    np.testing.assert_array_equal(plain.lambdas, cands[dip])
    assert np.abs(smooth.lambdas - centre).max() < np.diff(Design().grid_axis())[0]  # within a grid step
    assert smooth.J == basin[np.flatnonzero((cands == smooth.lambdas).all(axis=1))[0]]  # the unblurred J
    np.testing.assert_array_equal(smooth.landscape, plain.landscape)
    # Constraints still bind the blurred choice: leave only the dip feasible and it is the dip.
    far = tuning.tune(estimator, weights={"IAE": 1.0}, smooth=1.0, constraints={"IAE": 0.995}, **experiment)
    np.testing.assert_array_equal(far.lambdas, cands[dip])
    with pytest.raises(ValueError, match="smooth"):
        tuning.tune(estimator, weights={"IAE": 1.0}, smooth=-1.0, **experiment)


# --------------------------------------------------------------------------- first order: Λ of two


def test_first_order_grid_is_210_pairs():
    cands = tuning.candidates(None, Design(), size=2)
    assert cands.shape == (210, 2) and (np.diff(cands, axis=1) >= 0).all()
    axis = Design().grid_axis()
    assert {tuple(sorted(t)) for t in itertools.product(axis, repeat=2)} == {tuple(c) for c in cands}


@pytest.fixture(scope="module")
def heater_experiment(first_order_run):
    d = esojax.data.load(first_order_run[0] / "data", "test")
    return dict(
        z_hat_test=np.asarray(d["z_hat_test"][5]),
        sigma_n=float(d["sigma_n"][5]),
        x_test0=np.asarray(d["x_test0"][5]),
        x0=np.asarray(d["x0"][5]),
    )


def test_first_order_tune_smooth_constraints_and_refine(first_order_run, heater_experiment):
    estimator = first_order_run[1]
    assert estimator.order == 1
    weights = {"IAE": 1.0, "IAC": 0.5}
    result = tuning.tune(estimator, weights=weights, **heater_experiment)
    assert result.lambdas.shape == (2,) and result.gains.shape == (2,) and result.candidates.shape == (210, 2)
    np.testing.assert_allclose(result.gains, esojax.observer_gains(result.lambdas))
    assert result.J == pytest.approx(result.landscape.min())
    pred = estimator.predict(
        heater_experiment["z_hat_test"],
        result.candidates,
        heater_experiment["sigma_n"],
        heater_experiment["x_test0"],
        heater_experiment["x0"],
    )
    np.testing.assert_allclose(esojax.cost(pred, weights), result.landscape, rtol=2e-5)
    smooth = tuning.tune(estimator, weights=weights, smooth=1.0, **heater_experiment)
    blurred = tuning.smoothed_landscape(result.landscape, result.candidates, 1.0)
    assert smooth.lambdas.tolist() == result.candidates[np.argmin(blurred)].tolist()
    bound = float(np.median(result.criteria[:, 1]))
    constrained = tuning.tune(estimator, weights=weights, constraints={"IAC": bound}, **heater_experiment)
    assert constrained.predicted["IAC"] <= bound
    refined = tuning.tune(estimator, weights=weights, refine=True, **heater_experiment)
    assert refined.J <= result.J and refined.lambdas.shape == (2,)
    with pytest.raises(ValueError, match=r"z_hat_test must have shape \(\.\.\., 200, 2\)"):
        tuning.tune(estimator, weights=weights, **(heater_experiment | {"z_hat_test": np.zeros((200, 3))}))
    with pytest.raises(ValueError, match=r"x0 must have shape \(\.\.\., 1\)"):
        tuning.tune(estimator, weights=weights, **(heater_experiment | {"x0": np.zeros(2)}))


def test_first_order_ideal_tune_and_its_landscape():
    from benchmarks.plants.heater import HEATER

    params = {"c1": 1.0, "c2": 0.2, "c3": 4.0, "c4": 1.0, "c5": 1.0}
    weights = {"IAE": 1.0, "IAC": 1.0, "IACD": 0.01}
    axis = np.linspace(-80, -2, 6)
    result = tuning.ideal_tune(HEATER, params, [0.5], weights, sigma_n=0.005, grid=axis, seed=3)
    assert result.candidates.shape == (21, 2) and result.J == result.landscape.min()
    again = esojax.simulate(HEATER, params, result.lambdas, [0.5], sigma_n=0.005, seed=3)
    np.testing.assert_allclose(esojax.cost(again.criteria, weights), result.J, rtol=1e-6)
    square = tuning.full_landscape(result)
    assert square.shape == (6, 6)
    np.testing.assert_array_equal(square, square.T)
    bw = tuning.bandwidth_choice(result)
    assert bw.lambdas[0] == bw.lambdas[1] and bw.J >= result.J
    from esojax import plotting

    fig = plotting.landscape(result, title="heater")
    assert fig.axes[0].get_ylabel() == "λ2"


def test_an_estimators_own_smooth_is_the_default_of_tune(tiny_run, experiment, tmp_path, monkeypatch):
    import dataclasses

    _, estimator = tiny_run
    blurs = []
    original = tuning.smoothed_landscape
    monkeypatch.setattr(tuning, "smoothed_landscape", lambda *a: blurs.append(a[2]) or original(*a))
    weights = {"IAE": 1.0, "IAC": 1.0}
    blurred = dataclasses.replace(estimator, smooth=1.5)
    blurred.save(tmp_path / "est")
    loaded = esojax.estimator.read_estimator(tmp_path / "est")
    assert loaded.smooth == 1.5 and estimator.smooth == 0.0
    by_default = tuning.tune(loaded, weights=weights, **experiment)
    assert (
        by_default.lambdas.tolist()
        == tuning.tune(estimator, weights=weights, smooth=1.5, **experiment).lambdas.tolist()
    )
    plain = tuning.tune(loaded, weights=weights, smooth=0.0, **experiment)
    assert plain.lambdas.tolist() == tuning.tune(estimator, weights=weights, **experiment).lambdas.tolist()
    assert blurs == [1.5, 1.5]  # the estimator's blur by default, the asked one, and none when 0


REFERENCE_PARAMS = dict(b1=-12.0, b2=-20.0, b3=0.5, b4=0.5, b5=1.0, b6=0.5, b7=1.0)


@pytest.mark.parametrize(
    "recorded, x_test0, x0, sigma_n, reason",
    [
        (False, [-0.5, -0.5], [0.5, 0.5], 0.01, "novelty"),  # an all-zero ẑ
        (True, [-0.5, -0.5], [10.0, 10.0], 0.01, "x0 = [10.0, 10.0] outside the training range"),
        (True, [4.0, -0.5], [0.5, 0.5], 0.01, "x_test0 = [4.0, -0.5] outside the training range"),
        (True, [-0.5, -0.5], [0.5, 0.5], 0.05, "sigma_n = 0.05 above the training range's top 0.02"),
    ],
)
def test_tune_warns_of_an_unfamiliar_recording_or_inputs_outside_the_training_ranges(
    recorded, x_test0, x0, sigma_n, reason
):
    m1d = esojax.load_estimator("m1d")
    if recorded:
        z = esojax.simulate(
            "m1d", REFERENCE_PARAMS, esojax.bandwidth(25.0, order=2), [-0.5, -0.5], sigma_n=0.01, seed=3
        ).z_hat
    else:
        z = np.zeros((1000, 3))
    with pytest.warns(esojax.UnfamiliarRecording, match=re.escape(reason)) as said:
        result = esojax.tune(m1d, z, x_test0, x0, {"IAE": 1.0}, sigma_n=sigma_n)
    assert len(said) == 1 and result.familiar is False
    assert issubclass(esojax.UnfamiliarRecording, esojax.EsojaxWarning)


def test_a_familiar_recording_inside_the_ranges_tunes_without_a_warning():
    m1d = esojax.load_estimator("m1d")
    z = esojax.simulate(
        "m1d", REFERENCE_PARAMS, esojax.bandwidth(25.0, order=2), [-0.5, -0.5], sigma_n=0.01, seed=3
    ).z_hat
    with warnings.catch_warnings():
        warnings.simplefilter("error", esojax.EsojaxWarning)
        result = esojax.tune(m1d, z, [-0.5, -0.5], [0.5, 0.5], {"IAE": 1.0}, sigma_n=0.01)
    assert result.familiar is True


def test_export_refuses_a_sample_period_longer_than_the_observers_fastest_time_constant(tmp_path):
    m1d = esojax.load_estimator("m1d")
    z = esojax.simulate(
        "m1d", REFERENCE_PARAMS, esojax.bandwidth(25.0, order=2), [-0.5, -0.5], sigma_n=0.01, seed=3
    ).z_hat
    result = esojax.tune(m1d, z, [-0.5, -0.5], [0.5, 0.5], {"IAE": 1.0}, sigma_n=0.01)
    fastest = float(np.max(-result.lambdas))
    with pytest.raises(ValueError, match=r"too long for this observer: .*> 1; a rig must sample at dt <="):
        result.export(tmp_path / "rig", dt=1.01 / fastest)
    assert not (tmp_path / "rig").exists()
    result.export(tmp_path / "rig", dt=0.99 / fastest)  # just inside: written
    assert (tmp_path / "rig" / "observer.h").is_file()
