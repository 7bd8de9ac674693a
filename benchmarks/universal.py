"""Zero-shot tuning by the universal estimators on families they never saw (docs/method.md §7).

    python -m benchmarks.universal [--families m1d ns ...] [--systems 100] [--seed 7]
                                   [--out experiments/universal/results.json]

Each family is expressed as a loop in its own units, ``LoopUnits(order, k, ĝ, X)`` with its
design's k, its ĝ and X the largest |x0| it draws, and run on the canonical protocol in those
units (``units.design()``: basic experiment at −6.25·k for 40/k, 1 000 samples of ẑ). For
``--systems`` fresh systems and the paper's seven weightings it prints the regret
J_NN / J_ideal − 1 against ``ideal_tune`` (median, 90th percentile) of the universal estimator
of the family's order, zero-shot, through ``esojax.tune_in_units``. The peers, on the same
systems in the same run: the regret of keeping the basic experiment's observer (what the
engineer has without esojax), that of ``esojax.default_lambdas`` (which runs no experiment at
all) and, where one ships, the family's own estimator on its own design.

Goal: median ≤ 1 %, 90th percentile ≤ 10 % on every family.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DEFAULT_FAMILIES = [
    "m1d",
    "ns",
    "motor_speed",
    "benchmarks.plants.friction_arm:FRICTION_ARM",
    "benchmarks.plants.tank_level:TANK_LEVEL",
    "benchmarks.plants.levitation:LEVITATION",
    "benchmarks.plants.conveyor:CONVEYOR",
    "benchmarks.plants.pendulum:PENDULUM",
    "benchmarks.plants.heater:HEATER",
    "benchmarks.plants.oven:OVEN",
    "benchmarks.plants.ship_heading:SHIP_HEADING",
    "benchmarks.plants.quad_altitude:QUAD_ALTITUDE",
    "benchmarks.plants.hydraulic_axis:HYDRAULIC_AXIS",
]


def family_in_units(name: str, systems: int, seed: int):
    """``(plant, units, in_units, drawn)``: the family ``name``, its ``LoopUnits``, the family on the
    canonical protocol in those units, and ``systems`` fresh systems of it (stream ``seed``)."""
    import esojax
    from esojax.systems import draw_systems
    from esojax.units import LoopUnits

    plant = esojax.get_plant(name)
    units = LoopUnits.of_plant(plant)
    in_units = dataclasses.replace(plant, design=units.design())
    return plant, units, in_units, draw_systems(in_units, systems, seed)


def study(name: str, systems: int, seed: int, risk: float | None = None, paths: dict | None = None) -> dict:
    import esojax
    from esojax import evaluation
    from esojax.tuning import PAPER_WEIGHTINGS

    plant, units, in_units, drawn = family_in_units(name, systems, seed)
    start = time.perf_counter()
    estimator = esojax.load_estimator(f"universal{plant.order}", (paths or {}).get(plant.order))
    zero_shot = evaluation.tuning_study(
        estimator, in_units, drawn, PAPER_WEIGHTINGS, seed=seed, units=units, risk=risk
    )
    row = {
        "family": plant.name,
        "units": dataclasses.asdict(units),
        "risk": risk,
        "universal": evaluation.tuning_summary(zero_shot),
        "universal_per_weighting": [
            evaluation.tuning_summary({k: v[:, [w]] for k, v in zero_shot.items()})
            for w in range(len(PAPER_WEIGHTINGS))
        ],
        "seconds": time.perf_counter() - start,
    }
    try:
        own = esojax.load_estimator(plant)
    except ValueError:  # no estimator ships for the family
        return row
    row["shipped"] = evaluation.tuning_summary(
        evaluation.tuning_study(own, plant, drawn, PAPER_WEIGHTINGS, seed=seed)
    )
    return row


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--families", nargs="+", default=DEFAULT_FAMILIES)
    p.add_argument("--systems", type=int, default=100)
    p.add_argument("--seed", type=int, default=7)
    p.add_argument("--risk", type=float, default=None, help="the universal choice's tune(risk=)")
    p.add_argument("--universal1", type=Path, help="an order-1 estimator directory (default: shipped)")
    p.add_argument("--universal2", type=Path, help="likewise, order 2")
    p.add_argument("--out", type=Path, default=REPO / "experiments" / "universal" / "results.json")
    args = p.parse_args()
    from esojax.io import write_json

    rows = []
    print(f"zero-shot regret J_NN / J_ideal - 1 [%] on {args.systems} systems, the paper's 7 weightings")
    head = f"{'family':16s} {'k':>6s} {'g_hat':>8s} {'X':>6s}"
    print(f"{head} | {'universal':>17s} | {'basic ω0 kept':>17s} | {'default_lambdas':>17s} | shipped")
    for name in args.families:
        row = study(name, args.systems, args.seed, args.risk, {1: args.universal1, 2: args.universal2})
        rows.append(row)
        u, units = row["universal"], row["units"]
        shipped = (
            f"{row['shipped']['regret_median']:6.2f} / {row['shipped']['regret_p90']:6.2f}"
            if "shipped" in row
            else "-"
        )
        print(
            f"{row['family']:16s} {units['k']:6g} {units['g_hat']:8g} {units['x_scale']:6g} | "
            f"{u['regret_median']:6.2f} / {u['regret_p90']:8.2f} | "
            f"{u['basic_regret_median']:6.2f} (median)  | "
            f"{u['default_regret_median']:6.2f} / {u['default_regret_p90']:8.2f} | {shipped}",
            flush=True,
        )
        write_json(args.out, {"systems": args.systems, "seed": args.seed, "risk": args.risk, "rows": rows})
    worst = max(rows, key=lambda r: r["universal"]["regret_p90"])
    print(
        f"worst 90th percentile: {worst['family']} {worst['universal']['regret_p90']:.2f} % (goal <= 10 %); "
        f"worst median {max(r['universal']['regret_median'] for r in rows):.2f} % (goal <= 1 %)"
    )


if __name__ == "__main__":
    main()
