"""Accuracy of an estimator on a dataset split, in the criteria's own units (docs/method.md §3.6).

Criteria arrays end in an axis of ``C`` = :data:`esojax.criteria.N_CRITERIA`, in ``CRITERIA`` order.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping

import numpy as np

from esojax import trust
from esojax.choice import ChoiceRule
from esojax.criteria import CRITERIA, N_CRITERIA, cost, finite_cost, relative_error
from esojax.defaults import default_lambdas
from esojax.estimator import Estimator
from esojax.observer import bandwidth
from esojax.plants import Plant
from esojax.tuning import candidates, tune, tune_in_units
from esojax.units import LoopUnits
from esojax.warning_categories import UnfamiliarRecording

__all__ = [
    "accuracy",
    "interval_coverage",
    "predict_split",
    "regret_percentile",
    "tuning_study",
    "tuning_summary",
]

#: The paper's Table 2 (test split): mean MAPE in % per plant.
PAPER_MEAN_MAPE = {"m1d": 2.43, "ns": 3.98}


def predict_split(estimator: Estimator, arrays: Mapping[str, np.ndarray], batch_size: int = 512):
    """Predicted criteria for every label of a split: ``(n, C)``, or ``(n, K, C)`` when grouped.

    Batches of ``batch_size`` rows split over the devices (:meth:`Estimator.predict_rows`).
    """
    n = len(arrays["sigma_n"])
    names = ("z_hat_test", "lambdas", "sigma_n", "x_test0", "x0")
    out = [
        estimator.predict_rows(
            *(np.asarray(arrays[k][a : a + batch_size]) for k in names), size=min(batch_size, n)
        )
        for a in range(0, n, batch_size)
    ]
    return np.concatenate(out)


def accuracy(pred: np.ndarray, true: np.ndarray) -> dict[str, dict[str, float]]:
    """``{criterion: {"MAE", "MAPE"}}`` plus ``"mean"`` MAPE; MAPE in %. Labels ``(..., C)``; a
    non-finite label (a loop kept although it diverged) has no error and is left out."""
    pred, true = np.reshape(pred, (-1, N_CRITERIA)), np.reshape(true, (-1, N_CRITERIA))
    table = {}
    for i, name in enumerate(CRITERIA):
        finite = np.isfinite(true[:, i])
        p, t = pred[finite, i], true[finite, i]
        table[name] = {"MAE": float(np.abs(p - t).mean()), "MAPE": float(100 * relative_error(p, t).mean())}
    table["mean"] = {"MAPE": float(np.mean([table[n]["MAPE"] for n in CRITERIA]))}
    return table


def markdown_table(table: Mapping, plant: str) -> str:
    """:func:`accuracy`'s ``table`` in markdown, as ``esojax evaluate`` prints it and ``esojax fit``'s
    report holds it; for the paper's families the mean MAPE has the paper's beside it."""
    rows = ["| criterion | MAE | MAPE [%] |", "|---|---|---|"]
    rows += [f"| {n} | {table[n]['MAE']:.4g} | {table[n]['MAPE']:.2f} |" for n in CRITERIA]
    paper = PAPER_MEAN_MAPE.get(plant)
    beside = f" (paper: {paper})" if paper is not None else ""  # the paper's families only
    rows.append(f"| mean | | {table['mean']['MAPE']:.2f}{beside} |")
    return "\n".join(rows) + "\n"


def scatter_figure(pred: np.ndarray, true: np.ndarray, title: str):
    from esojax import plotting

    return plotting.predicted_vs_true(pred, true, CRITERIA, title)


def tuning_study(
    estimator: Estimator,
    plant: Plant,
    systems,
    weightings,
    *,
    seed: int = 0,
    n_omega: int = 200,
    smooth: float | None = None,
    risk: float | None = None,
    units=None,
    progress: bool = False,
) -> dict:
    """NN tuning against the truth on ``systems`` of a family, for each of ``weightings``.

    The protocol of :func:`esojax.trust.trials`: each system runs its basic experiment (noise from
    ``(seed, i)``), the estimator tunes it by every rule, and one noise realisation (common
    random numbers, ``seed + 1 + i``) gives the true criteria of every grid candidate (so the
    ideal choice and the NN choice's true J), of ``n_omega`` evenly spaced bandwidth observers
    over the design's ω range (the random-ω0 baseline in expectation) and of the basic
    experiment's ω0.

    Args:
      plant: the family (a :class:`~esojax.plants.Plant`: its design's grid and ω range).
      systems: ``esojax.systems.System`` s (``params (P,)``, ``sigma_n``,
        ``x_test0 (n,)``, ``x0 (n,)``).
      weightings: the choice rules (:class:`esojax.ChoiceRule`, in the loop's units with
        ``units``), or weight mappings, each then the rule ``ChoiceRule(weights, smooth=smooth,
        risk=risk)``: ``smooth`` (None: the estimator's own) and ``risk`` are the older form,
        kept until the next version, for mappings only.
      units: an ``esojax.units.LoopUnits``: the family is a loop in its own units on the
        canonical protocol (``design == units.design()``), tuned by a canonical-design
        ``estimator`` through ``esojax.tune_in_units`` (docs/method.md §7.1).

    Returns:
      ``{"regret": (S, W), "beats_random": (S, W)`` (the share of the ω0 sweep the NN choice
      beats), ``"beats_basic": (S, W)`` bool, ``"ideal_beats_random": (S, W)``}; regret is
      ``J_NN / J_ideal - 1`` (``inf`` where the NN choice diverged); ``"basic_regret": (S, W)``
      that of keeping the basic experiment's observer; with ``units``, ``"default_regret":
      (S, W)`` that of ``esojax.default_lambdas`` (docs/method.md §7.4), which runs no experiment;
      ``"predicted"``, ``"true"``: ``(S, M, C)`` the estimator's and the simulated criteria of
      every grid candidate (a calibration's arrays, ``esojax.trust.from_arrays``).

    Raises:
      ValueError: ``units`` of another order than the family's, or whose protocol
        (``units.design()``) is not the family's design; ``smooth`` or ``risk`` beside a rule.
    """
    _check_units(units, plant)
    rules = _rules(weightings, smooth=smooth, risk=risk)
    cands = candidates(None, plant.design, plant.n_lambdas)
    truth_lambdas = _truth_lambdas(plant, cands, n_omega)[0]
    out = _empty_study(len(systems), len(rules), len(cands), units is not None)
    # The fixed default of each weighting (a grid candidate): the same on every system.
    fixed = [
        _nearest(cands, default_lambdas(units.order, units.k, units.weights_to_canonical(r.weights)))
        for r in (rules if units else ())
    ]

    def tuned(recordings):  # trials' predict: every rule's tuning of system i
        def by_rule(i):
            r = recordings[i]
            experiment = (r.z_hat, r.x_test0, r.x0)
            if units is None:
                return [tune(estimator, *experiment, sigma_n=r.sigma_n, rule=rule) for rule in rules]
            return [
                tune_in_units(estimator, units, *experiment, sigma_n=r.sigma_n, rule=rule) for rule in rules
            ]

        return by_rule

    with warnings.catch_warnings():
        # A study scores every system, familiar or not: the warning is for one user's recording.
        warnings.simplefilter("ignore", UnfamiliarRecording)
        study = trust.trials(
            plant, systems, seed, truth_lambdas, tuned, progress=progress, desc="tuning study"
        )
        for i, _, _, results, truth in study:
            out["true"][i] = truth[: len(cands)]
            for w, (rule, nn) in enumerate(zip(rules, results, strict=True)):
                out["predicted"][i] = nn.criteria  # the same grid for every weighting
                j = np.asarray(cost(truth, rule.weights), np.float64)
                _score(out, (i, w), j, len(cands), _nearest(cands, nn.lambdas), fixed[w] if units else None)
    return out


def _rules(weightings, **options) -> list[ChoiceRule]:
    """The study's :class:`ChoiceRule` s: each of ``weightings`` a rule, or weights with ``options``
    (the older form's ``smooth=``, ``risk=``; ``None`` left out)."""
    given = {k: v for k, v in options.items() if v is not None}
    rules = []
    for w in weightings:
        if isinstance(w, ChoiceRule):
            if given:
                raise ValueError(f"{', '.join(sorted(given))}: give them in the rules, not beside them")
            rules.append(w)
        else:
            rules.append(ChoiceRule(w, **given))
    return rules


def _check_units(units, plant: Plant) -> None:
    """Refuse ``units`` (where given) of another order than the family's, or whose protocol is not
    the family's design: the NN choice is matched to the family's grid, and one off the loop's
    protocol would be matched to the nearest wrong candidate, silently."""
    if units is None:
        return
    if not isinstance(units, LoopUnits) or units.order != plant.order:
        raise ValueError(
            f"units must be an esojax.units.LoopUnits of the family's order {plant.order}, got {units!r}"
        )
    units.design().require_same(plant.design, f"plant {plant.name!r}", f"units {units} (units.design())")


def _truth_lambdas(plant: Plant, cands: np.ndarray, n_omega: int) -> tuple[np.ndarray, np.ndarray]:
    """The Λ whose truth :func:`tuning_study` simulates on each system, ``(M + n_omega + 1, n + 1)``:
    the grid ``cands (M, n + 1)``, ``n_omega`` bandwidth observers evenly over the design's ω
    range, then the basic experiment's; and that last one, ``(n + 1,)``."""
    low, high = plant.design.lambda_bounds
    sweep = np.asarray(bandwidth(np.linspace(-high, -low, n_omega), plant.order))
    basic_lambdas = np.asarray(bandwidth(plant.design.basic_omega0, plant.order))
    return np.concatenate([cands, sweep, basic_lambdas[None]]), basic_lambdas


def _empty_study(n_systems: int, n_weightings: int, m: int, with_default: bool) -> dict:
    """:func:`tuning_study`'s arrays, zeros: ``(S, W)`` each score (``default_regret`` only
    ``with_default``), ``predicted`` and ``true`` ``(S, M, C)``."""
    keys = ("regret", "beats_random", "beats_basic", "ideal_beats_random", "basic_regret")
    out = {
        k: np.zeros((n_systems, n_weightings)) for k in keys + (("default_regret",) if with_default else ())
    }
    out["predicted"] = np.zeros((n_systems, m, N_CRITERIA))
    out["true"] = np.zeros((n_systems, m, N_CRITERIA))
    return out


def _score(out: dict, at: tuple, j: np.ndarray, m: int, chosen: int, fixed: int | None) -> None:
    """One system and weighting of :func:`tuning_study`: ``j`` the true J of the ``m`` grid
    candidates, then the ω0 sweep, then the basic observer; ``chosen`` and ``fixed`` (the default
    Λ, where measured) grid positions."""
    j_grid, j_sweep, j_basic = j[:m], j[m:-1], j[-1]
    j_nn, j_ideal = j_grid[chosen], np.min(j_grid)
    out["regret"][at] = j_nn / j_ideal - 1.0
    out["beats_random"][at] = np.mean(j_nn < j_sweep)
    out["beats_basic"][at] = j_nn < j_basic
    out["ideal_beats_random"][at] = np.mean(j_ideal < j_sweep)
    out["basic_regret"][at] = j_basic / j_ideal - 1.0
    if fixed is not None:
        out["default_regret"][at] = j_grid[fixed] / j_ideal - 1.0


def interval_coverage(
    calibration,
    predicted,
    true,
    cands,
    weightings,
    *,
    levels=(0.5, 0.7, 0.8, 0.9, 0.95),
    smooth: float | None = None,
    pooled: bool = False,
) -> dict[str, np.ndarray]:
    """How often ``esojax.tune``'s intervals hold the truth on systems the calibration never saw.

    ``predicted``, ``true``: ``(S, M, C)`` on the design grid ``cands (M, n + 1)``, as
    :func:`tuning_study` returns them. ``weightings``: the choice rules (:class:`esojax.ChoiceRule`;
    their ``smooth=None`` is the plain arg-min here, there being no estimator: give the
    estimator's, ``rule.for_estimator(estimator)``), or weight mappings with the older form's
    ``smooth`` (None: 0), kept until the next version. For each rule, each system's candidate is
    chosen from ``predicted`` (the grid choice: no refinement); its J interval at each level
    comes from the rule replayed on ``calibration``, for the class of that candidate
    (:func:`esojax.trust.class_scores`) as ``esojax.tune`` makes it, or with ``pooled`` from all
    the calibration's choices.

    Returns:
      ``{"levels": (L,), "coverage": (L, W)`` the share of systems whose true J lies inside,
      ``"criteria_coverage": (L, W, C)``, ``"width": (W,)`` the median relative width
      ``(high - low) / J`` of the J interval at level 0.9 (``inf`` where it is unbounded),
      ``"slow": (S, W)`` bool, whether each choice is in the slow corner's class
      (:func:`esojax.trust.slow_corner`), ``"inside": (L, S, W)`` bool, whether its J interval
      holds the truth``}``.
    """
    predicted, true = np.asarray(predicted, np.float64), np.asarray(true, np.float64)
    rows = np.arange(len(predicted))
    slow = trust.slow_corner(cands)
    # One candidate of each class: the bounds depend on the choice only through its class.
    members = {c: int(np.flatnonzero(slow == c)[0]) for c in (False, True) if np.any(slow == c)}
    inside = np.zeros((len(levels), len(predicted), len(weightings)), bool)
    criteria_coverage = np.zeros((len(levels), len(weightings), N_CRITERIA))
    width = np.zeros(len(weightings))
    slow_choice = np.zeros((len(predicted), len(weightings)), bool)
    rules = _rules(weightings, smooth=smooth)
    for w, rule in enumerate(rules):
        alpha = rule.alpha
        best = rule.choose(predicted, cands, calibration=calibration)
        pred, truth = predicted[rows, best], true[rows, best]
        j_pred, j_true = pred @ alpha, finite_cost(truth, alpha)
        slow_choice[:, w] = slow[best]
        # The calibration's choices once; each level's and class's bounds from their scores, as
        # interval_bounds makes them, the 0.9 of the width among them: (S, C + 1) each.
        chosen, scores = rule.replay(calibration, cands)
        bounds = {}
        for level in (*levels, 0.9):
            by_class = {
                c: np.exp(
                    trust.conformal_bounds(
                        scores if pooled else trust.class_scores(scores, chosen, cands, at, level), level
                    )
                )
                for c, at in members.items()
            }
            bounds[level] = tuple(np.stack([by_class[c][side] for c in slow[best]]) for side in (0, 1))
        for i, level in enumerate(levels):
            low, high = bounds[level]
            inside[i, :, w] = (j_pred * low[:, -1] <= j_true) & (j_true <= j_pred * high[:, -1])
            criteria_coverage[i, w] = np.mean(
                (pred * low[:, :N_CRITERIA] <= truth) & (truth <= pred * high[:, :N_CRITERIA]), axis=0
            )
        low, high = bounds[0.9]
        width[w] = np.median(high[:, -1] - low[:, -1])
    return {
        "inside": inside,
        "slow": slow_choice,
        "coverage": inside.mean(axis=1),
        "levels": np.asarray(levels),
        "criteria_coverage": criteria_coverage,
        "width": width,
    }


def _nearest(cands: np.ndarray, lambdas: np.ndarray) -> int:
    """The index of the candidate of ``cands (M, n + 1)`` nearest ``lambdas (n + 1,)`` (a choice
    mapped back from another unit system lands a rounding off its grid point)."""
    return int(np.argmin(np.abs(cands - lambdas).sum(axis=1)))


def regret_percentile(regret: np.ndarray, q: float) -> float:
    """The ``q``-th percentile of ``regret`` (any shape; each value ≥ 0, ``inf`` where the
    choice diverged, nan where a system had no finite ideal), interpolated linearly between the
    sorted values as ``np.percentile`` does.

    Next to a diverged regret numpy's interpolation ``a + g (b − a)`` can give nan (``inf − inf``,
    or ``0 · inf`` where the percentile falls on ``a`` itself); here it is its limit: ``a``
    where it falls on ``a``, ``inf`` where it falls short of an infinite ``b``. A nan in
    ``regret`` gives nan.
    """
    x = np.asarray(regret, np.float64)
    with np.errstate(invalid="ignore"):
        value = np.percentile(x, q)
    if not np.isnan(value) or np.isnan(x).any():
        return float(value)
    # numpy's nan: the sorted neighbours are the same value (the percentile falls on it), or
    # the upper one is infinite.
    lower, higher = (np.percentile(x, q, method=m) for m in ("lower", "higher"))
    return float(lower) if lower == higher else np.inf


def tuning_summary(study: Mapping[str, np.ndarray]) -> dict[str, float]:
    """Regret median and 90th percentile (%), and the shares (%), over systems and weightings."""
    regret = study["regret"]
    return {
        "regret_median": float(100 * np.median(regret)),
        "regret_p90": 100 * regret_percentile(regret, 90),
        "beats_random": float(100 * study["beats_random"].mean()),
        "beats_basic": float(100 * study["beats_basic"].mean()),
        "ideal_beats_random": float(100 * study["ideal_beats_random"].mean()),
        "basic_regret_median": float(100 * np.median(study["basic_regret"])),
    } | (
        {
            "default_regret_median": float(100 * np.median(study["default_regret"])),
            "default_regret_p90": 100 * regret_percentile(study["default_regret"], 90),
        }
        if "default_regret" in study
        else {}
    )
