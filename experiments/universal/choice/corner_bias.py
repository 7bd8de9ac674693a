"""How far off the shipped universal2's predictions are at the grid's slowest corner, against
every other candidate, on kept truth.

    python experiments/universal/choice/corner_bias.py --truth DIR --families F ... > corner_bias.txt

The corner is the candidate whose eigenvalues all sit at the grid's slowest value (−k/4). For
each family (``broad/score.py``'s kept study: the shipped estimator's and the simulated
criteria of every grid candidate) and each criterion: the median, 10th and 90th percentile over
the systems of predicted / true there, and the same over every other candidate pooled. A
diverged candidate (true criterion infinite) counts as a ratio of 0.
"""

import argparse
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "experiments" / "universal" / "broad"))

from score import SEED, SYSTEMS, kept_truth  # noqa: E402

from esojax.criteria import CRITERIA  # noqa: E402
from esojax.tuning import candidates  # noqa: E402


def ratio_line(label: str, ratio: np.ndarray) -> str:
    """One line of the median [p10, p90] of ``ratio (N, C)`` per criterion."""
    q = np.quantile(ratio, [0.5, 0.1, 0.9], axis=0)
    return f"  {label:14s} " + "  ".join(
        f"{c} {q[0, i]:.2f} [{q[1, i]:.2f}, {q[2, i]:.2f}]" for i, c in enumerate(CRITERIA)
    )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--truth", type=Path, required=True)
    p.add_argument("--families", nargs="+", required=True)
    p.add_argument("--seed", type=int, default=SEED)
    p.add_argument("--systems", type=int, default=SYSTEMS)
    a = p.parse_args()
    print("predicted / true criterion: median [10th, 90th percentile] over the systems")
    for family in a.families:
        plant, _, in_units, _, study = kept_truth(family, a.truth, a.seed, a.systems)
        cands = np.abs(candidates(None, in_units.design, in_units.n_lambdas))
        corner = np.all(np.isclose(cands, cands.min()), axis=1)
        ratio = study["predicted"] / study["true"]  # (S, M, C)
        print(f"{plant.name} (seed {a.seed}, {a.systems} systems)")
        print(ratio_line("slowest corner", ratio[:, corner].reshape(-1, ratio.shape[-1])))
        print(ratio_line("the others", ratio[:, ~corner].reshape(-1, ratio.shape[-1])))


if __name__ == "__main__":
    main()
