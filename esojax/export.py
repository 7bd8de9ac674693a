"""The tuned observer outside esojax (docs/method.md §5.4): the discrete ESO and the controller
at a rig's sample period, as ``observer.json`` and as the C99 header ``observer.h``.

The rig runs, every ``dt``, the update of docs/method.md §1.4 in the form a controller in C
evaluates directly::

    u_q       = -(K · ẑ_q) / ĝ                     (before any actuator limit)
    ẑ_{q+1}   = Φ ẑ_q + Γu u_q + Γy y_q

with ``[Φ Γu Γy]`` the exact zero-order-hold discretisation of the ESO at that ``dt`` (inputs
held over the step), computed in float64 whatever JAX's precision, and ``K = [k², 2k, 1]`` at
order 2, ``[k, 1]`` at order 1 (:func:`esojax.controller.control`). ``u`` is the input the
observer must be fed: on a rig whose actuator limits it, the applied one.
"""

from __future__ import annotations

import json
import os
from importlib import metadata
from pathlib import Path

import jax
import numpy as np
from numpy.typing import ArrayLike

from esojax import checks
from esojax.controller import feedback_gains
from esojax.io import atomic_write, require_writable_dir
from esojax.observer import h_matrix, observer_gains, zoh_integral, zoh_squarings

__all__ = ["FILES", "c_header", "discrete_observer", "write"]

#: What :func:`write` puts in the directory.
FILES = ("observer.json", "observer.h")


def sample_period(dt, name: str = "dt") -> float:
    """``dt`` as a float, refused unless it is one finite number > 0.

    Raises:
      ValueError: naming ``name``, for anything else (0, a negative number, NaN, inf, a string,
        ``None``, a bool).
    """
    try:
        period = checks.real_number(name, dt)
    except ValueError:
        period = None
    if period is None or not period > 0:
        raise ValueError(
            f"{name} must be a positive finite number (the rig's sample period, in the loop's time "
            f"unit), got {dt!r}"
        )
    return period


def discrete_observer(lambdas: ArrayLike, g_hat: float, k: float, dt: float) -> dict:
    """The observer and controller of one tuned loop at sample period ``dt``, in float64.

    Args:
      lambdas: ``(n + 1,)`` observer eigenvalues, each < 0 (n = 1 or 2, the plant's order).
      g_hat: the loop's nominal input gain ĝ, non-zero; k: its controller gain, > 0.
      dt: the rig's sample period, > 0 (in the time unit the eigenvalues are per).

    Returns:
      ``observer.json``'s record: ``order`` n, ``dt``, ``g_hat``, ``k``, ``lambdas (n + 1,)``,
      ``l (n + 1,)`` (the gains), ``Phi (n + 1, n + 1)``, ``Gamma_u (n + 1,)``, ``Gamma_y (n + 1,)``
      and ``K (n + 1,)``, as plain floats and lists of floats.

    Raises:
      ValueError: naming the argument, for λ ≥ 0 or not of shape (3,) or (2,), ĝ = 0, k ≤ 0, a
        ``dt`` that is not a positive finite number, or one longer than the fastest eigenvalue's
        time constant (``max |λ| · dt > 1``).
    """
    lam = checks.hurwitz_lambdas(lambdas, size=None)
    if lam.ndim != 1:
        raise ValueError(f"lambdas must be one observer's (n + 1,) eigenvalues, got shape {lam.shape}")
    g_hat = checks.real_number("g_hat", g_hat)
    if g_hat == 0:
        raise ValueError("g_hat must be non-zero (the loop's nominal input gain)")
    k = float(checks.positive("k", checks.real_number("k", k)))
    dt = sample_period(dt)
    fastest = float(np.max(-lam))
    if fastest * dt > 1:
        # Past one time constant per step the rig's sampled loop no longer follows the observer
        # the estimator judged: the discrete update is exact, but of a loop sampled too slowly.
        raise ValueError(
            f"dt = {dt:g} is too long for this observer: its fastest eigenvalue {-fastest:g} gives "
            f"|λ|·dt = {fastest * dt:.3g} > 1; a rig must sample at dt <= {1 / fastest:.4g}"
        )
    order = lam.size - 1
    gains = np.asarray(observer_gains(lam), np.float64)
    # The simulator's own Ψ = ∫₀^dt exp(H s) ds, in float64 even in a float32 process: the rig's
    # update should be exact to its own arithmetic, not to esojax's default precision.
    with jax.enable_x64(True):
        psi = np.asarray(zoh_integral(lam, dt, zoh_squarings(dt * float(np.max(-lam)))), np.float64)
        h = np.asarray(h_matrix(gains), np.float64)
    # exp(H dt) = I + Ψ H (docs/method.md §1.4); b = ĝ e_n is column n of Ψ times ĝ.
    phi = np.eye(order + 1) + psi @ h
    gamma_u = psi[:, order - 1] * g_hat
    gamma_y = psi @ gains
    return {
        "order": int(order),
        "dt": dt,
        "g_hat": g_hat,
        "k": k,
        "lambdas": lam.tolist(),
        "l": gains.tolist(),
        "Phi": phi.tolist(),
        "Gamma_u": gamma_u.tolist(),
        "Gamma_y": gamma_y.tolist(),
        "K": [*map(float, feedback_gains(k, order)), 1.0],
    }


def _c(x: float) -> str:
    # repr is the shortest decimal that reads back as the same double (C's strtod rounds to
    # nearest as Python does), so the header holds exactly the JSON's numbers.
    return repr(float(x))


def _c_vector(values) -> str:
    return "{" + ", ".join(map(_c, values)) + "}"


def c_header(observer: dict) -> str:
    """The C99 header of :func:`discrete_observer`'s record ``observer``: its numbers (round-trip
    exact), ``ESOJAX_ORDER``, ``esojax_step`` and ``esojax_control``.

    Header-only: the functions are ``static inline`` and the tables ``static const``, so the header
    may be included by several files of one program.
    """
    n = observer["order"]
    size = n + 1
    try:
        version = metadata.version("esojax")
    except metadata.PackageNotFoundError:  # a source tree that was never installed
        version = "(not installed)"
    lambdas = ", ".join(map(_c, observer["lambdas"]))
    phi_rows = ",\n    ".join(_c_vector(row) for row in observer["Phi"])
    start, start_y = ("[x1(0), x2(0), 0]", "[y_0, 0, 0]") if n == 2 else ("[x1(0), 0]", "[y_0, 0]")
    return f"""\
/* observer.h: a tuned extended state observer (ESO) and its ADRC controller, exported by
 * esojax {version} (docs/method.md §5.4). C99, header-only, no dependencies.
 *
 * Order {n} plant; observer eigenvalues {lambdas};
 * sample period ESOJAX_DT. Every sample q, in this order:
 *
 *   y = the measured output x1 (sampled at the start of the period)
 *   u = esojax_control(z_hat);         u_q = -(K . z_hat_q) / g_hat
 *   apply u to the actuator (held until the next sample); if the actuator limits it,
 *   u = the value actually applied;    the observer must see what was applied
 *   esojax_step(z_hat, u, y);          z_hat_{{q+1}} = Phi z_hat_q + Gamma_u u_q + Gamma_y y_q
 *
 * Start with z_hat = {start} (or {start_y} where the state is not known).
 * The update is the exact zero-order-hold discretisation of the ESO at ESOJAX_DT: it is right
 * for that period only; export again (esojax tune ... export=DIR export_dt=...) for another.
 */
#ifndef ESOJAX_OBSERVER_H
#define ESOJAX_OBSERVER_H

#define ESOJAX_ORDER {n}
#define ESOJAX_STATES {size} /* the length of z_hat: ESOJAX_ORDER + 1 */
#define ESOJAX_DT ({_c(observer["dt"])})
#define ESOJAX_G_HAT ({_c(observer["g_hat"])})
#define ESOJAX_K ({_c(observer["k"])})

static const double esojax_phi[ESOJAX_STATES][ESOJAX_STATES] = {{
    {phi_rows}}};
static const double esojax_gamma_u[ESOJAX_STATES] = {_c_vector(observer["Gamma_u"])};
static const double esojax_gamma_y[ESOJAX_STATES] = {_c_vector(observer["Gamma_y"])};
static const double esojax_gain[ESOJAX_STATES] = {_c_vector(observer["K"])}; /* K */

/* z_hat <- Phi z_hat + Gamma_u u + Gamma_y y, in place; u the input applied over the period
 * that starts now, y the output measured at its start. */
static inline void esojax_step(double *z_hat, double u, double y)
{{
    double next[ESOJAX_STATES];
    for (int i = 0; i < ESOJAX_STATES; i++) {{
        double acc = 0.0;
        for (int j = 0; j < ESOJAX_STATES; j++)
            acc += esojax_phi[i][j] * z_hat[j];
        next[i] = acc + esojax_gamma_u[i] * u + esojax_gamma_y[i] * y;
    }}
    for (int i = 0; i < ESOJAX_STATES; i++)
        z_hat[i] = next[i];
}}

/* The control u = -(K . z_hat) / g_hat, before any actuator limit. */
static inline double esojax_control(const double *z_hat)
{{
    double acc = 0.0;
    for (int i = 0; i < ESOJAX_STATES; i++)
        acc -= esojax_gain[i] * z_hat[i];
    return acc / ESOJAX_G_HAT;
}}

#endif /* ESOJAX_OBSERVER_H */
"""


def write(directory: str | os.PathLike, observer: dict) -> tuple[Path, Path]:
    """Write ``observer.json`` and ``observer.h`` of the record ``observer`` into ``directory``
    (made if missing), each atomically. Returns their paths."""
    directory = require_writable_dir(directory, "directory")
    json_path, header_path = (directory / name for name in FILES)
    text = json.dumps(observer, indent=2) + "\n"  # json writes floats by repr: round-trip exact
    atomic_write(json_path, lambda f: f.write(text.encode()))
    header = c_header(observer)
    atomic_write(header_path, lambda f: f.write(header.encode()))
    return json_path, header_path
