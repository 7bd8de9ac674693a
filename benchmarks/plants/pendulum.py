"""A held-out family, written as a user would: one file (plus tests/conf/plant/pendulum.yaml).

A damped pendulum driven through a gearbox, with a periodic load torque (smooth, since
a step load would switch at different samples in float32 and float64):
``x2' = -c1 sin(x1) - c2 x2 + c3 u + c4 sin(2π c5 t)``.
"""

import dataclasses

import jax
import jax.numpy as jnp
from flax import struct

from esojax import Design
from esojax.plants import Plant


@struct.dataclass
class PendulumParams:
    c1: jax.Array
    c2: jax.Array
    c3: jax.Array
    c4: jax.Array
    c5: jax.Array


PENDULUM = Plant(
    name="pendulum",
    params_type=PendulumParams,
    f=lambda p, x1, x2, t: -p.c1 * jnp.sin(x1) - p.c2 * x2,
    g=lambda p, x1, x2, t: p.c3,
    d_star=lambda p, t: p.c4 * jnp.sin(2.0 * jnp.pi * p.c5 * t),
    g_hat=5.0,
    param_ranges={
        "c1": (1.0, 10.0),
        "c2": (0.0, 1.0),
        "c3": (3.0, 8.0),
        "c4": (0.0, 2.0),
        "c5": (0.1, 1.0),
    },
    x0_range=(-1.0, 1.0),
    sigma_n_range=(0.0, 0.01),
)

#: The same family on a 2 s horizon: a design of its own, and five times cheaper to simulate
#: (the fit and CLI tests use it).
PENDULUM_SHORT = dataclasses.replace(PENDULUM, name="pendulum_short", design=Design(horizon=2.0))
