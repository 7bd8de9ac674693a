"""``esojax fit`` benchmark: what a budget buys on this machine, for families that are not the paper's.

    python -m benchmarks.fit [--plants P ...] [--minutes 5 10 20] [--systems 100] [--root runs/bench-fit]
                             [--init m1d]

For each plant family and budget it runs ``esojax fit plant=P out=ROOT/NAME-Mmin minutes=M`` as a
user does (a fresh process; the wall time printed is from its start), then tunes ``--systems``
fresh systems of the family (a stream the fit never saw) for the paper's seven weightings and
prints: the fit's test mean MAPE, the regret J_NN / J_ideal − 1 (median, 90th percentile) against
``ideal_tune``, the shares of systems where the NN choice beats a random ω0 (in expectation over
the design's ω range) and the basic experiment's ω0 (25 at the paper's design). The peer,
measured on the same systems in the same run: the regret of keeping the basic ω0 (what the
engineer has without esojax) and, for m1d and ns, the shipped estimators. Finished entries are
kept in ``ROOT/results.json`` and a rerun skips them (and resumes an interrupted fit).

Goal at 20 minutes: median regret ≤ 1 %, 90th percentile ≤ 5 %.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DEFAULT_PLANTS = ["benchmarks.plants.pendulum:PENDULUM", "benchmarks.plants.friction_arm:FRICTION_ARM"]


def run_fit(plant: str, out: Path, minutes: float, init: str | None) -> float:
    env = dict(os.environ, PYTHONPATH=str(REPO))
    start = time.perf_counter()
    extra = [f"init={init}"] if init else []
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "esojax",
            "fit",
            f"plant={plant}",
            f"out={out}",
            f"minutes={minutes:g}",
            "progress=false",
            *extra,
        ],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
    )
    if proc.returncode != 0:
        raise SystemExit(f"esojax fit failed for {plant}: {proc.stderr.strip()}")
    return time.perf_counter() - start


def study(estimator, plant, systems: int, smooth: float | None = None) -> dict:
    from esojax import evaluation
    from esojax.systems import draw_systems
    from esojax.tuning import PAPER_WEIGHTINGS

    drawn = draw_systems(plant, systems, seed=7_777)
    result = evaluation.tuning_study(estimator, plant, drawn, PAPER_WEIGHTINGS, seed=15_554, smooth=smooth)
    return evaluation.tuning_summary(result)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--plants", nargs="+", default=DEFAULT_PLANTS)
    parser.add_argument("--minutes", nargs="+", type=float, default=[5, 10, 20])
    parser.add_argument("--systems", type=int, default=100)
    parser.add_argument("--root", type=Path, default=REPO / "runs" / "bench-fit")
    parser.add_argument("--init", default=None, help="start every fit from this estimator (e.g. m1d)")
    parser.add_argument(
        "--smooth",
        type=float,
        default=None,
        help="tune with this blur instead of each estimator's own (a finished fit is "
        "not rerun, only its systems tuned again; entries keyed '-smoothS')",
    )
    args = parser.parse_args()
    import esojax
    from esojax import data, evaluation

    results_path = args.root / "results.json"
    results = json.loads(results_path.read_text()) if results_path.exists() else {}
    for plant_arg in args.plants:
        plant = esojax.get_plant(plant_arg)
        for minutes in args.minutes:
            fit_key = f"{plant.name}-{minutes:g}min" + (f"-init-{Path(args.init).name}" if args.init else "")
            key = fit_key + (f"-smooth{args.smooth:g}" if args.smooth is not None else "")
            if key not in results:
                out = args.root / fit_key
                wall = (
                    results[fit_key]["wall_s"]
                    if fit_key in results
                    else run_fit(plant_arg, out, minutes, args.init)
                )
                report = json.loads((out / "report.json").read_text())
                estimator = esojax.load_estimator(plant, out / "estimator")
                entry = {
                    "plant": plant.name,
                    "minutes": minutes,
                    "init": args.init,
                    "wall_s": wall,
                    "smooth": estimator.smooth if args.smooth is None else args.smooth,
                    "test_mape": report["test"]["mean"]["MAPE"],
                    **study(estimator, plant, args.systems, args.smooth),
                }
                if plant.name in ("m1d", "ns"):
                    shipped = esojax.load_estimator(plant)
                    test = data.load(out / "data", "test")
                    pred = evaluation.predict_split(shipped, test)
                    mape = evaluation.accuracy(pred, test["criteria"])["mean"]["MAPE"]
                    entry["shipped"] = {"test_mape": mape, **study(shipped, plant, args.systems, args.smooth)}
                results[key] = entry
                args.root.mkdir(parents=True, exist_ok=True)
                results_path.write_text(json.dumps(results, indent=2))
            print_row(results[key])


def print_row(e: dict) -> None:
    budget = 60 * e["minutes"]
    init = f" init={e['init']}" if e.get("init") else ""
    init += f" smooth={e['smooth']:g}" if e.get("smooth") else ""
    print(
        f"{e['plant']:>14s} {e['minutes']:4g} min{init}: wall {e['wall_s']:6.0f} s "
        f"({e['wall_s'] / budget:.2f}x budget), "
        f"test MAPE {e['test_mape']:5.2f} %, regret median {e['regret_median']:5.2f} % / 90th "
        f"{e['regret_p90']:6.2f} %, beats random ω0 {e['beats_random']:5.1f} %, beats the basic ω0 "
        f"{e['beats_basic']:5.1f} %; peer basic-ω0 regret median {e['basic_regret_median']:.2f} % "
        f"({_ratio(e['basic_regret_median'], e['regret_median'])} the fit's)",
        flush=True,
    )
    if "shipped" in e:
        s = e["shipped"]
        print(
            f"{'':>14s} shipped estimator on the same systems: test MAPE {s['test_mape']:5.2f} %, regret "
            f"median {s['regret_median']:5.2f} % / 90th {s['regret_p90']:6.2f} %, beats random ω0 "
            f"{s['beats_random']:5.1f} %, beats the basic ω0 {s['beats_basic']:5.1f} %",
            flush=True,
        )


def _ratio(peer: float, fit: float) -> str:
    """``"54x"``; a fit whose median regret prints as 0.00 % has no meaningful ratio."""
    return f"{peer / fit:.0f}x" if fit >= 0.005 else "against a median of 0.00 %:"


if __name__ == "__main__":
    main()
