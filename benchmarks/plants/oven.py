"""A first-order benchmark family of a quiet loop, written by a user in °C and minutes: an oven.

``x1' = −c1 x1 + c2 u − c3 · [t > c4]``: the temperature error x1 (°C) of a lag of time constant
1/c1 (2 to 20 min), heated with gain c2 (°C/min per % of heater power, ±60 % around ĝ = 0.05)
and loaded by one heat loss c3 (°C/min) when the door opens at c4 min. No friction, no periodic
load, no drift: the most common kind of process loop, and the one a broad family of loops with
every term at once never draws. Its design is the canonical protocol at k = 1/min in units of
2 °C (40 min experiments, 1 000 samples of ẑ), as an engineer with no model would run it. First
written for a new-user trial of ``esojax tune plant=universal``; kept as a zero-shot benchmark.
"""

import jax
import jax.numpy as jnp
from flax import struct

from esojax import LoopUnits, Plant

G_HAT = 0.05


@struct.dataclass
class OvenParams:
    c1: jax.Array  # 1 / time constant, 1/min
    c2: jax.Array  # heater gain, °C/min per %
    c3: jax.Array  # door-open heat loss, °C/min
    c4: jax.Array  # when the door opens, min


def f(p, x1, e):
    return -p.c1 * x1


def g(p, x1, e):
    return p.c2


def d_star(p, e):
    return e


def exogenous(p, t):
    return -p.c3 * jnp.where(t > p.c4, 1.0, 0.0)


OVEN = Plant(
    name="oven",
    params_type=OvenParams,
    f=f,
    g=g,
    d_star=d_star,
    exogenous=exogenous,
    g_hat=G_HAT,
    param_ranges={"c1": (0.05, 0.5), "c2": (0.03, 0.08), "c3": (0.0, 0.5), "c4": (5.0, 35.0)},
    x0_range=(-2.0, 2.0),
    sigma_n_range=(0.0, 0.05),
    order=1,
    design=LoopUnits(order=1, k=1.0, g_hat=G_HAT, x_scale=2.0).design(),
)
