"""Estimator throughput on 1 and on all CPU devices in one run: training, inference, tuning, GFLOP/s.

    python -m benchmarks.train [--steps 20] [--presets lean paper] [--group 16]

Three layouts, each in a fresh subprocess (``JAX_NUM_CPU_DEVICES`` is fixed when JAX starts):
one CPU device (``JAX_NUM_CPU_DEVICES=1``); one device per core, as ``esojax.use_every_core()`` sets up,
with training and inference on ``devices=auto`` (one device per process on CPUs, what
``esojax train`` does); and the same devices with the work split over all of them
(``devices=all``). Synthetic batches of the real shapes (ẑ ``(·, 1000, 3)``), so it runs from
a clean checkout. For each model preset it prints:

* grouped training: 32 groups of ``--group`` labels a step, ẑ encoded once per group, log-ratio
  loss plus the within-group term, data parallel over the devices as ``esojax train`` runs it;
  labels per second;
* ungrouped training: batch 128 (the paper's recipe), labels (= samples) per second;
* inference: :meth:`Estimator.predict_rows` on batches of 512 experiments (split over the
  devices), samples per second;
* the achieved GFLOP/s of the grouped train step (XLA's own count of the step's flops over its
  time) beside a same-run peak: a 2048² float32 matmul split over the same devices;

and, once, the whole-grid ``esojax.tune`` latency with the shipped M1D estimator (1 540
candidates; median of 50), and the same grid split over the devices (:meth:`predict_on_grid`
on a sharded index: the peer that shows whether splitting it pays). Ratios: each figure
against the same figure on one device, measured in the same run.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

import numpy as np

SCALER_RANGES = dict(
    z_low=(-5.0, -5.0, -50.0),
    z_high=(5.0, 5.0, 50.0),
    sigma_max=0.02,
    x_low=-np.pi,
    x_high=np.pi,
    lambda_low=-80.0,
    lambda_high=-1.0,
)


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


def median_time(fn, repeats):
    """Median seconds of ``fn`` after one warm-up call (compilation excluded)."""
    import jax
    from tune import timed  # this folder's tune.py: the same timer as the tune benchmark

    jax.block_until_ready(fn())
    return timed(fn, repeats)


def worker(args) -> dict:
    """Every figure for each split this process has (``auto``, and ``all`` with several devices),
    the splits alternating over ``--repeats`` rounds; medians."""
    import jax
    from flax.training import train_state
    from jax.sharding import NamedSharding, PartitionSpec

    import esojax
    from esojax import parallel
    from esojax.estimator import Estimator, InputScaler, build_model, init_params, predict_criteria_on_grid
    from esojax.training import TrainConfig, make_optimizer, step_rate, train_step

    rng = np.random.default_rng(0)
    scaler = InputScaler(**SCALER_RANGES)
    m1d = esojax.M1D
    normaliser = m1d.criteria_normaliser
    splits = ["auto", "all"] if jax.device_count() > 1 else ["auto"]
    rounds = {split: [] for split in splits}

    estimator = esojax.load_estimator("m1d")
    from tune import REFERENCE

    z = esojax.simulate("m1d", REFERENCE, esojax.bandwidth(25.0, order=2), [-0.5, -0.5], sigma_n=0.01).z_hat
    tune_args = (estimator, z, [-0.5, -0.5], [0.5, 0.5], {"IAE": 1.0, "IAC": 1.0})
    axis, index = estimator.design.grid(estimator.order + 1)
    embedding = estimator.embed(z)
    xt, x0 = np.array([-0.5, -0.5]), np.array([0.5, 0.5])

    def measure(split) -> dict:
        mesh = parallel.data_mesh(split, local=True)
        out = {"devices": mesh.size}
        for preset in args.presets:
            model = build_model(preset)
            kw = dict(normaliser=normaliser, scaler=scaler, devices=split)
            grouped_batch = synthetic_batch(rng, 32, args.group)
            grouped = (
                32
                * args.group
                * step_rate(model, grouped_batch, steps=args.steps, loss="log_mse", rank_weight=2.0, **kw)
            )
            ungrouped = 128 * step_rate(model, synthetic_batch(rng, 128), steps=args.steps, loss="mse", **kw)
            params = init_params(model, jax.random.key(0), m1d.design.n_samples, m1d.order)
            # XLA's flop count of the same grouped step, compiled for one device.
            state = train_state.TrainState.create(
                apply_fn=model.apply, params=params, tx=make_optimizer(TrainConfig(), 100)
            )
            cost = (
                train_step.lower(
                    state,
                    grouped_batch,
                    model=model,
                    loss="log_mse",
                    rank_weight=2.0,
                    normaliser=normaliser,
                    scaler=scaler,
                )
                .compile()
                .cost_analysis()
            )
            cost = cost[0] if isinstance(cost, list) else cost
            rows = synthetic_batch(rng, 512)
            rows = tuple(rows[k] for k in ("z_hat_test", "lambdas", "sigma_n", "x_test0", "x0"))
            untrained = Estimator("m1d", preset, scaler, params, normaliser, m1d.design)
            inference = 512 / median_time(lambda e=untrained, r=rows: e.predict_rows(*r, devices=split), 10)
            out[preset] = {
                "grouped": grouped,
                "ungrouped": ungrouped,
                "inference": inference,
                "gflops": float(cost["flops"]) * grouped / (32 * args.group) / 1e9,
            }
        a = jax.device_put(
            rng.normal(size=(2048, 2048)).astype(np.float32),
            NamedSharding(mesh, PartitionSpec(parallel.BATCH_AXIS)),
        )
        b = jax.device_put(
            rng.normal(size=(2048, 2048)).astype(np.float32), NamedSharding(mesh, PartitionSpec())
        )
        matmul = jax.jit(lambda a, b: a @ b)
        out["peak_gflops"] = 2 * 2048**3 / median_time(lambda: matmul(a, b), 10) / 1e9
        if split == "auto":  # what esojax.tune does: the grid on one device
            out["tune_ms"] = 1e3 * median_time(lambda: esojax.tune(*tune_args, sigma_n=0.01).J, 50)
            out["grid_ms"] = 1e3 * median_time(
                lambda: estimator.predict_on_grid(embedding, axis, index, 0.01, xt, x0), 50
            )
        else:  # the peer: the grid's candidates split over the devices
            params = estimator.replicated_params(mesh)
            e = jax.device_put(embedding, NamedSharding(mesh, PartitionSpec()))
            split_index = NamedSharding(mesh, PartitionSpec(parallel.BATCH_AXIS))
            out["grid_ms"] = 1e3 * median_time(
                lambda: predict_criteria_on_grid(
                    estimator.model,
                    estimator.scaler,
                    estimator.criteria_normaliser,
                    params,
                    e,
                    axis,
                    jax.device_put(index, split_index),
                    0.01,
                    xt,
                    x0,
                ),
                50,
            )
        return out

    for _ in range(args.repeats):
        for split in splits:
            rounds[split].append(measure(split))
    return {split: jax.tree.map(lambda *x: float(np.median(x)), *r) for split, r in rounds.items()}


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=20)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--presets", nargs="+", default=["lean", "paper"])
    p.add_argument("--group", type=int, default=16)
    p.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.worker:
        print(json.dumps(worker(args)))
        return
    cores = len(os.sched_getaffinity(0))
    results = {}
    for n in (1, cores):
        env = dict(os.environ, JAX_NUM_CPU_DEVICES=str(n))
        command = [
            sys.executable,
            __file__,
            "--worker",
            "--steps",
            str(args.steps),
            "--group",
            str(args.group),
            "--repeats",
            str(args.repeats),
            "--presets",
            *args.presets,
        ]
        run = subprocess.run(command, env=env, capture_output=True, text=True, check=True)
        found = json.loads(run.stdout.strip().splitlines()[-1])
        results["1 device" if n == 1 else f"{n} dev, auto"] = found["auto"]
        if "all" in found:
            results[f"{n} dev, all"] = found["all"]
    base, default = results["1 device"], results[f"{cores} dev, auto"]
    print(
        f"cores: {cores}; medians of {args.repeats} rounds; '{cores} dev' = one CPU device per core as "
        "use_every_core() sets up, training on devices=auto (one per process on CPUs), inference on all; "
        "'all' = everything split over the devices (peer); ratio: esojax's default against 1 device"
    )
    best = {"grouped": "auto", "ungrouped": "auto", "gflops": "auto", "inference": "all"}
    for preset in args.presets:
        print(f"model={preset}")
        for key, label, unit in (
            ("grouped", f"grouped training (32 x {args.group})", "labels/s"),
            ("ungrouped", "ungrouped training (batch 128)", "labels/s"),
            ("inference", "inference (predict_rows, 512)", "samples/s"),
            ("gflops", "grouped train step", "GFLOP/s"),
        ):
            cells = "  ".join(
                f"{n}: {r[preset][key]:7.0f}"
                if key != "gflops"
                else f"{n}: {r[preset][key]:4.0f} of {r['peak_gflops']:3.0f}"
                for n, r in results.items()
            )
            mine = results.get(f"{cores} dev, {best[key]}", default)[preset][key]
            print(f"  {label:32s} {unit:9s} {cells}   -> {mine / base[preset][key]:.2f}x")
    print(
        f"whole-grid esojax.tune (1 540 candidates)  1 device: {base['tune_ms']:5.2f} ms  "
        f"{cores} dev: {default['tune_ms']:5.2f} ms"
    )
    cells = "  ".join(f"{n}: {r['grid_ms']:5.2f} ms" for n, r in results.items())
    print(f"  its head pass                           {cells}")


if __name__ == "__main__":
    main()
