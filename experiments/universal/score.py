"""Order-2 universal estimators scored zero-shot on benchmarks/universal.py's systems, the truth
simulated once.

    python -m experiments.universal.score --truth DIR --out results.json \
        --estimators shipped NAME=ESTIMATOR_DIR ... [--ensembles NAME+NAME ...] --families F ...

For each family (100 systems, seed 7, in its own units on the canonical protocol at its k, as
``benchmarks/universal.py`` draws them; another draw with ``--seed``, ``--systems``),
``DIR/<family>.npz`` keeps ``evaluation.tuning_study``'s
arrays with the shipped universal2: every grid candidate's simulated criteria and the shipped
estimator's predictions (made once, reused when present). Each other estimator predicts the same
basic experiments, and each weighting's choice is ``tune``'s (the estimator's blur) made on its
predictions; an ensemble chooses on the geometric mean of its members' predictions. Printed and
written: the regret's median and 90th percentile over the paper's seven weightings, and each
weighting's 90th percentile.
"""

import argparse
import warnings
from pathlib import Path

import numpy as np

import esojax
from benchmarks.universal import family_in_units
from esojax import evaluation
from esojax.criteria import cost
from esojax.io import write_json
from esojax.trust import basic_experiments
from esojax.tuning import PAPER_WEIGHTINGS, TrustUnavailable, candidates, choose, tune_in_units

SEED = 7
SYSTEMS = 100


def kept_truth(name: str, truth_dir: Path, seed: int = SEED, systems: int = SYSTEMS) -> tuple:
    """``(plant, units, in_units, drawn, arrays)``: the family and its study's arrays, simulated
    with the shipped universal2 unless ``truth_dir`` holds them (``<family>.npz`` for the
    benchmark's draw, ``<family>-s<seed>-n<systems>.npz`` for another)."""
    plant, units, in_units, drawn = family_in_units(name, systems, seed)
    tag = "" if (seed, systems) == (SEED, SYSTEMS) else f"-s{seed}-n{systems}"
    file = truth_dir / f"{plant.name}{tag}.npz"
    if not file.exists():
        truth_dir.mkdir(parents=True, exist_ok=True)  # before the minutes of simulation, not after
        study = evaluation.tuning_study(
            esojax.load_estimator("universal2"), in_units, drawn, PAPER_WEIGHTINGS, seed=seed, units=units
        )
        partial = file.with_suffix(".partial.npz")
        np.savez(partial, **study)
        partial.replace(file)
    return plant, units, in_units, drawn, dict(np.load(file))


def named_estimators(specs) -> tuple[dict, dict]:
    """``({name: dir or None}, {name: Estimator})`` of ``--estimators`` specs: ``shipped`` (the
    shipped universal2) or ``NAME=DIR``."""
    named = dict(s.split("=", 1) if "=" in s else (s, None) for s in specs)
    return named, {n: esojax.load_estimator("universal2", path) for n, path in named.items()}


def predictions(estimator, units, in_units, drawn, seed: int = SEED) -> np.ndarray:
    """``(S, M, C)`` the estimator's criteria of every grid candidate from each system's basic
    experiment (the study's noise, stream ``seed``), in the loop's units."""
    basic = basic_experiments(in_units, drawn, seed)[0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TrustUnavailable)  # a fine-tune carries no calibration
        tuned = [
            tune_in_units(estimator, units, basic[i], s.x_test0, s.x0, {"IAE": 1.0}, sigma_n=s.sigma_n)
            for i, s in enumerate(drawn)
        ]
    return np.stack([t.criteria for t in tuned])


def regret_of(true: np.ndarray, pick) -> np.ndarray:
    """``(S, W)`` J / J_ideal − 1 of each system and weighting, at the candidates
    ``pick(weights) -> (S,)`` indices chooses."""
    out = np.zeros((len(true), len(PAPER_WEIGHTINGS)))
    for w, weights in enumerate(PAPER_WEIGHTINGS):
        j = np.asarray(cost(true, weights), np.float64)
        out[:, w] = j[np.arange(len(j)), pick(weights)] / j.min(axis=1) - 1.0
    return out


def regret(predicted: np.ndarray, true: np.ndarray, cands: np.ndarray, smooth: float) -> np.ndarray:
    """``(S, W)`` J_NN / J_ideal − 1 of each system and weighting, ``tune``'s choice made on ``predicted``."""
    return regret_of(true, lambda weights: choose(predicted, cands, weights, smooth=smooth))


def summary(r: np.ndarray) -> dict:
    r = 100.0 * r
    return {
        "regret_median": float(np.median(r)),
        "regret_p90": evaluation.regret_percentile(r, 90),
        "p90_per_weighting": [evaluation.regret_percentile(r[:, w], 90) for w in range(r.shape[1])],
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--truth", type=Path, required=True)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--estimators", nargs="+", default=["shipped"], help="shipped, or NAME=DIR")
    p.add_argument("--ensembles", nargs="*", default=[], help="NAME+NAME: geometric mean of predictions")
    p.add_argument("--families", nargs="+", required=True)
    p.add_argument("--seed", type=int, default=SEED, help="the systems' stream (default: the benchmark's)")
    p.add_argument("--systems", type=int, default=SYSTEMS)
    a = p.parse_args()
    named, estimators = named_estimators(a.estimators)
    smooth = {n: e.smooth for n, e in estimators.items()}
    rows = {}
    for family in a.families:
        plant, units, in_units, drawn, study = kept_truth(family, a.truth, a.seed, a.systems)
        cands = candidates(None, in_units.design, in_units.n_lambdas)
        predicted = {
            n: study["predicted"]
            if path is None
            else predictions(estimators[n], units, in_units, drawn, a.seed)
            for n, path in named.items()
        }
        row = {n: summary(regret(predicted[n], study["true"], cands, smooth[n])) for n in named}
        for ensemble in a.ensembles:
            members = ensemble.split("+")
            mean = np.exp(np.mean([np.log(np.maximum(predicted[m], 1e-30)) for m in members], axis=0))
            row[ensemble] = summary(regret(mean, study["true"], cands, max(smooth[m] for m in members)))
        rows[plant.name] = row
        print(
            f"{plant.name:16s} "
            + " | ".join(f"{n} {s['regret_median']:.2f} / {s['regret_p90']:.2f}" for n, s in row.items()),
            flush=True,
        )
        write_json(a.out, {"systems": a.systems, "seed": a.seed, "estimators": named, "rows": rows})


if __name__ == "__main__":
    main()
