"""Systems: members of a plant family drawn from its sampling ranges (docs/method.md §2.3).

A *family* is a plant file's f, g, d* with ranges for every parameter; a *system* is one draw
of those parameters with the noise level and the two initial states of its experiments (the
basic one from ``x_test0``, the final one from ``x0``).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from esojax.plants import Plant

__all__ = ["System", "draw_systems"]


@dataclasses.dataclass
class System:
    """One member of a family: ``params (P,)``, ``sigma_n``, ``x_test0 (n,)``, ``x0 (n,)``."""

    params: np.ndarray
    sigma_n: float
    x_test0: np.ndarray
    x0: np.ndarray


def draw_systems(plant: Plant, n: int, seed: int) -> list[System]:
    """``n`` systems from ``plant``'s sampling ranges (a stream of its own per seed)."""
    rng = np.random.default_rng(seed)
    lo, hi = plant.param_bounds()
    return [
        System(
            rng.uniform(lo, hi),
            float(rng.uniform(*plant.sigma_n_range)),
            rng.uniform(*plant.x0_range, plant.order),
            rng.uniform(*plant.x0_range, plant.order),
        )
        for _ in range(n)
    ]
