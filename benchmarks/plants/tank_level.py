"""A first-order benchmark family on a slow time scale: the level of a tank with free outflow.

``h' = q_in/A − (a √(2 g0)/A) √h``: the inflow u (per unit of the tank's cross-section A) against
a Torricelli outflow, c1 = a √(2 g0) / A; the loop regulates the level error x1 = h − c3 about
the working level c3 (so the outflow's nonlinearity, √h, is felt as the level moves). The input
gain c2 = 1/A is uncertain ±50 % around ĝ = 1; a feed step c4 at time c5 (an upstream valve) and
a slow feed oscillation of c6 at c7 Hz (a pump cycle) load the loop. Its own time scale: 20 ms
steps, 100 s experiments, ẑ at 10 Hz, a controller pole at −0.2 rad/s and λ in [−4, −0.1].
"""

import jax
import jax.numpy as jnp
from flax import struct

from esojax import Design, Plant


@struct.dataclass
class TankLevelParams:
    c1: jax.Array  # outflow coefficient, √m / s
    c2: jax.Array  # 1 / cross-section, 1/m²
    c3: jax.Array  # working level, m
    c4: jax.Array  # feed step, m/s
    c5: jax.Array  # its time, s
    c6: jax.Array  # feed oscillation, m/s
    c7: jax.Array  # its frequency, Hz


def f(p, x1, e):
    return -p.c1 * jnp.sqrt(jnp.maximum(p.c3 + x1, 0.0))


def g(p, x1, e):
    return p.c2


def d_star(p, e):
    return e


def exogenous(p, t):
    return jnp.where(t >= p.c5, p.c4, 0.0) + p.c6 * jnp.sin(2.0 * jnp.pi * p.c7 * t)


TANK_LEVEL = Plant(
    name="tank_level",
    params_type=TankLevelParams,
    f=f,
    g=g,
    d_star=d_star,
    exogenous=exogenous,
    g_hat=1.0,
    param_ranges={
        "c1": (0.02, 0.1),
        "c2": (0.5, 1.5),
        "c3": (0.5, 2.0),
        "c4": (-0.05, 0.05),
        "c5": (20.0, 60.0),
        "c6": (0.0, 0.02),
        "c7": (0.01, 0.1),
    },
    x0_range=(-0.3, 0.3),
    sigma_n_range=(0.0, 0.01),
    design=Design(
        dt=0.02, horizon=100.0, record_rate=10.0, basic_omega0=1.0, k=0.2, lambda_bounds=(-4.0, -0.1)
    ),
    order=1,
)
