"""Does another choice rule, on the same predictions, close universal2's zero-shot tail?

    python experiments/universal/choice/rules.py --truth DIR [--seed 7] [--systems 100] \
        [--estimators NAME=DIR ...] --families F ...

On each family's kept study (``../broad/score.py``'s ``kept_truth``: every grid candidate
simulated, the shipped universal2's predictions), the regret J_NN / J_ideal − 1 over the paper's
seven weightings (median, 90th percentile, and the 1 IAE + 1 IAC weighting's 90th) of:

- ``smooth=s``: ``tune``'s blur of s grid steps (the shipped estimator records 0.75; 0 is the
  plain arg-min);
- ``risk=0.5``: ``tune(risk=0.5)``, each candidate's J scaled by the calibration's median ratio
  of truth to prediction there (docs/method.md §8.3);
- ``no slowest``: the blurred choice among the candidates with no eigenvalue at the grid's
  slowest value (−k/4), the ideal still over the whole grid;
- with ``--estimators``: the shipped estimator and those, each blurred, combined by the mean
  of their log J (``mean``), its maximum (``max``) or the mean plus one standard deviation
  (``mean+sd``).

And where the tail lies: of the system-weightings with a regret above 10 %, the share whose
choice, or whose ideal, has an eigenvalue at −k/4.
"""

import argparse
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "broad"))

from score import SEED, SYSTEMS, kept_truth, named_estimators, predictions, regret, regret_of  # noqa: E402

import esojax  # noqa: E402
from esojax.choice import ChoiceRule  # noqa: E402
from esojax.criteria import cost  # noqa: E402
from esojax.evaluation import regret_percentile  # noqa: E402
from esojax.tuning import PAPER_WEIGHTINGS, candidates, choose, smoothed_landscape  # noqa: E402

IAE_IAC = PAPER_WEIGHTINGS.index({"IAE": 1.0, "IAC": 1.0})


def regrets(true: np.ndarray, pick) -> np.ndarray:
    """``(S, W)`` the regret in % at the candidates ``pick(weights) -> (S,)`` chooses."""
    return 100.0 * regret_of(true, pick)


def at_slowest(cands: np.ndarray) -> np.ndarray:
    """``(M,)`` whether each candidate has an eigenvalue at the grid's slowest value (−k/4)."""
    return np.any(np.isclose(cands, cands.max()), axis=1)


class NoSlowest(ChoiceRule):
    """The rule's choice among the candidates with no eigenvalue at the grid's slowest value
    (−k/4): a rule of the library's kind, so ``replay`` and ``bounds`` would give its intervals."""

    def landscape(self, criteria, cands, factors=None):
        return np.where(at_slowest(cands), np.inf, super().landscape(criteria, cands, factors))


def blurred(predicted: np.ndarray, weights, cands: np.ndarray, smooth: float) -> np.ndarray:
    """``(S, M)`` the blurred log J ``tune`` takes the arg-min of (``smooth`` > 0)."""
    return smoothed_landscape(np.asarray(cost(predicted, weights), np.float64), cands, smooth)


def rules(study: dict, cands: np.ndarray, calibration, smooth: float, members: list) -> dict:
    """``{rule: (S, W) regrets}`` of every rule on one family's study; ``smooth`` the shipped
    estimator's blur, which the rules other than ``smooth=s`` use."""
    shipped, true = study["predicted"].astype(np.float64), study["true"]
    out = {}
    for s in (0.0, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0):
        out[f"smooth={s:g}"] = 100.0 * regret(shipped, true, cands, s)  # tune's own choice
    out["risk=0.5"] = regrets(
        true,
        lambda wt: ChoiceRule(wt, smooth=smooth, risk=0.5).choose(shipped, cands, calibration=calibration),
    )
    out["no slowest"] = regrets(true, lambda wt: NoSlowest(wt, smooth=smooth).choose(shipped, cands))
    if members:
        every = [shipped] + members
        combine = {
            "mean": lambda log_j: log_j.mean(0),
            "max": lambda log_j: log_j.max(0),
            "mean+sd": lambda log_j: log_j.mean(0) + log_j.std(0),
        }
        for name, f in combine.items():
            out[name] = regrets(
                true, lambda wt, f=f: f(np.stack([blurred(p, wt, cands, smooth) for p in every])).argmin(1)
            )
    return out


def tail_at_corner(study: dict, cands: np.ndarray, smooth: float) -> tuple[float, float]:
    """Of the shipped choice's system-weightings with a regret above 10 %: the shares whose
    choice, and whose ideal, has an eigenvalue at the grid's slowest value."""
    slow = at_slowest(cands)
    chosen_slow, ideal_slow = [], []
    for weights in PAPER_WEIGHTINGS:
        j = np.asarray(cost(study["true"], weights), np.float64)
        best = choose(study["predicted"], cands, weights, smooth=smooth)
        bad = j[np.arange(len(j)), best] / j.min(axis=1) - 1.0 > 0.10
        chosen_slow += list(slow[best[bad]])
        ideal_slow += list(slow[j.argmin(axis=1)[bad]])
    return float(np.mean(chosen_slow)), float(np.mean(ideal_slow))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--truth", type=Path, required=True)
    p.add_argument("--seed", type=int, default=SEED)
    p.add_argument("--systems", type=int, default=SYSTEMS)
    p.add_argument(
        "--estimators", nargs="*", default=[], help="NAME=DIR: ensemble members beside the shipped"
    )
    p.add_argument("--families", nargs="+", required=True)
    a = p.parse_args()
    named, estimators = named_estimators(a.estimators)
    shipped = esojax.load_estimator("universal2")
    for family in a.families:
        plant, units, in_units, drawn, study = kept_truth(family, a.truth, a.seed, a.systems)
        cands = candidates(None, in_units.design, in_units.n_lambdas)
        in_loop_units = shipped.calibration.rescaled(units.criteria_scales)  # as tune_in_units moves it
        members = [predictions(estimators[n], units, in_units, drawn, a.seed) for n in named]
        chosen, ideal = tail_at_corner(study, cands, shipped.smooth)
        print(
            f"{plant.name} (seed {a.seed}, {a.systems} systems): of the regrets above 10 %, "
            f"{100 * chosen:.0f} % chose and {100 * ideal:.0f} % had the ideal at an eigenvalue of -k/4"
        )
        for rule, r in rules(study, cands, in_loop_units, shipped.smooth, members).items():
            print(
                f"  {rule:11s} {np.median(r):5.2f} / {regret_percentile(r, 90):6.2f} %"
                f"  [1 IAE + 1 IAC: {regret_percentile(r[:, IAE_IAC], 90):5.1f}]",
                flush=True,
            )


if __name__ == "__main__":
    main()
