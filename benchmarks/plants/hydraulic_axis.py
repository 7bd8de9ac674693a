"""A valve-controlled hydraulic cylinder's position loop in millimetres and seconds, written for
benchmarks/universal.py alone (held out: written before any estimator or family change was
measured on it).

``x'' = b √(1 − r(x)) (1 + a_p sin(ω_p t)) · u − c x' − F(x') − k_s x − k_c max(x − x_c, 0) + d(t)``:
x the rod's position error (mm), u the servo valve's command (a fraction of its stroke). The
valve's flow gain b falls with the load pressure, √(1 − r) with r the share of the supply
pressure the contact force takes (Merritt's orifice law); the pump's ripple modulates it above
the loop's bandwidth. Oil and seal friction: viscous, and Coulomb with a Stribeck peak smoothed
over a small velocity. A return spring, and a one-sided contact: the tool meets the workpiece at
x_c and the force grows with the press-in. A constant load (the tool's weight) and a step when a
second tool engages.
k = 10 rad/s: the canonical protocol at that k (4 s, 250 Hz records).
"""

import jax
import jax.numpy as jnp
from flax import struct

from esojax import LoopUnits, Plant

G_HAT = 400.0  # nominal acceleration per unit valve command, mm/s²


@struct.dataclass
class HydraulicAxisParams:
    b: jax.Array  # flow gain at no load, mm/s² per unit command
    ap: jax.Array  # pump ripple's depth
    wp: jax.Array  # and frequency, rad/s
    c: jax.Array  # viscous friction, 1/s
    fc: jax.Array  # Coulomb seal friction, mm/s²
    fs: jax.Array  # Stribeck excess, mm/s²
    vs: jax.Array  # Stribeck velocity, mm/s
    eps: jax.Array  # velocity over which friction changes sign, mm/s
    ks: jax.Array  # return spring, 1/s²
    kc: jax.Array  # contact stiffness, 1/s²
    xc: jax.Array  # where the tool meets the workpiece, mm
    d0: jax.Array  # constant load, mm/s²
    ds: jax.Array  # second tool's load step, mm/s²
    ts: jax.Array  # and its time, s


def contact(p, x1):
    return p.kc * jnp.maximum(x1 - p.xc, 0.0)


def f(p, x1, x2, t):
    stribeck = p.fs * jnp.exp(-jnp.square(x2 / p.vs))
    seal = (p.fc + stribeck) * jnp.tanh(x2 / p.eps)
    return -p.c * x2 - seal - p.ks * x1 - contact(p, x1)


def g(p, x1, x2, t):
    load_share = jnp.clip(contact(p, x1) / p.b, 0.0, 0.8)
    return p.b * jnp.sqrt(1.0 - load_share) * (1.0 + p.ap * jnp.sin(p.wp * t))


def d_star(p, t):
    return p.d0 + jnp.where(t >= p.ts, p.ds, 0.0)


HYDRAULIC_AXIS = Plant(
    name="hydraulic_axis",
    params_type=HydraulicAxisParams,
    f=f,
    g=g,
    d_star=d_star,
    g_hat=G_HAT,
    param_ranges={
        "b": (250.0, 700.0),
        "ap": (0.0, 0.1),
        "wp": (40.0, 120.0),
        "c": (0.0, 8.0),
        "fc": (0.0, 40.0),
        "fs": (0.0, 30.0),
        "vs": (2.0, 10.0),
        "eps": (0.2, 2.0),
        "ks": (0.0, 20.0),
        "kc": (0.0, 60.0),
        "xc": (-2.0, 6.0),
        "d0": (-30.0, 30.0),
        "ds": (-40.0, 40.0),
        "ts": (0.4, 3.6),
    },
    x0_range=(-5.0, 5.0),
    sigma_n_range=(0.0, 0.05),
    design=LoopUnits(order=2, k=10.0, g_hat=G_HAT, x_scale=5.0).design(),
)
