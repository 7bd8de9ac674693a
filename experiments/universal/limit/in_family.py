"""The shipped universal2's tuning regret in its own family, per weighting, from its calibration.

    python experiments/universal/limit/in_family.py

The calibration (docs/method.md §8) holds the estimator's predictions and log(true / predicted) of
every grid candidate on its held-out universal2 systems, so the true criteria of every candidate
are there. For each of the paper's weightings (canonical units): the regret J_NN / J_ideal − 1 of
``tune``'s choice (the estimator's blur), its median and 90th percentile, how often the ideal and
the choice sit at the grid's all-slowest candidate (−k/4 for every eigenvalue), and the 90th
percentile over the systems where neither does. Systems with no finite candidate are left out.
"""

import numpy as np

import esojax
from esojax.criteria import cost
from esojax.evaluation import regret_percentile
from esojax.tuning import PAPER_WEIGHTINGS, candidates, choose


def main() -> None:
    estimator = esojax.load_estimator("universal2")
    calibration = estimator.calibration
    predicted = np.asarray(calibration.predicted, np.float64)
    true = predicted * np.exp(np.asarray(calibration.log_ratio, np.float64))
    cands = candidates(None, estimator.design, 3)
    corner = int(np.argmax(cands.min(axis=1)))  # the row whose fastest eigenvalue is slowest: all at −k/4
    print(f"{len(true)} held-out universal2 systems, {len(cands)} candidates; corner {cands[corner]}")
    for weights in PAPER_WEIGHTINGS:
        j = np.asarray(cost(true, weights), np.float64)
        chosen = choose(predicted, cands, weights, smooth=estimator.smooth)
        kept = np.isfinite(j).any(axis=1)
        ideal = np.argmin(j, axis=1)
        regret = 100.0 * (j[np.arange(len(j)), chosen] / np.min(j, axis=1) - 1.0)
        away = kept & (ideal != corner) & (chosen != corner)
        print(
            f"{str(weights):48s} median {np.median(regret[kept]):5.2f} %  p90 "
            f"{regret_percentile(regret[kept], 90):6.2f} %  ideal at corner {np.mean(ideal == corner):.3f}  "
            f"chosen there {np.mean(chosen == corner):.3f}  "
            f"p90 away from it {regret_percentile(regret[away], 90):6.2f} %"
        )


if __name__ == "__main__":
    main()
