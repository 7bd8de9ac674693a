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


#: docs/method.md §7.2's switched terms of each family and what each zeroes when off.
TERMS2 = {
    "viscous": ["lc"],
    "coulomb": ["fc", "fs"],
    "drag": ["cd"],
    "stiffness": ["k1"],
    "cubic": ["k3"],
    "varying": ["kt"],
    "quadratic": ["q2"],
    "constant_load": ["d0"],
    "step_load": ["ds"],
    "ramp_load": ["dr"],
    "periodic_load": ["da"],
    "gain_variation": ["gv", "gw"],
}
TERMS1 = {
    "viscous": ["lc"],
    "coulomb": ["fc", "fs"],
    "drag": ["cd"],
    "regulation": ["a1"],
    "varying": ["kt"],
    "constant_load": ["d0"],
    "step_load": ["ds"],
    "ramp_load": ["dr"],
    "periodic_load": ["da"],
    "gain_variation": ["gv"],
}
TERMS = {"universal1": TERMS1, "universal2": TERMS2}


def _on(p, terms):
    """The parameters with each term of ``terms`` that is off (its switch >= pon) at zero."""
    q = dict(p)
    for term, names in terms.items():
        for name in names:
            q[name] = np.where(p[f"s_{term}"] < p["pon"], p[name], 0.0)
    return q


def _f2(p, x1, x2, t):
    p = _on(p, TERMS2)
    return -_stiffness(p, "k1", t) * x1 - p["k3"] * x1**3 + p["q2"] * x2**2 - _friction(p, x2)


def _g2(p, x1, x2, t):
    p = _on(p, TERMS2)
    return np.exp(p["lg"]) * (1 + p["gv"] * np.tanh(2 * x1) + p["gw"] * np.sin(2 * x2))


UNIVERSAL2_REF = RefPlant(
    name="universal2",
    param_names=esojax.get_plant("universal2").param_names,
    g_hat=1.0,
    f=_f2,
    g=_g2,
    d_star=lambda p, t: _load(_on(p, TERMS2), t),
)
UNIVERSAL1_REF = RefPlant1(
    name="universal1",
    param_names=esojax.get_plant("universal1").param_names,
    g_hat=1.0,
    f=lambda p, x1, t: -_stiffness(_on(p, TERMS1), "a1", t) * x1 - _friction(_on(p, TERMS1), x1 + p["v0"]),
    g=lambda p, x1, t: np.exp(p["lg"]) * (1 + _on(p, TERMS1)["gv"] * np.tanh(2 * x1)),
    d_star=lambda p, t: _load(_on(p, TERMS1), t),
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


@pytest.mark.parametrize("name", ["universal1", "universal2"])
def test_the_universal_families_switch_their_terms_so_that_the_number_on_is_uniform(name):
    plant, terms = esojax.get_plant(name), TERMS[name]
    params = np.stack([s.params for s in esojax.systems.draw_systems(plant, 4000, 11)])
    p = dict(zip(plant.param_names, params.T, strict=True))
    on = np.stack([p[f"s_{term}"] < p["pon"] for term in terms], axis=1)
    counts = np.bincount(on.sum(axis=1), minlength=len(terms) + 1) / len(on)
    # Uniform over 0 … len(terms) terms on, within 4000 draws' binomial spread (under 0.5 % s.d.).
    np.testing.assert_allclose(counts, 1 / (len(terms) + 1), atol=0.02)
    # A system with every term off is a pure integrator (of its order): f = 0, g = e^lg, no load.
    plain = {k: v[0] for k, v in p.items()} | {"pon": 0.0}
    jp = plant.params_type(**{k: np.float32(v) for k, v in plain.items()})
    e = plant.exogenous(jp, 3.0)
    states = [np.linspace(-1.0, 1.0, 5)] * plant.order
    np.testing.assert_array_equal(np.asarray(plant.f(jp, *states, e)), 0.0)
    assert float(e[0]) == 0.0
    assert float(plant.g(jp, *[0.7] * plant.order, e)) == pytest.approx(np.exp(plain["lg"]))


@pytest.mark.pinned
def test_universal1_matches_the_float64_reference():
    plant = esojax.get_plant("universal1")
    params, lambdas, x0 = draw_first_order_cases(plant, 8, np.random.default_rng(zlib.crc32(b"universal1")))
    result = esojax.simulate(plant, params, lambdas, x0)
    assert_matches_reference(result, reference_run(plant, UNIVERSAL1_REF, params, lambdas, x0))
