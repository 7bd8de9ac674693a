"""Choosing observer eigenvalues (docs/method.md §4): NN-based, ideal, and the bandwidth baselines.

Cost ``J = Σ α_i C_i`` over the criteria with non-negative weights. The default grid is the
design's: each λi on ``linspace(*lambda_bounds, grid_points)``, at the paper's design
``linspace(-80, -1, 20)``: 8 000 ordered candidates, 1 540 distinct up to permutation, and
since the criteria do not depend on the order of Λ only those are evaluated. A first-order
family's Λ has two eigenvalues: 400 ordered, 210 distinct (docs/method.md §4.1). Criteria arrays end
in an axis of ``C`` = :data:`esojax.criteria.N_CRITERIA`, in ``CRITERIA`` order.
"""

from __future__ import annotations

import functools
import itertools
import warnings
from collections.abc import Mapping

import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax import struct
from numpy.typing import ArrayLike

from esojax import checks, choice, trust
from esojax.choice import ChoiceRule, as_rule
from esojax.criteria import CRITERIA, finite_cost, weight_vector
from esojax.design import Design, ascending_tuples
from esojax.estimator import Estimator, load_estimator, predict_criteria
from esojax.export import discrete_observer, sample_period
from esojax.export import write as write_observer
from esojax.observer import observer_gains
from esojax.plants import Plant, get_plant, known_plants
from esojax.recording import Recording
from esojax.simulation import simulate
from esojax.units import CANONICAL, LoopUnits
from esojax.warning_categories import TrustUnavailable, UnfamiliarRecording

__all__ = [
    "PAPER_WEIGHTINGS",
    "InfeasibleConstraints",
    "TuneResult",
    "bandwidth_choice",
    "candidates",
    "choose",
    "full_landscape",
    "ideal_tune",
    "interval_bounds",
    "random_omega0",
    "replayed_choices",
    "smoothed_landscape",
    "tune",
    "tune_in_units",
    "tune_universal",
]

#: The weightings the paper tunes for (its Figs. 9-12 and Table 3): M1D's three, then NS's four.
PAPER_WEIGHTINGS = (
    {"IAE": 1.0},
    {"IAE": 1.0, "IAC": 1.0},
    {"IAE": 0.9, "IAC": 0.0998, "IACD": 0.0002},
    {"IADEE": 1.0},
    {"IAE": 10.0, "IAC": 1.0},
    {"IAE": 20.0, "IAC": 1.0, "IACD": 0.005},
    {"IAE": 50.0, "IADEE": 0.1},
)


def candidates(axis, design: Design, size: int) -> np.ndarray:
    """Distinct candidates up to permutation, ``(M, size)`` sorted ascending within each row.

    ``axis``: the values of each λi; ``None``: the design's grid axis. ``size``: eigenvalues per
    candidate, ``plant.n_lambdas`` (n + 1 for a plant of order n). For an axis of m values,
    ``M = m (m + 1) (m + 2) / 6`` at size 3 (1 540 for the paper's 20), ``m (m + 1) / 2`` at size 2
    (210).
    """
    axis, index = _grid(axis, design, size)
    return axis[index]


def _grid(axis, design: Design, size: int) -> tuple[np.ndarray, np.ndarray]:
    """The distinct sorted axis values ``(m,)`` and each candidate's positions in it ``(M, size)``
    (``size``: ``plant.n_lambdas``); ``axis`` ``None``: the design's grid."""
    if axis is None:
        return design.grid(size)
    axis = np.asarray(axis, np.float64).ravel()
    checks.hurwitz_lambdas(axis[:, None], name="grid", size=1)
    axis = np.unique(axis)
    return axis, ascending_tuples(len(axis), size)


@struct.dataclass
class TuneResult:
    """The chosen Λ and the landscape it was chosen from.

    Attributes:
      lambdas: ``(n + 1,)`` sorted ascending; gains: ``(n + 1,)`` the observer gains ``l``.
      predicted: ``{criterion: float}`` at the choice (the estimator's, or the simulated truth).
      J: the cost at the choice.
      candidates: ``(M, n + 1)``; criteria: ``(M, C)``; landscape: ``(M,)`` J of every candidate
        (``inf`` where infeasible under the constraints or diverged).
      g_hat, k, dt: the loop the choice is for (its ĝ, controller gain and the design's sample
        period, in the loop's units), which :meth:`export` writes the observer for; ``None``
        where the maker did not know them (``tune`` with an estimator of a family that is not
        registered leaves ``g_hat`` unknown: ``result.replace(g_hat=plant.g_hat)``).
      interval: ``{criterion: (low, high)}``, J_interval: ``(low, high)``, the ``level``
        prediction intervals of the true criteria and J of the final experiment at the choice
        (docs/method.md §8.1); novelty, novelty_threshold, familiar: the recording's familiarity
        score, the estimator's threshold and whether it is at most that (§8.2). ``None`` where
        the estimator carries no calibration (intervals also on a grid other than the design's).
    """

    lambdas: np.ndarray
    gains: np.ndarray
    predicted: dict
    J: float
    candidates: np.ndarray
    criteria: np.ndarray
    landscape: np.ndarray
    g_hat: float | None = struct.field(pytree_node=False, default=None)
    k: float | None = struct.field(pytree_node=False, default=None)
    dt: float | None = struct.field(pytree_node=False, default=None)
    interval: dict | None = struct.field(pytree_node=False, default=None)
    J_interval: tuple | None = struct.field(pytree_node=False, default=None)
    level: float | None = struct.field(pytree_node=False, default=None)
    novelty: float | None = struct.field(pytree_node=False, default=None)
    novelty_threshold: float | None = struct.field(pytree_node=False, default=None)
    familiar: bool | None = struct.field(pytree_node=False, default=None)

    def export(self, directory, dt: float | None = None) -> dict:
        """Write the chosen observer and controller for a rig: ``directory/observer.json`` and
        ``directory/observer.h`` (C99), the exact zero-order-hold update at sample period ``dt``
        (docs/method.md §5.4, :mod:`esojax.export`).

        Args:
          directory: made if missing; both files are replaced atomically.
          dt: the rig's sample period, in the loop's time unit; ``None``: the design's (:attr:`dt`).

        Returns:
          ``observer.json``'s record (``Phi``, ``Gamma_u``, ``Gamma_y``, ``K``, ...).

        Raises:
          ValueError: naming ``dt`` when it is not a positive finite number; naming what this
            result does not know (``g_hat``, ``k`` or ``dt``) when it cannot say the loop.
        """
        observer = self.observer(dt)
        write_observer(directory, observer)
        return observer

    def observer(self, dt: float | None = None) -> dict:
        """The record :meth:`export` writes (``observer.json``'s), computed and checked without
        writing anything: the discrete observer and controller at sample period ``dt``
        (``None``: the design's).

        Raises:
          ValueError: as :meth:`export`, and for a ``dt`` longer than the fastest eigenvalue's
            time constant (:func:`esojax.export.discrete_observer`).
        """
        if dt is not None:
            dt = sample_period(dt)
        loop = {"g_hat": self.g_hat, "k": self.k, "dt": self.dt if dt is None else dt}
        unknown = [name for name, value in loop.items() if value is None]
        if unknown:
            given = ", ".join(f"{name}=..." for name in unknown)
            raise ValueError(
                f"this TuneResult does not record the loop's {', '.join(unknown)}, which the export "
                f"needs: give {'it' if len(unknown) == 1 else 'them'} with result.replace({given})"
            )
        return discrete_observer(self.lambdas, **loop)


def _result(cands, criteria, landscape, best=None, **loop) -> TuneResult:
    """The choice ``best`` (default: the arg-min of ``landscape``); ``loop``: the result's g_hat, k, dt."""
    best = int(np.argmin(landscape)) if best is None else best
    lam = np.sort(cands[best])
    return TuneResult(
        lambdas=lam,
        gains=np.asarray(observer_gains(lam)),
        J=float(landscape[best]),
        predicted={name: float(criteria[best, i]) for i, name in enumerate(CRITERIA)},
        candidates=cands,
        criteria=criteria,
        landscape=landscape,
        **loop,
    )


def _family_g_hat(name: str) -> float | None:
    """ĝ of the registered plant family ``name`` (an estimator's); ``None`` for one esojax cannot
    look up by name (a family imported from the user's file)."""
    return get_plant(name).g_hat if name in known_plants() else None


class InfeasibleConstraints(ValueError):
    """No candidate of the grid satisfies the constraints :func:`tune` was given."""


def require_canonical(estimator: Estimator, order: int, what: str = "the estimator") -> None:
    """Refuse, naming ``what``, an estimator that cannot tune a loop of ``order`` in its own units
    (:func:`tune_in_units`): one of another design than the canonical one, or of another order.

    Raises:
      ValueError: naming the design fields or the orders that differ.
    """
    if not isinstance(estimator, Estimator):
        raise ValueError(f"estimator must be an esojax Estimator, got {type(estimator).__name__}")
    CANONICAL.require_same(estimator.design, what, "the canonical design")
    if estimator.order != order:
        raise ValueError(f"{what} is of order {estimator.order}, the loop of order {order}")


def _constrained_cost(criteria: np.ndarray, alpha: np.ndarray, constraints: Mapping | None) -> np.ndarray:
    """J ``(..., M)`` of criteria ``(..., M, C)``, ``inf`` where a constraint is broken or a loop diverged."""
    cost = finite_cost(criteria, alpha)
    for name, bound in (constraints or {}).items():  # compared in float64, whatever criteria's type
        cost = np.where(criteria[..., CRITERIA.index(name)].astype(np.float64) <= bound, cost, np.inf)
    return cost


# -- the choice rule's older forms: esojax.ChoiceRule's methods (esojax/choice.py) are their home.


def interval_bounds(
    calibration: trust.Calibration,
    cands: np.ndarray,
    weights: Mapping[str, float],
    *,
    constraints: Mapping[str, float] | None = None,
    smooth: float = 0.0,
    level: float = trust.LEVEL,
    risk: float | None = None,
    at: int | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """``ChoiceRule(weights, constraints, smooth, risk).bounds(calibration, cands, level, at)``
    (:meth:`esojax.ChoiceRule.bounds`), the form before the rule had a type: the log-ratio bounds
    ``(low (C + 1,), high (C + 1,))`` of the true criteria and J at :func:`tune`'s choice
    (docs/method.md §8.1). Deprecated: kept until the next version."""
    rule = ChoiceRule(weights, constraints=constraints, smooth=smooth, risk=risk)
    return rule.bounds(calibration, cands, trust.check_level(level), at)


def replayed_choices(
    calibration: trust.Calibration,
    cands: np.ndarray,
    weights: Mapping[str, float],
    *,
    constraints: Mapping[str, float] | None = None,
    smooth: float = 0.0,
    risk: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """``ChoiceRule(weights, constraints, smooth, risk).replay(calibration, cands)``
    (:meth:`esojax.ChoiceRule.replay`): ``(chosen (S,), scores (S', C + 1))``. Deprecated: kept
    until the next version."""
    return ChoiceRule(weights, constraints=constraints, smooth=smooth, risk=risk).replay(calibration, cands)


def choose(
    criteria, cands, weights: Mapping[str, float], *, constraints=None, smooth: float = 0.0, factors=None
):
    """:func:`tune`'s choice among ``cands (M, n + 1)`` from criteria ``(..., M, C)`` (with
    ``factors``: its ``risk=`` rule): indices ``(...)``, ``-1`` where no candidate is feasible.
    ``ChoiceRule(weights, constraints, smooth).choose(criteria, cands)`` (:meth:`esojax.ChoiceRule.choose`,
    which takes ``risk=`` in the rule and the calibration); deprecated: kept until the next version."""
    rule = ChoiceRule(weights, constraints=constraints, smooth=smooth)
    return choice._argmin(rule.landscape(np.asarray(criteria, np.float64), cands, factors))


def _trust(
    estimator: Estimator,
    recording: Recording,
    embedding,
    on_design_grid: bool,
    cands: np.ndarray,
    best: int,
    rule: ChoiceRule,
    level: float,
):
    """The familiarity of ``recording`` (embedded as ``embedding``) and the log-ratio bounds of
    ``rule``'s criteria and J at the choice ``cands[best]`` on the estimator's calibration
    systems (docs/method.md §8), as :class:`TuneResult` fields.

    A state or noise level outside the estimator's training ranges makes the recording
    unfamiliar whatever its novelty, also without a calibration."""
    calibration = estimator.calibration
    outside = estimator.scaler.outside_ranges(recording.sigma_n, recording.x_test0, recording.x0)
    if calibration is None:
        warnings.warn(
            f"the estimator of {estimator.plant!r} carries no calibration: no intervals or familiarity "
            "(esojax.trust.calibrate measures one; docs/method.md §8)",
            TrustUnavailable,
            stacklevel=4,
        )
        _warn_unfamiliar(estimator, outside, None)
        return {"familiar": False} if outside else {}
    novelty = float(calibration.novelty(trust.recording_features(estimator, recording, embedding=embedding)))
    out = {"novelty": novelty, "novelty_threshold": calibration.threshold}
    if novelty > calibration.threshold:
        outside.append(f"novelty {novelty:.3g} above the threshold {calibration.threshold:.3g}")
    out["familiar"] = not outside
    _warn_unfamiliar(estimator, outside, calibration)
    if not on_design_grid:  # the calibration holds the design grid's candidates only
        return out
    return out | {"level": level, "bounds": rule.bounds(calibration, cands, level, at=best)}


def _warn_unfamiliar(estimator: Estimator, reasons: list[str], calibration) -> None:
    """One :class:`UnfamiliarRecording` warning naming every reason, where there is one."""
    if not reasons:
        return
    trusted = "its choice" if calibration is None else "its choice and intervals"
    warnings.warn(
        f"the basic experiment is unlike those the estimator of {estimator.plant!r} was trained on "
        f"({'; '.join(reasons)}): {trusted} may not hold for this loop",
        UnfamiliarRecording,
        stacklevel=5,
    )


def _with_intervals(result: TuneResult, trusted: dict) -> TuneResult:
    """``result`` with ``trusted``'s familiarity, and its log-ratio bounds made intervals around
    the result's own predictions."""
    bounds = trusted.pop("bounds", None)
    if bounds is not None:
        low, high = np.exp(bounds[0]), np.exp(bounds[1])
        trusted["interval"] = {
            name: (float(result.predicted[name] * low[i]), float(result.predicted[name] * high[i]))
            for i, name in enumerate(CRITERIA)
        }
        trusted["J_interval"] = (float(result.J * low[-1]), float(result.J * high[-1]))
    return result.replace(**trusted)


def tune(
    estimator: Estimator,
    z_hat_test: ArrayLike,
    x_test0: ArrayLike,
    x0: ArrayLike,
    weights: Mapping[str, float] | None = None,
    *,
    sigma_n: float,
    rule: ChoiceRule | None = None,
    grid: ArrayLike | None = None,
    level: float = trust.LEVEL,
    constraints: Mapping[str, float] | None = None,
    smooth: float | None = None,
    refine: bool | None = None,
    refine_steps: int | None = None,
    risk: float | None = None,
) -> TuneResult:
    """NN-based tuning from one basic experiment (docs/method.md §4.2).

    The encoder runs once; the head evaluates every distinct grid candidate in one jitted
    call; ``rule`` (an :class:`esojax.ChoiceRule`) chooses among them (docs/method.md §4.2).
    Its ``constraints`` bound predicted criteria (``{"IAC": 5.0}``: IAC ≤ 5). With its
    ``refine`` the best feasible grid point is polished by projected gradient descent on
    the predicted J through the estimator, λ kept in the design's ``lambda_bounds``.

    The rule's ``smooth = s > 0`` chooses the arg-min of the predicted log J blurred by a Gaussian of
    s grid steps along each λ axis (:func:`smoothed_landscape`), instead of the plain
    arg-min. The estimator's errors vary from candidate to candidate, so the plain arg-min
    tends to land where it underestimates J most; near-equal neighbours average that out.
    ``J``, ``predicted`` and ``landscape`` stay the unblurred predictions. ``None`` (the default):
    the estimator's own, :attr:`Estimator.smooth` (0.75 for ``esojax fit``'s, 0 for estimators
    that record none: the shipped ones).

    Args:
      z_hat_test: ``(T, n + 1)`` ẑ of the basic experiment at the record rate of the estimator's
        design (the paper's: ω0 = 25, 1000 samples at 100 Hz), n the family's order.
      x_test0, x0: ``(n,)`` the basic experiment's and the final experiment's initial states.
      weights: ``{criterion: α}`` of J (docs/method.md §4.1): the older form of
        ``rule=ChoiceRule(weights)``, kept (with ``constraints=``, ``smooth=``, ``refine=``,
        ``refine_steps=`` and ``risk=``, the rule's fields) until the next version.
      rule: the :class:`esojax.ChoiceRule`: weights, constraints, blur, risk, refinement.
      sigma_n: scalar, the basic experiment's noise level; required, as the estimator's input.
      grid: the axis values (default: the design's).
      level: the coverage of ``interval`` and ``J_interval`` (docs/method.md §8.1): replayed on
        the estimator's calibration systems with this rule (weights, constraints, blur), so the
        selection effect of the arg-min is in them. With ``refine`` they are the grid
        choice's bounds around the refined prediction.
      the rule's risk: ``q`` in (0, 1): choose by the predicted J times each candidate's ``q``-quantile of
        J_true / J_pred over the calibration systems (docs/method.md §8.3), a candidate the
        estimator often underestimates paying for it; ``None``: by the predicted J. Needs a
        calibrated estimator and the design grid. ``J`` and ``predicted`` stay the predictions.

    Warns:
      TrustUnavailable: once per family, for an estimator without a calibration.
      UnfamiliarRecording: a recording whose novelty is above the calibration's threshold, or
        whose ``sigma_n``, ``x_test0`` or ``x0`` lies outside the estimator's training ranges
        (``familiar`` is then ``False``; docs/method.md §8.2).

    Raises:
      ValueError: naming the argument for bad input, or when no candidate is feasible.
    """
    _require_estimator(estimator)
    recording = Recording.checked(estimator.design, estimator.order, z_hat_test, sigma_n, x_test0, x0)
    rule = as_rule(
        rule,
        weights,
        constraints=constraints,
        smooth=smooth,
        refine=refine,
        refine_steps=refine_steps,
        risk=risk,
    )
    return _tune(estimator, recording, rule, grid, level)


def _tune(estimator: Estimator, recording: Recording, rule: ChoiceRule, grid, level) -> TuneResult:
    """:func:`tune` of a checked recording by ``rule``."""
    design, n = estimator.design, estimator.order
    level = trust.check_level(level)
    rule = rule.for_estimator(estimator)
    if rule.risk is not None and (estimator.calibration is None or grid is not None):
        raise ValueError(
            "risk= needs an estimator with a calibration (docs/method.md §8.4) and the design's grid"
        )
    axis, index = _grid(grid, design, n + 1)
    cands = axis[index]
    embedding = estimator.embed(recording.z_hat)
    criteria = np.asarray(
        estimator.predict_on_grid(embedding, axis, index, recording.sigma_n, recording.x_test0, recording.x0),
        np.float64,
    )
    landscape = rule.cost(criteria)
    if not np.isfinite(landscape).any():
        raise InfeasibleConstraints(
            f"constraints {rule.constraints or {}}: no candidate of the grid satisfies them"
        )
    best = int(choice._argmin(rule.landscape(criteria, cands, rule.risk_factors(estimator.calibration))))
    if best < 0:  # only the risk rule leaves none: every feasible candidate's factor is infinite
        raise ValueError(
            f"risk={rule.risk:g}: at every feasible candidate more than {1 - rule.risk:.0%} of the "
            "calibration's loops diverged; choose without risk="
        )
    loop = {"g_hat": _family_g_hat(estimator.plant), "k": design.k, "dt": design.dt}
    result = _result(cands, criteria, landscape, best=best, **loop)
    trusted = _trust(estimator, recording, embedding, grid is None, cands, best, rule, level)
    if rule.refine:
        result = _refined(estimator, result, embedding, recording, rule)
    return _with_intervals(result, trusted)


def _require_estimator(estimator) -> None:
    """Refuse anything but an :class:`Estimator`, naming what it got."""
    if not isinstance(estimator, Estimator):
        raise ValueError(
            f"estimator must be an esojax Estimator (esojax.load_estimator(plant) gives the shipped "
            f"one), got {type(estimator).__name__} {estimator!r:.40}"
        )


def _checked_recording(design: Design, n: int, z_hat_test, sigma_n, x_test0, x0) -> Recording:
    """The basic experiment, checked (``ValueError`` naming the argument) for an estimator of
    ``design`` and order ``n`` (:meth:`Recording.checked`)."""
    return Recording.checked(design, n, z_hat_test, sigma_n, x_test0, x0)


def _refined(estimator, result: TuneResult, embedding, recording: Recording, rule: ChoiceRule) -> TuneResult:
    """``result`` with its Λ polished by ``rule.refine_steps`` of projected gradient descent on the
    predicted J, λ kept in the design's ``lambda_bounds``, where that lowers the constrained
    predicted J: refinement must not make the choice worse or infeasible."""
    _, sigma, xt, x0 = recording
    bounds = estimator.design.lambda_bounds
    alpha = jnp.asarray(rule.alpha, jnp.float32)
    lam = _refine(estimator, embedding, result.lambdas, sigma, xt, x0, alpha, rule.refine_steps, bounds)
    pred = np.asarray(estimator.predict_from_embedding(embedding, lam, sigma, xt, x0), np.float64)
    cost = float(rule.cost(pred[None])[0])
    if cost < result.J:
        lam = np.sort(lam)
        result = result.replace(
            lambdas=lam,
            gains=np.asarray(observer_gains(lam)),
            J=cost,
            predicted={name: float(pred[i]) for i, name in enumerate(CRITERIA)},
        )
    return result


def tune_in_units(
    estimator: Estimator,
    units: LoopUnits,
    z_hat_test: ArrayLike,
    x_test0: ArrayLike,
    x0: ArrayLike,
    weights: Mapping[str, float] | None = None,
    *,
    sigma_n: float,
    rule: ChoiceRule | None = None,
    level: float = trust.LEVEL,
    constraints: Mapping[str, float] | None = None,
    smooth: float | None = None,
    refine: bool | None = None,
    refine_steps: int | None = None,
    risk: float | None = None,
) -> TuneResult:
    """:func:`tune` for a loop in its own units, with an estimator of the canonical design
    (docs/method.md §7.1): the loop's basic experiment, weights and constraints are mapped to
    canonical units (:meth:`Recording.in_canonical`, :meth:`ChoiceRule.in_canonical`), tuned
    there, and the choice mapped back. ``rule``: the :class:`esojax.ChoiceRule`, its weights and
    constraints in the loop's units; ``weights`` and the rule's fields as keywords are its older
    form, kept until the next version (:func:`tune`).

    Args:
      units: the loop's order, k, ĝ and state scale.
      z_hat_test: ``(1000, n + 1)`` ẑ of the basic experiment in the loop's units: every
        eigenvalue at ``-6.25·k``, ``40/k`` long, handed on at ``25·k`` per time unit
        (``units.design()``).
      x_test0, x0: ``(n,)``; sigma_n: the basic experiment's noise level; all in the loop's units.

    Returns: the :class:`TuneResult` in the loop's units: ``lambdas``, ``gains`` (``l_i`` per
    its time unit to the i), ``candidates`` per its time unit, ``predicted`` and ``criteria`` in
    its criteria's units; ``J`` and ``landscape`` (J of every candidate) are the canonical ones,
    which are the loop's: the canonical weights carry the criteria's scales.

    Raises:
      ValueError: an estimator of another design than the canonical one or of another order,
        or bad input, naming the argument.
    """
    if not isinstance(units, LoopUnits):
        raise ValueError(f"units must be an esojax.units.LoopUnits, got {type(units).__name__}")
    require_canonical(estimator, units.order)
    # Left an array: tune names a sigma_n that is not one number.
    loop = Recording(z_hat_test, sigma_n, x_test0, x0).in_canonical(units)
    rule = as_rule(
        rule,
        weights,
        constraints=constraints,
        smooth=smooth,
        refine=refine,
        refine_steps=refine_steps,
        risk=risk,
    )
    try:
        canonical = tune(
            estimator,
            loop.z_hat,
            loop.x_test0,
            loop.x0,
            sigma_n=loop.sigma_n,
            rule=rule.in_canonical(units),
            level=level,
        )
    except InfeasibleConstraints:
        # tune names the bounds in canonical units; the caller gave them in the loop's.
        raise InfeasibleConstraints(
            f"constraints {dict(rule.constraints or {})}: no candidate of the grid satisfies them"
        ) from None
    lambdas = units.lambdas_from_canonical(canonical.lambdas)
    predicted = units.criteria_from_canonical([canonical.predicted[name] for name in CRITERIA])
    interval = canonical.interval and {
        name: tuple(bounds * units.criteria_scales[i] for bounds in canonical.interval[name])
        for i, name in enumerate(CRITERIA)
    }
    # The canonical J, its interval and the landscape are already the loop's: its weights carry
    # the criteria's scales. Novelty is of the canonical recording, the same in any units.
    return canonical.replace(
        lambdas=lambdas,
        gains=np.asarray(observer_gains(lambdas)),
        predicted=dict(zip(CRITERIA, predicted.tolist(), strict=True)),
        candidates=units.lambdas_from_canonical(canonical.candidates),
        criteria=units.criteria_from_canonical(canonical.criteria),
        interval=interval,
        g_hat=units.g_hat,
        k=units.k,
        dt=units.design().dt,
    )


def tune_universal(
    z_hat_test: ArrayLike,
    x_test0: ArrayLike,
    x0: ArrayLike,
    weights: Mapping[str, float] | None = None,
    *,
    order: int,
    g_hat: float,
    k: float,
    sigma_n: float,
    x_scale: float = 1.0,
    rule: ChoiceRule | None = None,
    level: float = trust.LEVEL,
    constraints: Mapping[str, float] | None = None,
    smooth: float | None = None,
    refine: bool | None = None,
    refine_steps: int | None = None,
    risk: float | None = None,
) -> TuneResult:
    """Tune a loop without a model of its plant (docs/method.md §7.3): :func:`tune_in_units`
    with the shipped universal estimator of its order.

    Everything is in the loop's own units: ``z_hat_test (1000, order + 1)`` of the basic
    experiment at ``k`` (every eigenvalue at ``-6.25·k``, ``40/k`` long), ``x_test0`` and ``x0``
    ``(order,)``, σn, the ``rule``'s weights and constraints (an :class:`esojax.ChoiceRule`;
    ``weights`` and its fields as keywords: the older form, :func:`tune`) and the result.

    Raises:
      ValueError: an order other than 1 or 2, a k or x_scale not > 0, a g_hat of 0, or bad
        input, naming the argument.
    """
    # A bad loop is named before the estimator is loaded.
    units = LoopUnits(order, k, g_hat, x_scale)
    estimator = load_estimator(f"universal{units.order}")
    return tune_in_units(
        estimator,
        units,
        z_hat_test,
        x_test0,
        x0,
        sigma_n=sigma_n,
        rule=as_rule(
            rule,
            weights,
            constraints=constraints,
            smooth=smooth,
            refine=refine,
            refine_steps=refine_steps,
            risk=risk,
        ),
        level=level,
    )


def smoothed_landscape(landscape: np.ndarray, cands: np.ndarray, sigma: float) -> np.ndarray:
    """log J ``(..., M)`` of distinct ``cands (M, n + 1)`` blurred by a Gaussian of ``sigma`` grid steps.

    The blur runs over the ordered m^(n+1) grid (each distinct candidate stands for all its
    permutations), one axis at a time, edges extended by their nearest value; the same
    kernel on every axis keeps the result permutation-invariant. Returns ``(..., M)``.
    """
    axis = np.unique(cands)
    m, size = len(axis), cands.shape[-1]
    lead = np.shape(landscape)[:-1]
    order = _ordered_index(m, size)
    full = np.log(np.maximum(landscape, np.finfo(np.float64).tiny))[..., order].reshape(lead + (m,) * size)
    kernel = _gaussian_matrix(m, sigma)
    for dim in range(len(lead), len(lead) + size):
        full = np.moveaxis(np.tensordot(kernel, full, axes=(1, dim)), 0, dim)
    return full[(...,) + tuple(np.searchsorted(axis, cands).T)]


@functools.cache
def _gaussian_matrix(m: int, sigma: float) -> np.ndarray:
    """``(m, m)``: row i the Gaussian weights over grid positions, tails folded onto the edges."""
    radius = int(np.ceil(4 * sigma))
    offsets = np.arange(-radius, radius + 1)
    weights = np.exp(-0.5 * (offsets / sigma) ** 2)
    weights /= weights.sum()
    matrix = np.zeros((m, m))
    for i in range(m):
        np.add.at(matrix[i], np.clip(i + offsets, 0, m - 1), weights)
    return matrix


def _refine(estimator, embedding, start, sigma, xt, x0, alpha, steps, bounds) -> np.ndarray:
    lam = _refine_run(
        estimator.model,
        estimator.scaler,
        estimator.criteria_normaliser,
        estimator.params,
        embedding,
        jnp.asarray(start, jnp.float32),
        sigma,
        xt,
        x0,
        alpha,
        steps=int(steps),
        bounds=tuple(map(float, bounds)),
    )
    return np.asarray(lam, np.float64)


@functools.partial(jax.jit, static_argnums=(0, 1, 2), static_argnames=("steps", "bounds"))
def _refine_run(model, scaler, normaliser, params, embedding, lam, sigma, xt, x0, alpha, *, steps, bounds):
    """Projected Adam on the predicted J over Λ, compiled once per model and step count."""
    lo, hi = bounds
    opt = optax.adam(0.5)

    def cost(lam):
        return jnp.dot(
            predict_criteria(model, scaler, normaliser, params, embedding, lam, sigma, xt, x0), alpha
        )

    def body(carry, _):
        lam, state = carry
        updates, state = opt.update(jax.grad(cost)(lam), state)
        return (jnp.clip(optax.apply_updates(lam, updates), lo, hi), state), None

    (lam, _), _ = jax.lax.scan(body, (lam, opt.init(lam)), None, length=steps)
    return lam


def ideal_tune(
    plant: Plant | str,
    params: Mapping[str, ArrayLike] | ArrayLike,
    x0: ArrayLike,
    weights: Mapping[str, float],
    *,
    sigma_n: float = 0.0,
    grid: ArrayLike | None = None,
    seed: int = 0,
    k: float | None = None,
) -> TuneResult:
    """The ideal estimator (docs/method.md §4.3): every distinct candidate simulated on the true plant
    with common random numbers (``common_noise=True``, ``seed``); the true arg-min of J.

    ``grid`` and ``k`` default to the plant's design.
    ``simulate(plant, params, result.lambdas, x0, sigma_n=sigma_n, seed=seed)`` reproduces ``.J``.
    """
    alpha = weight_vector(weights)
    plant = get_plant(plant)
    cands = candidates(grid, plant.design, plant.n_lambdas)
    rollout = simulate(plant, params, cands, x0, sigma_n=sigma_n, seed=seed, k=k, common_noise=True)
    criteria = rollout.criteria_array.astype(np.float64)
    # simulate has checked k; one number (not a batch of them) is the loop's.
    k = plant.design.k if k is None else (np.asarray(k, np.float64).item() if np.size(k) == 1 else None)
    loop = {"g_hat": plant.g_hat, "k": k, "dt": plant.design.dt}
    return _result(cands, criteria, _constrained_cost(criteria, alpha, None), **loop)


def bandwidth_choice(result: TuneResult) -> TuneResult:
    """The best λ1 = … = λ_{n+1} of a landscape (the bandwidth baseline on the same axis)."""
    diagonal = np.flatnonzero(result.candidates[:, 0] == result.candidates[:, -1])
    best = diagonal[int(np.argmin(result.landscape[diagonal]))]
    loop = {"g_hat": result.g_hat, "k": result.k, "dt": result.dt}
    return _result(result.candidates, result.criteria, result.landscape, best=best, **loop)


def random_omega0(rng: np.random.Generator, design: Design) -> float:
    """The random-ω0 baseline: ω0 ~ U over the design's λ range (U[1, 80] at the paper's)."""
    low, high = design.lambda_bounds
    return float(rng.uniform(-high, -low))


@functools.cache
def _ordered_index(m: int, size: int) -> np.ndarray:
    """For each of the m^size ordered candidates, the row of its sorted tuple in ``candidates``."""
    cands = {tuple(c): i for i, c in enumerate(ascending_tuples(m, size).tolist())}
    return np.array([cands[tuple(sorted(t))] for t in itertools.product(range(m), repeat=size)])


def full_landscape(result: TuneResult) -> np.ndarray:
    """The landscape on all m^(n+1) ordered candidates of the result's grid (m values per axis),
    ``(m,) * (n + 1)`` indexed by grid position."""
    size = result.candidates.shape[-1]
    m = len(np.unique(result.candidates))
    return result.landscape[_ordered_index(m, size)].reshape((m,) * size)
