"""Plant files with the mistakes users make: each must be refused by name, before any work."""

import dataclasses

import jax.numpy as jnp

from benchmarks.plants.pendulum import PENDULUM

#: f returns two values per loop.
WRONG_SHAPE = dataclasses.replace(PENDULUM, name="wrong_shape", f=lambda p, x1, x2, t: jnp.stack([x1, x2]))
#: f is NaN wherever x1 < 0 (a log of a signed angle).
NAN_F = dataclasses.replace(PENDULUM, name="nan_f", f=lambda p, x1, x2, t: jnp.log(x1) - p.c2 * x2)
#: Not a Plant at all.
NOT_A_PLANT = {"name": "pendulum"}

#: The short pendulum's family under another design (3 s): estimators fitted on 2 s do not fit it.
from benchmarks.plants.pendulum import PENDULUM_SHORT  # noqa: E402
from esojax import Design  # noqa: E402

ANOTHER_DESIGN = dataclasses.replace(PENDULUM_SHORT, design=Design(horizon=3.0))
