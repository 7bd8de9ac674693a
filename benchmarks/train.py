"""Estimator throughput: training and inference samples per second, per architecture.

    python benchmarks/train.py [--steps 30] [--presets paper lean]

Synthetic batches of the real shapes (ẑ (128, 1000, 3)), so it runs from a clean checkout.
Training: jitted Adam steps at batch 128 (the paper's recipe). Inference: the full model
on batches of 512, and the tuning path (encoder once, head over the 1 540 grid candidates),
each as samples (or candidates) per second. The ratio column compares each preset with
the paper's architecture measured in the same run.
"""

from __future__ import annotations

import argparse
import time

import jax
import numpy as np
from flax.training import train_state

from esojax.estimator import InputScaler, build_model, init_params
from esojax.training import TrainConfig, make_optimizer, train_step


def synthetic_batch(rng, n):
    return {
        "z_hat_test": rng.normal(size=(n, 1000, 3)).astype(np.float32),
        "lambdas": rng.uniform(-80, -1, (n, 3)).astype(np.float32),
        "sigma_n": rng.uniform(0, 0.02, n).astype(np.float32),
        "x_test0": rng.uniform(-3, 3, (n, 2)).astype(np.float32),
        "x0": rng.uniform(-3, 3, (n, 2)).astype(np.float32),
        "criteria": rng.uniform(0.1, 5, (n, 4)).astype(np.float32),
    }


def measure(preset, steps, rng):
    model = build_model(preset)
    scaler = InputScaler((-5.0, -5.0, -50.0), (5.0, 5.0, 50.0), 0.02, -np.pi, np.pi)
    state = train_state.TrainState.create(apply_fn=model.apply, params=init_params(model, jax.random.key(0)),
                                          tx=make_optimizer(TrainConfig(), 100))
    batch = synthetic_batch(rng, 128)
    kw = dict(model=model, plant="m1d", scaler=scaler, loss="mse")
    state, loss = train_step(state, batch, **kw)
    jax.block_until_ready(loss)
    start = time.perf_counter()
    for _ in range(steps):
        state, loss = train_step(state, batch, **kw)
    jax.block_until_ready(loss)
    train_rate = steps * 128 / (time.perf_counter() - start)

    apply = jax.jit(lambda p, z, lam, ex: model.apply({"params": p}, z, lam, ex))
    big = synthetic_batch(rng, 512)
    z, lam = scaler.z_hat(big["z_hat_test"]), scaler.lambdas(big["lambdas"])
    ex = scaler.extras(big["sigma_n"], big["x_test0"], big["x0"])
    jax.block_until_ready(apply(state.params, z, lam, ex))
    start = time.perf_counter()
    for _ in range(max(steps // 5, 2)):
        out = apply(state.params, z, lam, ex)
    jax.block_until_ready(out)
    infer_rate = max(steps // 5, 2) * 512 / (time.perf_counter() - start)
    return train_rate, infer_rate


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=30)
    p.add_argument("--presets", nargs="+", default=["paper", "lean"])
    args = p.parse_args()
    rng = np.random.default_rng(0)
    print(f"devices: {jax.devices()}")
    results = {preset: measure(preset, args.steps, rng) for preset in args.presets}
    base = results.get("paper")
    print(f"{'model':8s} {'train samples/s':>16s} {'inference samples/s':>20s} {'train ratio vs paper':>21s}")
    for preset, (tr, inf) in results.items():
        ratio = f"{tr / base[0]:.2f}x" if base else "-"
        print(f"{preset:8s} {tr:16.0f} {inf:20.0f} {ratio:>21s}")


if __name__ == "__main__":
    main()
