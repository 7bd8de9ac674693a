"""A conveyor belt's speed loop, written for benchmarks/universal.py alone (no estimator saw it).

The belt speed error x1 in rpm about an operating speed c2, the drive command u in percent,
seconds: ``x1' = −c1 v − c3 tanh(v / 5) − c4 v|v| + c5 u + d(t)``, ``v = x1 + c2``: viscous
and Coulomb friction of the rollers and the air drag of the load at the belt's actual speed,
a drive gain known to ±60 %, and material dropped onto the belt at a random time plus a
periodic load from an eccentric roller. A slow loop: k = 2 /s, so its own design runs 2 ms
steps over 20 s (the canonical protocol at that k).
"""

import jax
import jax.numpy as jnp
from flax import struct

from esojax import Design, Plant


@struct.dataclass
class ConveyorParams:
    c1: jax.Array  # viscous friction, 1/s
    c2: jax.Array  # operating speed, rpm
    c3: jax.Array  # Coulomb friction, rpm/s
    c4: jax.Array  # drag, 1/(rpm s)
    c5: jax.Array  # drive gain, rpm/s per %
    c6: jax.Array  # material load, rpm/s
    c7: jax.Array  # its time, s
    c8: jax.Array  # eccentric load amplitude, rpm/s
    c9: jax.Array  # its frequency, Hz


def f(p, x1, e):
    v = x1 + p.c2
    return -p.c1 * v - p.c3 * jnp.tanh(v / 5.0) - p.c4 * v * jnp.abs(v)


def g(p, x1, e):
    return p.c5


def d_star(p, e):
    return e


def exogenous(p, t):
    return -jnp.where(t >= p.c7, p.c6, 0.0) + p.c8 * jnp.sin(2.0 * jnp.pi * p.c9 * t)


CONVEYOR = Plant(
    name="conveyor",
    params_type=ConveyorParams,
    f=f,
    g=g,
    d_star=d_star,
    exogenous=exogenous,
    g_hat=50.0,
    param_ranges={
        "c1": (0.2, 2.0),
        "c2": (-100.0, 100.0),
        "c3": (0.0, 60.0),
        "c4": (0.0, 0.005),
        "c5": (20.0, 80.0),
        "c6": (0.0, 40.0),
        "c7": (2.0, 15.0),
        "c8": (0.0, 20.0),
        "c9": (0.02, 0.5),
    },
    x0_range=(-100.0, 100.0),
    sigma_n_range=(0.0, 2.0),
    design=Design(
        dt=2e-3, horizon=20.0, record_rate=50.0, basic_omega0=12.5, k=2.0, lambda_bounds=(-40.0, -0.5)
    ),
    order=1,
)
