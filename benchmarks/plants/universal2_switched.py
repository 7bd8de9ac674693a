"""universal2 with its terms switched on and off as universal1's are (docs/method.md §7.2).

The same loops as ``esojax.plants.universal.UNIVERSAL2``, plus an on-share ``pon`` and one switch
per term: viscous, Coulomb and Stribeck friction, drag, the linear and the cubic stiffness, the
stiffness's time variation, the quadratic velocity term, the constant, step, ramp and periodic
loads and the gain's state variation; a term is on where its switch is below ``pon``, so the
number of terms on is uniform over 0 … 12. The experiment of experiments/universal/switched/:
whether universal1's recipe closes universal2's zero-shot gap.
"""

import jax
from flax import struct

from esojax import Plant
from esojax.plants.universal import UNIVERSAL2, Universal2Params, d_star, exogenous, f2, g2, switched

SWITCHED_TERMS2 = {
    "viscous": ("lc",),
    "coulomb": ("fc", "fs"),
    "drag": ("cd",),
    "stiffness": ("k1",),
    "cubic": ("k3",),
    "varying": ("kt",),
    "quadratic": ("q2",),
    "constant_load": ("d0",),
    "step_load": ("ds",),
    "ramp_load": ("dr",),
    "periodic_load": ("da",),
    "gain_variation": ("gv", "gw"),
}


@struct.dataclass
class Universal2SwitchedParams(Universal2Params):
    pon: jax.Array
    s_viscous: jax.Array
    s_coulomb: jax.Array
    s_drag: jax.Array
    s_stiffness: jax.Array
    s_cubic: jax.Array
    s_varying: jax.Array
    s_quadratic: jax.Array
    s_constant_load: jax.Array
    s_step_load: jax.Array
    s_ramp_load: jax.Array
    s_periodic_load: jax.Array
    s_gain_variation: jax.Array


def switched2(p):
    return switched(p, SWITCHED_TERMS2)


UNIVERSAL2_SWITCHED = Plant(
    name="universal2_switched",
    params_type=Universal2SwitchedParams,
    f=lambda p, x1, x2, e: f2(switched2(p), x1, x2, e),
    g=lambda p, x1, x2, e: g2(switched2(p), x1, x2, e),
    d_star=d_star,
    exogenous=lambda p, t: exogenous(switched2(p), t),
    g_hat=1.0,
    param_ranges={
        **UNIVERSAL2.param_ranges,
        "pon": (0.0, 1.0),
        **{f"s_{term}": (0.0, 1.0) for term in SWITCHED_TERMS2},
    },
    x0_range=UNIVERSAL2.x0_range,
    sigma_n_range=UNIVERSAL2.sigma_n_range,
    order=2,
    design=UNIVERSAL2.design,
)
