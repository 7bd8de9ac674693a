"""The integral performance criteria (docs/method.md §1.5), in one table, and the cost built on them."""

from collections.abc import Mapping
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from numpy.typing import ArrayLike

from esojax import checks

__all__ = ["CRITERIA", "N_CRITERIA", "cost", "finite_cost", "relative_error", "weight_vector", "weighted_sum"]


class Step(NamedTuple):
    """The signals of one step q of a loop that the criteria integrate (scalars, or matching
    arrays): the output ``x1``, the applied input ``u`` and the one before ``u_prev``, the total
    disturbance ``d`` and its estimate ``d_hat``, the step ``dt``."""

    x1: jax.Array
    u: jax.Array
    u_prev: jax.Array
    d: jax.Array
    d_hat: jax.Array
    dt: float


#: The one table of the criteria (docs/method.md §1.5): each by its term at step q, summed over
#: the steps (rectangle rule). Its order is that of every criteria array ``(..., N_CRITERIA)``.
TERMS = {
    "IAE": lambda q: jnp.abs(q.x1) * q.dt,
    "IAC": lambda q: jnp.abs(q.u) * q.dt,
    # A total variation, without dt; u_prev = u at q = 0 gives no jump there.
    "IACD": lambda q: jnp.abs(q.u - q.u_prev),
    "IADEE": lambda q: jnp.abs(q.d - q.d_hat) * q.dt,
}
#: The criteria's names, in the order of :data:`TERMS`.
CRITERIA = tuple(TERMS)
#: Their count: the last axis of every criteria array, the estimator's outputs.
N_CRITERIA = len(CRITERIA)


class Accumulators(NamedTuple):
    """Running sums of one loop, ``sums``: one per criterion, in :data:`CRITERIA` order."""

    sums: tuple

    @classmethod
    def zeros_like(cls, x) -> "Accumulators":
        zero = jnp.zeros_like(x)
        return cls((zero,) * N_CRITERIA)

    def add(self, x1, u, u_prev, d, d_hat, dt) -> "Accumulators":
        """Add step q's term of each criterion (:data:`TERMS`)."""
        q = Step(x1, u, u_prev, d, d_hat, dt)
        return Accumulators(
            tuple(total + term(q) for total, term in zip(self.sums, TERMS.values(), strict=True))
        )

    def stack(self) -> jax.Array:
        """``(N_CRITERIA,)`` in :data:`CRITERIA` order."""
        return jnp.stack(self.sums)


def as_dict(stacked) -> dict[str, np.ndarray]:
    """``(..., N_CRITERIA)`` -> ``{name: (...)}``."""
    return {name: stacked[..., i] for i, name in enumerate(CRITERIA)}


def weight_vector(weights: Mapping[str, float]) -> np.ndarray:
    """``{criterion: α}`` (missing ones are 0) -> ``α (N_CRITERIA,)``.

    Raises:
      ValueError: naming ``weights`` for an unknown criterion, a negative or
        non-finite weight, or all weights zero.
    """
    weights = checks.criterion_numbers("weights", weights, CRITERIA)
    alpha = np.array([weights.get(name, 0.0) for name in CRITERIA])
    if np.any(alpha < 0):
        raise ValueError(f"weights must be non-negative, got {weights}")
    if not np.any(alpha > 0):
        raise ValueError("weights: at least one weight must be positive")
    return alpha


def cost(criteria: Mapping[str, ArrayLike] | ArrayLike, weights: Mapping[str, float]) -> jax.Array:
    """``J = Σ α_i · criterion_i`` for criteria ``(..., N_CRITERIA)`` or ``{name: (...)}``."""
    alpha = weight_vector(weights)
    if isinstance(criteria, Mapping):
        criteria = jnp.stack([jnp.asarray(criteria[n]) for n in CRITERIA], axis=-1)
    return weighted_sum(jnp.asarray(criteria), alpha, jnp)


def weighted_sum(criteria, alpha, xp=np):
    """``Σ α_i · criteria[..., i]``; an unweighted criterion counts 0 even where it is ``inf``
    (0 · inf would be NaN for a diverged loop). ``xp``: ``numpy`` or ``jax.numpy``."""
    return (xp.where(alpha > 0, criteria, 0.0) * alpha).sum(axis=-1)


def finite_cost(criteria: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """``Σ α_i · criteria[..., i]`` (:func:`weighted_sum`), ``inf`` where any criterion is not
    finite: a diverged loop costs ``inf`` whatever the weights.

    Summed column by column in the criteria's order, the same bits as :func:`weighted_sum`'s
    sum over the last axis, without its ``(..., C)`` temporaries: the replay of a tuning on a
    calibration's ``(S, M, C)`` predictions (docs/method.md §8.1) is this sum."""
    criteria = np.asarray(criteria)
    total = np.zeros(criteria.shape[:-1], np.result_type(criteria, alpha, np.float32))
    finite = np.ones(criteria.shape[:-1], bool)
    for column, weight in zip(np.moveaxis(criteria, -1, 0), np.asarray(alpha), strict=True):
        finite &= np.isfinite(column)
        if weight > 0:
            total = total + column * weight
    return np.where(finite, total, np.inf)


def relative_error(pred, true, xp=np):
    """``|pred - true| / |true|``, elementwise: what a MAPE averages (training's validation and
    ``esojax evaluate`` both). ``xp``: ``numpy`` or ``jax.numpy``."""
    return xp.abs(pred - true) / xp.abs(true)
