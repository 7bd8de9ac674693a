"""MOTOR_SPEED: the speed loop of a current-controlled DC motor, a first-order family (docs/method.md §2.4).

The mechanical equation of a DC motor whose current loop is fast against its speed loop, the
textbook plant of first-order ADRC (Herbst 2013, §3; Gao 2003): with ω the shaft speed, u the
current command and every torque divided by the inertia J,

    ω' = K_t/J · u − (b/J) ω − (τ_c/J) tanh(ω / ε) − τ_L(t)/J

viscous friction c1, Coulomb friction c2 (smoothed over ε = 0.05 rad/s: a model the RK4 step
can follow, Olsson et al. 1998), torque constant c3 = K_t/J, uncertain ±50 % around the ESO's
ĝ = 100. The loop regulates the speed error x1 = ω − ω_ref to zero at an operating speed
ω_ref = c4 (around zero speed the Coulomb term switches sign, far from it it is a constant
load). The load torque is a step of c5 at time c6 (a tool engaging) plus a periodic load of
amplitude c7 at c8 Hz (an eccentric or cogging load). x0 is the initial speed error (a set-point
step). Its own time scale: 1 ms steps, 4 s experiments, ẑ at 200 Hz, a controller pole at
−k = −10 rad/s and λ in [−200, −5].
"""

import jax
import jax.numpy as jnp
from flax import struct

from esojax.design import Design
from esojax.plants.base import Plant, register

__all__ = ["MOTOR_SPEED", "MotorSpeedParams"]

#: Speed over which the Coulomb term changes sign, rad/s.
COULOMB_SMOOTHING = 0.05


@struct.dataclass
class MotorSpeedParams:
    c1: jax.Array  # viscous friction b/J, 1/s
    c2: jax.Array  # Coulomb friction τ_c/J, rad/s²
    c3: jax.Array  # torque constant K_t/J, rad/s² per A
    c4: jax.Array  # operating speed ω_ref, rad/s
    c5: jax.Array  # load step τ_L/J, rad/s²
    c6: jax.Array  # its time, s
    c7: jax.Array  # periodic load amplitude, rad/s²
    c8: jax.Array  # its frequency, Hz


def f(p: MotorSpeedParams, x1, e):
    speed = x1 + p.c4
    return -p.c1 * speed - p.c2 * jnp.tanh(speed / COULOMB_SMOOTHING)


def g(p: MotorSpeedParams, x1, e):
    return p.c3


def d_star(p: MotorSpeedParams, e):
    return e


def exogenous(p: MotorSpeedParams, t):
    """``d*(t) = −τ_L(t)/J``, the only time-dependent term."""
    return -(jnp.where(t >= p.c6, p.c5, 0.0) + p.c7 * jnp.sin(2.0 * jnp.pi * p.c8 * t))


MOTOR_SPEED = register(
    Plant(
        name="motor_speed",
        params_type=MotorSpeedParams,
        f=f,
        g=g,
        d_star=d_star,
        exogenous=exogenous,
        g_hat=100.0,
        param_ranges={
            "c1": (0.5, 5.0),
            "c2": (0.0, 20.0),
            "c3": (50.0, 150.0),
            "c4": (-20.0, 20.0),
            "c5": (-50.0, 50.0),
            "c6": (1.0, 3.0),
            "c7": (0.0, 20.0),
            "c8": (0.5, 5.0),
        },
        x0_range=(-10.0, 10.0),
        sigma_n_range=(0.0, 0.2),
        design=Design(
            horizon=4.0, record_rate=200.0, basic_omega0=50.0, k=10.0, lambda_bounds=(-200.0, -5.0)
        ),
        order=1,
    )
)
