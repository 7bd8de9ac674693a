"""A ship's heading loop in degrees and seconds, written for benchmarks/universal.py alone (held
out: written before any estimator or family change was measured on it).

Nomoto's second-order model with Norrbin's nonlinear manoeuvring term (Fossen, "Handbook of
Marine Craft Hydrodynamics and Motion Control", 2011, §7.2):
``ψ'' = −(n1 ψ' + n3 ψ'³)/T + (K/T) δ + d(t)``, ψ the heading error (°), δ the rudder (°).
n1 may be negative: a directionally unstable hull, whose cubic term n3 > 0 still stabilises
large turn rates. The rudder's effectiveness K/T falls with the speed through the water, which
itself drops as the ship turns hard (by up to 40 %: a gain that depends on ψ', even in it).
Waves give a yaw moment at their encounter period (5 to 15 s, above the loop's bandwidth), a
wind gust steps in at a random time, and a current gives a constant moment. A slow loop:
k = 0.4 rad/s, so its design runs the canonical protocol at that k (100 s, 10 Hz).

First written with the cubic term's sign tied to n1's (``−(1/T)(ψ' + n3 ψ'³)``), which made
an unstable hull's cubic destabilising too: 8 of 100 systems then diverged under every grid
observer, and the benchmark had no ideal choice for them. Mended before any estimator's regret
on the family was looked at.
"""

import jax
import jax.numpy as jnp
from flax import struct

from esojax import LoopUnits, Plant

G_HAT = 0.02  # nominal K/T, °/s² per ° of rudder


@struct.dataclass
class ShipHeadingParams:
    s1: jax.Array  # n1/T, 1/s (< 0: unstable hull)
    s2: jax.Array  # n3/T, s/°²
    s3: jax.Array  # rudder effectiveness K/T, °/s² per °
    s4: jax.Array  # its loss in a hard turn
    s5: jax.Array  # wave yaw moment amplitude, °/s²
    s6: jax.Array  # wave encounter frequency, rad/s
    s7: jax.Array  # wave phase
    s8: jax.Array  # current moment, °/s²
    s9: jax.Array  # gust moment, °/s²
    s10: jax.Array  # gust time, s


def f(p, x1, x2, t):
    return -p.s1 * x2 - p.s2 * x2**3


def g(p, x1, x2, t):
    return p.s3 * (1.0 - p.s4 * jnp.square(jnp.tanh(x2 / 3.0)))


def d_star(p, t):
    waves = p.s5 * jnp.sin(p.s6 * t + p.s7)
    return waves + p.s8 + jnp.where(t >= p.s10, p.s9, 0.0)


SHIP_HEADING = Plant(
    name="ship_heading",
    params_type=ShipHeadingParams,
    f=f,
    g=g,
    d_star=d_star,
    g_hat=G_HAT,
    param_ranges={
        "s1": (-0.02, 0.2),
        "s2": (0.0, 0.01),
        "s3": (0.012, 0.035),
        "s4": (0.0, 0.4),
        "s5": (0.0, 0.8),
        "s6": (0.4, 1.25),
        "s7": (0.0, 6.283),
        "s8": (-0.5, 0.5),
        "s9": (-1.0, 1.0),
        "s10": (10.0, 90.0),
    },
    x0_range=(-20.0, 20.0),
    sigma_n_range=(0.0, 0.5),
    design=LoopUnits(order=2, k=0.4, g_hat=G_HAT, x_scale=20.0).design(),
)
