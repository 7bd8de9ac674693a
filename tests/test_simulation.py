"""esojax.simulate against the independent float64 reference, and its properties."""

import dataclasses
import zlib

import jax
import numpy as np
import pytest

import esojax
from benchmarks.plants.heater import HEATER
from benchmarks.plants.pendulum import PENDULUM
from esojax.criteria import CRITERIA
from esojax.noise import unit_noise
from esojax.simulation import loop_keys
from tests import pinned
from tests.reference import (
    M1D_REF,
    NS_REF,
    RefPlant,
    RefPlant1,
    simulate_ref,
    simulate_ref_order1,
    truncnorm_std_factor,
)

PENDULUM_REF = RefPlant(
    name="pendulum",
    param_names=("c1", "c2", "c3", "c4", "c5"),
    g_hat=5.0,
    f=lambda p, x1, x2, t: -p["c1"] * np.sin(x1) - p["c2"] * x2,
    g=lambda p, x1, x2, t: p["c3"] * np.ones_like(x1),
    d_star=lambda p, t: p["c4"] * np.sin(2 * np.pi * p["c5"] * t),
)
PLANTS = {"ns": (esojax.NS, NS_REF), "m1d": (esojax.M1D, M1D_REF), "pendulum": (PENDULUM, PENDULUM_REF)}
M1D_REFERENCE_CASE = pinned.REFERENCE_CASE


def draw_cases(plant, n, rng):
    """n loops from the plant's sampling ranges (docs/method.md §2.3).

    The first has the highest gains (λ = -80 ×3).
    """
    lo, hi = plant.param_bounds()
    params = rng.uniform(lo, hi, (n, plant.n_params))
    lambdas = rng.uniform(-80.0, -1.0, (n, 3))
    lambdas[0] = -80.0
    lambdas[1] = (-80.0, -1.0, -1.0)
    x0 = rng.uniform(*plant.x0_range, (n, 2))
    return params, lambdas, x0


def assert_matches_reference(result, ref, rtol=pinned.FLOAT32_RTOL):
    assert not ref["diverged"].any()
    assert not result.diverged.any()
    for name in CRITERIA:
        np.testing.assert_allclose(result.criteria[name], ref["criteria"][name], rtol=rtol, err_msg=name)
    scale = np.abs(ref["z_hat"]).max(axis=1, keepdims=True)
    assert (np.abs(result.z_hat - ref["z_hat"]) <= rtol * scale).all()


@pytest.mark.pinned
@pytest.mark.parametrize("name", sorted(PLANTS))
def test_noise_free_runs_match_float64_reference(name):
    plant, ref_plant = PLANTS[name]
    params, lambdas, x0 = draw_cases(plant, 12, np.random.default_rng(zlib.crc32(name.encode())))
    result = esojax.simulate(plant, params, lambdas, x0)
    ref = simulate_ref(ref_plant, dict(zip(plant.param_names, params.T, strict=True)), lambdas, x0)
    assert_matches_reference(result, ref)


@pytest.mark.pinned
def test_a_non_default_design_matches_the_float64_reference():
    # Half the step, half the horizon, λ to -200 (so the ZOH integral is doubled once), a record
    # rate of 200 Hz and another k and divergence bound: every field off the paper's.
    design = esojax.Design(
        dt=5e-4,
        horizon=5.0,
        record_rate=200.0,
        basic_omega0=30.0,
        k=3.0,
        lambda_bounds=(-200.0, -5.0),
        divergence_bound=500.0,
    )
    assert design.zoh_squarings == 1
    plant = dataclasses.replace(PENDULUM, design=design)
    params, _, x0 = draw_cases(plant, 12, np.random.default_rng(11))
    lambdas = np.random.default_rng(12).uniform(-200.0, -5.0, (12, 3))
    lambdas[0] = -200.0
    sigma = np.full(12, 0.01)
    result = esojax.simulate(plant, params, lambdas, x0, sigma_n=sigma, seed=4)
    assert result.z_hat.shape == (12, 1000, 3)
    m = design.decimation  # 10 steps of 0.5 ms per 200 Hz sample
    xi = [np.asarray(unit_noise(key, 10_000, size=m), np.float64) for key in loop_keys(4, np.arange(12))]
    named = dict(zip(plant.param_names, params.T, strict=True))
    ref = simulate_ref(
        PENDULUM_REF,
        named,
        lambdas,
        x0,
        noise=sigma[:, None] * np.stack(xi),
        k=3.0,
        n_steps=10_000,
        dt=5e-4,
        decimation=m,
    )
    assert_matches_reference(result, ref)


@pytest.mark.pinned
def test_noisy_runs_match_reference_fed_the_same_noise():
    plant, ref_plant = PLANTS["m1d"]
    params, lambdas, x0 = draw_cases(plant, 6, np.random.default_rng(7))
    sigma = np.full(6, 0.02)
    result = esojax.simulate(plant, params, lambdas, x0, sigma_n=sigma, seed=3)
    xi = [np.asarray(unit_noise(key, 10_000), np.float64) for key in loop_keys(3, np.arange(6))]
    noise = sigma[:, None] * np.stack(xi)
    named = dict(zip(plant.param_names, params.T, strict=True))
    ref = simulate_ref(ref_plant, named, lambdas, x0, noise=noise)
    # IACD sums |Δu| of noise-driven jumps: float32 rounding of u enters it directly.
    assert_matches_reference(result, ref)


@pytest.mark.pinned
def test_reference_case_values():
    np.testing.assert_allclose(
        pinned.reference_case_criteria(), pinned.REFERENCE_CASE_CRITERIA, rtol=pinned.REFERENCE_CASE_RTOL
    )


def test_shapes_broadcast_over_leading_axes():
    lambdas = esojax.bandwidth(np.linspace(5, 60, 6).reshape(2, 3), order=2)
    r = esojax.simulate("m1d", M1D_REFERENCE_CASE, lambdas, [1.0, 0.0], sigma_n=0.01)
    assert r.z_hat.shape == (2, 3, 1000, 3)
    assert r.diverged.shape == (2, 3)
    assert all(r.criteria[n].shape == (2, 3) for n in CRITERIA)
    assert r.criteria_array.shape == (2, 3, 4)
    single = esojax.simulate("m1d", np.array(list(M1D_REFERENCE_CASE.values())), [-25.0] * 3, [1.0, 0.0])
    assert single.z_hat.shape == (1000, 3) and single.diverged.shape == ()


def test_noise_free_runs_are_deterministic():
    a = esojax.simulate("ns", np.full(6, 0.5) + 0.5, [-30.0, -20.0, -10.0], [0.2, 0.1], seed=0)
    b = esojax.simulate("ns", np.full(6, 0.5) + 0.5, [-30.0, -20.0, -10.0], [0.2, 0.1], seed=99)
    np.testing.assert_array_equal(a.z_hat, b.z_hat)
    np.testing.assert_array_equal(a.criteria_array, b.criteria_array)


def test_noise_depends_on_seed_only():
    def run(seed):
        return esojax.simulate("m1d", M1D_REFERENCE_CASE, [-25.0] * 3, [1.0, 0.0], sigma_n=0.01, seed=seed)

    a, b, c = run(1), run(1), run(2)
    np.testing.assert_array_equal(a.criteria_array, b.criteria_array)
    np.testing.assert_array_equal(a.z_hat, b.z_hat)
    assert not np.array_equal(a.z_hat, c.z_hat)
    assert a.criteria["IACD"] != c.criteria["IACD"]


def test_noise_statistics():
    xi = np.concatenate([np.asarray(unit_noise(k, 10_000)) for k in loop_keys(5, np.arange(20))])
    assert np.abs(xi).max() <= 3.0
    # A truncated normal, not a clipped one: no mass piles up at ±3.
    assert np.mean(np.abs(xi) > 2.99) < 1e-4
    assert abs(xi.mean()) < 0.01
    np.testing.assert_allclose(xi.std(), truncnorm_std_factor(), rtol=0.01)


def test_loop_result_depends_only_on_its_own_inputs_and_index():
    rng = np.random.default_rng(0)
    params, lambdas, x0 = draw_cases(esojax.M1D, 7, rng)
    sigma = rng.uniform(0, 0.02, 7)
    many = esojax.simulate("m1d", params, lambdas, x0, sigma_n=sigma, seed=4)
    one = esojax.simulate("m1d", params[0], lambdas[0], x0[0], sigma_n=sigma[0], seed=4)
    np.testing.assert_array_equal(one.z_hat, many.z_hat[0])
    np.testing.assert_array_equal(one.criteria_array, many.criteria_array[0])
    fewer = esojax.simulate("m1d", params[:5], lambdas[:5], x0[:5], sigma_n=sigma[:5], seed=4, chunk_size=2)
    np.testing.assert_array_equal(fewer.z_hat, many.z_hat[:5])
    np.testing.assert_array_equal(fewer.criteria_array, many.criteria_array[:5])


def test_common_noise_gives_every_loop_loop_zeros_noise():
    lambdas = esojax.bandwidth(np.array([25.0, 25.0, 40.0]), order=2)
    r = esojax.simulate(
        "m1d", M1D_REFERENCE_CASE, lambdas, [1.0, 0.0], sigma_n=0.01, seed=8, common_noise=True
    )
    np.testing.assert_array_equal(r.z_hat[0], r.z_hat[1])
    single = esojax.simulate("m1d", M1D_REFERENCE_CASE, lambdas[2], [1.0, 0.0], sigma_n=0.01, seed=8)
    np.testing.assert_array_equal(single.z_hat, r.z_hat[2])


def test_divergence_is_flagged_with_inf_and_no_nan():
    x0 = np.array([[50.0, 50.0], [0.2, 0.1], [2000.0, 0.0]])
    r = esojax.simulate("ns", np.array([1.0, 0.5, 1.0, 1.0, 0.15, 1.0]), [-25.0] * 3, x0)
    np.testing.assert_array_equal(r.diverged, [True, False, True])
    assert np.isposinf(r.criteria_array[[0, 2]]).all()
    assert np.isfinite(r.criteria_array[1]).all()
    assert np.isfinite(r.z_hat).all()


def test_wrong_sign_g_hat_diverges_as_spec_says():
    # The paper's NS table prints g_hat = -1; docs/method.md §2.1: that loop diverges.
    import dataclasses

    paper_ns = dataclasses.replace(esojax.NS, name="ns_paper", g_hat=-1.0)
    r = esojax.simulate(paper_ns, np.array([1.0, 0.5, 1.0, 1.0, 0.15, 1.0]), [-25.0] * 3, [0.2, 0.1])
    assert r.diverged and np.isposinf(r.criteria["IAE"])


def test_user_plant_by_import_path():
    params = {"c1": 5.0, "c2": 0.3, "c3": 5.0, "c4": 1.0, "c5": 0.5}
    a = esojax.simulate("benchmarks.plants.pendulum:PENDULUM", params, [-20.0] * 3, [0.5, 0.0])
    b = esojax.simulate(PENDULUM, params, [-20.0] * 3, [0.5, 0.0])
    np.testing.assert_array_equal(a.criteria_array, b.criteria_array)


def test_shorter_horizon_is_a_prefix_of_the_full_one():
    case = ("m1d", M1D_REFERENCE_CASE, [-25.0] * 3, [1.0, 0.0])
    full = esojax.simulate(*case, sigma_n=0.01, seed=2)
    short = esojax.simulate(*case, sigma_n=0.01, seed=2, n_steps=2000)
    assert short.z_hat.shape == (200, 3)
    np.testing.assert_allclose(short.z_hat, full.z_hat[:200], rtol=1e-6, atol=1e-6)


GOOD = dict(plant="m1d", params=M1D_REFERENCE_CASE, lambdas=[-25.0] * 3, x0=[1.0, 0.0])


@pytest.mark.parametrize(
    "change, argument",
    [
        ({"plant": "cartpole"}, "plant"),
        ({"plant": 3}, "plant"),
        ({"plant": "nope.module:X"}, "plant"),
        ({"lambdas": [-25.0, 0.0, -25.0]}, "lambdas"),
        ({"lambdas": [-25.0, 3.0, -25.0]}, "lambdas"),
        ({"lambdas": [-25.0, np.nan, -25.0]}, "lambdas"),
        ({"lambdas": [-25.0, -25.0]}, "lambdas"),
        ({"x0": [1.0, np.inf]}, "x0"),
        ({"x0": [1.0, 0.0, 0.0]}, "x0"),
        ({"sigma_n": -0.1}, "sigma_n"),
        ({"sigma_n": np.nan}, "sigma_n"),
        ({"k": 0.0}, "k"),
        ({"seed": 1.5}, "seed"),
        ({"params": {"b1": -8.0}}, "params"),
        ({"params": np.zeros(6)}, "params"),
        ({"params": dict(M1D_REFERENCE_CASE, b3=np.nan)}, "params"),
        ({"lambdas": np.full((2, 3), -25.0), "x0": np.zeros((3, 2))}, "batch shapes"),
        ({"lambdas": np.zeros((0, 3)) - 1}, "empty batch"),
        ({"n_steps": 1505}, "n_steps"),
    ],
)
def test_bad_input_raises_value_error_naming_the_argument(change, argument):
    kwargs = GOOD | change
    with pytest.raises(ValueError, match=argument):
        esojax.simulate(**kwargs)


def test_runs_on_every_local_device():
    # A sharded batch over two host devices gives the same loops as one device (subprocess,
    # since the device count is fixed at JAX start-up).
    import subprocess
    import sys

    code = (
        "import jax, numpy as np, esojax;"
        "r = esojax.simulate('m1d', np.array([-8.8255, -20.169, .25, .25, 2., 1., 1.]),"
        " esojax.bandwidth(np.linspace(5, 70, 5), order=2), [1., 0.], sigma_n=0.01, seed=3);"
        "print(jax.device_count()); np.save('/dev/stdout', r.z_hat[:, ::50].astype(np.float32))"
    )
    outs = []
    for devices in ("1", "2"):
        env = dict(__import__("os").environ, JAX_NUM_CPU_DEVICES=devices, JAX_PLATFORMS="cpu")
        proc = subprocess.run([sys.executable, "-c", code], capture_output=True, env=env, check=True)
        count, _, payload = proc.stdout.partition(b"\n")
        assert count.decode() == devices
        outs.append(payload)
    assert outs[0] == outs[1]


def test_keys_are_index_derived():
    keys = loop_keys(0, np.arange(3))
    assert jax.random.key_data(keys).shape[0] == 3


from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@given(
    plant=st.sampled_from(["m1d", "ns"]),
    unit=st.lists(st.floats(0.0, 1.0), min_size=7, max_size=7),
    lambdas=st.lists(st.floats(-200.0, -0.01), min_size=3, max_size=3),
    x0=st.lists(st.floats(-50.0, 50.0), min_size=2, max_size=2),
    sigma=st.floats(0.0, 0.5),
    k=st.floats(0.1, 30.0),
    seed=st.integers(0, 2**31 - 1),
)
@settings(max_examples=25, deadline=None)
def test_any_valid_input_gives_finite_criteria_or_flagged_divergence(
    plant, unit, lambdas, x0, sigma, k, seed
):
    p = esojax.get_plant(plant)
    lo, hi = p.param_bounds()
    params = lo + (hi - lo) * np.asarray(unit[: p.n_params])
    r = esojax.simulate(plant, params, lambdas, x0, sigma_n=sigma, seed=seed, k=k, n_steps=1000)
    c = r.criteria_array
    assert not np.isnan(c).any() and not np.isnan(r.z_hat).any()
    if r.diverged:
        assert np.isposinf(c).all()
    else:
        assert np.isfinite(c).all() and (c >= 0).all()


# ------------------------------------------------------------------- first order (docs/method.md §1)

MOTOR_SPEED_REF = RefPlant1(
    name="motor_speed",
    param_names=tuple(f"c{i}" for i in range(1, 9)),
    g_hat=100.0,
    f=lambda p, x1, t: -p["c1"] * (x1 + p["c4"]) - p["c2"] * np.tanh((x1 + p["c4"]) / 0.05),
    g=lambda p, x1, t: p["c3"] * np.ones_like(x1),
    d_star=lambda p, t: -(np.where(t >= p["c6"], p["c5"], 0.0) + p["c7"] * np.sin(2 * np.pi * p["c8"] * t)),
)
HEATER_REF = RefPlant1(
    name="heater",
    param_names=("c1", "c2", "c3", "c4", "c5"),
    g_hat=5.0,
    f=lambda p, x1, t: -p["c1"] * x1 - p["c2"] * x1 * np.abs(x1),
    g=lambda p, x1, t: p["c3"] * np.ones_like(x1),
    d_star=lambda p, t: p["c4"] * np.sin(2 * np.pi * p["c5"] * t),
)
FIRST_ORDER = {"motor_speed": (esojax.MOTOR_SPEED, MOTOR_SPEED_REF), "heater": (HEATER, HEATER_REF)}


def draw_first_order_cases(plant, n, rng):
    """n loops of a first-order family; the first at the fastest observer, the second spread."""
    lo, hi = plant.param_bounds()
    low, high = plant.design.lambda_bounds
    lambdas = rng.uniform(low, high, (n, 2))
    lambdas[0], lambdas[1] = low, (low, high)
    return rng.uniform(lo, hi, (n, plant.n_params)), lambdas, rng.uniform(*plant.x0_range, (n, 1))


def reference_run(plant, ref_plant, params, lambdas, x0, noise=None):
    d = plant.design
    named = dict(zip(plant.param_names, params.T, strict=True))
    return simulate_ref_order1(
        ref_plant, named, lambdas, x0, noise=noise, k=d.k, n_steps=d.n_steps, dt=d.dt, decimation=d.decimation
    )


@pytest.mark.pinned
@pytest.mark.parametrize("name", sorted(FIRST_ORDER))
def test_first_order_loops_match_the_float64_reference(name):
    plant, ref_plant = FIRST_ORDER[name]
    n = 8
    params, lambdas, x0 = draw_first_order_cases(plant, n, np.random.default_rng(zlib.crc32(name.encode())))
    sigma = np.linspace(0.0, plant.sigma_n_range[1], n)
    result = esojax.simulate(plant, params, lambdas, x0, sigma_n=sigma, seed=5)
    assert result.z_hat.shape == (n, plant.design.n_samples, 2)
    m = plant.design.decimation
    xi = [
        np.asarray(unit_noise(key, plant.design.n_steps, size=m), np.float64)
        for key in loop_keys(5, np.arange(n))
    ]
    ref = reference_run(plant, ref_plant, params, lambdas, x0, noise=sigma[:, None] * np.stack(xi))
    assert_matches_reference(result, ref)


def test_first_order_shapes_and_refusals():
    plant = esojax.MOTOR_SPEED
    params = {n: float(np.mean(r)) for n, r in plant.param_ranges.items()}
    r = esojax.simulate(plant, params, esojax.bandwidth([30.0, 60.0], order=1), [[2.0]], sigma_n=0.01)
    assert r.z_hat.shape == (2, 800, 2) and r.criteria_array.shape == (2, 4)
    assert np.isfinite(r.criteria_array).all() and not r.diverged.any()
    with pytest.raises(ValueError, match=r"lambdas must have shape \(\.\.\., 2\)"):
        esojax.simulate(plant, params, [-25.0] * 3, [2.0])
    with pytest.raises(ValueError, match=r"x0 must have shape \(\.\.\., 1\)"):
        esojax.simulate(plant, params, [-25.0] * 2, [2.0, 0.0])
    with pytest.raises(ValueError, match="must all be < 0"):
        esojax.simulate(plant, params, [-25.0, 1.0], [2.0])


def test_the_first_order_loop_rejects_its_disturbance():
    # The compensated loop is x1' ≈ -k x1: with a fast observer x1 decays like e^{-k t} despite
    # the load, and ẑ2 tracks the total disturbance; a slow observer tracks it worse.
    plant = HEATER
    params = {"c1": 1.0, "c2": 0.2, "c3": 3.0, "c4": 1.5, "c5": 1.0}
    _, fast = esojax.simulation.trajectory(plant, params, [-80.0, -80.0], [1.0])
    _, slow = esojax.simulation.trajectory(plant, params, [-3.0, -3.0], [1.0])
    t = np.arange(plant.design.n_steps) * plant.design.dt
    late = t > 1.0
    np.testing.assert_allclose(fast.x1[t == 0.5], np.exp(-4.0 * 0.5), atol=0.03)
    assert np.abs(fast.d - fast.d_hat)[late].max() < 0.2 * np.abs(fast.d)[late].max()
    assert np.abs(slow.d - slow.d_hat)[late].mean() > 3 * np.abs(fast.d - fast.d_hat)[late].mean()
