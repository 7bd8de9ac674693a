"""How far universal2's zero-shot predictions are off at the grid's slowest candidate, every
eigenvalue at −k/4, against everywhere else (README.md here).

    python experiments/universal/edges/corner.py [--universal2 DIR] [--families ns ...]

On benchmarks/universal.py's systems (100, seed 7): the median |log(predicted / true)| of each
criterion at that candidate and at every other but the slowest 60, over the systems whose loop
did not diverge there.
"""

import argparse
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(REPO))

import esojax  # noqa: E402
from benchmarks.universal import family_in_units  # noqa: E402
from esojax import evaluation  # noqa: E402
from esojax.tuning import PAPER_WEIGHTINGS  # noqa: E402

SLOWEST = 60  # the candidates nearest the corner, left out of "elsewhere"


def corner_errors(name: str, estimator, systems: int = 100, seed: int = 7) -> dict:
    plant, units, in_units, drawn = family_in_units(name, systems, seed)
    out = evaluation.tuning_study(estimator, in_units, drawn, PAPER_WEIGHTINGS[:1], seed=seed, units=units)
    with np.errstate(divide="ignore", invalid="ignore"):  # a diverged loop's criteria are inf
        error = np.abs(np.log(out["predicted"] / out["true"]))  # (S, M, C); the corner last
    corner = error[:, -1][np.isfinite(error[:, -1]).all(-1)]
    rest = error[:, :-SLOWEST].reshape(-1, error.shape[-1])
    rest = rest[np.isfinite(rest).all(-1)]
    return {
        "family": plant.name,
        "diverged_at_corner": int(systems - len(corner)),
        "corner": np.median(corner, 0).round(2).tolist(),
        "elsewhere": np.median(rest, 0).round(2).tolist(),
    }


if __name__ == "__main__":
    p = argparse.ArgumentParser()
    p.add_argument("--universal2", type=Path, help="an order-2 estimator directory (default: shipped)")
    p.add_argument("--families", nargs="+", default=["ns", "benchmarks.plants.friction_arm:FRICTION_ARM"])
    a = p.parse_args()
    estimator = esojax.load_estimator("universal2", a.universal2)
    for name in a.families:
        if esojax.get_plant(name).order == 2:
            print(corner_errors(name, estimator), flush=True)
