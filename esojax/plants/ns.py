"""NS: the nonlinear benchmark system of the paper (Xue & Huang), docs/method.md §2.1.

``f = sin(a1 t) x1 + x2²``, ``g = a4 + a5 sin(a6 x2)``, ``d* = a2 cos(a3 t)``.
The paper's table prints ``g_hat = -1``; with ``g > 0`` over the whole range that
violates its own Assumption 5 and the loop diverges, so docs/method.md §2.1 fixes ``g_hat = +1``.
"""

import jax
import jax.numpy as jnp
from flax import struct

from esojax.normalisation import CriteriaNormaliser, CriterionMap
from esojax.plants.base import Plant, register

__all__ = ["NS", "NSParams"]


@struct.dataclass
class NSParams:
    a1: jax.Array
    a2: jax.Array
    a3: jax.Array
    a4: jax.Array
    a5: jax.Array
    a6: jax.Array


def exogenous(p: NSParams, t):
    """The time-only signals: ``(sin(a1 t), d*(t) = a2 cos(a3 t))``."""
    return jnp.sin(p.a1 * t), p.a2 * jnp.cos(p.a3 * t)


def f(p: NSParams, x1, x2, e):
    return e[0] * x1 + x2 * x2


def g(p: NSParams, x1, x2, e):
    return p.a4 + p.a5 * jnp.sin(p.a6 * x2)


def d_star(p: NSParams, e):
    return e[1]


NS = register(
    Plant(
        name="ns",
        params_type=NSParams,
        f=f,
        g=g,
        d_star=d_star,
        exogenous=exogenous,
        g_hat=1.0,
        param_ranges={
            "a1": (0.0, 2.0),
            "a2": (0.0, 1.0),
            "a3": (0.0, 2.0),
            "a4": (0.5, 1.5),
            "a5": (0.0, 0.3),
            "a6": (0.0, 2.0),
        },
        x0_range=(-1.0, 1.0),
        sigma_n_range=(0.0, 0.01),
        # The paper's normaliser (docs/method.md §3.4): IAE/3.7, IAC/80, (log(IACD - 4) - 3)/8, IADEE/50;
        # noise-free runs can have IACD near or below 4, hence the log map's floor.
        criteria_normaliser=CriteriaNormaliser(
            (
                CriterionMap(scale=3.7),
                CriterionMap(scale=80.0),
                CriterionMap(log=True, offset=4.0, shift=3.0, scale=8.0),
                CriterionMap(scale=50.0),
            )
        ),
    )
)
