"""How far off universal2's estimators are at the grid's slow corner, in their own family.

    python experiments/universal/limit/corner_error.py --data DIR [--split validation] \
        --estimators shipped NAME=ESTIMATOR_DIR ...

On a grouped universal2 split (Λ on the grid), each estimator's log(true / predicted) of every
label, summarised for the labels whose three eigenvalues all sit at the grid's slowest value
(−k/4: −1 in canonical units), those with exactly two there, and the rest: the median (a bias)
and the median and 90th percentile of its size, per criterion (IAE, IAC, IACD, IADEE). Labels
whose loop diverged are left out.
"""

import argparse
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(REPO / "experiments/universal/broad"))

from score import named_estimators  # noqa: E402

from esojax import data, evaluation  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", type=Path, required=True)
    p.add_argument("--split", default="validation")
    p.add_argument("--estimators", nargs="+", default=["shipped"], help="shipped, or NAME=DIR")
    a = p.parse_args()
    arrays = data.load(a.data, a.split)
    lambdas, true = np.asarray(arrays["lambdas"]), np.asarray(arrays["criteria"], np.float64)
    slowest = np.isclose(lambdas, data.design_of(a.data, a.split).lambda_bounds[1]).sum(axis=-1)
    regions = {"all three slowest": slowest == 3, "two slowest": slowest == 2, "the rest": slowest < 2}
    print(f"{a.data}/{a.split}: " + ", ".join(f"{k} {v.sum()} labels" for k, v in regions.items()))
    _, estimators = named_estimators(a.estimators)
    for name, estimator in estimators.items():
        log_ratio = np.log(true / evaluation.predict_split(estimator, arrays).astype(np.float64))
        finite = np.isfinite(log_ratio).all(axis=-1)
        for region, where in regions.items():
            lr = log_ratio[where & finite]
            print(
                f"{name:10s} {region:18s} n={len(lr):6d}  median {np.round(np.median(lr, 0), 3)}  "
                f"median |.| {np.round(np.median(np.abs(lr), 0), 3)}  "
                f"p90 |.| {np.round(np.percentile(np.abs(lr), 90, 0), 3)}",
                flush=True,
            )


if __name__ == "__main__":
    main()
