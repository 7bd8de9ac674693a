"""A plant family of your own, second order: a one-link arm (README, "Your own plant family").

``x2' = -a1 sin(x1) - a2 x2 + a3 u + 0.5 sin(2t)``: gravity, viscous friction, an input gain the
ESO knows only as ĝ = 4, and a periodic load. From the repository root it is
``plant=examples.my_arm:ARM``; copied into your own directory as ``my_arm.py``, ``plant=my_arm:ARM``.
"""

import jax
import jax.numpy as jnp
from flax import struct

from esojax import Design, Plant


@struct.dataclass
class ArmParams:
    a1: jax.Array  # gravity
    a2: jax.Array  # viscous friction
    a3: jax.Array  # input gain


ARM = Plant(
    name="arm",
    params_type=ArmParams,
    f=lambda p, x1, x2, t: -p.a1 * jnp.sin(x1) - p.a2 * x2,
    g=lambda p, x1, x2, t: p.a3,
    d_star=lambda p, t: 0.5 * jnp.sin(2.0 * t),
    g_hat=4.0,
    param_ranges={"a1": (2.0, 12.0), "a2": (0.1, 2.0), "a3": (2.0, 6.0)},
    x0_range=(-1.0, 1.0),
    sigma_n_range=(0.0, 0.01),
    # The paper's design; a family on another time scale gives its own, e.g.
    # Design(dt=5e-4, horizon=5.0, lambda_bounds=(-200.0, -5.0)) (docs/method.md §6.1).
    design=Design(),
)
