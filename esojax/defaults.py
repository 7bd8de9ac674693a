"""Fixed eigenvalues for a loop that runs no experiment (docs/method.md §7.4).

Over many systems of the universal family of an order (§7.2), every candidate of the canonical
grid was simulated once (one noise realisation per system, shared by its candidates); the
criteria ship as a table (``esojax/pretrained/defaults/universal{n}.npz``). For a weighting,
each candidate's regret on a system is ``J / J_best − 1``; the default is the candidate of the
lowest mean regret over the systems, in the loop's units ``λ_c · k / 4``. It is what to use when
no experiment is run, and on average better than the bandwidth rule's one ω0.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from importlib import resources
from pathlib import Path

import numpy as np

from esojax.criteria import finite_cost, weight_vector
from esojax.units import CANONICAL, LoopUnits

__all__ = ["default_lambdas", "table"]

#: Where the tables ship: ``universal{n}.npz`` for order n.
TABLE_DIR = Path(str(resources.files("esojax") / "pretrained" / "defaults"))


@functools.lru_cache(maxsize=2)
def table(order: int) -> dict[str, np.ndarray]:
    """The shipped table of the universal family of ``order``: ``candidates (M, n + 1)`` canonical,
    ``criteria (S, M, N_CRITERIA)`` float64 (``inf`` where the loop diverged), ``systems``, ``seed``.

    Cached and shared between calls: not to be modified.
    """
    order = LoopUnits(order, CANONICAL.k, 1.0).order  # a bad order named, not a missing file
    with np.load(TABLE_DIR / f"universal{order}.npz") as z:
        return {
            "candidates": z["candidates"].astype(np.float64),
            "criteria": z["criteria"].astype(np.float64),
            "systems": int(z["systems"]),
            "seed": int(z["seed"]),
        }


def mean_regret(order: int, weights: Mapping[str, float]) -> np.ndarray:
    """``(M,)`` each canonical candidate's mean regret over the shipped table's systems."""
    return mean_regret_on(table(order)["criteria"], weights)


def mean_regret_on(criteria: np.ndarray, weights: Mapping[str, float]) -> np.ndarray:
    """``(M,)`` from ``criteria (S, M, N_CRITERIA)``: each candidate's mean over the S systems of its
    regret ``J / J_best − 1`` for ``weights`` (``inf`` for one that diverged on any of them)."""
    j = finite_cost(criteria, weight_vector(weights))
    return (j / j.min(axis=1, keepdims=True) - 1.0).mean(axis=0)


def default_lambdas(order: int, k: float, weights: Mapping[str, float]) -> np.ndarray:
    """``(order + 1,)`` fixed observer eigenvalues for a loop of ``order`` and controller gain
    ``k`` (in the loop's time unit): the canonical candidate of the lowest mean regret over the
    universal family for ``weights``, times ``k / 4``.

    Weights are those of the canonical criteria: a loop's own weights mapped by
    ``LoopUnits(order, k, ĝ, X).weights_to_canonical``, whose scales depend on k as well as
    ĝ and X. A weighting of one criterion is the same in any units (a cost's scale does not
    move its arg-min); one of several is the loop's only for the canonical loop (k = 4, ĝ = 1,
    X = 1).

    Raises:
      ValueError: an order other than 1 or 2, a k that is not > 0, bad weights.
    """
    units = LoopUnits(order, k, 1.0)
    weight_vector(weights)  # named before the table is read
    best = int(np.argmin(mean_regret(units.order, weights)))
    return units.lambdas_from_canonical(table(units.order)["candidates"][best])
