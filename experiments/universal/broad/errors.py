"""Where order-2 universal estimators' predictions are off: the median |log(predicted / true)|
of each criterion (IAE, IAC, IACD, IADEE).

    python experiments/universal/broad/errors.py --truth DIR --estimators shipped NAME=DIR ... \
        [--families F ...] [--validation DATA]

On each family's kept study (``score.py --truth DIR``: benchmarks/universal.py's systems), split
by candidate: the slowest, every eigenvalue at −k/4; those with some eigenvalue slower than
−2.5·k; the rest. With ``--validation``, also on a generated split (``esojax generate``'s
``validation``) as a whole, with the training loss there (log-MSE, rank weight 2: the
fine-tunes' ``val`` figure).
"""

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from score import kept_truth, named_estimators, predictions  # noqa: E402

from esojax import data, evaluation, training  # noqa: E402
from esojax.design import PAPER  # noqa: E402
from esojax.tuning import candidates  # noqa: E402


def median_log_errors(predicted: np.ndarray, true: np.ndarray) -> list[float]:
    """Per criterion, over the rows ``(..., C)`` whose label is finite and positive."""
    ok = np.isfinite(true) & (true > 0)
    e = np.abs(np.log(np.maximum(predicted, 1e-30) / np.where(ok, true, 1.0)))
    return [round(float(np.median(e[..., c][ok[..., c]])), 4) for c in range(true.shape[-1])]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--truth", type=Path, required=True)
    p.add_argument("--estimators", nargs="+", default=["shipped"])
    p.add_argument("--families", nargs="*", default=[])
    p.add_argument("--validation", type=Path)
    a = p.parse_args()
    named, estimators = named_estimators(a.estimators)
    cands = candidates(None, PAPER, 3)  # canonical: −1 is −k/4, −10 is −2.5·k
    slowest = np.all(cands == -1.0, axis=1)
    regions = {
        "slowest": slowest,
        "some slower than -2.5k": (cands.max(axis=1) > -10.0) & ~slowest,
        "all -2.5k or faster": cands.max(axis=1) <= -10.0,
    }
    for family in a.families:
        plant, units, in_units, drawn, study = kept_truth(family, a.truth)
        for n, path in named.items():
            pred = study["predicted"] if path is None else predictions(estimators[n], units, in_units, drawn)
            cells = [f"{r} {median_log_errors(pred[:, m], study['true'][:, m])}" for r, m in regions.items()]
            print(f"{plant.name:16s} {n:12s} " + " | ".join(cells), flush=True)
    if a.validation:
        arrays = data.load(a.validation, "validation")
        true = np.asarray(arrays["criteria"][:])
        for n, estimator in estimators.items():
            pred = evaluation.predict_split(estimator, arrays)
            loss, mape = training.evaluate(
                estimator.params,
                arrays,
                model=estimator.model,
                normaliser=estimator.criteria_normaliser,
                scaler=estimator.scaler,
                loss="log_mse",
                rank_weight=2.0,
            )
            errors = median_log_errors(pred, true)
            print(f"{'validation':16s} {n:12s} {errors} loss {loss:.5f} MAPE {mape:.2f} %", flush=True)


if __name__ == "__main__":
    main()
