"""How far the shipped estimators' intervals and familiarity can be trusted (docs/method.md §8).

    python -m benchmarks.trust [--families m1d ns motor_speed] [--systems 200] [--seed 8888]
                               [--out experiments/calibration/results.json]

For each family: ``--systems`` fresh systems (a stream no calibration used) run their basic
experiment and every grid candidate (``evaluation.tuning_study``), and for the paper's seven
weightings it prints

- the share of systems whose true J at ``esojax.tune``'s choice lies inside its 90 % interval,
  and the interval's median relative width; beside it, the peer measured in the same run: the
  same split-conformal interval made from the calibration's log ratios at a *random* candidate
  (what a test-split error gives, blind to the arg-min's selection effect);
- that share at the choices in the slow corner (``esojax.trust.slow_corner``) and elsewhere,
  beside the pooled interval's (one set of scores, every calibration choice's, for every choice);
- the share of the family's own recordings flagged unfamiliar, and of every other shipped or
  benchmark family's of the same order run on this family's design;
- the regret J_NN / J_ideal − 1 (median, 90th percentile) of the plain choice and of the
  risk-aware ones (``tune(risk=q)``), from the same arrays.

Goal: coverage 88-92 %, own recordings flagged ≤ 3 %, other families' ≥ 95 %.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
ORDER2 = [
    "m1d",
    "ns",
    "benchmarks.plants.friction_arm:FRICTION_ARM",
    "benchmarks.plants.levitation:LEVITATION",
]
ORDER1 = [
    "motor_speed",
    "benchmarks.plants.tank_level:TANK_LEVEL",
    "benchmarks.plants.conveyor:CONVEYOR",
    "benchmarks.plants.oven:OVEN",
]
RISKS = (0.5, 0.75, 0.9)


def study(name: str, systems: int, seed: int) -> dict:
    import esojax
    from esojax import evaluation, trust, tuning
    from esojax.systems import draw_systems

    plant = esojax.get_plant(name)
    estimator = esojax.load_estimator(plant)
    calibration = estimator.calibration
    if calibration is None:
        raise SystemExit(
            f"{name}: the shipped estimator carries no calibration (esojax experiment experiment=calibration)"
        )
    drawn = draw_systems(plant, systems, seed)
    weightings = tuning.PAPER_WEIGHTINGS
    arrays = evaluation.tuning_study(estimator, plant, drawn, weightings, seed=2 * seed)
    cands = tuning.candidates(None, plant.design, plant.n_lambdas)
    # tune's intervals, and beside them the pooled one (one set of scores for every choice), on
    # the same choices.
    coverage, pooled = (
        evaluation.interval_coverage(
            calibration,
            arrays["predicted"],
            arrays["true"],
            cands,
            weightings,
            levels=(0.9,),
            smooth=estimator.smooth,
            pooled=p,
        )
        for p in (False, True)
    )
    # The peer: scores at one random candidate per calibration system, not at its choice.
    rng = np.random.default_rng(seed)
    random_choice = rng.integers(0, len(cands), calibration.systems)
    naive = []
    for weights in weightings:
        alpha = np.array([weights.get(c, 0.0) for c in esojax.CRITERIA])
        low, high = trust.conformal_bounds(trust.choice_scores(calibration, random_choice, alpha), 0.9)
        best = tuning.choose(arrays["predicted"], cands, weights, smooth=estimator.smooth)
        rows = np.arange(systems)
        j_pred = arrays["predicted"][rows, best] @ alpha
        j_true = arrays["true"][rows, best] @ alpha
        naive.append(np.mean((j_pred * np.exp(low[-1]) <= j_true) & (j_true <= j_pred * np.exp(high[-1]))))
    own = calibration.novelty(trust.basic_features(estimator, plant, drawn, 2 * seed))
    others = {}
    for other_name in ORDER2 if plant.order == 2 else ORDER1:
        other = esojax.get_plant(other_name)
        if other.name == plant.name:
            continue
        other = dataclasses.replace(other, design=plant.design)
        scores = calibration.novelty(
            trust.basic_features(estimator, other, draw_systems(other, systems, seed), seed)
        )
        others[other.name] = float(np.mean(scores > calibration.threshold))
    regret = {"plain": _regret(arrays, cands, weightings, estimator.smooth, None)}
    for q in RISKS:
        regret[f"risk={q:g}"] = _regret(arrays, cands, weightings, estimator.smooth, (calibration, q))
    return {
        "family": plant.name,
        "systems": systems,
        "calibration_systems": calibration.systems,
        "coverage_90": coverage["coverage"][0].tolist(),
        "coverage_90_mean": float(coverage["coverage"][0].mean()),
        "width_90": coverage["width"].tolist(),
        "width_90_median": float(np.median(coverage["width"])),
        "slow_choices": float(coverage["slow"].mean()),
        **{
            f"{prefix}coverage_90_{where}": _share(c["inside"][0], c["slow"] == (where == "slow"))
            for prefix, c in (("", coverage), ("pooled_", pooled))
            for where in ("slow", "rest")
        },
        "pooled_coverage_90_mean": float(pooled["coverage"][0].mean()),
        "naive_coverage_90": naive,
        "naive_coverage_90_mean": float(np.mean(naive)),
        "own_flagged": float(np.mean(own > calibration.threshold)),
        "other_flagged": others,
        "regret": regret,
    }


def _share(inside: np.ndarray, where: np.ndarray) -> float | None:
    """The share of ``inside`` that is true where ``where`` is; ``None`` where it never is."""
    return float(inside[where].mean()) if where.any() else None


def _regret(arrays, cands, weightings, smooth, risk) -> dict:
    import esojax
    from esojax import trust, tuning
    from esojax.criteria import finite_cost

    rows = np.arange(len(arrays["true"]))
    regrets = []
    for weights in weightings:
        alpha = np.array([weights.get(c, 0.0) for c in esojax.CRITERIA])
        factors = None if risk is None else trust.risk_factors(risk[0], alpha, risk[1])
        best = tuning.choose(arrays["predicted"], cands, weights, smooth=smooth, factors=factors)
        j = finite_cost(arrays["true"], alpha)
        regrets.append(j[rows, best] / j.min(axis=1) - 1.0)
    regrets = np.stack(regrets, 1)
    return {"median": float(100 * np.median(regrets)), "p90": float(100 * np.percentile(regrets, 90))}


def _percent(share: float | None) -> str:
    return "-" if share is None else f"{100 * share:.1f} %"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--families", nargs="+", default=["m1d", "ns", "motor_speed"])
    parser.add_argument("--systems", type=int, default=200)
    parser.add_argument("--seed", type=int, default=8888)
    parser.add_argument("--out", type=Path, default=REPO / "experiments" / "calibration" / "results.json")
    args = parser.parse_args()
    results = json.loads(args.out.read_text()) if args.out.exists() else {}
    for name in args.families:
        row = study(name, args.systems, args.seed)
        results[row["family"]] = row
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(results, indent=1))
        others = ", ".join(f"{k} {100 * v:.0f} %" for k, v in row["other_flagged"].items())
        risks = "; ".join(f"{k} {v['median']:.2f} / {v['p90']:.2f} %" for k, v in row["regret"].items())
        print(
            f"{row['family']:>12}: 90 % interval of J holds the truth in "
            f"{100 * row['coverage_90_mean']:.1f} % "
            f"(per weighting {', '.join(f'{100 * c:.0f}' for c in row['coverage_90'])}), median width "
            f"{100 * row['width_90_median']:.1f} %; peer (scores at a random candidate) "
            f"{100 * row['naive_coverage_90_mean']:.1f} %; at the {100 * row['slow_choices']:.0f} % "
            f"of choices in the slow corner {_percent(row['coverage_90_slow'])}, elsewhere "
            f"{_percent(row['coverage_90_rest'])} (pooled interval: "
            f"{_percent(row['pooled_coverage_90_slow'])}, {_percent(row['pooled_coverage_90_rest'])}); "
            f"own recordings flagged "
            f"{100 * row['own_flagged']:.1f} %, "
            f"others {others}; regret median / 90th: {risks}",
            flush=True,
        )


if __name__ == "__main__":
    main()
