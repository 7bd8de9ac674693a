"""Property: any one corrupted argument of the public API raises ValueError naming it.

See docs/commands.md, "Bad input".
"""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import esojax
from tests.test_simulation import M1D_REFERENCE_CASE


def _valid():
    return {
        "lambdas": np.array([-30.0, -25.0, -20.0]),
        "x0": np.array([0.5, -0.5]),
        "x_test0": np.array([-0.5, 0.5]),
        "sigma_n": np.array(0.01),
        "z_hat_test": np.zeros((1000, 3)),
    }


@st.composite
def corruption(draw, names):
    """``(name, bad value)``: one argument with a NaN/inf entry, a wrong shape or out of range."""
    name = draw(st.sampled_from(names))
    value = _valid()[name].copy()
    # σn broadcasts over a batch, so no shape of it is wrong as such.
    kinds = {"lambdas": ["non-finite", "shape", "unstable"], "sigma_n": ["non-finite", "negative"]}.get(
        name, ["non-finite", "shape"]
    )
    kind = draw(st.sampled_from(kinds))
    flat = value.reshape(-1)
    i = draw(st.integers(0, flat.size - 1))
    if kind == "non-finite":
        flat[i] = draw(st.sampled_from([np.nan, np.inf, -np.inf]))
    elif kind == "unstable":
        flat[i] = draw(st.floats(0.0, 1e6))
    elif kind == "negative":
        flat[i] = -draw(st.floats(1e-9, 1e3))
    else:
        value = np.append(value, 0.0) if value.ndim == 1 else value[: draw(st.integers(0, 999))]
    return name, value


# tiny_run is session-scoped: reusing it across examples is what is wanted.
SETTINGS = settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


@given(corruption(["lambdas", "x0", "sigma_n"]))
@SETTINGS
def test_simulate(bad):
    name, value = bad
    args = {k: v for k, v in _valid().items() if k in ("lambdas", "x0", "sigma_n")} | {name: value}
    with pytest.raises(ValueError, match=name):
        esojax.simulate("m1d", M1D_REFERENCE_CASE, **args, n_steps=1000)


@given(corruption(["z_hat_test", "lambdas", "sigma_n", "x_test0", "x0"]))
@SETTINGS
def test_predict(tiny_run, bad):
    name, value = bad
    with pytest.raises(ValueError, match=name):
        tiny_run[1].predict(**(_valid() | {name: value}))


@given(corruption(["z_hat_test", "sigma_n", "x_test0", "x0"]))
@SETTINGS
def test_tune(tiny_run, bad):
    name, value = bad
    args = {k: v for k, v in _valid().items() if k != "lambdas"} | {name: value}
    with pytest.raises(ValueError, match=name):
        esojax.tune(tiny_run[1], **args, weights={"IAE": 1.0})


@pytest.mark.parametrize(
    "call",
    [
        lambda est: est.predict(np.zeros((1000, 3)), np.zeros((0, 3)), 0.01, [0, 0], [0, 0]),
        lambda est: esojax.tune(
            est, np.zeros((1000, 3)), [0, 0], [0, 0], {"IAE": 1.0}, sigma_n=0.01, grid=[]
        ),
        lambda est: esojax.simulate("m1d", M1D_REFERENCE_CASE, np.zeros((0, 3)), [0, 0], sigma_n=0.01),
    ],
)
def test_empty_batches_are_rejected(tiny_run, call):
    with pytest.raises(ValueError, match="empty"):
        call(tiny_run[1])
