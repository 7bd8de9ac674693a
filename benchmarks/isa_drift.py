"""How far each number the tests pin (tests/pinned.py) moves with the CPU's instruction set.

    python -m benchmarks.isa_drift [--isa default AVX512 AVX2 AVX SSE4_2] [--loops 12]

Each instruction set runs in fresh subprocesses with ``XLA_FLAGS=--xla_cpu_max_isa=<isa>``
(XLA then compiles what a CPU with only that set would run; a set above the machine's is the
machine's own), once in float32 and once with ``JAX_ENABLE_X64=1``. Printed, per pinned
quantity and instruction set: its deviation from the pinned value (relative, or how many
dataset digests still match), and its tolerance in tests/pinned.py divided by the worst
deviation over the sets: the margin a CPU that none of them stands for has left.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
ISAS = ("default", "AVX512", "AVX2", "AVX", "SSE4_2")


def worker(loops: int) -> dict:
    """The pinned quantities' deviations in this process (float32 or float64 as it runs)."""
    import esojax
    from benchmarks.numerics import worker as reference_errors
    from tests import pinned

    worst_reference = max(max(case.values()) for case in reference_errors(loops).values())
    if esojax.data.precision() == "float64":
        return {"float64 vs reference": worst_reference}
    found = {"float32 vs reference": worst_reference}
    for plant, pinned_values in sorted(pinned.SHIPPED_PREDICTIONS.items()):
        drift = np.abs(pinned.shipped_predictions(plant) / np.asarray(pinned_values) - 1).max()
        found[f"shipped {plant} predictions"] = float(drift)
    criteria = pinned.reference_case_criteria()
    found["reference case criteria"] = float(np.abs(criteria / pinned.REFERENCE_CASE_CRITERIA - 1).max())
    made = {}
    for case in pinned.SPLIT_CASES:
        with tempfile.TemporaryDirectory() as out:
            made[case] = pinned.split_digests(case, Path(out))
    for isa, pinned_digests in pinned.SPLIT_DIGESTS.items():
        pairs = [(made[c][name], want) for c, d in pinned_digests.items() for name, want in d.items()]
        found[f"split digests, {isa} set"] = f"{sum(a == b for a, b in pairs)}/{len(pairs)}"
    found["isa class the tests pick"] = str(pinned.isa_class())
    return found


def tolerances() -> dict:
    from tests import pinned

    shipped = {f"shipped {p} predictions": pinned.SHIPPED_RTOL for p in pinned.SHIPPED_PREDICTIONS}
    return shipped | {
        "reference case criteria": pinned.REFERENCE_CASE_RTOL,
        "float32 vs reference": pinned.FLOAT32_RTOL,
        "float64 vs reference": pinned.FLOAT64_RTOL,
    }


def run_worker(isa: str, x64: bool, loops: int) -> dict:
    env = dict(os.environ, JAX_ENABLE_X64="1" if x64 else "0", JAX_PLATFORMS="cpu")
    flags = env.get("XLA_FLAGS", "")
    if isa != "default":
        flags += f" --xla_cpu_max_isa={isa}"
    env["XLA_FLAGS"] = flags.strip()
    run = subprocess.run(
        [sys.executable, "-m", "benchmarks.isa_drift", "--worker", "--loops", str(loops)],
        env=env,
        capture_output=True,
        text=True,
        cwd=REPO,
    )
    if run.returncode != 0:
        raise SystemExit(f"{isa}: the worker failed:\n{run.stderr[-2000:]}")
    return json.loads(run.stdout.strip().splitlines()[-1])


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--isa", nargs="+", default=list(ISAS), help="XLA instruction sets (default: all)")
    p.add_argument("--loops", type=int, default=12, help="random systems per plant against the reference")
    p.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.worker:
        print(json.dumps(worker(args.loops)))
        return
    found = {isa: run_worker(isa, False, args.loops) | run_worker(isa, True, args.loops) for isa in args.isa}
    rows = list(found[args.isa[0]])
    limits = tolerances()
    print(f"deviation from the pinned value per XLA instruction set (--xla_cpu_max_isa), {args.loops} loops")
    print(
        f"{'quantity':30s}" + "".join(f"{isa:>11s}" for isa in args.isa) + f"{'tolerance':>11s}{'margin':>9s}"
    )
    for row in rows:
        values = [found[isa][row] for isa in args.isa]
        if isinstance(values[0], str):
            print(f"{row:30s}" + "".join(f"{v:>11s}" for v in values) + f"{'exact':>11s}")
            continue
        worst = max(values)
        margin = f"{limits[row] / worst:8.0f}x" if worst > 0 else "   (none)"
        print(f"{row:30s}" + "".join(f"{v:11.1e}" for v in values) + f"{limits[row]:11.0e}" + margin)


if __name__ == "__main__":
    main()
