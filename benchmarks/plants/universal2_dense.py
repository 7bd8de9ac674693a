"""universal2 drawn densely where its shipped estimator fails zero-shot (experiments/universal/dense/).

universal2's loops as they were drawn before it switched its terms (docs/method.md §7.2), with each
friction term (viscous, Coulomb, Stribeck, drag), the static stiffness (k1, k3) and its time
variation truly off in a share of the systems, and the quadratic velocity term q2 in [−2, 2]:
undamped, marginally stable loops such as NS, which uniform draws of universal2 almost never
make. An experiment's family, for the question whether such data closes universal2's zero-shot
gap; it shares universal2's design, so universal2's weights fine-tune on it.
"""

import jax
import jax.numpy as jnp
from flax import struct

from esojax import Plant
from esojax.plants.universal import (
    UNIVERSAL2,
    UNIVERSAL2_TERM_RANGES,
    Universal2Terms,
    d_star,
    exogenous,
    force2,
    gain2,
)

#: Each switch is drawn uniformly from [0, 1]; its terms are off below this share.
OFF_SHARE = 0.35


@struct.dataclass
class Universal2DenseParams(Universal2Terms):
    on_viscous: jax.Array
    on_coulomb: jax.Array
    on_stribeck: jax.Array
    on_drag: jax.Array
    on_stiffness: jax.Array
    on_varying: jax.Array


def _switched(p: Universal2DenseParams) -> Universal2DenseParams:
    def on(switch, value):
        return jnp.where(switch > OFF_SHARE, value, 0.0)

    return p.replace(
        lc=on(p.on_viscous, p.lc),  # exp(0) - 1 = 0: no viscous friction
        fc=on(p.on_coulomb, p.fc),
        fs=on(p.on_stribeck, p.fs),
        cd=on(p.on_drag, p.cd),
        k1=on(p.on_stiffness, p.k1),
        k3=on(p.on_stiffness, p.k3),
        kt=on(p.on_varying, p.kt),
    )


def f(p, x1, x2, e):
    return force2(_switched(p), x1, x2, e)


def exogenous_switched(p, t):
    return exogenous(_switched(p), t)


UNIVERSAL2_DENSE = Plant(
    name="universal2_dense",
    params_type=Universal2DenseParams,
    f=f,
    g=gain2,
    d_star=d_star,
    exogenous=exogenous_switched,
    g_hat=1.0,
    param_ranges={
        **UNIVERSAL2_TERM_RANGES,
        "q2": (-2.0, 2.0),
        **{
            name: (0.0, 1.0)
            for name in ("on_viscous", "on_coulomb", "on_stribeck", "on_drag", "on_stiffness", "on_varying")
        },
    },
    x0_range=UNIVERSAL2.x0_range,
    sigma_n_range=UNIVERSAL2.sigma_n_range,
    order=2,
    design=UNIVERSAL2.design,
)
