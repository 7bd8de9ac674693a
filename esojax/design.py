"""The experiment design of a plant family (docs/method.md §6.1): every protocol constant, once.

A :class:`Design` fixes the time scale of the closed loop (RK4 and sample period ``dt``, the
horizon, the rate ẑ is handed on at), the basic experiment (its ESO bandwidth), the
controller gain, the λ range the dataset draws from and the tuning grid covers, and the
divergence bound. Its default is the paper's; a plant family carries its own
(:attr:`esojax.Plant.design`), and datasets, estimators and recordings record the design
they were made with, so one of another design is refused by name.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math
from collections.abc import Mapping

import numpy as np

__all__ = ["PAPER", "Design"]


@dataclasses.dataclass(frozen=True)
class Design:
    """The experiment protocol of one plant family.

    Attributes:
      dt: plant RK4 step and ESO/controller sample period, seconds.
      horizon: length of every experiment, seconds; ``n_steps = horizon / dt``.
      record_rate: Hz at which ẑ is handed on; ``decimation = 1 / (record_rate · dt)`` steps.
      basic_omega0: the basic experiment's ESO bandwidth (every eigenvalue ``-basic_omega0``).
      k: controller gain (both closed-loop poles at ``-k``).
      lambda_bounds: ``(low, high)``, both < 0: the range of each λi in datasets and the grid.
      grid_points: tuning-grid values per λ axis (``linspace`` over ``lambda_bounds``).
      divergence_bound: a loop with any ``|x_i|`` above it is diverged.
    """

    dt: float = 1e-3
    horizon: float = 10.0
    record_rate: float = 100.0
    basic_omega0: float = 25.0
    k: float = 4.0
    lambda_bounds: tuple[float, float] = (-80.0, -1.0)
    grid_points: int = 20
    divergence_bound: float = 1e3

    def __post_init__(self):
        object.__setattr__(self, "lambda_bounds", tuple(float(b) for b in self.lambda_bounds))
        for name in ("dt", "horizon", "record_rate", "basic_omega0", "k", "divergence_bound"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"design: {name} must be a positive number, got {value!r}")
        low, high = self.lambda_bounds
        if not (len(self.lambda_bounds) == 2 and low < high < 0):
            raise ValueError(
                f"design: lambda_bounds must be (low, high) with low < high < 0, got {self.lambda_bounds}"
            )
        if not (isinstance(self.grid_points, int) and self.grid_points >= 2):
            raise ValueError(f"design: grid_points must be an integer >= 2, got {self.grid_points!r}")
        _whole("horizon / dt", self.horizon / self.dt)
        _whole("1 / (record_rate · dt)", 1.0 / (self.record_rate * self.dt))
        if self.n_steps % self.decimation:
            raise ValueError(
                f"design: the horizon ({self.n_steps} steps) must hold a whole number of "
                f"record periods ({self.decimation} steps)"
            )

    # -- derived sizes

    @property
    def n_steps(self) -> int:
        """Steps of one experiment, N."""
        return round(self.horizon / self.dt)

    @property
    def decimation(self) -> int:
        """Steps per recorded ẑ sample."""
        return round(1.0 / (self.record_rate * self.dt))

    @property
    def n_samples(self) -> int:
        """Recorded ẑ samples of one experiment, T."""
        return self.n_steps // self.decimation

    @property
    def steps_per_second(self) -> int | None:
        """``1 / dt`` when it is a whole number (times are then formed exactly as ``k / rate``)."""
        rate = 1.0 / self.dt
        return round(rate) if abs(rate - round(rate)) < 1e-9 * rate else None

    @property
    def zoh_squarings(self) -> int:
        """Doublings the ESO's ZOH integral needs beyond the default design's ``dt · max|λ|``.

        The φ1 series of :func:`esojax.observer.zoh_integral` is sized for ``dt · |λ| ≤ 0.08``;
        a coarser design computes it on ``dt / 2^s`` and doubles ``s`` times
        (:func:`esojax.observer.zoh_squarings` of the design's largest ``dt · |λ|``).
        """
        from esojax.observer import zoh_squarings  # here: the observer imports JAX, a Design need not

        return zoh_squarings(self.dt * max(abs(self.lambda_bounds[0]), self.basic_omega0))

    def grid_axis(self) -> np.ndarray:
        """The ``grid_points`` values of each λi: ``linspace(*lambda_bounds, grid_points)``."""
        return np.linspace(self.lambda_bounds[0], self.lambda_bounds[1], self.grid_points)

    def grid(self, size: int) -> tuple[np.ndarray, np.ndarray]:
        """The tuning grid of Λ with ``size`` eigenvalues (n + 1): :meth:`grid_axis` ``(m,)`` and the
        ascending positions in it of each distinct candidate up to permutation ``(M, size)``
        (``axis[index]`` are the candidates)."""
        axis = self.grid_axis()
        return axis, ascending_tuples(len(axis), size)

    # -- records

    def to_dict(self) -> dict:
        return {
            f.name: (list(v) if isinstance(v := getattr(self, f.name), tuple) else v)
            for f in dataclasses.fields(self)
        }

    @classmethod
    def from_dict(cls, d: Mapping) -> Design:
        """The design recorded in a manifest, run or estimator: every field, as :meth:`to_dict` writes.

        Raises:
          ValueError: naming the fields unknown or missing.
        """
        known = {f.name for f in dataclasses.fields(cls)}
        unknown, missing = set(d) - known, known - set(d)
        if unknown:
            raise ValueError(f"design: unknown fields {sorted(unknown)}; known: {sorted(known)}")
        if missing:
            raise ValueError(f"design: the record lacks {sorted(missing)}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})

    def differences(self, other: Design) -> list[str]:
        """``["dt is 0.0005, not 0.001", ...]`` (self's value, then other's): one per field that differs."""
        return [
            f"{f.name} is {getattr(self, f.name)}, not {getattr(other, f.name)}"
            for f in dataclasses.fields(self)
            if getattr(self, f.name) != getattr(other, f.name)
        ]

    def require_same(self, other: Design, what: str, against: str) -> None:
        """Refuse ``what`` (made with ``other``) for ``against`` (made with ``self``), naming fields.

        Raises:
          ValueError: ``"<what> was made with another experiment design than <against>: dt is
            0.0005, not 0.001"``.
        """
        diff = other.differences(self)
        if diff:
            raise ValueError(
                f"{what} was made with another experiment design than {against}: " + "; ".join(diff)
            )


@functools.cache
def ascending_tuples(m: int, size: int) -> np.ndarray:
    """``(M, size)`` every ascending tuple of ``size`` positions in ``range(m)``, repeats allowed:
    ``M = m (m + 1) (m + 2) / 6`` at size 3, ``m (m + 1) / 2`` at size 2. Read-only (shared)."""
    index = np.array(list(itertools.combinations_with_replacement(range(m), size)), np.int32)
    index.flags.writeable = False
    return index


def _whole(name: str, value: float) -> None:
    if abs(value - round(value)) > 1e-9 * max(1.0, abs(value)) or round(value) < 1:
        raise ValueError(f"design: {name} must be a whole number >= 1, got {value:g}")


#: The paper's design: every default above.
PAPER = Design()
