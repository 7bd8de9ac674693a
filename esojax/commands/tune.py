"""``esojax tune``: λ, gains and predicted criteria for a recorded basic experiment."""

from __future__ import annotations

import json

import numpy as np
from omegaconf import DictConfig

from esojax import plotting, recording
from esojax.cli import UserError
from esojax.commands import criteria_values, criterion_weights, estimator_path, option, state
from esojax.criteria import CRITERIA
from esojax.estimator import load_estimator
from esojax.io import atomic_write
from esojax.plants import get_plant
from esojax.tuning import tune


def run(cfg: DictConfig) -> dict:
    # The options first: a mistyped one is named before any file is read.
    weights = criterion_weights(cfg)
    constraints = criteria_values(cfg, "constraints") or None
    smooth = option(cfg, "smooth", float, 0.0, optional=True)
    refine = option(cfg, "refine", bool)
    given = {
        key: (option(cfg, key, float, 0.0) if key == "sigma_n" else state(cfg[key], key))
        for key in recording.METADATA
        if cfg[key] is not None
    }
    plant = get_plant(cfg.plant.name)
    # The estimator next: one of another design is named before the recording is read against it.
    estimator = load_estimator(plant, estimator_path(cfg))
    z_hat, meta = recording.read(cfg.recording, plant.design, plant.order)
    inputs = {}
    for key in recording.METADATA:
        if key in given:
            inputs[key] = given[key]
            continue
        value = meta.get(key)
        if value is None:
            raise UserError(f"{key} is neither in {cfg.recording} nor given as {key}=...")
        # A first-order state may be one number, in the file as on the command line.
        inputs[key] = float(value) if key == "sigma_n" else state(value, key)
    smooth = estimator.smooth if smooth is None else smooth
    result = tune(
        estimator,
        z_hat,
        inputs["x_test0"],
        inputs["x0"],
        weights,
        sigma_n=inputs["sigma_n"],
        constraints=constraints,
        smooth=smooth,
        refine=refine,
    )
    print(f"λ = {np.round(result.lambdas, 3).tolist()}")
    print(f"l = {np.round(result.gains, 3).tolist()}")
    print("predicted: " + ", ".join(f"{n} = {result.predicted[n]:.4g}" for n in CRITERIA))
    print(f"J = {result.J:.6g}  (weights {weights})")
    summary = {
        "plant": plant.name,
        "experiment": str(cfg.recording),
        "weights": weights,
        "constraints": constraints or {},
        "smooth": smooth,
        "lambdas": result.lambdas.tolist(),
        "gains": result.gains.tolist(),
        "predicted": result.predicted,
        "J": result.J,
        **inputs,
    }
    atomic_write(cfg.out, lambda f: f.write(json.dumps(summary, indent=2).encode()))
    if cfg.plot:
        fig = plotting.landscape(result, title=f"{plant.name}: predicted J")
        atomic_write(cfg.plot, lambda f: fig.savefig(f, format="png", dpi=110))
    return summary
