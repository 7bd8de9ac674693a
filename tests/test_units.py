"""Canonical units (docs/method.md §7.1): exact maps, and one loop in two unit systems."""

import dataclasses
import json
import subprocess
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest
from flax import struct

import esojax
from esojax import recording
from esojax.units import CANONICAL, LoopUnits
from tests.script import esojax_command, user_env

LOOPS = [LoopUnits(2, 4.0, 1.0), LoopUnits(2, 7.3, -2.5, 0.2), LoopUnits(1, 0.05, 300.0, 40.0)]
#: Degrees per radian, milliseconds per second, milliamperes per ampere.
DEG, MS, MA = 180.0 / np.pi, 1e3, 1e3


@pytest.mark.parametrize("loop", LOOPS, ids=str)
def test_every_map_inverts_its_partner(loop):
    rng = np.random.default_rng(0)
    n = loop.order
    z, x = rng.normal(size=(5, 7, n + 1)), rng.normal(size=(5, n))
    lam, c = -rng.uniform(0.1, 90.0, (5, n + 1)), rng.uniform(0.1, 9.0, (5, 4))
    pairs = [
        (loop.z_hat_to_canonical, loop.z_hat_from_canonical, z),
        (loop.states_to_canonical, loop.states_from_canonical, x),
        (loop.lambdas_to_canonical, loop.lambdas_from_canonical, lam),
        (loop.criteria_to_canonical, loop.criteria_from_canonical, c),
        (loop.sigma_n_to_canonical, loop.sigma_n_from_canonical, np.abs(x)),
        (loop.time_to_canonical, loop.time_from_canonical, np.abs(x)),
        (loop.input_to_canonical, loop.input_from_canonical, x),
    ]
    for to, back, value in pairs:
        np.testing.assert_allclose(back(to(value)), value, rtol=1e-14, err_msg=to.__name__)


def test_the_canonical_loop_is_the_identity_and_its_design_the_papers():
    loop = LoopUnits(2, CANONICAL.k, 1.0, 1.0)
    z = np.random.default_rng(1).normal(size=(4, 3))
    np.testing.assert_array_equal(loop.z_hat_to_canonical(z), z)
    np.testing.assert_array_equal(loop.criteria_scales, np.ones(4))
    assert loop.design() == CANONICAL == esojax.Design()


def test_the_protocol_in_the_loops_units():
    design = LoopUnits(2, 8.0, 3.0, 0.5).design()  # k = 8: twice as fast as canonical
    assert design.k == 8.0 and design.basic_omega0 == 6.25 * 8.0
    assert design.dt == pytest.approx(0.004 / 8.0) and design.horizon == pytest.approx(40.0 / 8.0)
    assert design.n_samples == 1000 and design.record_rate == pytest.approx(25.0 * 8.0)
    assert design.lambda_bounds == pytest.approx((-20.0 * 8.0, -0.25 * 8.0))
    assert design.divergence_bound == 500.0


def test_a_cost_is_the_canonical_cost_under_the_scaled_weights():
    loop = LoopUnits(2, 12.0, -0.7, 3.0)
    canonical = np.random.default_rng(2).uniform(0.1, 5.0, (10, 4))
    weights = {"IAE": 1.0, "IACD": 0.25}
    physical = esojax.cost(loop.criteria_from_canonical(canonical), weights)
    np.testing.assert_allclose(
        esojax.cost(canonical, loop.weights_to_canonical(weights)), physical, rtol=1e-6
    )
    bounds = loop.constraints_to_canonical({"IAC": 2.0})
    assert bounds["IAC"] * loop.criteria_scales[1] == pytest.approx(2.0)


@pytest.mark.parametrize(
    "kw, message",
    [
        (dict(order=3), "order must be 1 or 2, got 3"),
        (dict(order=True), "order must be an integer, got True"),
        (dict(order=1.5), "order must be an integer, got 1.5"),
        (dict(k=0.0), "k must be > 0, got 0"),
        (dict(k=-4.0), "k must be > 0, got -4"),
        (dict(k="fast"), "k must be a number, got 'fast'"),
        (dict(g_hat=0.0), "g_hat must be non-zero"),
        (dict(g_hat=float("nan")), "g_hat must be finite"),
        (dict(x_scale=0.0), "x_scale must be > 0, got 0"),
        (dict(x_scale=-1.0), "x_scale must be > 0, got -1"),
    ],
)
def test_a_bad_loop_is_named(kw, message):
    with pytest.raises(ValueError, match=message):
        LoopUnits(**({"order": 2, "k": 4.0, "g_hat": 1.0} | kw))


def test_a_whole_float_order_is_the_int():
    loop = LoopUnits(2.0, 4.0, 1.0)
    assert loop.order == 2 and type(loop.order) is int


# --------------------------------------------------------------------------- one loop, two unit systems


@struct.dataclass
class ServoParams:
    a: jnp.ndarray  # stiffness
    b: jnp.ndarray  # viscous friction
    c: jnp.ndarray  # input gain
    p: jnp.ndarray  # load amplitude
    w: jnp.ndarray  # load frequency


def servo(loop: LoopUnits, name: str) -> esojax.Plant:
    """``x1'' = -a x1 - b x2 + c u + p sin(w t)``, run on the canonical protocol in ``loop``'s units."""
    return esojax.Plant(
        name=name,
        params_type=ServoParams,
        f=lambda q, x1, x2, t: -q.a * x1 - q.b * x2,
        g=lambda q, x1, x2, t: q.c,
        d_star=lambda q, t: q.p * jnp.sin(q.w * t),
        g_hat=loop.g_hat,
        param_ranges={n: (0.0, 1.0) for n in ("a", "b", "c", "p", "w")},
        x0_range=(-loop.x_scale, loop.x_scale),
        sigma_n_range=(0.0, 0.0),
        design=loop.design(),
    )


#: The servo in SI (rad, s, A) and in (degree, ms, mA): each parameter carries its units' factors.
SI = LoopUnits(2, k=8.0, g_hat=40.0, x_scale=0.5)
SI_PARAMS = dict(a=30.0, b=2.0, c=55.0, p=3.0, w=4.0)
MILLI = LoopUnits(2, k=SI.k / MS, g_hat=SI.g_hat * DEG / MS**2 / MA, x_scale=SI.x_scale * DEG)
MILLI_PARAMS = dict(
    a=SI_PARAMS["a"] / MS**2,
    b=SI_PARAMS["b"] / MS,
    c=SI_PARAMS["c"] * DEG / MS**2 / MA,
    p=SI_PARAMS["p"] * DEG / MS**2,
    w=SI_PARAMS["w"] / MS,
)
#: What a recording's columns are multiplied by from SI to (degree, ms, mA): ẑ1 [deg],
#: ẑ2 [deg/ms], ẑ3 [deg/ms²], and the states.
Z_FACTORS = np.array([DEG, DEG / MS, DEG / MS**2])


def basic_experiment(loop: LoopUnits, plant, params, x_test0):
    protocol = loop.design()
    lambdas = esojax.bandwidth(protocol.basic_omega0, loop.order)
    return esojax.simulate(plant, params, lambdas, x_test0, sigma_n=0.0).z_hat


def test_one_servo_in_two_unit_systems_runs_one_canonical_loop():
    x_test0 = np.array([0.3, -0.2])
    z_si = basic_experiment(SI, servo(SI, "servo_si"), SI_PARAMS, x_test0)
    z_milli = basic_experiment(MILLI, servo(MILLI, "servo_milli"), MILLI_PARAMS, x_test0 * Z_FACTORS[:2])
    canonical_si, canonical_milli = SI.z_hat_to_canonical(z_si), MILLI.z_hat_to_canonical(z_milli)
    scale = np.abs(canonical_si).max(axis=0)
    # Two float32 simulations of one canonical loop: equal to float32's rounding.
    assert (np.abs(canonical_milli - canonical_si) <= 1e-4 * scale).all()
    # A loop that moved: ẑ1 away from x_test0, ẑ2 and ẑ3 (started at 0) off zero.
    assert (np.ptp(canonical_si, axis=0) > 0.1).all()


def test_one_servo_in_two_unit_systems_has_one_set_of_canonical_criteria():
    # The criteria's scales (IAE X/s, IAC X s^(n-1)/|ĝ|, IACD X s^n/|ĝ|, IADEE X s^(n-1)) against
    # two simulations, not against the code that defines them.
    x0, lambdas = np.array([0.3, -0.2]), np.array([-20.0, -12.0, -30.0])  # 1/s
    si = esojax.simulate(servo(SI, "servo_si"), SI_PARAMS, lambdas, x0, sigma_n=0.0)
    milli = esojax.simulate(
        servo(MILLI, "servo_milli"), MILLI_PARAMS, lambdas / MS, x0 * Z_FACTORS[:2], sigma_n=0.0
    )
    c_si, c_milli = np.asarray(si.criteria_array), np.asarray(milli.criteria_array)
    # IAE in deg·ms, IAC in mA·ms, IACD in mA, IADEE in deg/ms² · ms.
    factors = np.array([DEG * MS, MA * MS, MA, DEG / MS])
    np.testing.assert_allclose(c_milli, c_si * factors, rtol=1e-4)
    np.testing.assert_allclose(
        SI.criteria_to_canonical(c_si), MILLI.criteria_to_canonical(c_milli), rtol=1e-4
    )
    assert (c_si > 0).all()


def test_a_recording_converted_exactly_gets_the_same_physical_eigenvalues():
    # A canonical-design estimator tunes both: the shipped m1d one stands for the universal one.
    estimator = esojax.load_estimator("m1d")
    x_test0, x0 = np.array([0.3, -0.2]), np.array([0.1, 0.2])
    z_si = basic_experiment(SI, servo(SI, "servo_si"), SI_PARAMS, x_test0)
    weights = {"IAE": 1.0, "IAC": 1.0}
    si = esojax.tune_in_units(estimator, SI, z_si, x_test0, x0, weights, sigma_n=0.0)
    # The same recording in degrees, milliseconds and milliamperes (IAC in mA·ms: 1e6 times).
    milli_weights = {"IAE": 1.0 / (DEG * MS), "IAC": 1.0 / (MA * MS)}
    milli = esojax.tune_in_units(
        estimator,
        MILLI,
        z_si * Z_FACTORS,
        x_test0 * Z_FACTORS[:2],
        x0 * Z_FACTORS[:2],
        milli_weights,
        sigma_n=0.0,
    )
    np.testing.assert_allclose(milli.lambdas * MS, si.lambdas, rtol=1e-12)  # 1/ms -> 1/s
    np.testing.assert_allclose(milli.J, si.J, rtol=1e-5)
    np.testing.assert_allclose(milli.predicted["IAC"], si.predicted["IAC"] * MA * MS, rtol=1e-5)
    assert (si.lambdas >= SI.design().lambda_bounds[0] - 1e-9).all()
    assert (si.lambdas <= SI.design().lambda_bounds[1] + 1e-9).all()


def test_tune_in_units_refuses_an_estimator_off_the_canonical_design_or_order():
    m1d, z = esojax.load_estimator("m1d"), np.zeros((1000, 3))
    one = dict(weights={"IAE": 1.0}, sigma_n=0.0)
    with pytest.raises(ValueError, match="another experiment design than the canonical design"):
        esojax.tune_in_units(esojax.load_estimator("motor_speed"), SI, z, [0, 0], [0, 0], **one)
    with pytest.raises(ValueError, match="the estimator is of order 2, the loop of order 1"):
        esojax.tune_in_units(m1d, LoopUnits(1, 4.0, 1.0), z[:, :2], [0], [0], **one)
    with pytest.raises(ValueError, match="z_hat_test must have shape"):
        esojax.tune_in_units(m1d, SI, z[:, :2], [0, 0], [0, 0], **one)
    with pytest.raises(ValueError, match="x0 must have shape"):
        esojax.tune_in_units(m1d, SI, z, [0, 0], [0], **one)
    with pytest.raises(ValueError, match="sigma_n must have shape"):
        esojax.tune_in_units(m1d, SI, z, [0, 0], [0, 0], {"IAE": 1.0}, sigma_n=[0.0, 0.1])


def test_tune_in_units_names_infeasible_constraints_in_the_loops_units():
    x_test0, x0 = np.array([0.3, -0.2]), np.array([0.1, 0.2])
    z_si = basic_experiment(SI, servo(SI, "servo_si"), SI_PARAMS, x_test0)
    with pytest.raises(ValueError, match=r"constraints \{'IAE': 1e-12\}: no candidate"):
        esojax.tune_in_units(
            esojax.load_estimator("m1d"),
            SI,
            z_si,
            x_test0,
            x0,
            {"IAE": 1.0},
            sigma_n=0.0,
            constraints={"IAE": 1e-12},
        )


# --------------------------------------------------------------------------- esojax tune plant=universal


def tune_loop(tmp_path, loop: LoopUnits, recording, *extra, out="result.json"):
    command = esojax_command() + [
        "tune",
        "plant=universal",
        f"order={loop.order}",
        f"g_hat={loop.g_hat!r}",
        f"k={loop.k!r}",
        f"x_scale={loop.x_scale!r}",
        f"experiment={recording}",
        f"out={tmp_path / out}",
        "plot=null",
        *extra,
    ]
    return subprocess.run(command, cwd=tmp_path, env=user_env(), capture_output=True, text=True)


def test_the_cli_tunes_one_loop_in_two_unit_systems_to_the_same_eigenvalues(tmp_path):
    # The shipped m1d estimator stands for a universal one (both are of the canonical design).
    m1d = Path(esojax.__file__).parent / "pretrained" / "m1d"
    x_test0, x0 = np.array([0.3, -0.2]), np.array([0.1, 0.2])
    z_si = basic_experiment(SI, servo(SI, "servo_si"), SI_PARAMS, x_test0)
    period = 1.0 / SI.design().record_rate
    recording.write_csv(tmp_path / "si.csv", z_si, period=period, sigma_n=0.0, x_test0=x_test0, x0=x0)
    recording.write_csv(
        tmp_path / "milli.csv",
        z_si * Z_FACTORS,
        period=period * MS,
        sigma_n=0.0,
        x_test0=x_test0 * Z_FACTORS[:2],
        x0=x0 * Z_FACTORS[:2],
    )
    si_weights = ("weights.IAE=1", "weights.IAC=1")
    si = tune_loop(tmp_path, SI, "si.csv", f"estimator={m1d}", *si_weights, out="si.json")
    assert si.returncode == 0, si.stderr
    milli_weights = (f"weights.IAE={1 / (DEG * MS)!r}", f"weights.IAC={1 / (MA * MS)!r}")
    milli = tune_loop(tmp_path, MILLI, "milli.csv", f"estimator={m1d}", *milli_weights, out="milli.json")
    assert milli.returncode == 0, milli.stderr
    a, b = (json.loads((tmp_path / f).read_text()) for f in ("si.json", "milli.json"))
    np.testing.assert_allclose(np.asarray(b["lambdas"]) * MS, a["lambdas"], rtol=1e-9)
    assert a["plant"] == "universal2" and a["J"] == pytest.approx(b["J"], rel=1e-5)
    assert b["loop"] == {"order": 2, "k": MILLI.k, "g_hat": MILLI.g_hat, "x_scale": MILLI.x_scale}
    # What is printed is what is recorded, to 6 digits, however small the gains are in these units.
    printed = {
        line[:1]: json.loads(line[4:]) for line in milli.stdout.splitlines() if line[:4] in ("λ = ", "l = ")
    }
    np.testing.assert_allclose(printed["λ"], b["lambdas"], rtol=1e-5)
    np.testing.assert_allclose(printed["l"], b["gains"], rtol=1e-5)
    assert min(np.abs(b["gains"])) < 5e-3  # where three decimals printed a rounded gain


def test_a_tuning_study_in_units_refuses_a_family_off_the_loops_protocol():
    m1d = esojax.load_estimator("m1d")
    with pytest.raises(ValueError, match="plant 'm1d' was made with another experiment design than units"):
        esojax.evaluation.tuning_study(m1d, esojax.M1D, [], [{"IAE": 1.0}], units=LoopUnits(2, 8.0, 1.0))
    with pytest.raises(ValueError, match="units must be an esojax.units.LoopUnits of the family's order 2"):
        esojax.evaluation.tuning_study(m1d, esojax.M1D, [], [{"IAE": 1.0}], units=LoopUnits(1, 4.0, 1.0))


def test_a_tuning_study_in_units_measures_the_fixed_default_against_the_ideal():
    from esojax.systems import draw_systems
    from esojax.tuning import candidates

    family, units, weights = esojax.get_plant("universal1"), LoopUnits(1, 4.0, 1.0), {"IAE": 1.0, "IAC": 1.0}
    systems = draw_systems(family, 2, 3)
    study = esojax.evaluation.tuning_study(
        esojax.load_estimator("universal1"), family, systems, [weights], seed=9, units=units
    )
    assert study["default_regret"].shape == (2, 1)
    # System 1 by hand: the default and every grid candidate on the study's noise (seed + 1 + i).
    s = systems[1]
    grid = candidates(None, family.design, 2)
    run = dict(sigma_n=s.sigma_n, seed=9 + 1 + 1, common_noise=True)
    ideal = np.min(
        np.asarray(esojax.cost(esojax.simulate(family, s.params, grid, s.x0, **run).criteria, weights))
    )
    fixed = esojax.simulate(family, s.params, esojax.default_lambdas(1, 4.0, weights), s.x0, **run).criteria
    np.testing.assert_allclose(
        study["default_regret"][1, 0], float(esojax.cost(fixed, weights)) / ideal - 1, rtol=1e-5
    )
    # risk= reaches the choice: the regret of tune's risk rule on the study's own predictions (the
    # same for every weighting), for a weighting where it moves a choice.
    from esojax import trust, tuning

    estimator, risk_weights = esojax.load_estimator("universal1"), {"IAE": 20.0, "IAC": 1.0, "IACD": 0.005}
    risky = esojax.evaluation.tuning_study(
        estimator, family, systems, [risk_weights], seed=9, units=units, risk=0.9
    )
    factors = trust.risk_factors(estimator.calibration, tuning.weight_vector(risk_weights), 0.9)
    plain, chosen = (
        tuning.choose(study["predicted"], grid, risk_weights, smooth=estimator.smooth, factors=f)
        for f in (None, factors)
    )
    assert (plain != chosen).any()
    j = np.asarray(esojax.cost(study["true"], risk_weights), np.float64)
    np.testing.assert_allclose(risky["regret"][:, 0], j[[0, 1], chosen] / j.min(axis=1) - 1, rtol=1e-9)


def _family_in(units: LoopUnits):
    """The pendulum family as a loop of ``units`` (its x0 range ±X, the canonical design in them)."""
    from benchmarks.plants.pendulum import PENDULUM

    x = units.x_scale
    return dataclasses.replace(
        PENDULUM, name="pendulum_in_units", g_hat=units.g_hat, x0_range=(-x, x), design=units.design()
    )


def test_the_universal_estimator_in_a_loops_units_predicts_its_canonical_criteria_in_them():
    units = LoopUnits(2, 37.0, -6.0, 0.3)
    family = _family_in(units)
    assert LoopUnits.of_plant(family) == units
    universal = esojax.load_estimator("universal2")
    moved = universal.in_units(units, family)
    assert moved.plant == family.name and moved.design == family.design and moved.params is universal.params
    rng = np.random.default_rng(4)
    z, lam = (
        rng.normal(size=(1000, 3)) * [0.3, 0.5, 5.0],
        np.array([[-60.0, -12.0, -4.0], [-9.0, -3.0, -1.5]]),
    )
    sigma, xt, x0 = 0.02, np.array([0.4, -0.2]), np.array([-0.5, 0.1])
    canonical = universal.predict(z, lam, sigma, xt, x0)
    loop = moved.predict(
        units.z_hat_from_canonical(z),
        units.lambdas_from_canonical(lam),
        units.sigma_n_from_canonical(sigma),
        units.states_from_canonical(xt),
        units.states_from_canonical(x0),
    )
    as_array = lambda p: np.stack([p[c] for c in esojax.CRITERIA], -1)  # noqa: E731
    # Float32 rounding of the moved scalers only: the weights are the same.
    np.testing.assert_allclose(units.criteria_to_canonical(as_array(loop)), as_array(canonical), rtol=1e-4)


def test_a_design_off_the_canonical_protocol_in_the_loops_units_is_named():
    units = LoopUnits(2, 37.0, -6.0, 0.3)
    family = _family_in(units)
    units.require_design(family.design, "it")  # float64 rounding of a hand-written design passes
    units.require_design(dataclasses.replace(family.design, dt=0.004 / 37.0 * (1 + 1e-12)), "it")
    slower = dataclasses.replace(family.design, horizon=2 * family.design.horizon, divergence_bound=1.0)
    with pytest.raises(
        ValueError,
        match=r"^the design of plant 'p' is not the canonical one .*: horizon is 2\.16\d*, not 1\.08\d*$",
    ):
        units.require_design(slower, "plant 'p'")
    with pytest.raises(
        ValueError, match="is of order 2, plant 'pendulum_in_units' of order 2, the loop units of order 1"
    ):
        esojax.load_estimator("universal2").in_units(LoopUnits(1, 4.0, 1.0), family)
    with pytest.raises(
        ValueError, match="the estimator of 'motor_speed' was made with another experiment design"
    ):
        esojax.load_estimator("motor_speed").in_units(units, family)
