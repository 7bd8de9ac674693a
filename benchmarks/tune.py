"""Tuning benchmark: latency of whole-grid tuning and its quality against the ideal estimator.

    python -m benchmarks.tune [--systems 100] [--seed 0] [--checkpoint-m1d DIR] [--checkpoint-ns DIR]
                             [--plants m1d ns]

Prints
  * compiled ``esojax.tune`` latency over the 1 540 distinct candidates (goal <= 50 ms), beside
    the peer it replaces: the full model applied to all 8 000 ordered candidates, re-encoding ẑ
    for each (the same answer, no factorisation, no deduplication);
  * ``esojax tune`` end to end from process start (goal <= 5 s);
  * over ``--systems`` random systems per plant (sampling ranges of docs/method.md §2.3, the
    paper's weightings in turn): regret J_NN / J_ideal - 1 (median goal <= 1 %, 90th percentile
    <= 5 %) and the share of systems where the NN choice beats a random ω0 ~ U[1, 80] (goal
    >= 95 %); the same with the blurred choice (``smooth=0.75``) and with gradient refinement
    off the grid, and, as the peer, the share for the ideal grid choice (random ω0 is continuous,
    so it can land between grid points nearer the optimum).

The share is printed twice: with one ω0 draw per system (a 0/1 outcome each), and as its
expectation over ω0 ~ U[1, 80] — the fraction of 400 evenly spaced ω0 the choice beats, per
system, averaged. Both estimate the same probability; the second without the draw's noise
(with 100 systems, one draw each, its standard error is about 2 points at 95 %). The expected
share is printed with its standard error over systems (std / sqrt(n)): the spread of which
systems were drawn, which ``--seed`` changes (0 is the figure docs/performance.md quotes).
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import jax
import numpy as np

import esojax
from esojax import evaluation, recording, tuning
from esojax.criteria import cost
from esojax.design import Design
from esojax.estimator import PerformanceEstimator

WEIGHTINGS = {
    "m1d": [{"IAE": 1.0}, {"IAE": 1.0, "IAC": 1.0}, {"IAE": 0.9, "IAC": 0.0998, "IACD": 0.0002}],
    "ns": [
        {"IADEE": 1.0},
        {"IAE": 10.0, "IAC": 1.0},
        {"IAE": 20.0, "IAC": 1.0, "IACD": 0.005},
        {"IAE": 50.0, "IADEE": 0.1},
    ],
}
N_OMEGA0 = 400  # ω0 values for the expected share
SMOOTH = 0.75  # grid steps: the blurred choice's σ
REFERENCE = dict(b1=-12.0, b2=-20.0, b3=0.5, b4=0.5, b5=1.0, b6=0.5, b7=1.0)


def timed(fn, repeats):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        jax.block_until_ready(fn())
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def latency(estimator):
    z = esojax.simulate("m1d", REFERENCE, esojax.bandwidth(25.0, order=2), [-0.5, -0.5], sigma_n=0.01).z_hat
    args = (estimator, z, [-0.5, -0.5], [0.5, 0.5], {"IAE": 1.0, "IAC": 1.0})
    esojax.tune(*args, sigma_n=0.01)
    t_tune = timed(lambda: esojax.tune(*args, sigma_n=0.01).J, 30)
    axis = Design().grid_axis()
    ordered = np.array(list(itertools.product(axis, repeat=3)))
    s = estimator.scaler
    model: PerformanceEstimator = estimator.model
    denormalise = esojax.M1D.criteria_normaliser.denormalise
    apply = jax.jit(lambda p, z, lam, ex: denormalise(model.apply({"params": p}, z, lam, ex)))
    zs = np.broadcast_to(np.asarray(s.z_hat(z)), (len(ordered),) + z.shape)
    extras = np.broadcast_to(np.asarray(s.extras(0.01, [-0.5, -0.5], [0.5, 0.5])), (len(ordered), 5))
    lam = np.asarray(s.lambdas(ordered))

    def naive():
        pred = apply(estimator.params, zs, lam, extras)
        return ordered[int(np.argmin(np.asarray(pred) @ np.array([1.0, 1.0, 0, 0])))]

    naive()
    t_naive = timed(naive, 3)
    print(f"whole-grid tune (1 540 distinct, encoder once): {1e3 * t_tune:8.1f} ms   (goal <= 50 ms)")
    if estimator.calibration is not None:  # the intervals and familiarity's share of it
        bare = dataclasses.replace(estimator, calibration=None)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # TrustUnavailable, by construction here
            esojax.tune(bare, *args[1:], sigma_n=0.01)
            t_bare = timed(lambda: esojax.tune(bare, *args[1:], sigma_n=0.01).J, 30)
        print(
            f"of which intervals + familiarity ({estimator.calibration.systems} calibration systems): "
            f"{1e3 * (t_tune - t_bare):.1f} ms (the choice alone: {1e3 * t_bare:.1f} ms)"
        )
    print(
        f"peer: full model on 8 000 ordered candidates:   {1e3 * t_naive:8.1f} ms   "
        f"-> esojax.tune is {t_naive / t_tune:.0f}x faster"
    )
    rule = esojax.ChoiceRule({"IAE": 1.0, "IAC": 1.0})
    t_rule = timed(lambda: esojax.tune(*args[:4], sigma_n=0.01, rule=rule).J, 30)
    print(f"the same by rule= (esojax.ChoiceRule):          {1e3 * t_rule:8.1f} ms   (goal <= 10 ms)")
    return z


def end_to_end(z, checkpoint):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "rec.csv"
        recording.write_csv(path, z, period=0.01, sigma_n=0.01, x_test0=[-0.5, -0.5], x0=[0.5, 0.5])
        args = [
            sys.executable,
            "-m",
            "esojax",
            "tune",
            f"experiment={path}",
            "weights.IAC=1",
            f"out={Path(tmp) / 'r.json'}",
            f"plot={Path(tmp) / 'l.png'}",
        ]
        if checkpoint:
            args.append(f"checkpoint={checkpoint}")
        times = []
        for _ in range(3):
            start = time.perf_counter()
            subprocess.run(args, check=True, capture_output=True, cwd=tmp)
            times.append(time.perf_counter() - start)
    print(f"esojax tune end to end from process start:    {np.median(times):8.2f} s    (goal <= 5 s)")


def quality(plant_name, estimator, n_systems, seed=0):
    plant = esojax.get_plant(plant_name)
    rng = np.random.default_rng(seed)
    lo, hi = plant.param_bounds()
    omega0 = np.linspace(1.0, 80.0, 2 * N_OMEGA0 + 1)[1::2]  # midpoints: U[1, 80] in expectation
    regrets, beats, expected = [], [], []  # columns: NN grid, NN blurred, NN refined, ideal grid
    for i in range(n_systems):
        weights = WEIGHTINGS[plant_name][i % len(WEIGHTINGS[plant_name])]
        params = rng.uniform(lo, hi)
        sigma = rng.uniform(*plant.sigma_n_range)
        x_test0, x0 = rng.uniform(*plant.x0_range, 2), rng.uniform(*plant.x0_range, 2)
        z = esojax.simulate(
            plant, params, esojax.bandwidth(25.0, plant.order), x_test0, sigma_n=sigma, seed=2 * i
        ).z_hat
        nn = esojax.tune(estimator, z, x_test0, x0, weights, sigma_n=sigma)
        smoothed = esojax.tune(estimator, z, x_test0, x0, weights, sigma_n=sigma, smooth=SMOOTH)
        refined = esojax.tune(estimator, z, x_test0, x0, weights, sigma_n=sigma, refine=True)
        ideal = esojax.ideal_tune(plant, params, x0, weights, sigma_n=sigma, seed=2 * i + 1)
        choices = np.stack(
            [
                nn.lambdas,
                smoothed.lambdas,
                refined.lambdas,
                ideal.lambdas,
                esojax.bandwidth(tuning.random_omega0(rng, plant.design), plant.order),
            ]
        )
        final = esojax.simulate(
            plant,
            params,
            np.concatenate([choices, esojax.bandwidth(omega0, plant.order)]),
            x0,
            sigma_n=sigma,
            seed=2 * i + 1,
            common_noise=True,
        )
        j = np.asarray(cost(final.criteria, weights))
        regrets.append(j[:4] / ideal.J - 1)
        beats.append(j[:4] <= j[4])
        expected.append((j[:4, None] <= j[None, 5:]).mean(axis=1))
    r, b = 100 * np.array(regrets), 100 * np.mean(beats, axis=0)
    e, e_se = 100 * np.mean(expected, axis=0), 100 * np.std(expected, axis=0, ddof=1) / np.sqrt(n_systems)
    print(
        f"{plant_name}: {n_systems} systems  regret median {np.median(r[:, 0]):6.2f} %  (goal <= 1 %)   "
        f"90th pct {evaluation.regret_percentile(r[:, 0], 90):6.2f} %  (goal <= 5 %)   "
        f"NN beats random ω0 in {b[0]:5.1f} % of single draws, "
        f"{e[0]:5.1f} ± {e_se[0]:.1f} % in expectation (goal >= 95 %)"
    )
    for col, label in ((1, f"smooth={SMOOTH}"), (2, "refine=True")):
        print(
            f"{plant_name}:   with {label}: regret median {np.median(r[:, col]):6.2f} %, 90th pct "
            f"{evaluation.regret_percentile(r[:, col], 90):6.2f} %, beats random ω0 in {b[col]:5.1f} % / "
            f"{e[col]:5.1f} ± {e_se[col]:.1f} %"
        )
    print(
        f"{plant_name}:   peer: the ideal grid choice itself beats random ω0 in "
        f"{b[3]:5.1f} % / {e[3]:5.1f} ± {e_se[3]:.1f} %"
    )


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--systems", type=int, default=100)
    p.add_argument("--seed", type=int, default=0, help="draws the systems of the quality figures")
    p.add_argument("--checkpoint-m1d", default=None)
    p.add_argument("--checkpoint-ns", default=None)
    p.add_argument("--plants", nargs="+", choices=["m1d", "ns"], default=["m1d", "ns"])
    args = p.parse_args()
    print(f"devices: {jax.devices()}")
    m1d = esojax.load_estimator("m1d", args.checkpoint_m1d)
    z = latency(m1d)
    end_to_end(z, args.checkpoint_m1d)
    if args.systems:  # --systems 0: the timings only
        for plant in args.plants:
            estimator = m1d if plant == "m1d" else esojax.load_estimator("ns", args.checkpoint_ns)
            quality(plant, estimator, args.systems, args.seed)


if __name__ == "__main__":
    main()
