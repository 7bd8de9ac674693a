"""A first-order user plant, written as a user would: a heated block about its working temperature.

``x1' = -c1 x1 - c2 x1|x1| + c3 u + c4 sin(2π c5 t)``: Newtonian cooling, a radiation-like
quadratic loss, a heater gain the ESO knows to ±60 %, and a periodic heat load. On a 2 s
horizon of its own (the fit and CLI tests use it: cheap to simulate).
"""

import jax
import jax.numpy as jnp
from flax import struct

from esojax import Design, Plant


@struct.dataclass
class HeaterParams:
    c1: jax.Array
    c2: jax.Array
    c3: jax.Array
    c4: jax.Array
    c5: jax.Array


HEATER = Plant(
    name="heater",
    params_type=HeaterParams,
    f=lambda p, x1, t: -p.c1 * x1 - p.c2 * x1 * jnp.abs(x1),
    g=lambda p, x1, t: p.c3,
    d_star=lambda p, t: p.c4 * jnp.sin(2.0 * jnp.pi * p.c5 * t),
    g_hat=5.0,
    param_ranges={"c1": (0.1, 2.0), "c2": (0.0, 0.5), "c3": (2.0, 8.0), "c4": (0.0, 2.0), "c5": (0.2, 2.0)},
    x0_range=(-1.0, 1.0),
    sigma_n_range=(0.0, 0.01),
    design=Design(horizon=2.0),
    order=1,
)
