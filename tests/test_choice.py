"""The choice rule (esojax/choice.py, docs/method.md §4.4) and the Recording value it is applied to."""

import dataclasses
import warnings

import numpy as np
import pytest

import esojax
from esojax import trust
from esojax.choice import ChoiceRule, as_rule
from esojax.recording import Recording, write_csv
from esojax.systems import draw_systems
from esojax.tuning import candidates
from esojax.units import LoopUnits

RULES = [
    ChoiceRule({"IAE": 1.0, "IAC": 1.0}),
    ChoiceRule({"IAE": 0.9, "IAC": 0.0998, "IACD": 0.0002}, smooth=0.75),
    ChoiceRule({"IAE": 1.0}, constraints={"IAC": 30.0}),
    ChoiceRule({"IAE": 1.0, "IAC": 1.0}, risk=0.5),
    ChoiceRule(
        {"IAE": 50.0, "IADEE": 0.1}, constraints={"IAE": 5.0, "IAC": 200.0}, refine=True, refine_steps=20
    ),
]


@pytest.fixture(scope="module")
def m1d():
    return esojax.load_estimator("m1d")


@pytest.fixture(scope="module")
def recordings():
    return trust.basic_recordings(esojax.M1D, draw_systems(esojax.M1D, 2, 31), 31)


def _fields(result):
    return (result.lambdas, result.J, result.landscape, result.interval, result.J_interval, result.novelty)


def _same(a, b):
    for x, y in zip(a, b, strict=True):
        if isinstance(x, dict):
            assert x == y
        else:
            np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("rule", RULES, ids=range(len(RULES)))
def test_the_older_keyword_form_gives_the_rule_s_result_bit_for_bit(m1d, recordings, rule):
    r = recordings[0]
    old = {"constraints": rule.constraints, "smooth": rule.smooth, "risk": rule.risk, "refine": rule.refine}
    if rule.refine:
        old["refine_steps"] = rule.refine_steps
    by_rule = esojax.tune(m1d, r.z_hat, r.x_test0, r.x0, sigma_n=r.sigma_n, rule=rule)
    by_keywords = esojax.tune(m1d, r.z_hat, r.x_test0, r.x0, rule.weights, sigma_n=r.sigma_n, **old)
    _same(_fields(by_rule), _fields(by_keywords))


@pytest.mark.parametrize("rule", RULES[:3], ids=range(3))
def test_tune_universal_and_tune_in_units_take_the_rule_in_the_loop_s_units(rule):
    units = LoopUnits(2, 8.0, 3.0, 2.0)
    loop = esojax.M1D
    z = esojax.simulate(
        loop, loop.param_bounds()[0], esojax.bandwidth(25.0, 2), [-0.5, -0.5], sigma_n=0.01
    ).z_hat
    z = np.asarray(z) * units.z_scales  # a recording in the loop's units (its shape is all that matters)
    args = (z, [-1.0, -1.0], [1.0, 1.0])
    loop_units = dict(order=2, g_hat=3.0, k=8.0, x_scale=2.0, sigma_n=0.02)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", esojax.UnfamiliarRecording)
        a = esojax.tune_universal(*args, rule=rule, **loop_units)
        b = esojax.tune_universal(
            *args, rule.weights, constraints=rule.constraints, smooth=rule.smooth, **loop_units
        )
        c = esojax.tune_in_units(esojax.load_estimator("universal2"), units, *args, sigma_n=0.02, rule=rule)
    _same(_fields(a), _fields(b))
    _same(_fields(a), _fields(c))


def test_the_replay_s_fast_arg_min_is_the_float64_arg_min_of_every_candidate(m1d):
    calibration = m1d.calibration
    cands = candidates(None, m1d.design, 3)
    for rule in [
        RULES[0],
        RULES[2],
        RULES[4],
        ChoiceRule({"IACD": 1.0}),
        ChoiceRule({"IADEE": 3.0, "IAC": 1e-3}),
    ]:
        chosen, scores = rule.replay(calibration, cands)
        exact = rule.choose(calibration.predicted, cands)
        np.testing.assert_array_equal(chosen, exact)
        np.testing.assert_array_equal(scores, trust.choice_scores(calibration, exact, rule.alpha))


def test_the_fast_arg_min_keeps_ties_infeasible_and_diverged_systems_as_argmin_does(m1d):
    rng = np.random.default_rng(0)
    predicted = rng.uniform(0.5, 2.0, (40, 30, 4)).astype(np.float32)
    predicted[:, 7] = predicted[:, 3]  # ties: the first index wins
    predicted[5] = np.inf  # every loop diverged: -1
    predicted[6, :, 2] = np.nan  # a NaN criterion of weight 0 still makes J infinite
    predicted[7, :, 0] = 3e38  # near float32's range: decided in float64
    predicted[8, :, 1] = 1e-41  # subnormal
    calibration = dataclasses.replace(
        m1d.calibration, predicted=predicted, log_ratio=np.zeros_like(predicted)
    )
    cands = np.sort(rng.uniform(-80, -1, (30, 3)), axis=1)
    for rule in [ChoiceRule({"IAE": 1.0, "IAC": 1.0}), ChoiceRule({"IAE": 1.0}, constraints={"IAC": 1.0})]:
        chosen, _ = rule.replay(calibration, cands)
        np.testing.assert_array_equal(chosen, rule.choose(predicted.astype(np.float64), cands))
        assert chosen[5] == -1 and chosen[6] == -1


def test_a_rule_of_another_kind_overrides_the_landscape_and_is_replayed_for_the_intervals(m1d):
    class NoSlowest(ChoiceRule):
        def landscape(self, criteria, cands, factors=None):
            slowest = np.any(np.isclose(cands, cands.max()), axis=1)
            return np.where(slowest, np.inf, super().landscape(criteria, cands, factors))

    rule = NoSlowest({"IAE": 1.0, "IAC": 1.0})
    cands = candidates(None, m1d.design, 3)
    chosen, _ = rule.replay(m1d.calibration, cands)
    assert not np.any(np.isclose(cands[chosen], cands.max()))
    low, high = rule.bounds(m1d.calibration, cands, 0.9)
    assert np.all(low <= high)


def test_a_rule_names_its_bad_field_and_the_call_refuses_a_rule_beside_its_fields():
    for kwargs, name in [
        ({"weights": {"IAE": -1.0}}, "weights"),
        ({"weights": {"XYZ": 1.0}}, "weights"),
        ({"weights": {"IAE": 1.0}, "constraints": {"IAC": "a"}}, "constraints"),
        ({"weights": {"IAE": 1.0}, "smooth": -1}, "smooth"),
        ({"weights": {"IAE": 1.0}, "risk": 1.5}, "risk"),
        ({"weights": {"IAE": 1.0}, "refine_steps": 0}, "refine_steps"),
    ]:
        with pytest.raises(ValueError, match=name):
            ChoiceRule(**kwargs)
    rule = ChoiceRule({"IAE": 1.0})
    with pytest.raises(ValueError, match="smooth: give them in the rule"):
        as_rule(rule, smooth=0.5)
    with pytest.raises(ValueError, match="rule must be an esojax.ChoiceRule"):
        as_rule({"IAE": 1.0})
    with pytest.raises(ValueError, match="give the choice rule"):
        as_rule(None)
    assert as_rule(None, {"IAE": 1.0}, smooth=0.5) == ChoiceRule({"IAE": 1.0}, smooth=0.5)


def test_a_recording_is_checked_field_by_field_unpacks_as_the_old_tuple_and_reads_from_a_file(tmp_path):
    design = esojax.M1D.design
    z = np.zeros((design.n_samples, 3))
    with pytest.raises(ValueError, match="z_hat_test must have shape"):
        Recording.checked(design, 2, z[:, :2], 0.01, [0, 0], [0, 0])
    with pytest.raises(ValueError, match="sigma_n"):
        Recording.checked(design, 2, z, -1.0, [0, 0], [0, 0])
    with pytest.raises(ValueError, match="x0"):
        Recording.checked(design, 2, z, 0.01, [0, 0], [0, 0, 0])
    one = Recording.checked(design, 2, z, 0.01, [-0.5, -0.5], [0.5, 0.5])
    z_hat, sigma, x_test0, x0 = one
    assert sigma == 0.01 and x0.tolist() == [0.5, 0.5]
    path = tmp_path / "rec.csv"
    write_csv(path, z, period=1 / design.record_rate, sigma_n=0.01, x_test0=[-0.5, -0.5], x0=[0.5, 0.5])
    read = Recording.from_file(path, design, 2, x0=[0.25, 0.25])
    assert read.sigma_n == 0.01 and read.x0.tolist() == [0.25, 0.25]
    np.testing.assert_array_equal(read.z_hat, z)


def test_the_protocol_gives_each_system_its_recording_prediction_and_common_noise_truth(m1d):
    systems = draw_systems(esojax.M1D, 2, 8)
    lambdas = candidates(None, m1d.design, 3)[:5]
    batch = trust.basic_recordings(esojax.M1D, systems, 8)
    got = list(trust.trials(esojax.M1D, systems, 8, lambdas, lambda recs: lambda i: recs[i].sigma_n))
    for trial, s in zip(got, systems, strict=True):
        assert trial.predicted == s.sigma_n
        np.testing.assert_array_equal(trial.recording.z_hat, batch[trial.index].z_hat)
        truth = esojax.simulate(
            esojax.M1D, s.params, lambdas, s.x0, sigma_n=s.sigma_n, seed=9 + trial.index, common_noise=True
        )
        np.testing.assert_array_equal(trial.true, truth.criteria_array.astype(np.float64))
