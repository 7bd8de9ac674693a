"""What a rig whose sample period is not the canonical 0.004/k costs the universal estimators.

    python -m benchmarks.universal_dt [--order 1] [--systems 50] [--dtk 0.001 0.002 0.004 0.008 0.01 0.02]

The canonical protocol samples the loop every 0.004/k (docs/method.md §7.1); a rig runs its ESO
and controller at the period it has. For each ``dt·k`` the universal family of ``--order`` runs
at that sample period (the rest of the protocol kept: 40/k long, ẑ handed on as 1 000 samples,
so dt·k must divide 0.04), the universal estimator tunes it from its basic experiment, and the
regret J_NN / J_ideal − 1 against ``ideal_tune`` at that same period is printed, for the paper's
seven weightings, beside that of keeping the basic experiment's observer (the peer, on the same
systems in the same run). At dt·k = 0.004 this is the in-family regret of the fit's report.
"""

from __future__ import annotations

import argparse
import dataclasses


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--order", type=int, default=1, choices=(1, 2))
    p.add_argument("--systems", type=int, default=50)
    p.add_argument("--seed", type=int, default=5)
    p.add_argument("--dtk", type=float, nargs="+", default=[0.001, 0.002, 0.004, 0.008, 0.01, 0.02])
    args = p.parse_args()
    import esojax
    from esojax import evaluation
    from esojax.systems import draw_systems
    from esojax.tuning import PAPER_WEIGHTINGS
    from esojax.units import CANONICAL

    family = esojax.get_plant(f"universal{args.order}")
    estimator = esojax.load_estimator(family)
    systems = draw_systems(family, args.systems, args.seed)
    print(f"universal{args.order}, {args.systems} systems, the paper's 7 weightings: regret [%]")
    print(f"{'dt·k':>7s} | {'median':>7s} {'90th pct':>9s} | {'basic ω0 kept: median':>22s}")
    for dtk in args.dtk:
        rig = dataclasses.replace(family, design=dataclasses.replace(CANONICAL, dt=dtk / CANONICAL.k))
        # Canonical but for dt: tuned as is (no units=, which asks for the protocol's dt), as a
        # rig at this period would be by the canonical estimator.
        study = evaluation.tuning_study(estimator, rig, systems, PAPER_WEIGHTINGS, seed=args.seed)
        s = evaluation.tuning_summary(study)
        regret = f"{s['regret_median']:7.2f} {s['regret_p90']:9.2f}"
        print(f"{dtk:7.3f} | {regret} | {s['basic_regret_median']:22.2f}", flush=True)


if __name__ == "__main__":
    main()
