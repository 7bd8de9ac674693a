"""Estimator throughput: training and inference samples per second, per architecture.

    python benchmarks/train.py [--steps 30] [--presets paper lean]

Synthetic batches of the real shapes (ẑ (128, 1000, 3)), so it runs from a clean checkout.
Training: jitted Adam steps at batch 128 (the paper's recipe). Inference: the full model
on batches of 512, and the tuning path (encoder once, head over the 1 540 grid candidates),
each as samples (or candidates) per second. The ratio column compares each preset with
the paper's architecture measured in the same run.

Grouped training (``--group K``, default 16; a split made with ``esojax generate group=K``):
32 groups of K labels a step, ẑ encoded once per group, with the ranking term on; printed as
labels per second against the same model's ungrouped batch-128 steps.
"""

from __future__ import annotations

import argparse
import time

import jax
import numpy as np

import esojax
from esojax.estimator import InputScaler, build_model, init_params
from esojax.training import step_rate


def synthetic_batch(rng, n, group=1):
    per_final = (n,) if group == 1 else (n, group)
    return {
        "z_hat_test": rng.normal(size=(n, 1000, 3)).astype(np.float32),
        "lambdas": rng.uniform(-80, -1, per_final + (3,)).astype(np.float32),
        "sigma_n": rng.uniform(0, 0.02, n).astype(np.float32),
        "x_test0": rng.uniform(-3, 3, (n, 2)).astype(np.float32),
        "x0": rng.uniform(-3, 3, (n, 2)).astype(np.float32),
        "criteria": rng.uniform(0.1, 5, per_final + (4,)).astype(np.float32),
    }


SCALER = InputScaler((-5.0, -5.0, -50.0), (5.0, 5.0, 50.0), 0.02, -np.pi, np.pi)


def train_rate(model, batch, labels, steps, **kw):
    """Labels per second of jitted Adam steps on one batch, compilation excluded."""
    kw = dict(normaliser=esojax.M1D.criteria_normaliser, scaler=SCALER) | kw
    return labels * step_rate(model, batch, steps=steps, **kw)


def measure(preset, steps, rng):
    model = build_model(preset)
    params = init_params(model, jax.random.key(0))
    rate = train_rate(model, synthetic_batch(rng, 128), 128, steps, loss="mse")

    apply = jax.jit(lambda p, z, lam, ex: model.apply({"params": p}, z, lam, ex))
    big = synthetic_batch(rng, 512)
    z, lam = SCALER.z_hat(big["z_hat_test"]), SCALER.lambdas(big["lambdas"])
    ex = SCALER.extras(big["sigma_n"], big["x_test0"], big["x0"])
    jax.block_until_ready(apply(params, z, lam, ex))
    start = time.perf_counter()
    for _ in range(max(steps // 5, 2)):
        out = apply(params, z, lam, ex)
    jax.block_until_ready(out)
    infer_rate = max(steps // 5, 2) * 512 / (time.perf_counter() - start)
    return rate, infer_rate


def measure_grouped(preset, steps, rng, group):
    model = build_model(preset)
    grouped = train_rate(model, synthetic_batch(rng, 32, group), 32 * group, steps, loss="log_mse",
                         rank_weight=2.0)
    ungrouped = train_rate(model, synthetic_batch(rng, 128), 128, steps, loss="log_mse")
    return grouped, ungrouped


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=30)
    p.add_argument("--presets", nargs="+", default=["paper", "lean"])
    p.add_argument("--group", type=int, default=16)
    args = p.parse_args()
    rng = np.random.default_rng(0)
    print(f"devices: {jax.devices()}")
    results = {preset: measure(preset, args.steps, rng) for preset in args.presets}
    base = results.get("paper")
    print(f"{'model':8s} {'train samples/s':>16s} {'inference samples/s':>20s} {'train ratio vs paper':>21s}")
    for preset, (tr, inf) in results.items():
        ratio = f"{tr / base[0]:.2f}x" if base else "-"
        print(f"{preset:8s} {tr:16.0f} {inf:20.0f} {ratio:>21s}")
    print(f"grouped training, 32 groups x {args.group} labels a step (ẑ encoded once per group):")
    for preset in args.presets:
        grouped, ungrouped = measure_grouped(preset, args.steps, rng, args.group)
        print(f"{preset:8s} {grouped:10.0f} labels/s   peer, ungrouped batch 128: {ungrouped:8.0f} labels/s"
              f"   -> {grouped / ungrouped:.1f}x")


if __name__ == "__main__":
    main()
