"""Actuator limits (docs/method.md §1.9): the applied input, what the observer is fed, the criteria on
it, the float64 reference with limits, no limits = the loop as it was, and bad limits refused."""

import dataclasses
import json
import zlib

import jax
import numpy as np
import pytest

import esojax
from esojax.criteria import CRITERIA
from esojax.noise import unit_noise
from esojax.plants.base import check_plant
from esojax.simulation import loop_keys, rollout_batch, trajectory
from tests import pinned
from tests.reference import M1D_REF, NS_REF, simulate_ref, simulate_ref_order1
from tests.test_simulation import MOTOR_SPEED_REF, draw_cases, draw_first_order_cases

#: float32 against the float64 reference, criteria (the Goal of issue 30): measured 6.2e-5 at worst.
LIMITED_CRITERIA_RTOL = 1e-4
#: ẑ, relative to each channel's largest value: measured 4.1e-4 at worst, where both limits
#: hold an M1D loop saturated at |x1| ≈ 2.3 for a second and ẑ2's channel peaks at 0.6 — float32's
#: ulp of ẑ1 there, times observer gains near l2 = 6 500, is the floor (1e-12 in float64).
LIMITED_Z_HAT_RTOL = 1e-3

#: (family, reference, limits, rate limit): magnitude, rate and both, each binding in most loops.
CASES = {
    "m1d-magnitude": (esojax.M1D, M1D_REF, (-0.8, 0.8), None),
    "m1d-rate": (esojax.M1D, M1D_REF, None, 30.0),
    "m1d-both": (esojax.M1D, M1D_REF, (-0.5, 0.8), 20.0),
    "ns-both": (esojax.NS, NS_REF, (-5.0, 5.0), 200.0),
}


def limited(plant, u_limits, du_max=None):
    return dataclasses.replace(plant, name=f"{plant.name}_limited_test", u_limits=u_limits, du_max=du_max)


def run_case(name, n, sigma, seed):
    """esojax (this process's precision) and the float64 reference fed its noise, on ``n`` loops."""
    base, ref_plant, u_limits, du_max = CASES[name]
    plant = limited(base, u_limits, du_max)
    params, lambdas, x0 = draw_cases(plant, n, np.random.default_rng(zlib.crc32(name.encode())))
    sigma = np.full(n, sigma)
    result = esojax.simulate(plant, params, lambdas, x0, sigma_n=sigma, seed=seed)
    dtype = np.float64 if jax.config.jax_enable_x64 else np.float32
    xi = np.stack(
        [np.asarray(unit_noise(key, 10_000, dtype), np.float64) for key in loop_keys(seed, range(n))]
    )
    named = dict(zip(plant.param_names, params.T, strict=True))
    ref = simulate_ref(
        ref_plant, named, lambdas, x0, noise=sigma[:, None] * xi, u_limits=u_limits, du_max=du_max
    )
    return result, ref


def errors(result, ref):
    """``(criteria, ẑ)`` worst relative errors (ẑ relative to each channel's largest value)."""
    assert not ref["diverged"].any() and not result.diverged.any()
    crit = max(float(np.max(np.abs(result.criteria[c] / ref["criteria"][c] - 1))) for c in CRITERIA)
    scale = np.abs(ref["z_hat"]).max(axis=1, keepdims=True)
    return crit, float(np.max(np.abs(result.z_hat - ref["z_hat"]) / scale))


def binds(ref) -> bool:
    """Whether the limits bind in most loops, and on more than a few steps of them."""
    at_limit = ref["u"] != ref["u_commanded"]
    return at_limit.any(axis=1).mean() >= 0.5 and at_limit.mean() >= 0.02


# --------------------------------------------------------------------------- the reference


@pytest.mark.pinned
@pytest.mark.parametrize("name", sorted(CASES))
def test_limited_loops_match_the_float64_reference(name):
    result, ref = run_case(name, 8, 0.005, seed=3)
    assert binds(ref), "the limits must bind for this to test them"
    crit, z = errors(result, ref)
    assert crit <= LIMITED_CRITERIA_RTOL and z <= LIMITED_Z_HAT_RTOL, (crit, z)


@pytest.mark.pinned
def test_a_limited_first_order_loop_matches_the_float64_reference():
    # A current limit of ±0.3 A and 200 A/s on the motor's speed loop (its commands reach ±1 A).
    plant = limited(esojax.MOTOR_SPEED, (-0.3, 0.3), 200.0)
    d = plant.design
    params, lambdas, x0 = draw_first_order_cases(plant, 6, np.random.default_rng(5))
    result = esojax.simulate(plant, params, lambdas, x0)
    named = dict(zip(plant.param_names, params.T, strict=True))
    ref = simulate_ref_order1(
        MOTOR_SPEED_REF, named, lambdas, x0, k=d.k, n_steps=d.n_steps, dt=d.dt, decimation=d.decimation,
        u_limits=(-0.3, 0.3), du_max=200.0,
    )  # fmt: skip
    ref["u_commanded"] = np.zeros_like(ref["u"])  # (order 1 keeps no commanded record)
    assert np.mean(np.abs(ref["u"]) >= 0.3 - 1e-12) > 0.05
    crit, z = errors(result, ref)
    assert crit <= LIMITED_CRITERIA_RTOL and z <= LIMITED_Z_HAT_RTOL, (crit, z)


@pytest.mark.x64
@pytest.mark.pinned
@pytest.mark.parametrize("name", sorted(CASES))
def test_limited_loops_match_the_float64_reference_to_1e_9(name):
    assert jax.config.jax_enable_x64, "the x64 tests run with JAX_ENABLE_X64=1 (see .ci/run)"
    result, ref = run_case(name, 6, 0.005, seed=2)
    assert result.z_hat.dtype == np.float64 and binds(ref)
    assert max(errors(result, ref)) <= pinned.FLOAT64_RTOL


# --------------------------------------------------------------------------- what the loop does


def test_the_limits_bind_and_the_observer_is_fed_the_applied_input():
    # A tight limit on M1D's reference system from far out: u(0) = 0.8·2.5 = 2 is clipped to 0.6,
    # rising at most 10/s from rest.
    u_limits, du_max = (-0.6, 0.6), 10.0
    plant = limited(esojax.M1D, u_limits, du_max)
    params = dict(b1=-12.0, b2=-20.0, b3=0.5, b4=0.5, b5=1.0, b6=0.5, b7=1.0)
    lambdas, x0 = [-25.0, -25.0, -25.0], [2.5, 0.0]
    rollout, record = trajectory(plant, params, lambdas, x0)
    named = {k: np.array([v]) for k, v in params.items()}
    fed_applied = simulate_ref(M1D_REF, named, lambdas, x0, u_limits=u_limits, du_max=du_max)
    fed_commanded = simulate_ref(
        M1D_REF, named, lambdas, x0, u_limits=u_limits, du_max=du_max, observer_input="commanded"
    )
    # The actuator held both limits, from rest (|u_a,0| ≤ du_max·dt), and bound.
    u = record.u
    step = du_max * plant.design.dt
    assert np.abs(u).max() <= 0.6 and abs(u[0]) <= step * (1 + 1e-6)
    assert np.abs(np.diff(u)).max() <= step * (1 + 1e-5)
    assert np.mean(fed_applied["u"] != fed_applied["u_commanded"]) > 0.3
    np.testing.assert_allclose(u, fed_applied["u"][0], rtol=1e-4, atol=5e-5)
    # esojax is the loop whose observer is fed the applied input ...
    z3 = rollout.z_hat[:, 2]
    z3_applied, z3_commanded = fed_applied["z_hat"][0, :, 2], fed_commanded["z_hat"][0, :, 2]
    scale = np.abs(z3_applied).max()
    assert np.abs(z3 - z3_applied).max() <= 1e-3 * scale
    # ... and it matters: fed the command, ẑ3 takes the input never delivered for disturbance.
    assert np.abs(z3_commanded - z3_applied).max() > 0.3 * scale
    for name in CRITERIA:
        np.testing.assert_allclose(rollout.criteria[name], fed_applied["criteria"][name][0], rtol=1e-4)
    # IAC and IACD are of the applied input (IACD with no jump at q = 0).
    np.testing.assert_allclose(rollout.criteria["IAC"], np.abs(u).sum() * plant.design.dt, rtol=1e-5)
    np.testing.assert_allclose(rollout.criteria["IACD"], np.abs(np.diff(u)).sum(), rtol=1e-4)


def test_no_limits_is_the_loop_as_it_was():
    # A family constructed with the fields left None is M1D: the same traced loop and the same
    # bytes (the pinned dataset digests and shipped predictions of tests/pinned.py pin "as it was").
    plain = dataclasses.replace(esojax.M1D, name="m1d_copy", u_limits=None, du_max=None)
    assert not plain.limited and esojax.M1D.u_limits is None and esojax.M1D.du_max is None
    params, lambdas, x0 = draw_cases(plain, 4, np.random.default_rng(0))
    a = esojax.simulate(esojax.M1D, params, lambdas, x0, sigma_n=0.01, seed=1, n_steps=2000)
    b = esojax.simulate(plain, params, lambdas, x0, sigma_n=0.01, seed=1, n_steps=2000)
    np.testing.assert_array_equal(a.criteria_array, b.criteria_array)
    np.testing.assert_array_equal(a.z_hat, b.z_hat)

    def jaxpr(plant):
        keys = loop_keys(0, np.arange(2))
        args = (plant.params_from_array(np.zeros((2, 7), np.float32)),) + tuple(
            np.zeros(s, np.float32) for s in ((2, 3), (2, 2), (2,), (2,))
        )
        return str(jax.make_jaxpr(lambda *a: rollout_batch(plant, *a, keys, n_steps=20))(*args))

    assert jaxpr(plain) == jaxpr(esojax.M1D)
    assert jaxpr(limited(esojax.M1D, (-1.0, 1.0))) != jaxpr(esojax.M1D)
    # A limit that never binds changes no number beyond float32's last bits: the limited loop is
    # another compiled program (XLA fuses it otherwise) and sums its criteria per record period,
    # with compensation (docs/method.md §1.9).
    wide_limits = limited(esojax.M1D, (-1e6, 1e6), 1e9)
    wide = esojax.simulate(wide_limits, params, lambdas, x0, sigma_n=0.01, seed=1, n_steps=2000)
    np.testing.assert_allclose(wide.criteria_array, a.criteria_array, rtol=2e-5)
    scale = np.abs(a.z_hat).max(axis=1, keepdims=True)
    assert (np.abs(wide.z_hat - a.z_hat) <= 1e-5 * scale).all()


@pytest.mark.parametrize(
    "fields, message",
    [
        ({"u_limits": (2.0, 1.0)}, "u_limits must have low < high, got (2.0, 1.0)"),
        ({"u_limits": (1.0, 1.0)}, "u_limits must have low < high"),
        ({"u_limits": (float("nan"), 1.0)}, "u_limits must be finite, got (nan, 1.0)"),
        ({"u_limits": (-1.0, float("inf"))}, "u_limits must be finite"),
        ({"u_limits": (1.0,)}, "u_limits must be (low, high), two numbers"),
        ({"u_limits": 2.0}, "u_limits must be (low, high), two numbers"),
        ({"du_max": 0.0}, "du_max must be a finite number > 0, got 0.0"),
        ({"du_max": -5.0}, "du_max must be a finite number > 0"),
        ({"du_max": float("nan")}, "du_max must be a finite number > 0, got nan"),
        ({"du_max": float("inf")}, "du_max must be a finite number > 0"),
        ({"du_max": "fast"}, "du_max must be a number, got 'fast'"),
    ],
)
def test_bad_limits_are_one_line_naming_the_field(fields, message):
    with pytest.raises(ValueError) as info:
        dataclasses.replace(esojax.M1D, name="bad", **fields)
    text = str(info.value)
    assert "\n" not in text and text.startswith("plant 'bad': ") and message in text, text


def test_a_plant_file_with_bad_limits_is_named_in_one_line(tmp_path, monkeypatch):
    (tmp_path / "bad_limits_plant.py").write_text(
        "import dataclasses\nimport esojax\n\n"
        "PLANT = dataclasses.replace(esojax.M1D, name='rig', u_limits=(2.0, -2.0))\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(ValueError) as info:
        esojax.get_plant("bad_limits_plant:PLANT")
    text = str(info.value)
    assert "\n" not in text and "bad_limits_plant.py line 4" in text, text
    assert "plant 'rig': u_limits must have low < high, got (2.0, -2.0)" in text


# --------------------------------------------------------------------------- the shipped family


def test_the_shipped_limited_family_is_m1d_on_a_saturating_amplifier():
    plant = check_plant(esojax.get_plant("m1d_limited"))
    assert plant is esojax.M1D_LIMITED and plant.u_limits == (-1.5, 1.5) and plant.du_max is None
    for field in ("params_type", "g_hat", "param_ranges", "x0_range", "sigma_n_range", "design", "order"):
        assert getattr(plant, field) == getattr(esojax.M1D, field), field
    assert plant.criteria_normaliser is None  # fitted, as any user family's
    # The limit binds in a good share of the family's basic experiments (52 % over 1 000 systems).
    rng = np.random.default_rng(0)
    n = 48
    lo, hi = plant.param_bounds()
    params = rng.uniform(lo, hi, (n, plant.n_params))
    x_test0 = rng.uniform(*plant.x0_range, (n, 2))
    sigma = rng.uniform(*plant.sigma_n_range, n)
    _, record = trajectory(
        plant, params, esojax.bandwidth(25.0, order=2), x_test0, sigma_n=sigma, n_steps=2000
    )
    at_limit = (np.abs(record.u) >= 1.5 * (1 - 1e-6)).any(axis=1)
    assert np.abs(record.u).max() <= 1.5 and 0.25 < at_limit.mean() < 0.8, at_limit.mean()


def test_a_split_records_its_limits_and_refuses_other_ones(tmp_path):
    from esojax import data

    plant = limited(esojax.M1D, (-1.0, 1.0), 50.0)
    data.generate(plant, "train", 4, 0, tmp_path, n_steps=200, shard_size=2, progress=False)
    config = json.loads((tmp_path / "train" / "manifest.json").read_text())["config"]
    assert config["u_limits"] == [-1.0, 1.0] and config["du_max"] == 50.0
    # Same name and seed, other limits: the split is not another run's to finish.
    other = limited(esojax.M1D, (-2.0, 2.0), 50.0)
    with pytest.raises(data.DatasetError, match="different u_limits"):
        data.generate(other, "train", 4, 0, tmp_path, n_steps=200, shard_size=2, progress=False)
    plain = dataclasses.replace(other, u_limits=None, du_max=None)
    with pytest.raises(data.DatasetError, match="different du_max, u_limits"):
        data.generate(plain, "train", 4, 0, tmp_path, n_steps=200, shard_size=2, progress=False)
