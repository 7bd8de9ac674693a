"""M1D: a DC-motor driven one-degree-of-freedom manipulator, docs/method.md §2.2.

``f = b1 x2``, ``g = b2`` (``b2 = -K_I/(JR)``) and a piecewise external
disturbance: nothing, a step, a sawtooth and a sine, 2.5 s each.
"""

import math

import jax
import jax.numpy as jnp
from flax import struct

from esojax.normalisation import CriteriaNormaliser
from esojax.plants.base import Plant, register

__all__ = ["M1D", "M1DParams"]


@struct.dataclass
class M1DParams:
    b1: jax.Array
    b2: jax.Array
    b3: jax.Array
    b4: jax.Array
    b5: jax.Array
    b6: jax.Array
    b7: jax.Array


def sawtooth(cycles):
    """Rising sawtooth of ``cycles`` periods: range [-1, 1), -1 at 0 (scipy's convention)."""
    return 2.0 * (cycles - jnp.floor(cycles)) - 1.0


def f(p: M1DParams, x1, x2, e):
    return p.b1 * x2


def g(p: M1DParams, x1, x2, e):
    return p.b2


def d_star(p: M1DParams, e):
    return e


def exogenous(p: M1DParams, t):
    """``d*(t)``, the only time-dependent term."""
    # saw(2π b5 (t-5)) is b5 (t-5) periods: no 2π round trip through the angle.
    saw = p.b3 + p.b4 * sawtooth(p.b5 * (t - 5.0))
    sine = p.b3 + p.b6 * jnp.sin(2.0 * jnp.pi * p.b7 * (t - 7.5))
    load = jnp.where(t < 2.5, 0.0, jnp.where(t < 5.0, p.b3, jnp.where(t < 7.5, saw, sine)))
    return p.b2 * load


M1D = register(
    Plant(
        name="m1d",
        params_type=M1DParams,
        f=f,
        g=g,
        d_star=d_star,
        exogenous=exogenous,
        g_hat=-20.0,
        param_ranges={
            "b1": (-20.0, -4.0),
            "b2": (-30.0, -10.0),
            "b3": (0.0, 0.5),
            "b4": (0.0, 0.5),
            "b5": (0.0, 2.0),
            "b6": (0.0, 0.5),
            "b7": (0.0, 2.0),
        },
        x0_range=(-math.pi, math.pi),
        sigma_n_range=(0.0, 0.02),
        # The paper's normaliser (docs/method.md §3.4): IAE/8, IAC/10, IACD/4000, IADEE/100.
        criteria_normaliser=CriteriaNormaliser.linear(8.0, 10.0, 4000.0, 100.0),
    )
)
