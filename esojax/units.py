"""Canonical units: any ADRC loop as a loop of the paper's design (docs/method.md §7.1).

ADRC knows of a loop only its order n, the nominal gain ĝ (b0) and the controller gain k; with
a state scale X (the size of the states the loop works at) these fix a change of units under
which the loop runs the canonical design — the paper's: k = 4, ĝ = 1, dt = 1 ms, 10 s, ẑ at
100 Hz, basic experiment at ω0 = 25, λ in [-80, -1]. With ``s = k / 4``:

- time ``τ = s·t``; states ``ξ_i = x_i / (X·s^(i-1))`` (x_i the (i-1)-th derivative of the
  output); input ``υ = u·ĝ / (X·s^n)``; ẑ like the states, ``i = 1 … n + 1``; eigenvalues
  ``λ_c = λ / s``; noise ``σn,c = σn / X``;
- criteria ``IAE = X/s · IAE_c``, ``IAC = X·s^(n-1)/|ĝ| · IAC_c``, ``IACD = X·s^n/|ĝ| · IACD_c``,
  ``IADEE = X·s^(n-1) · IADEE_c``; so a cost ``Σ w_i C_i`` is the canonical cost with weights
  ``w_i`` times those factors, and has the same arg-min.

Every map is a multiplication by a product of powers of s, X and |ĝ|, exact up to float64
rounding: the same loop written in radians or degrees, seconds or milliseconds, amperes or
milliamperes gets the same physical eigenvalues.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import numpy as np
from numpy.typing import ArrayLike

from esojax import checks
from esojax.criteria import CRITERIA
from esojax.design import PAPER, Design

__all__ = ["CANONICAL", "LoopUnits"]

#: The canonical design: the paper's.
CANONICAL = PAPER


@dataclasses.dataclass(frozen=True)
class LoopUnits:
    """A loop's own units, relative to the canonical ones.

    Attributes:
      order: the plant's order n, 1 or 2.
      k: the controller gain of the loop (its closed-loop poles at ``-k``), 1/time unit, > 0.
      g_hat: the nominal input gain ĝ (b0), non-zero; its sign is the loop's.
      x_scale: X > 0, the size of the output the loop works at (``x1`` of ``x0``, ``x_test0`` in
        [-X, X]); the canonical states are in [-1, 1] when each ``x_i`` is within ``X·s^(i-1)``.
    """

    order: int
    k: float
    g_hat: float
    x_scale: float = 1.0

    def __post_init__(self):
        # A whole float (2.0) is taken as its int: the order names files (``universal2``).
        order = checks.whole_number("order", self.order)
        if order not in (1, 2):
            raise ValueError(f"order must be 1 or 2, got {order!r}")
        k = checks.real_number("k", self.k)
        if k <= 0:
            raise ValueError(f"k must be > 0, got {k:g}")
        g_hat = checks.real_number("g_hat", self.g_hat)
        if g_hat == 0:
            raise ValueError("g_hat must be non-zero: it is the input's nominal gain")
        x_scale = checks.real_number("x_scale", self.x_scale)
        if x_scale <= 0:
            raise ValueError(f"x_scale must be > 0, got {x_scale:g}")
        object.__setattr__(self, "order", order)
        object.__setattr__(self, "k", k)
        object.__setattr__(self, "g_hat", g_hat)
        object.__setattr__(self, "x_scale", x_scale)

    @property
    def s(self) -> float:
        """The time scale: the loop's time runs ``s`` times slower than canonical time."""
        return self.k / CANONICAL.k

    @property
    def z_scales(self) -> np.ndarray:
        """``(n + 1,)`` ``X·s^(i-1)``: a loop's ẑ_i is ``z_scales[i-1]`` times the canonical one;
        its first ``n`` are the states'."""
        return self.x_scale * self.s ** np.arange(self.order + 1, dtype=np.float64)

    @property
    def input_scale(self) -> float:
        """``u = input_scale · υ``: ``X·s^n / ĝ`` (signed: the canonical ĝ is +1)."""
        return self.x_scale * self.s**self.order / self.g_hat

    @property
    def criteria_scales(self) -> np.ndarray:
        """``(N_CRITERIA,)`` the loop's criteria over the canonical ones, in ``esojax.CRITERIA`` order."""
        x, s, n, g = self.x_scale, self.s, self.order, abs(self.g_hat)
        scales = {"IAE": x / s, "IAC": x * s ** (n - 1) / g, "IACD": x * s**n / g, "IADEE": x * s ** (n - 1)}
        return np.array([scales[name] for name in CRITERIA])

    # ------------------------------------------------------------------ loop -> canonical

    def time_to_canonical(self, t: ArrayLike) -> np.ndarray:
        return np.asarray(t, np.float64) * self.s

    def states_to_canonical(self, x: ArrayLike, name: str = "x") -> np.ndarray:
        """``(..., n)`` states (``x0``, ``x_test0``) in canonical units; ``name`` for errors."""
        return checks.finite_array(name, x, (self.order,)) / self.z_scales[: self.order]

    def z_hat_to_canonical(self, z_hat: ArrayLike, name: str = "z_hat") -> np.ndarray:
        """``(..., n + 1)`` ẑ in canonical units; ``name`` for errors."""
        return checks.finite_array(name, z_hat, (self.order + 1,)) / self.z_scales

    def input_to_canonical(self, u: ArrayLike) -> np.ndarray:
        return np.asarray(u, np.float64) / self.input_scale

    def lambdas_to_canonical(self, lambdas: ArrayLike) -> np.ndarray:
        """``(..., n + 1)`` observer eigenvalues, 1/time unit of the loop -> canonical."""
        return checks.hurwitz_lambdas(lambdas, size=self.order + 1) / self.s

    def sigma_n_to_canonical(self, sigma_n: ArrayLike) -> np.ndarray:
        return checks.non_negative("sigma_n", sigma_n) / self.x_scale

    def criteria_to_canonical(self, criteria: ArrayLike) -> np.ndarray:
        """``(..., N_CRITERIA)`` criteria in ``esojax.CRITERIA`` order -> canonical."""
        return np.asarray(criteria, np.float64) / self.criteria_scales

    def weights_to_canonical(self, weights: Mapping[str, float]) -> dict[str, float]:
        """The weights of the canonical cost whose arg-min is the loop's cost's: ``w_i`` times
        the criterion's scale, so that ``Σ w_i C_i = Σ w_c,i C_c,i``."""
        weights = checks.criterion_numbers("weights", weights, CRITERIA)
        return {name: w * self._scale(name) for name, w in weights.items()}

    def constraints_to_canonical(self, constraints: Mapping[str, float]) -> dict[str, float]:
        """Bounds on criteria in the loop's units -> the same bounds on canonical criteria."""
        constraints = checks.criterion_numbers("constraints", constraints, CRITERIA)
        return {name: bound / self._scale(name) for name, bound in constraints.items()}

    def _scale(self, criterion: str) -> float:
        return float(self.criteria_scales[CRITERIA.index(criterion)])

    # ------------------------------------------------------------------ canonical -> loop

    def time_from_canonical(self, tau: ArrayLike) -> np.ndarray:
        return np.asarray(tau, np.float64) / self.s

    def states_from_canonical(self, xi: ArrayLike) -> np.ndarray:
        return np.asarray(xi, np.float64) * self.z_scales[: self.order]

    def z_hat_from_canonical(self, z_hat: ArrayLike) -> np.ndarray:
        return np.asarray(z_hat, np.float64) * self.z_scales

    def input_from_canonical(self, upsilon: ArrayLike) -> np.ndarray:
        return np.asarray(upsilon, np.float64) * self.input_scale

    def lambdas_from_canonical(self, lambdas: ArrayLike) -> np.ndarray:
        return np.asarray(lambdas, np.float64) * self.s

    def sigma_n_from_canonical(self, sigma_n: ArrayLike) -> np.ndarray:
        return np.asarray(sigma_n, np.float64) * self.x_scale

    def criteria_from_canonical(self, criteria: ArrayLike) -> np.ndarray:
        return np.asarray(criteria, np.float64) * self.criteria_scales

    @classmethod
    def of_plant(cls, plant) -> LoopUnits:
        """A plant family's loop units: its order, its design's k, its ĝ, and X the largest |x0|
        it draws (``plant.x0_range``)."""
        return cls(plant.order, plant.design.k, plant.g_hat, max(abs(b) for b in plant.x0_range))

    # ------------------------------------------------------------------ the protocol

    def design(self, canonical: Design = CANONICAL) -> Design:
        """The canonical design in the loop's units: dt ``0.004/k``, horizon ``40/k``, ẑ at
        ``25·k`` per time unit (the same 1 000 samples), the basic experiment's eigenvalues at ``-6.25·k``,
        the controller gain ``k``, λ in ``[-20·k, -0.25·k]`` (at the paper's design).

        The divergence bound, one number for every state, is the first state's: ``1e3·X``. It is
        the one map that is not exact: at order 2 with ``s ≠ 1`` the loop's x2 diverges at
        ``1e3·X``, not the canonical ``1e3·X·s``.
        """
        s = self.s
        return dataclasses.replace(
            canonical,
            dt=canonical.dt / s,
            horizon=canonical.horizon / s,
            record_rate=canonical.record_rate * s,
            basic_omega0=canonical.basic_omega0 * s,
            k=canonical.k * s,
            lambda_bounds=tuple(b * s for b in canonical.lambda_bounds),
            divergence_bound=canonical.divergence_bound * self.x_scale,
        )

    def require_design(self, design: Design, what: str, canonical: Design = CANONICAL) -> None:
        """Refuse ``what`` (of ``design``) unless its design is :meth:`design` in these units, to
        float64 rounding (a family written by hand has ``dt = 5e-05`` where ``0.001 / 20`` rounds
        otherwise), naming every field that differs. The divergence bound is not compared: it only
        decides which loops count as diverged (see :meth:`design`).

        Raises:
          ValueError: ``"the design of <what> is not the canonical one in its units (k=…, ĝ=…, X=…):
            dt is 0.0004, not 0.001; …"``.
        """
        expected = self.design(canonical)
        differ = []
        for f in dataclasses.fields(Design):
            have, want = getattr(design, f.name), getattr(expected, f.name)
            if f.name != "divergence_bound" and not np.allclose(have, want, rtol=1e-9, atol=0.0):
                differ.append(f"{f.name} is {have}, not {want}")
        if differ:
            raise ValueError(
                f"the design of {what} is not the canonical one in its units (order {self.order}, "
                f"k={self.k:g}, g_hat={self.g_hat:g}, x_scale={self.x_scale:g}): " + "; ".join(differ)
            )
