"""A benchmark family of other physics: a geared arm with friction and an angle-dependent input gain.

``x2' = -a1 sin(x1) - a2 x2 - a3 tanh(x2 / 0.05) + a4 (1 + a5 cos x1) u + d*(t)``: gravity, viscous
and (smoothed) Coulomb friction, a motor constant that varies with the arm's angle (the lever
arm of a linkage), and a load step of size a6 at time a7 (a payload picked up). The ESO's
nominal gain ĝ = 4 sits inside the range of the true gain, a4 (1 + a5 cos x1) ∈ [1.4, 7.8],
so g / ĝ stays in (0, 3) as the paper's Assumption 5 asks.
"""

import jax
import jax.numpy as jnp
from flax import struct

from esojax import Plant


@struct.dataclass
class FrictionArmParams:
    a1: jax.Array  # gravity, 1/s²
    a2: jax.Array  # viscous friction, 1/s
    a3: jax.Array  # Coulomb friction, rad/s²
    a4: jax.Array  # input gain
    a5: jax.Array  # its variation with the angle
    a6: jax.Array  # load step, rad/s²
    a7: jax.Array  # its time, s


def f(p, x1, x2, t):
    return -p.a1 * jnp.sin(x1) - p.a2 * x2 - p.a3 * jnp.tanh(x2 / 0.05)


def g(p, x1, x2, t):
    return p.a4 * (1.0 + p.a5 * jnp.cos(x1))


def d_star(p, t):
    return jnp.where(t >= p.a7, p.a6, 0.0)


FRICTION_ARM = Plant(
    name="friction_arm",
    params_type=FrictionArmParams,
    f=f,
    g=g,
    d_star=d_star,
    g_hat=4.0,
    param_ranges={
        "a1": (2.0, 12.0),
        "a2": (0.1, 2.0),
        "a3": (0.0, 1.5),
        "a4": (2.0, 6.0),
        "a5": (-0.3, 0.3),
        "a6": (-2.0, 2.0),
        "a7": (2.0, 6.0),
    },
    x0_range=(-1.0, 1.0),
    sigma_n_range=(0.0, 0.01),
)
