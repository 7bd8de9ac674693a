"""Criteria <-> the estimator's [0, 1] targets, per plant family (docs/method.md §3.4, §6.2).

Each criterion ``c`` has its own monotone map ``y = (T(c) - shift) / scale``, clipped to
[0, 1], with ``T(c) = c`` (linear) or ``T(c) = log(max(c - offset, floor))`` (log). The
benchmark families declare the paper's maps in their plant files; any other family's maps
are fitted on its training split (:meth:`CriteriaNormaliser.fit`), stored in that split's
manifest and in every estimator trained on it, and read back from there.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import jax.numpy as jnp
import numpy as np

from esojax.criteria import N_CRITERIA

__all__ = ["CriteriaNormaliser"]

#: A log map floors ``c - offset`` here before the log.
LOG_FLOOR = 1e-6
#: A fitted log map spans the training labels' log range widened by this much on each side, so
#: a system a little outside the training spread is still represented without clipping.
FIT_MARGIN = 0.5


@dataclasses.dataclass(frozen=True)
class CriterionMap:
    """``y = (T(c) - shift) / scale``; ``T`` the identity, or ``log(max(c - offset, LOG_FLOOR))``."""

    log: bool = False
    offset: float = 0.0
    shift: float = 0.0
    scale: float = 1.0

    def forward(self, c):
        if self.log:
            return (jnp.log(jnp.maximum(c - self.offset, LOG_FLOOR)) - self.shift) / self.scale
        return c / self.scale if self.shift == 0.0 else (c - self.shift) / self.scale

    def inverse(self, y):
        if self.log:
            return self.offset + jnp.exp(self.scale * y + self.shift)
        return y * self.scale if self.shift == 0.0 else y * self.scale + self.shift

    def rescaled(self, factor: float) -> CriterionMap:
        """The map of the criterion ``factor · c`` (``factor > 0``): ``rescaled(f).forward(f·c) ==
        forward(c)``, exactly but for a log map's ``LOG_FLOOR``, which stays where it is."""
        if self.log:
            return dataclasses.replace(
                self, offset=self.offset * factor, shift=self.shift + float(np.log(factor))
            )
        return dataclasses.replace(self, shift=self.shift * factor, scale=self.scale * factor)


@dataclasses.dataclass(frozen=True)
class CriteriaNormaliser:
    """One map per criterion, ``N_CRITERIA`` of them in ``CRITERIA`` order."""

    maps: tuple[CriterionMap, ...]

    @classmethod
    def linear(cls, *scales: float) -> CriteriaNormaliser:
        """``y = c / scale`` for each criterion."""
        return cls(tuple(CriterionMap(scale=float(s)) for s in scales))

    @classmethod
    def fit(cls, criteria: np.ndarray) -> CriteriaNormaliser:
        """Log maps spanning the finite, positive labels ``(..., N_CRITERIA)`` of a training split.

        Raises:
          ValueError: a criterion without a single finite positive label.
        """
        c = np.asarray(criteria, np.float64)
        c = c.reshape(-1, c.shape[-1])
        maps = []
        for i in range(c.shape[1]):
            column = c[:, i]
            column = column[np.isfinite(column) & (column > 0)]
            if column.size == 0:
                raise ValueError(f"criterion {i}: no finite positive label to fit a normaliser on")
            low = float(np.log(column.min())) - FIT_MARGIN
            high = float(np.log(column.max())) + FIT_MARGIN
            maps.append(CriterionMap(log=True, shift=low, scale=high - low))
        return cls(tuple(maps))

    def rescaled(self, factors) -> CriteriaNormaliser:
        """The normaliser of the criteria ``factors (N_CRITERIA,) · c``: each map
        :meth:`CriterionMap.rescaled`."""
        return CriteriaNormaliser(
            tuple(m.rescaled(float(f)) for m, f in zip(self.maps, factors, strict=True))
        )

    def normalise(self, criteria):
        """Criteria ``(..., N_CRITERIA)`` in their own units -> targets in [0, 1]."""
        c = jnp.asarray(criteria)
        y = jnp.stack([m.forward(c[..., i]) for i, m in enumerate(self.maps)], -1)
        return jnp.clip(y, 0.0, 1.0)

    def denormalise(self, y):
        """Inverse of :meth:`normalise` on [0, 1] (a clipped target maps to its bound)."""
        y = jnp.asarray(y)
        return jnp.stack([m.inverse(y[..., i]) for i, m in enumerate(self.maps)], -1)

    def to_dict(self) -> dict:
        return {"maps": [dataclasses.asdict(m) for m in self.maps]}

    @classmethod
    def from_dict(cls, d: Mapping) -> CriteriaNormaliser:
        try:
            maps = tuple(CriterionMap(**m) for m in d["maps"])
        except (KeyError, TypeError) as exc:
            raise ValueError(f"malformed criteria normaliser record: {exc}") from None
        if len(maps) != N_CRITERIA:
            raise ValueError(f"a criteria normaliser has {N_CRITERIA} maps, this record has {len(maps)}")
        return cls(maps)
