"""A plant family of your own, first order: a heated block (README, "First order").

``x1' = -c1 x1 - c2 x1|x1| + c3 u + c4 sin(2π c5 t)``, x1 the temperature error about the set
point: Newtonian cooling, a radiation-like quadratic loss, a heater gain the ESO knows only as
ĝ = 5 (to ±60 %), and a periodic heat load. ``order=1``: ``f`` and ``g`` take ``(p, x1, t)``, the
observer has two states (docs/method.md §1.2). From the repository root it is
``plant=examples.my_heater:HEATER``; copied into your own directory, ``plant=my_heater:HEATER``.
"""

import jax
import jax.numpy as jnp
from flax import struct

from esojax import Plant


@struct.dataclass
class HeaterParams:
    c1: jax.Array  # cooling
    c2: jax.Array  # quadratic loss
    c3: jax.Array  # heater gain
    c4: jax.Array  # periodic load, amplitude
    c5: jax.Array  # its frequency, Hz


HEATER = Plant(
    name="my_heater",
    params_type=HeaterParams,
    f=lambda p, x1, t: -p.c1 * x1 - p.c2 * x1 * jnp.abs(x1),
    g=lambda p, x1, t: p.c3,
    d_star=lambda p, t: p.c4 * jnp.sin(2.0 * jnp.pi * p.c5 * t),
    g_hat=5.0,
    param_ranges={"c1": (0.1, 2.0), "c2": (0.0, 0.5), "c3": (2.0, 8.0), "c4": (0.0, 2.0), "c5": (0.2, 2.0)},
    x0_range=(-1.0, 1.0),
    sigma_n_range=(0.0, 0.01),
    order=1,
)
