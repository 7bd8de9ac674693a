"""``esojax demo``: tune the reference M1D loop from one experiment and compare with baselines."""

from __future__ import annotations

import time
import warnings

import numpy as np
from omegaconf import DictConfig

from esojax import plotting
from esojax.config import criterion_weights, estimator_path, option, reference_inputs
from esojax.criteria import cost
from esojax.estimator import load_estimator
from esojax.observer import bandwidth
from esojax.plants import get_plant
from esojax.simulation import simulate, trajectory
from esojax.tuning import bandwidth_choice, ideal_tune, tune
from esojax.warning_categories import UnfamiliarRecording

__all__ = ["run"]


def run(cfg: DictConfig) -> dict:
    family = get_plant(cfg.plant.name)
    plant = family.name
    params, sigma_n, x_test0, x0 = reference_inputs(family, cfg)
    weights = criterion_weights(cfg)
    plot_path = None if cfg.plot is None else plotting.figure_path(cfg.plot, "plot")
    estimator = load_estimator(family, estimator_path(cfg))  # a bad one refused before any work
    basic_seed = option(cfg, "seed", int)
    final_seed = basic_seed + 1
    design = family.design
    omega0 = design.basic_omega0
    print(
        f"1. basic experiment on {plant} {params}: ω0 = {omega0:g} from x_test0 = {x_test0}, σn = {sigma_n}"
    )
    z_hat = simulate(
        family, params, bandwidth(omega0, family.order), x_test0, sigma_n=sigma_n, seed=basic_seed
    ).z_hat
    with warnings.catch_warnings():  # compile once, then time: the timed call warns, once
        warnings.simplefilter("ignore", UnfamiliarRecording)
        tune(estimator, z_hat, x_test0, x0, weights, sigma_n=sigma_n)
    start = time.perf_counter()
    nn = tune(estimator, z_hat, x_test0, x0, weights, sigma_n=sigma_n)
    latency = time.perf_counter() - start
    print(
        f"2. NN tuning over {len(nn.candidates)} distinct candidates in {1e3 * latency:.1f} ms: "
        f"λ = {np.round(nn.lambdas, 2).tolist()}"
    )
    print(f"   {_familiarity(nn)}")
    print("3. ideal tuning: every candidate simulated on the true plant (the ground truth)")
    ideal = ideal_tune(family, params, x0, weights, sigma_n=sigma_n, seed=final_seed)
    best_bw = bandwidth_choice(ideal)
    choices = {
        "NN-tuned": nn.lambdas,
        "ideal": ideal.lambdas,
        "best bandwidth": best_bw.lambdas,
        f"ω0 = {omega0:g}": np.asarray(bandwidth(omega0, family.order)),
    }
    rows, records = [], {}
    for name, lam in choices.items():
        rollout, record = trajectory(family, params, lam, x0, sigma_n=sigma_n, seed=final_seed)
        j = float(cost(rollout.criteria, weights))
        rows.append((name, lam, j))
        records[name] = record
    j_ideal = rows[1][2]
    table = [f"\n{'':16s} {'λ':>26s} {'true J':>10s} {'regret':>9s}"]
    for name, lam, j in rows:
        regret = 100 * (j / j_ideal - 1)
        table.append(f"{name:16s} {str(np.round(lam, 1).tolist()):>26s} {j:10.5g} {regret:8.2f}%")
    label = " + ".join(f"{v:g}·{k}" for k, v in weights.items())
    interval = (
        ""
        if nn.J_interval is None
        else f", its 90 % interval [{nn.J_interval[0]:.5g}, {nn.J_interval[1]:.5g}]"
    )
    table.append(f"(J = {label}; the NN predicted J = {nn.J:.5g} for its choice{interval})")
    print("\n".join(table))
    if plot_path is not None:
        title = f"{plant} reference case, J = {label}"
        plotting.save(plotting.compare_transients(records, title=title, dt=design.dt), plot_path)
        print(f"figure: {plot_path}")
    return {name: {"lambdas": lam.tolist(), "J": j} for name, lam, j in rows}


def _familiarity(result) -> str:
    """Whether the estimator knows recordings like this one (docs/method.md §8.2), in a line."""
    if result.familiar is None:
        return "familiarity: unknown (the estimator carries no calibration)"
    if result.novelty is None:  # no calibration, but a state or noise outside the training ranges
        return "familiarity: UNFAMILIAR, outside the estimator's training ranges (the warning above)"
    score = f"novelty {result.novelty:.3g}, threshold {result.novelty_threshold:.3g}"
    if result.familiar:
        return f"familiarity: like the recordings the estimator was trained on ({score})"
    return f"familiarity: UNFAMILIAR ({score}; the warning above): the interval may not hold"
