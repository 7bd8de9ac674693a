"""The choice rule of a tuning (docs/method.md §4.2): which grid candidate a landscape of predicted
criteria picks, and the same rule replayed on an estimator's calibration for the intervals (§8.1).

A :class:`ChoiceRule` holds what decides the choice: the weights of J, the constraints, the blur,
the risk level and the gradient refinement. ``esojax.tune``, ``tune_in_units`` and
``tune_universal`` take one as ``rule=``; so do ``evaluation.tuning_study`` and
``evaluation.interval_coverage``. Another rule is a subclass that overrides :meth:`ChoiceRule.landscape`
(the values whose arg-min is the choice); whatever it chooses, :meth:`ChoiceRule.replay` replays it
on a calibration, so the intervals carry its selection effect.

Criteria arrays end in an axis of ``C`` = :data:`esojax.criteria.N_CRITERIA`, in ``CRITERIA`` order.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping

import numpy as np

from esojax import checks, trust
from esojax.criteria import CRITERIA, finite_cost, weight_vector

__all__ = ["ChoiceRule"]

#: The relative margin of the float32 pass of :meth:`ChoiceRule.replay` over the float64 J: its
#: rounding of non-negative weights times non-negative criteria, summed, is below 6·2⁻²⁴ of J.
_MARGIN = 1e-5
#: Its absolute margin: float32 products below the normal range round to a multiple of 2⁻¹⁴⁹.
_FLOOR = 16 * float(np.finfo(np.float32).tiny)


@dataclasses.dataclass(frozen=True)
class ChoiceRule:
    """How a tuning chooses among the grid's candidates (docs/method.md §4.2).

    Attributes:
      weights: ``{criterion: α}`` of J = Σ α_i C_i (docs/method.md §4.1), non-negative, one > 0.
      constraints: ``{criterion: bound}``: only candidates whose predicted criterion is at most
        the bound are feasible (``{"IAC": 5.0}``: IAC ≤ 5); ``None``: no bound.
      smooth: ``s > 0``: the arg-min of the predicted log J blurred by a Gaussian of ``s`` grid
        steps (:func:`esojax.tuning.smoothed_landscape`); 0: the plain arg-min; ``None``: the
        estimator's own (:attr:`esojax.Estimator.smooth`) where an estimator tunes, the plain
        arg-min where the rule chooses on criteria alone (:meth:`choose`, :meth:`replay`;
        :meth:`for_estimator` resolves it).
      risk: ``q`` in (0, 1): the arg-min of J times each candidate's ``q``-quantile of
        J_true / J_pred over the calibration systems (docs/method.md §8.3); ``None``: of J.
      refine: polish the grid choice by ``refine_steps`` of projected gradient descent on the
        predicted J (``esojax.tune``); the replay on a calibration is the grid choice's.

    Raises:
      ValueError: naming the field for a bad value (one line).
    """

    weights: Mapping[str, float]
    constraints: Mapping[str, float] | None = None
    smooth: float | None = None
    risk: float | None = None
    refine: bool = False
    refine_steps: int = 200

    def __post_init__(self):
        weight_vector(self.weights)  # names a bad weight
        object.__setattr__(self, "weights", checks.criterion_numbers("weights", self.weights, CRITERIA))
        constraints = checks.criterion_numbers("constraints", self.constraints or {}, CRITERIA)
        object.__setattr__(self, "constraints", constraints or None)
        if self.smooth is not None:
            object.__setattr__(self, "smooth", float(checks.non_negative("smooth", self.smooth)))
        if self.risk is not None:
            object.__setattr__(self, "risk", trust.check_level(self.risk, "risk"))
        if not isinstance(self.refine, bool | np.bool_):
            raise ValueError(f"refine must be true or false, got {self.refine!r}")
        object.__setattr__(self, "refine", bool(self.refine))
        object.__setattr__(
            self, "refine_steps", checks.whole_number("refine_steps", self.refine_steps, minimum=1)
        )

    # -- derived

    @functools.cached_property
    def alpha(self) -> np.ndarray:
        """``(C,)`` the weights in ``CRITERIA`` order."""
        return weight_vector(self.weights)

    def replace(self, **changes) -> ChoiceRule:
        """The rule with ``changes`` (``rule.replace(weights={"IAE": 1.0})``), checked again."""
        return dataclasses.replace(self, **changes)

    def for_estimator(self, estimator) -> ChoiceRule:
        """The rule with ``smooth=None`` resolved to ``estimator``'s own blur."""
        return self if self.smooth is not None else self.replace(smooth=float(estimator.smooth))

    def in_canonical(self, units) -> ChoiceRule:
        """The rule of a loop in ``units`` (:class:`esojax.units.LoopUnits`) in canonical units:
        its weights and constraints mapped (docs/method.md §7.1); J is the same number in both."""
        return self.replace(
            weights=units.weights_to_canonical(self.weights),
            constraints=units.constraints_to_canonical(self.constraints or {}) or None,
        )

    # -- choosing

    def cost(self, criteria) -> np.ndarray:
        """J ``(..., M)`` (float64) of criteria ``(..., M, C)``, ``inf`` where a constraint is
        broken or a loop diverged."""
        cost = finite_cost(criteria, self.alpha)
        for name, bound in (self.constraints or {}).items():  # in float64, whatever criteria's type
            cost = np.where(criteria[..., CRITERIA.index(name)].astype(np.float64) <= bound, cost, np.inf)
        return cost

    def landscape(self, criteria, cands: np.ndarray, factors=None) -> np.ndarray:
        """``(..., M)`` the values whose arg-min over the last axis is the choice, ``inf`` at the
        infeasible candidates: J of ``criteria (..., M, C)`` (:meth:`cost`), times ``factors
        (M,)`` (:func:`esojax.trust.risk_factors`, for ``risk``), blurred (``smooth``) as its log
        among the feasible candidates. A rule of another kind overrides this."""
        scale = 1.0 if factors is None else factors
        landscape = self.cost(criteria) * scale
        if self.smooth:
            # Blurred without the constraints (an infeasible neighbour says nothing about a
            # point's cost), then masked: the choice stays feasible.
            from esojax.tuning import smoothed_landscape

            blurred = smoothed_landscape(finite_cost(criteria, self.alpha) * scale, cands, self.smooth)
            landscape = np.where(np.isfinite(landscape), blurred, np.inf)
        return landscape

    def risk_factors(self, calibration) -> np.ndarray | None:
        """``(M,)`` the ``risk`` rule's factors on ``calibration`` (``None`` without ``risk``)."""
        if self.risk is None:
            return None
        if calibration is None:
            raise ValueError("risk= needs an estimator with a calibration (docs/method.md §8.4)")
        return trust.risk_factors(calibration, self.alpha, self.risk)

    def choose(self, criteria, cands: np.ndarray, *, calibration=None) -> np.ndarray:
        """The choice among ``cands (M, n + 1)`` from criteria ``(..., M, C)``: indices ``(...)``,
        ``-1`` where no candidate is feasible. ``calibration``: the estimator's, for ``risk``."""
        criteria = np.asarray(criteria)
        return _argmin(self.landscape(criteria, cands, self.risk_factors(calibration)))

    # -- replaying on a calibration (docs/method.md §8.1)

    def replay(self, calibration: trust.Calibration, cands: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The rule replayed on each calibration system: ``(chosen (S,), scores (S', C + 1))``,
        each system's candidate of the design grid ``cands (M, n + 1)`` (``-1`` where none is
        feasible) and the conformity scores of those chosen (:func:`esojax.trust.choice_scores`).

        The plain and constrained arg-min is found by a float32 pass over the calibration's
        predictions that keeps each system's candidates within :data:`_MARGIN` of its least J,
        then the float64 J of those: the same choice as the float64 J of every candidate."""
        if type(self).landscape is ChoiceRule.landscape and not self.smooth and self.risk is None:
            chosen = _fast_choice(calibration, self.alpha, self._feasible(calibration))
        else:
            chosen = self.choose(calibration.predicted, cands, calibration=calibration)
        return chosen, trust.choice_scores(calibration, chosen, self.alpha)

    def bounds(
        self,
        calibration: trust.Calibration,
        cands: np.ndarray,
        level: float = trust.LEVEL,
        at: int | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The log-ratio bounds ``(low (C + 1,), high (C + 1,))`` of the true criteria and J over
        their predictions at the rule's choice, split-conformal at ``level`` over :meth:`replay`'s
        scores (docs/method.md §8.1). ``at``: the index in ``cands`` of the choice the bounds are
        for (:func:`esojax.trust.class_scores` picks its class's scores); ``None``: pooled."""
        chosen, scores = self.replay(calibration, cands)
        if at is not None:
            scores = trust.class_scores(scores, chosen, cands, at, level)
        return trust.conformal_bounds(scores, level)

    def _feasible(self, calibration) -> np.ndarray | None:
        """``(S, M)`` bool where every constraint holds on the calibration's predictions (``None``:
        no constraint), compared in float64 as :meth:`cost` does."""
        feasible = None
        for name, bound in (self.constraints or {}).items():
            ok = calibration.columns[CRITERIA.index(name)].astype(np.float64) <= bound
            feasible = ok if feasible is None else feasible & ok
        return feasible


def _argmin(landscape: np.ndarray) -> np.ndarray:
    """Indices ``(...)`` of the arg-min over the last axis, ``-1`` where nothing is finite."""
    best = np.argmin(landscape, axis=-1)
    return np.where(np.isfinite(landscape).any(axis=-1), best, -1)


def _fast_choice(calibration: trust.Calibration, alpha: np.ndarray, feasible) -> np.ndarray:
    """``(S,)`` the arg-min of the float64 J (:func:`esojax.criteria.finite_cost`, ``inf`` where not
    ``feasible (S, M)``) of the calibration's predictions, ``-1`` where none is finite.

    A float32 J first: non-negative terms, so it is within a relative 6·2⁻²⁴ of the float64 J,
    and every candidate whose float64 J can be a system's least lies within :data:`_MARGIN` of
    that system's least float32 J. Those are few; their float64 J (the same arithmetic, element
    by element, as over the whole array) decide, ties to the first index as ``np.argmin``."""
    columns = calibration.columns  # (C, S, M) float32, each contiguous
    approx = None
    for column, weight in zip(columns, alpha.astype(np.float32), strict=True):
        if weight > 0:
            term = np.multiply(column, weight)
            approx = term if approx is None else np.add(approx, term, out=approx)
    mask = calibration.finite if feasible is None else calibration.finite & feasible
    if feasible is not None or not calibration.all_finite:
        np.copyto(approx, np.inf, where=~mask)
    best32 = approx.argmin(axis=1)
    low = approx[np.arange(len(approx)), best32].astype(np.float64)
    limit = low * (1 + _MARGIN) + _FLOOR
    # A system whose least J is not finite in float32 (none feasible, or near its range): every
    # candidate's float64 J, as before.
    exact_rows = ~(limit < float(np.finfo(np.float32).max) / 4)
    # Rounded up to float32, a bound no lower: the comparison stays in float32.
    limit = np.nextafter(limit.astype(np.float32), np.float32(np.inf))
    limit[exact_rows] = -np.inf
    near = approx <= limit[:, None]
    count = np.count_nonzero(near, axis=1)
    chosen = np.where(count == 1, best32, -1)  # alone within the margin: the float64 arg-min
    several = np.flatnonzero(count > 1)
    rows, cols = np.nonzero(near[several])
    rows = several[rows]
    predicted = calibration.predicted
    j = finite_cost(predicted[rows, cols], alpha)
    order = np.lexsort((cols, j, rows))  # by system, then J, then index: each system's first
    rows, cols = rows[order], cols[order]
    first = np.r_[True, rows[1:] != rows[:-1]] if len(rows) else np.zeros(0, bool)
    chosen[rows[first]] = cols[first]
    for s in np.flatnonzero(exact_rows):
        cost = finite_cost(predicted[s], alpha)
        chosen[s] = int(_argmin(np.where(mask[s], cost, np.inf)))
    return chosen


def as_rule(rule, weights=None, **options) -> ChoiceRule:
    """The :class:`ChoiceRule` of a call given ``rule=`` or, the older form, ``weights`` and the
    rule's options (``constraints``, ``smooth``, ``risk``, ``refine``, ``refine_steps``; those
    left ``None`` take the rule's defaults).

    Raises:
      ValueError: both ``rule`` and ``weights`` or an option, neither, or a ``rule`` that is not
        a :class:`ChoiceRule`.
    """
    given = {name: value for name, value in options.items() if value is not None}
    if rule is None:
        if weights is None:
            raise ValueError("give the choice rule: rule=esojax.ChoiceRule(weights, ...) (or weights)")
        if isinstance(weights, ChoiceRule):  # a rule passed where the weights went
            return as_rule(weights, **options)
        return ChoiceRule(weights, **given)
    if not isinstance(rule, ChoiceRule):
        raise ValueError(f"rule must be an esojax.ChoiceRule, got {type(rule).__name__}")
    clash = (["weights"] if weights is not None else []) + sorted(given)
    if clash:
        raise ValueError(f"{', '.join(clash)}: give them in the rule (rule.replace(...)), not beside it")
    return rule
