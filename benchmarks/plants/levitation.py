"""A magnetic levitation rig, written for benchmarks/universal.py alone (no estimator saw it).

A steel ball held under an electromagnet, about its operating gap, in millimetres and seconds,
the coil current u in amperes: ``x1'' = p1 x1 + p2 x1³ − p3 x2 + p4 (1 + p5 tanh(x1 / 2)) u + d(t)``.
Open-loop unstable (the magnet's pull grows as the gap closes: a pole at +20 to +35 rad/s),
an input gain that depends on the gap, air drag, and a payload dropped onto the ball at a
random time plus the mismatch of the gravity compensation. A fast loop: k = 80 rad/s, so
its own design runs 50 µs steps over 0.5 s (the canonical protocol at that k).
"""

import jax
import jax.numpy as jnp
from flax import struct

from esojax import Design, Plant


@struct.dataclass
class LevitationParams:
    p1: jax.Array  # magnetic stiffness, 1/s² (destabilising)
    p2: jax.Array  # its growth with the gap, 1/(s² mm²)
    p3: jax.Array  # air drag, 1/s
    p4: jax.Array  # force per ampere, mm/s² per A
    p5: jax.Array  # its dependence on the gap
    p6: jax.Array  # gravity compensation mismatch, mm/s²
    p7: jax.Array  # payload, mm/s²
    p8: jax.Array  # its time, s


def f(p, x1, x2, t):
    return p.p1 * x1 + p.p2 * x1**3 - p.p3 * x2


def g(p, x1, x2, t):
    return p.p4 * (1.0 + p.p5 * jnp.tanh(x1 / 2.0))


def d_star(p, t):
    return p.p6 + jnp.where(t >= p.p8, p.p7, 0.0)


LEVITATION = Plant(
    name="levitation",
    params_type=LevitationParams,
    f=f,
    g=g,
    d_star=d_star,
    g_hat=5000.0,
    param_ranges={
        "p1": (400.0, 1200.0),
        "p2": (0.0, 100.0),
        "p3": (0.0, 20.0),
        "p4": (3000.0, 8000.0),
        "p5": (-0.3, 0.3),
        "p6": (-1000.0, 1000.0),
        "p7": (-3000.0, 3000.0),
        "p8": (0.05, 0.4),
    },
    x0_range=(-2.0, 2.0),
    sigma_n_range=(0.0, 0.05),
    design=Design(
        dt=5e-5, horizon=0.5, record_rate=2000.0, basic_omega0=500.0, k=80.0, lambda_bounds=(-1600.0, -20.0)
    ),
)
