"""universal2 with two more kinds of term (experiments/universal/broad/; not what ships).

Session 20 found the held-out ship_heading outside universal2 in kind, not in range: it has a
damping that grows with the cube of the velocity (Norrbin's hull) and an input gain that varies
with the rate evenly (a rudder losing authority in a turn), and universal2 draws neither. This
family draws both broadly, as terms of their own switched on and off like the others
(docs/method.md §7.2), at sizes unrelated to the ship's:

- cubic damping ``−c3 x2³``, c3 ∈ [0, 1.5] (stabilising only: a negative cubic damping escapes
  in finite time): quadratic drag's smooth cousin, viscous couplings, hulls;
- a gain even in the rate, ``1 + gr tanh(x2²)``, gr ∈ [−0.5, 0.5]: authority lost or gained at
  speed (rudders, propellers, back-EMF-limited drives).

Every other range is universal2's, so universal2's weights fine-tune on it.
"""

import dataclasses

import jax
import jax.numpy as jnp
from flax import struct

from esojax.plants.universal import (
    SWITCHED_TERMS2,
    UNIVERSAL2,
    Universal2Params,
    exogenous,
    force2,
    gain2,
    switched,
)

BROAD_TERMS = {**SWITCHED_TERMS2, "cubic_damping": ("c3",), "rate_gain": ("gr",)}


@struct.dataclass
class Universal2BroadParams(Universal2Params):
    c3: jax.Array  # cubic damping
    gr: jax.Array  # the input gain's even dependence on x2
    s_cubic_damping: jax.Array
    s_rate_gain: jax.Array


def f(p, x1, x2, e):
    p = switched(p, BROAD_TERMS)
    return force2(p, x1, x2, e) - p.c3 * x2**3


def g(p, x1, x2, e):
    p = switched(p, BROAD_TERMS)
    return gain2(p, x1, x2, e) * (1.0 + p.gr * jnp.tanh(x2 * x2))


def exogenous_broad(p, t):
    return exogenous(switched(p, BROAD_TERMS), t)


UNIVERSAL2_BROAD = dataclasses.replace(
    UNIVERSAL2,
    name="universal2_broad",
    params_type=Universal2BroadParams,
    f=f,
    g=g,
    exogenous=exogenous_broad,
    param_ranges={
        **UNIVERSAL2.param_ranges,
        "c3": (0.0, 1.5),
        "gr": (-0.5, 0.5),
        "s_cubic_damping": (0.0, 1.0),
        "s_rate_gain": (0.0, 1.0),
    },
)

#: The same family under universal2's name, for fine-tuning universal2's weights on it: `esojax
#: train` keeps an ``init``'s criteria normaliser only for a family of its name (another would
#: take the data's and shift every output of the start), and the estimator it writes then loads
#: as universal2's (``esojax.load_estimator("universal2", path)``).
AS_UNIVERSAL2 = dataclasses.replace(UNIVERSAL2_BROAD, name="universal2")
