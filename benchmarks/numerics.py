"""Worst relative error of esojax.simulate against the float64 reference, in float32 and in float64.

    python -m benchmarks.numerics [--loops 24]

Each precision runs in a fresh subprocess (``JAX_ENABLE_X64`` is process-wide): random systems
of both plants from their sampling ranges (docs/method.md §2.3), λ = −80 ×3 and (−80, −1, −1)
included, noise-free and noisy (the reference fed the very noise esojax drew), against the
NumPy reference of ``tests/reference.py``. Printed: the worst relative error over the four
criteria and over ẑ (relative to each channel's largest value), per precision, and the ratio
float32 / float64. Goals: float64 ≤ 1e-9; float32 about 1e-4 (within 5e-3).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import zlib
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]


def worker(loops: int) -> dict:
    import esojax
    from esojax.criteria import CRITERIA
    from esojax.noise import unit_noise
    from esojax.simulation import loop_keys
    from tests.reference import M1D_REF, NS_REF, simulate_ref
    from tests.test_simulation import draw_cases

    dtype = np.float64 if esojax.data.precision() == "float64" else np.float32
    worst = {}
    for name, plant, ref_plant in (("m1d", esojax.M1D, M1D_REF), ("ns", esojax.NS, NS_REF)):
        params, lambdas, x0 = draw_cases(plant, loops, np.random.default_rng(zlib.crc32(name.encode())))
        named = dict(zip(plant.param_names, params.T, strict=True))
        for sigma in (0.0, 0.02):
            result = esojax.simulate(plant, params, lambdas, x0, sigma_n=np.full(loops, sigma), seed=5)
            noise = None
            if sigma:
                keys = loop_keys(5, np.arange(loops))
                xi = [np.asarray(unit_noise(k, 10_000, dtype), np.float64) for k in keys]
                noise = sigma * np.stack(xi)
            ref = simulate_ref(ref_plant, named, lambdas, x0, noise=noise)
            true = ref["criteria"]
            criteria = max(
                float(np.max(np.abs(result.criteria[c] - true[c]) / np.abs(true[c]))) for c in CRITERIA
            )
            scale = np.abs(ref["z_hat"]).max(axis=1, keepdims=True)
            z_hat = float(np.max(np.abs(result.z_hat - ref["z_hat"]) / scale))
            key = f"{name}, {'noisy' if sigma else 'noise-free'}"
            worst[key] = {"criteria": criteria, "z_hat": z_hat}
    return worst


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--loops", type=int, default=24)
    p.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.worker:
        print(json.dumps(worker(args.loops)))
        return
    found = {}
    for precision, flag in (("float32", "0"), ("float64", "1")):
        env = dict(os.environ, JAX_ENABLE_X64=flag)
        run = subprocess.run(
            [sys.executable, "-m", "benchmarks.numerics", "--worker", "--loops", str(args.loops)],
            env=env,
            cwd=REPO,
            capture_output=True,
            text=True,
            check=True,
        )
        found[precision] = json.loads(run.stdout.strip().splitlines()[-1])
    print(
        f"worst relative error against the float64 reference, {args.loops} random systems per plant and case"
    )
    print(f"{'case':22s} {'float32 criteria':>17s} {'ẑ':>9s}   {'float64 criteria':>17s} {'ẑ':>9s}")
    for case in found["float32"]:
        a, b = found["float32"][case], found["float64"][case]
        print(f"{case:22s} {a['criteria']:17.2e} {a['z_hat']:9.2e}   {b['criteria']:17.2e} {b['z_hat']:9.2e}")
    worst = {p: max(max(v.values()) for v in f.values()) for p, f in found.items()}
    print(
        f"worst: float32 {worst['float32']:.2e} (goal <= 5e-3), "
        f"float64 {worst['float64']:.2e} (goal <= 1e-9)"
        f"   -> float64 is {worst['float32'] / worst['float64']:.0e}x closer"
    )


if __name__ == "__main__":
    main()
