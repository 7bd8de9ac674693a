"""How often the shipped estimators' 90 % J intervals hold the truth at choices in the slow corner
and elsewhere: pooled scores (every calibration choice's) against the slow corner's own.

    python -m experiments.calibration.slow_corner [--estimators m1d ns motor_speed universal1 universal2]
        [--truth DIR --families ns ...]

Each estimator's calibration (docs/method.md §8.1) is split in two halves of its systems; each half
calibrates the other's choices for the paper's seven weightings, and back (so every system is
tested once, by intervals it took no part in). Printed: the share of J intervals that hold the
true J, over all choices, over those in the slow corner (``esojax.trust.slow_corner``) and the
rest, and each's median relative width, for the pooled interval (``interval_bounds(at=None)``),
the one ``esojax.tune`` makes (``at=`` its choice) and one that takes each class's scores alone,
away from the corner too. With ``--truth`` (a
``python -m experiments.universal.score`` truth directory), the same for the shipped universal2's
full calibration on those held-out families' systems, in their own units, zero-shot.
"""

import argparse
import dataclasses
from pathlib import Path

import numpy as np

import esojax
from esojax import trust
from esojax.criteria import finite_cost
from esojax.tuning import (
    PAPER_WEIGHTINGS,
    candidates,
    choose,
    interval_bounds,
    replayed_choices,
    weight_vector,
)


def held(calibration, cal_cands, predicted, true, cands, weights, calibration_weights, smooth, rule):
    """``(inside, slow, width)`` ``(S,)`` each: whether each system's J interval at its choice
    holds its true J, whether that choice is in the slow corner, the interval's relative width.
    ``cands``: the systems' grid in their units, ``cal_cands`` the calibration's (canonical), in
    the same order; ``calibration_weights``: ``weights`` in the calibration's units. ``rule``: a
    key of :data:`RULES`."""
    slow = trust.slow_corner(cands)
    best = choose(predicted, cands, weights, smooth=smooth)
    rows, alpha = np.arange(len(best)), weight_vector(weights)
    j_pred, j_true = predicted[rows, best] @ alpha, finite_cost(true[rows, best], alpha)
    bound = RULES[rule]
    bounds = {c: np.exp(bound(calibration, cal_cands, calibration_weights, smooth, c)) for c in (False, True)}
    low = np.array([bounds[c][0][-1] for c in slow[best]])
    high = np.array([bounds[c][1][-1] for c in slow[best]])
    return (j_pred * low <= j_true) & (j_true <= j_pred * high), slow[best], high - low


def _each_class_alone(calibration, cands, weights, smooth, slow: bool):
    """Both classes from their own choices' scores (not what ``tune`` does away from the corner)."""
    chosen, scores = replayed_choices(calibration, cands, weights, smooth=smooth)
    there = trust.slow_corner(cands)[chosen[chosen >= 0]] == slow
    return trust.conformal_bounds(scores[there], trust.LEVEL)


#: How each rule bounds a choice of the class ``slow``: every choice's scores; ``tune``'s; each
#: class's own.
RULES = {
    "pooled": lambda cal, cands, weights, smooth, slow: interval_bounds(cal, cands, weights, smooth=smooth),
    "tune's": lambda cal, cands, weights, smooth, slow: interval_bounds(
        cal, cands, weights, smooth=smooth, at=int(np.flatnonzero(trust.slow_corner(cands) == slow)[0])
    ),
    "classes": _each_class_alone,
}


def report(name: str, runs: dict) -> None:
    """Print ``runs`` (``{label: [(inside, slow, width), ...]}``, :func:`held`'s) for ``name``."""
    for label, parts in runs.items():
        inside, slow, width = (np.concatenate(a) for a in zip(*parts, strict=True))

        def share(m, inside=inside):
            return f"{100 * inside[m].mean():5.1f} %" if m.any() else "    -  "

        def median(m, width=width):
            return f"{100 * np.median(width[m]):6.1f} %" if m.any() else "     -  "

        print(
            f"{name:14s} {label}: holds {100 * inside.mean():5.1f} %; slow corner "
            f"({100 * slow.mean():4.1f} % of choices) {share(slow)}, elsewhere {share(~slow)}; "
            f"median width {median(slow)}, {median(~slow)}",
            flush=True,
        )


ESTIMATORS = ["m1d", "ns", "motor_speed", "universal1", "universal2"]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--estimators", nargs="+", default=ESTIMATORS)
    p.add_argument("--truth", type=Path)
    p.add_argument("--families", nargs="*", default=[])
    a = p.parse_args()
    for name in a.estimators:
        e = esojax.load_estimator(name)
        cal, cands = e.calibration, candidates(None, e.design, e.order + 1)
        predicted = np.asarray(cal.predicted, np.float64)
        true = predicted * np.exp(np.asarray(cal.log_ratio, np.float64))
        n = len(predicted)
        halves = [np.arange(n) < n // 2, np.arange(n) >= n // 2]
        runs = {rule: [] for rule in RULES}
        for c, t in (halves, halves[::-1]):
            half = dataclasses.replace(cal, predicted=cal.predicted[c], log_ratio=cal.log_ratio[c])
            for rule in RULES:
                for w in PAPER_WEIGHTINGS:
                    runs[rule].append(held(half, cands, predicted[t], true[t], cands, w, w, e.smooth, rule))
        report(f"{name} ({n})", runs)
    if a.families:
        from experiments.universal.score import kept_truth

        e = esojax.load_estimator("universal2")
        cal_cands = candidates(None, e.design, 3)
        for family in a.families:
            plant, units, in_units, _, study = kept_truth(family, a.truth)
            cands = candidates(None, in_units.design, 3)
            runs = {
                rule: [
                    held(
                        e.calibration,
                        cal_cands,
                        study["predicted"],
                        study["true"],
                        cands,
                        w,
                        units.weights_to_canonical(w),
                        e.smooth,
                        rule,
                    )
                    for w in PAPER_WEIGHTINGS
                ]
                for rule in RULES
            }
            report(f"{plant.name} (zero-shot)", runs)


if __name__ == "__main__":
    main()
