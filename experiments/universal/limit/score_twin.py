"""Regret of the twin's predictions (twin.py's output), alone and with the shipped universal2's.

    python experiments/universal/limit/score_twin.py --truth DIR --twin DIR --lag 12 --families ns ...

Rules, each ``tune``'s choice (the shipped estimator's blur) on: ``nn`` the shipped estimator's
predictions; ``twin`` the twin's; ``geomean`` their geometric mean; ``veto`` the estimator's, with
every candidate at which the twin diverged left out (the estimator's where the twin diverged at
every one).
"""

import argparse
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "experiments/universal/broad"))

from score import kept_truth, regret, summary  # noqa: E402

import esojax  # noqa: E402
from esojax.io import write_json  # noqa: E402
from esojax.tuning import candidates  # noqa: E402


def rules(nn: np.ndarray, twin: np.ndarray) -> dict[str, np.ndarray]:
    """``{rule: (S, M, C)}`` the criteria each rule chooses on."""
    diverged = ~np.isfinite(twin).all(axis=-1, keepdims=True)
    every = diverged.all(axis=1, keepdims=True)
    veto = np.where(diverged & ~every, np.inf, nn)
    geomean = np.sqrt(nn * twin)
    return {"nn": nn, "twin": twin, "geomean": geomean, "veto": veto}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--truth", type=Path, required=True)
    p.add_argument("--twin", type=Path, required=True)
    p.add_argument("--lag", type=int, default=12)
    p.add_argument("--families", nargs="+", required=True)
    p.add_argument("--out", type=Path)
    a = p.parse_args()
    smooth = esojax.load_estimator("universal2").smooth
    rows = {}
    for family in a.families:
        plant, _, in_units, _, study = kept_truth(family, a.truth)
        twin = np.load(a.twin / f"{plant.name}-lag{a.lag}.npz")["twin"]
        cands = candidates(None, in_units.design, in_units.n_lambdas)
        chosen_on = rules(study["predicted"], twin)
        row = {n: summary(regret(c, study["true"], cands, smooth)) for n, c in chosen_on.items()}
        row["twin_diverged_share"] = float(np.mean(~np.isfinite(twin).all(axis=-1)))
        row["true_diverged_share"] = float(np.mean(~np.isfinite(study["true"]).all(axis=-1)))
        rows[plant.name] = row
        print(
            f"{plant.name:14s} "
            + " | ".join(f"{n} {row[n]['regret_median']:.2f} / {row[n]['regret_p90']:.2f}" for n in chosen_on)
            + f" | diverged: twin {row['twin_diverged_share']:.3f}, true {row['true_diverged_share']:.3f}",
            flush=True,
        )
    if a.out:
        write_json(a.out, {"lag": a.lag, "rows": rows})


if __name__ == "__main__":
    main()
