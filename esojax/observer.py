"""The linear extended state observer (ESO): pole placement and exact discretisation.

Continuous ESO of a plant of order n (docs/method.md §1.2):  ``ż = H z + b u + l y``,
``H = A - l cᵀ`` with ``A`` the (n+1)-chain of integrators and ``c = e1``; ``b = ĝ e_n``
(``[0, ĝ, 0]`` at order 2, ``[ĝ, 0]`` at order 1). Inputs ``(u, y)`` are held over each sample
period. Functions take the n + 1 eigenvalues or gains on the last axis, 3 or 2.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np

from esojax import checks
from esojax.plants.base import ORDERS

__all__ = ["bandwidth", "eso_increment", "gains_of", "h_matrix", "observer_gains", "zoh_integral"]

Array = jax.Array


def observer_gains(lambdas: Array) -> Array:
    """Gains ``l (..., n+1)`` (float64 NumPy) placing the eigenvalues of ``H`` at ``lambdas (..., n+1)``.

    The gains are the coefficients of ``det(sI - H) = Π (s - λi)``: for n + 1 = 3,
    ``l1 = -(λ1+λ2+λ3)``, ``l2 = λ1λ2 + λ1λ3 + λ2λ3``, ``l3 = -λ1λ2λ3``
    (``s³ + l1 s² + l2 s + l3``); for n + 1 = 2, ``l1 = -(λ1+λ2)``, ``l2 = λ1λ2``.

    Raises:
      ValueError: naming ``lambdas``, unless it is a non-empty ``(..., 3)`` or ``(..., 2)`` array
        of finite, strictly negative values (a stable observer).
    """

    return _gains(checks.hurwitz_lambdas(lambdas, size=None), np)  # float64, whatever JAX's precision


def gains_of(lambdas: Array) -> Array:
    """:func:`observer_gains` without the checks, for traced values inside jitted code."""
    return _gains(jnp.asarray(lambdas), jnp)


def _gains(lambdas, xp):
    if lambdas.shape[-1] == 2:
        l1, l2 = lambdas[..., 0], lambdas[..., 1]
        return xp.stack([-(l1 + l2), l1 * l2], axis=-1)
    l1, l2, l3 = lambdas[..., 0], lambdas[..., 1], lambdas[..., 2]
    return xp.stack([-(l1 + l2 + l3), l1 * l2 + l1 * l3 + l2 * l3, -(l1 * l2 * l3)], axis=-1)


def bandwidth(omega0: Array, order: int) -> Array:
    """Bandwidth parametrisation: ``omega0 (...)`` -> ``lambdas (..., order + 1) = -omega0``, for a
    plant of ``order`` n (``plant.order``).

    Raises:
      ValueError: naming ``omega0``, unless it is a non-empty array of finite values > 0, or
        ``order`` unless it is 1 or 2.
    """

    if order not in ORDERS:
        raise ValueError(f"order must be one of {ORDERS} (the plant's), got {order!r}")
    omega0 = checks.finite_array("omega0", omega0)
    if omega0.size == 0:
        raise ValueError(f"omega0 is empty: shape {omega0.shape}")
    if np.any(omega0 <= 0):
        bad = omega0[omega0 <= 0].ravel()[:3].tolist()
        raise ValueError(f"omega0 must be > 0 (the observer's bandwidth, rad/s), got {bad}")
    return jnp.repeat(-jnp.asarray(omega0)[..., None], order + 1, axis=-1)


def h_matrix(gains: Array) -> Array:
    """``H = A - l cᵀ`` for gains ``(..., n+1)`` -> ``(..., n+1, n+1)``: row i is
    ``[-l_i, e_{i+1}]``."""
    gains = jnp.asarray(gains)
    size = gains.shape[-1]
    zero, one = jnp.zeros_like(gains[..., 0]), jnp.ones_like(gains[..., 0])
    rows = [
        jnp.stack([-gains[..., i]] + [one if j == i + 1 else zero for j in range(1, size)], -1)
        for i in range(size)
    ]
    return jnp.stack(rows, axis=-2)


PHI1_TERMS = 18  # ‖H̃ dt‖∞ < 0.75 at the default design (docs/method.md §1.4): tail < 1e-17
#: The largest ``dt · max|λ|`` the series of :data:`PHI1_TERMS` terms is sized for, in one step.
ZOH_REACH = 0.08


def zoh_squarings(reach: float) -> int:
    """Doublings :func:`zoh_integral` needs for ``reach = dt · max|λ|``: the series runs on
    ``dt / 2^s`` with ``dt · max|λ| / 2^s ≤`` :data:`ZOH_REACH`; 0 up to the default design's reach."""
    return max(0, math.ceil(math.log2(reach / ZOH_REACH * (1 - 1e-12))))


def zoh_integral(lambdas: Array, dt: float, squarings: int = 0) -> Array:
    """``Ψ = ∫₀^dt exp(H s) ds`` for one observer, ``lambdas (n+1,)`` -> ``(n+1, n+1)``.

    With inputs held over the step the exact ZOH update is
    ``z_{k+1} = exp(H dt) z_k + Ψ (b u_k + l y_k)``, and since
    ``exp(H dt) = I + Ψ H`` it equals ``z_k + Ψ ż(t_k)``: an increment, which
    float32 represents without the cancellation between ``Φ z`` and ``Γy y``
    that costs a plain ``Φ, Γ`` update several percent at high gains.

    ``H`` spans six decades at high gains (``l3 = 5.12e5`` for λ = -80), so it is
    balanced first with ``T = diag(1, 1/ω, 1/ω², …)``, ``ω`` a power of two near
    ``|Π λi|^(1/(n+1))`` (exact to apply and undo). Then ``‖H̃ dt‖ < 0.75`` and
    ``Ψ̃ = dt φ1(H̃ dt)``, ``φ1(A) = Σ Aⁿ/(n+1)!``, converges to working precision in
    :data:`PHI1_TERMS` Horner steps. (``jax.scipy.linalg.expm`` would do, but its
    LAPACK solve deadlocks XLA's CPU runtime when several host devices run it at once.)

    A design with a larger ``dt · |λ|`` passes ``squarings = s > 0``: the series runs on
    ``h = dt / 2^s`` and is doubled ``s`` times, ``Ψ(2h) = (I + E(h)) Ψ(h)``, ``E(2h) = E(h)²``
    with ``E(h) = exp(H h) = I + Ψ(h) H``.
    """
    gains = gains_of(lambdas)
    size = gains.shape[-1]
    omega = jnp.exp2(jnp.round(jnp.log2(gains[-1]) / float(size)))
    scale = jnp.stack([jnp.ones_like(omega), 1.0 / omega] + [1.0 / omega**i for i in range(2, size)])  # T
    a = h_matrix(gains) * scale[:, None] / scale[None, :] * dt  # H̃ dt
    if squarings:
        a = a / 2**squarings
    eye = jnp.eye(size, dtype=a.dtype)
    phi1 = eye
    for n in range(PHI1_TERMS, 0, -1):
        phi1 = eye + (a @ phi1) / (n + 1)
    if not squarings:
        return (phi1 * dt) * scale[None, :] / scale[:, None]
    # In the balanced coordinates: Ψ̃(h) = h φ1(H̃ h), Ẽ(h) = I + Ψ̃(h) H̃.
    h = dt / 2**squarings
    psi = phi1 * h
    h_tilde = a / h
    for _ in range(squarings):
        e = eye + psi @ h_tilde
        psi = psi + e @ psi
    return psi * scale[None, :] / scale[:, None]


def eso_increment(psi: Array, gains: Array, g_hat: float, z: tuple, u: Array, y: Array) -> tuple:
    """``Δz = Ψ ż = Ψ (A z + b u + l (y - z1))`` for one observer of n + 1 states.

    Args:
      psi: ``(n+1, n+1)`` from :func:`zoh_integral`.
      gains: ``(n+1,)`` observer gains.
      z: tuple ``(z1, …, z_{n+1})`` of scalars; ``u``, ``y``: scalars.
    Returns:
      ``(Δz1, …, Δz_{n+1})``.
    """
    size = len(z)
    innovation = y - z[0]
    # ż_i = z_{i+1} (+ ĝ u in the row of the last plant state) + l_i (y - z1); ż_{n+1} = l_{n+1} (y - z1)
    w = [z[i + 1] + g_hat * u if i == size - 2 else z[i + 1] for i in range(size - 1)]
    w = [wi + gains[i] * innovation for i, wi in enumerate(w)] + [gains[size - 1] * innovation]
    out = []
    for i in range(size):
        acc = psi[i, 0] * w[0]
        for j in range(1, size):
            acc = acc + psi[i, j] * w[j]
        out.append(acc)
    return tuple(out)
