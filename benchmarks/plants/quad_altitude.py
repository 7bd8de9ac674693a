"""A multirotor's altitude loop in metres and seconds, written for benchmarks/universal.py alone
(held out: written before any estimator or family change was measured on it).

``z'' = b (1 + ρ / (1 + ((h0 + z) / 0.25)²)) cos φ(t) · u − c1 z' − c2 z'|z'| + d(t)``: z the height
error (m) about a hover setpoint h0, u the collective throttle about hover (a fraction). Thrust
per unit throttle b, raised by the ground effect ρ near the ground (even in the height, largest
at a low setpoint) and lowered as the vehicle tilts in a manoeuvre (φ(t) a roll of random size
and rate); linear and quadratic air drag; a hover-throttle mismatch (the battery sagging, a
payload), a payload dropped at a random time and turbulence of two random tones.
k = 3 rad/s: the canonical protocol at that k (13.3 s, 75 Hz records).
"""

import jax
import jax.numpy as jnp
from flax import struct

from esojax import LoopUnits, Plant

G_HAT = 20.0  # nominal thrust per unit throttle, m/s²


@struct.dataclass
class QuadAltitudeParams:
    b: jax.Array  # thrust per unit throttle, m/s²
    rho: jax.Array  # ground-effect gain at the ground
    h0: jax.Array  # setpoint height, m
    phi: jax.Array  # roll amplitude in the manoeuvre, rad
    wphi: jax.Array  # its rate, rad/s
    c1: jax.Array  # linear drag, 1/s
    c2: jax.Array  # quadratic drag, 1/m
    d0: jax.Array  # hover mismatch, m/s²
    dp: jax.Array  # payload drop, m/s²
    tp: jax.Array  # its time, s
    a1: jax.Array  # turbulence amplitudes, m/s²
    w1: jax.Array  # and frequencies, rad/s
    a2: jax.Array
    w2: jax.Array


def f(p, x1, x2, t):
    return -p.c1 * x2 - p.c2 * x2 * jnp.abs(x2)


def g(p, x1, x2, t):
    ground = 1.0 + p.rho / (1.0 + jnp.square((p.h0 + x1) / 0.25))
    return p.b * ground * jnp.cos(p.phi * jnp.sin(p.wphi * t))


def d_star(p, t):
    gusts = p.a1 * jnp.sin(p.w1 * t) + p.a2 * jnp.sin(p.w2 * t + 1.0)
    return p.d0 + jnp.where(t >= p.tp, p.dp, 0.0) + gusts


QUAD_ALTITUDE = Plant(
    name="quad_altitude",
    params_type=QuadAltitudeParams,
    f=f,
    g=g,
    d_star=d_star,
    g_hat=G_HAT,
    param_ranges={
        "b": (12.0, 30.0),
        "rho": (0.0, 0.5),
        "h0": (0.6, 3.0),
        "phi": (0.0, 0.5),
        "wphi": (0.2, 2.0),
        "c1": (0.0, 1.0),
        "c2": (0.0, 0.5),
        "d0": (-2.0, 2.0),
        "dp": (0.0, 3.0),
        "tp": (1.0, 12.0),
        "a1": (0.0, 1.5),
        "w1": (0.5, 6.0),
        "a2": (0.0, 1.0),
        "w2": (6.0, 20.0),
    },
    x0_range=(-0.5, 0.5),
    sigma_n_range=(0.0, 0.02),
    design=LoopUnits(order=2, k=3.0, g_hat=G_HAT, x_scale=0.5).design(),
)
