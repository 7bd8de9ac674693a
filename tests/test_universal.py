"""The universal families (docs/method.md §7.2): well-formed, and simulated as the float64
reference transcribes them from the docs."""

import zlib

import numpy as np
import pytest

import esojax
from esojax.plants.base import check_plant
from tests import pinned
from tests.reference import RefPlant, RefPlant1, simulate_ref
from tests.test_simulation import assert_matches_reference, draw_cases, draw_first_order_cases, reference_run


def _load(p, t):
    step = p["ds"] / (1.0 + np.exp(-(t - p["ts"]) / 0.02))
    ramp = p["dr"] * np.maximum(t - p["tr"], 0.0)
    cycles = p["fw"] * t + p["ph"] / (2 * np.pi)
    saw = 2.0 * (cycles - np.floor(cycles + 0.5))
    return p["d0"] + step + ramp + p["da"] * ((1 - p["sh"]) * np.sin(2 * np.pi * cycles) + p["sh"] * saw)


def _friction(p, v):
    sign = np.tanh(v / np.exp(p["le"]))
    stribeck = p["fs"] * np.exp(-((v / p["vs"]) ** 2))
    return (np.exp(p["lc"]) - 1) * v + (p["fc"] + stribeck) * sign + p["cd"] * v * np.abs(v)


def _stiffness(p, base, t):
    return p[base] + p["kt"] * np.sin(2 * np.pi * p["fk"] * t)


def _f2(p, x1, x2, t):
    return -_stiffness(p, "k1", t) * x1 - p["k3"] * x1**3 + p["q2"] * x2**2 - _friction(p, x2)


UNIVERSAL2_REF = RefPlant(
    name="universal2",
    param_names=esojax.get_plant("universal2").param_names,
    g_hat=1.0,
    f=_f2,
    g=lambda p, x1, x2, t: np.exp(p["lg"]) * (1 + p["gv"] * np.tanh(2 * x1) + p["gw"] * np.sin(2 * x2)),
    d_star=_load,
)
UNIVERSAL1_REF = RefPlant1(
    name="universal1",
    param_names=esojax.get_plant("universal1").param_names,
    g_hat=1.0,
    f=lambda p, x1, t: -_stiffness(p, "a1", t) * x1 - _friction(p, x1 + p["v0"]),
    g=lambda p, x1, t: np.exp(p["lg"]) * (1 + p["gv"] * np.tanh(2 * x1)),
    d_star=_load,
)


@pytest.mark.parametrize("name", ["universal1", "universal2"])
def test_the_universal_families_are_canonical_and_well_formed(name):
    plant = check_plant(esojax.get_plant(name))
    assert plant.design == esojax.units.CANONICAL and plant.g_hat == 1.0
    assert plant.order == int(name[-1]) and plant.x0_range == (-1.0, 1.0)
    assert plant.sigma_n_range == (0.0, 0.05)
    # The input gain over ĝ spans 0.5 to 1.8 times, and stays positive over the state range.
    lo, hi = plant.param_bounds()
    lg = plant.param_names.index("lg")
    np.testing.assert_allclose(np.exp([lo[lg], hi[lg]]), [0.5, 1.8])
    # |tanh| and |sin| reach 1: the state can take the gain's variation to its bounds.
    variation = sum(max(abs(lo[i]), abs(hi[i])) for i, p in enumerate(plant.param_names) if p in ("gv", "gw"))
    assert 0.0 < variation < 1.0


@pytest.mark.pinned
def test_universal2_matches_the_float64_reference():
    plant = esojax.get_plant("universal2")
    params, lambdas, x0 = draw_cases(plant, 8, np.random.default_rng(zlib.crc32(b"universal2")))
    result = esojax.simulate(plant, params, lambdas, x0)
    ref = simulate_ref(UNIVERSAL2_REF, dict(zip(plant.param_names, params.T, strict=True)), lambdas, x0)
    assert_matches_reference(result, ref, rtol=pinned.FLOAT32_RTOL)


@pytest.mark.pinned
def test_universal1_matches_the_float64_reference():
    plant = esojax.get_plant("universal1")
    params, lambdas, x0 = draw_first_order_cases(plant, 8, np.random.default_rng(zlib.crc32(b"universal1")))
    result = esojax.simulate(plant, params, lambdas, x0)
    assert_matches_reference(result, reference_run(plant, UNIVERSAL1_REF, params, lambdas, x0))
