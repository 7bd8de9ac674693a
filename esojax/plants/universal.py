"""The universal families: broad loops of order 2 and 1 in canonical units (docs/method.md §7.2).

A loop mapped to canonical units (§7.1) has ĝ = 1, the controller gain 4, states of order 1
and the paper's design. These families draw what real loops of that kind are made of, of
either sign where physics allows, so that an estimator trained on them has seen the physics of
a loop it is handed without a model. Each system switches each term on or off as well, so that
a quiet loop with few terms is as common as one with all of them (:data:`SWITCHED_TERMS2`,
:data:`SWITCHED_TERMS1`):

- restoring and destabilising terms: a linear stiffness of either sign (a spring, an inverted
  pendulum's gravity), modulated in time (a rotating or varying load), a cubic term that
  stiffens or softens (a pendulum's sin x1 softens), an asymmetric quadratic velocity term
  (order 2); self-regulation of either sign (order 1: cooling, a leak, a runaway process);
- friction: viscous (from slightly negative damping to a time constant of 1/25 s), Coulomb
  and Stribeck, smoothed over a random velocity ε (sharp to soft), and quadratic drag; at
  order 1 about an operating point (a speed loop away from zero speed);
- an input gain unlike ĝ (0.5 to 1.8 times it, log-uniform) that varies with the state by up
  to ±40 % in x1 and ±30 % in x2 (a gearbox, a valve's characteristic, a heater's power);
- external loads: a constant one, a step and the start of a ramp at random times (a load
  engaging, a drift), and a periodic load of random amplitude, frequency (0.05 to 2 Hz, below
  and around the closed-loop bandwidth), phase and shape (sine to sawtooth: an eccentric,
  cogging, a pump);
- measurement noise up to σn = 0.05 of the state scale.

Scale parameters that span decades are drawn log-uniformly (``c1 = exp(lc) − 1``, the gain,
ε). Sources: the friction model follows Olsson et al. (1998), "Friction models and friction
compensation"; the plant classes — motors and manipulators, inverted pendulums, thermal and
level processes, with their input-gain uncertainty — Gao (2003), Han (2009) and Herbst (2013),
the ADRC papers whose loops docs/method.md §2 draws on.
"""

import math

import jax
import jax.numpy as jnp
from flax import struct

from esojax.plants.base import Plant, register

__all__ = ["UNIVERSAL1", "UNIVERSAL2", "Universal1Params", "Universal2Params"]

#: Rise time scale of a load step (canonical seconds): a load engages within about 0.1 s.
STEP_RISE = 0.02


@struct.dataclass
class LoadParams:
    """What both families share: the external load ``d*(t)``, a time-varying stiffness, friction
    and the input gain's scale and dependence on x1."""

    d0: jax.Array  # constant load
    ds: jax.Array  # step amplitude
    ts: jax.Array  # step time
    dr: jax.Array  # ramp slope
    tr: jax.Array  # ramp start
    da: jax.Array  # periodic amplitude
    fw: jax.Array  # periodic frequency, Hz
    ph: jax.Array  # periodic phase
    sh: jax.Array  # periodic shape: 0 a sine, 1 a sawtooth
    kt: jax.Array  # amplitude of the time-varying stiffness
    fk: jax.Array  # its frequency, Hz
    lc: jax.Array  # viscous friction c1 = exp(lc) - 1 (< 0: negative damping)
    fc: jax.Array  # Coulomb friction
    fs: jax.Array  # Stribeck excess of static friction
    vs: jax.Array  # Stribeck velocity
    le: jax.Array  # log of the velocity over which friction changes sign
    cd: jax.Array  # quadratic drag
    lg: jax.Array  # log of the input gain over ĝ
    gv: jax.Array  # the input gain's dependence on x1


SHARED_RANGES = {
    "d0": (-3.0, 3.0),
    "ds": (-6.0, 6.0),
    "ts": (0.0, 10.0),
    "dr": (-0.5, 0.5),
    "tr": (0.0, 10.0),
    "da": (0.0, 5.0),
    "fw": (0.05, 2.0),
    "ph": (0.0, 2.0 * math.pi),
    "sh": (0.0, 1.0),
    "kt": (-1.5, 1.5),
    "fk": (0.0, 0.5),
    "lc": (math.log(0.5), math.log(26.0)),
    "fc": (0.0, 2.0),
    "fs": (0.0, 2.0),
    "vs": (0.05, 0.5),
    "le": (math.log(0.003), math.log(0.05)),
    "cd": (0.0, 2.0),
    "lg": (math.log(0.5), math.log(1.8)),
    "gv": (-0.4, 0.4),
}


def exogenous(p, t):
    """``(d*(t), sin(2π fk t))``: the load, and the time-varying stiffness's modulation."""
    step = p.ds * jax.nn.sigmoid((t - p.ts) / STEP_RISE)
    ramp = p.dr * jnp.maximum(t - p.tr, 0.0)
    cycles = p.fw * t + p.ph / (2.0 * jnp.pi)
    saw = 2.0 * (cycles - jnp.floor(cycles + 0.5))  # in [-1, 1), rising through 0 with the sine
    periodic = p.da * ((1.0 - p.sh) * jnp.sin(2.0 * jnp.pi * cycles) + p.sh * saw)
    return p.d0 + step + ramp + periodic, jnp.sin(2.0 * jnp.pi * p.fk * t)


def friction(p, v):
    """Viscous, Coulomb, Stribeck and quadratic drag at velocity ``v``: a force against it."""
    sign = jnp.tanh(v / jnp.exp(p.le))
    stribeck = p.fs * jnp.exp(-jnp.square(v / p.vs))
    return (jnp.exp(p.lc) - 1.0) * v + (p.fc + stribeck) * sign + p.cd * v * jnp.abs(v)


def d_star(p, e):
    return e[0]


def switched(p, terms):
    """``p`` with the parameters of every term of ``terms`` (``{term: names}``) that is off
    zeroed: term T is on where ``p.s_T < p.pon``."""
    off = {}
    for term, names in terms.items():
        on = getattr(p, f"s_{term}") < p.pon
        off |= {name: jnp.where(on, getattr(p, name), 0.0) for name in names}
    return p.replace(**off)


@struct.dataclass
class Universal2Terms(LoadParams):
    """universal2's terms, every one on: what a family that switches them its own way builds on."""

    k1: jax.Array  # linear stiffness (< 0: destabilising)
    k3: jax.Array  # cubic stiffening (< 0: softening)
    q2: jax.Array  # asymmetric quadratic velocity term
    gw: jax.Array  # the input gain's dependence on x2


#: The ranges of :class:`Universal2Terms`' fields. Natural frequencies up to 4 rad/s (the
#: controller's poles) and an unstable pole up to 2 rad/s: slow and fast, stable and unstable
#: plants alike.
UNIVERSAL2_TERM_RANGES = {
    **SHARED_RANGES,
    "k1": (-4.0, 16.0),
    "k3": (-3.0, 6.0),
    "q2": (-1.0, 1.0),
    "gw": (-0.3, 0.3),
}


def force2(p: Universal2Terms, x1, x2, e):
    """universal2's f with every term of ``p`` as it is (no switches applied)."""
    stiffness = p.k1 + p.kt * e[1]
    return -stiffness * x1 - p.k3 * x1**3 + p.q2 * x2 * x2 - friction(p, x2)


def gain2(p: Universal2Terms, x1, x2, e):
    """universal2's g with every term of ``p`` as it is (no switches applied)."""
    return jnp.exp(p.lg) * (1.0 + p.gv * jnp.tanh(2.0 * x1) + p.gw * jnp.sin(2.0 * x2))


#: universal2's terms that each system switches on or off (docs/method.md §7.2), with the
#: parameters each one zeroes when off.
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
class Universal2Params(Universal2Terms):
    # As universal1's: term T is on where s_T < pon, so the number of terms on is uniform over
    # 0 … 12 (a double integrator with one load step is as common as every term at once).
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


def switched2(p: Universal2Params) -> Universal2Params:
    """``p`` with every term that is off zeroed (:data:`SWITCHED_TERMS2`)."""
    return switched(p, SWITCHED_TERMS2)


def f2(p: Universal2Params, x1, x2, e):
    return force2(switched2(p), x1, x2, e)


def g2(p: Universal2Params, x1, x2, e):
    return gain2(switched2(p), x1, x2, e)


def exogenous2(p: Universal2Params, t):
    return exogenous(switched2(p), t)


UNIVERSAL2 = register(
    Plant(
        name="universal2",
        params_type=Universal2Params,
        f=f2,
        g=g2,
        d_star=d_star,
        exogenous=exogenous2,
        g_hat=1.0,
        param_ranges={
            **UNIVERSAL2_TERM_RANGES,
            "pon": (0.0, 1.0),
            **{f"s_{term}": (0.0, 1.0) for term in SWITCHED_TERMS2},
        },
        x0_range=(-1.0, 1.0),
        sigma_n_range=(0.0, 0.05),
        order=2,
    )
)


#: universal1's terms that each system switches on or off (docs/method.md §7.2), with the
#: parameters each one zeroes when off (``lc = 0``: ``e^lc − 1 = 0``, no viscous friction).
SWITCHED_TERMS1 = {
    "viscous": ("lc",),
    "coulomb": ("fc", "fs"),
    "drag": ("cd",),
    "regulation": ("a1",),
    "varying": ("kt",),
    "constant_load": ("d0",),
    "step_load": ("ds",),
    "ramp_load": ("dr",),
    "periodic_load": ("da",),
    "gain_variation": ("gv",),
}


@struct.dataclass
class Universal1Params(LoadParams):
    a1: jax.Array  # self-regulation (< 0: a runaway process)
    v0: jax.Array  # the operating point friction acts about
    # Which terms are on: term T is on where its switch s_T < pon. With pon uniform in [0, 1] the
    # number of terms on is uniform over 0 … 10: a plain integrator or lag with a step load is
    # as common as a loop with every term at once.
    pon: jax.Array
    s_viscous: jax.Array
    s_coulomb: jax.Array
    s_drag: jax.Array
    s_regulation: jax.Array
    s_varying: jax.Array
    s_constant_load: jax.Array
    s_step_load: jax.Array
    s_ramp_load: jax.Array
    s_periodic_load: jax.Array
    s_gain_variation: jax.Array


def switched1(p: Universal1Params) -> Universal1Params:
    """``p`` with every term that is off zeroed (:data:`SWITCHED_TERMS1`)."""
    return switched(p, SWITCHED_TERMS1)


def f1(p: Universal1Params, x1, e):
    p = switched1(p)
    regulation = p.a1 + p.kt * e[1]
    return -regulation * x1 - friction(p, x1 + p.v0)


def g1(p: Universal1Params, x1, e):
    p = switched1(p)
    return jnp.exp(p.lg) * (1.0 + p.gv * jnp.tanh(2.0 * x1))


def exogenous1(p: Universal1Params, t):
    return exogenous(switched1(p), t)


UNIVERSAL1 = register(
    Plant(
        name="universal1",
        params_type=Universal1Params,
        f=f1,
        g=g1,
        d_star=d_star,
        exogenous=exogenous1,
        g_hat=1.0,
        # With friction's viscous part, time constants from 1/30 s to none, and a runaway pole
        # up to 1.5 rad/s (the controller's: 4).
        param_ranges={
            **SHARED_RANGES,
            "a1": (-1.0, 6.0),
            "v0": (-1.5, 1.5),
            "pon": (0.0, 1.0),
            **{f"s_{term}": (0.0, 1.0) for term in SWITCHED_TERMS1},
        },
        x0_range=(-1.0, 1.0),
        sigma_n_range=(0.0, 0.05),
        order=1,
    )
)
