"""Pieces shared by the tuning experiments: paper-size splits, and NN vs ideal vs baselines."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from esojax import data
from esojax.criteria import CRITERIA, cost
from esojax.observer import bandwidth
from esojax.plants import Plant, get_plant
from esojax.simulation import simulate, trajectory
from esojax.systems import System
from esojax.tuning import bandwidth_choice, ideal_tune, random_omega0, tune

__all__ = ["compare", "paper_split", "setup_plants", "transients"]


def setup_plants(setups) -> dict[str, Plant]:
    """The families a list of setups names (each setup's ``plant`` and ``estimator_plant``), by
    the name given: resolved once, before any run, so an unknown one is named first."""
    names = dict.fromkeys(name for s in setups for name in (s.plant, s.get("estimator_plant", s.plant)))
    return {name: get_plant(name) for name in names}


def paper_split(plant: Plant, split: str, path: Path, seed: int) -> None:
    """Generate ``path/split`` at the paper's size unless a complete split is there already, of
    any size (one made by hand, smaller or larger, is used as it is); an interrupted one resumes."""
    manifest = Path(path) / split / "manifest.json"
    if manifest.exists() and json.loads(manifest.read_text()).get("complete"):
        return
    data.generate(plant, split, data.PAPER_SIZES[split], seed, path)


def compare(plant: Plant, estimator, system: System, weights: dict, seed: int, rng=None, ideal: bool = True):
    """Basic experiment, NN tuning, and the true J of NN / ideal / bandwidth / random ω0.

    Every final experiment uses the same noise realisation (``seed + 1``).
    """
    design = plant.design
    basic = bandwidth(design.basic_omega0, plant.order)
    z = simulate(plant, system.params, basic, system.x_test0, sigma_n=system.sigma_n, seed=seed).z_hat
    nn = tune(estimator, z, system.x_test0, system.x0, weights, sigma_n=system.sigma_n)
    out = {"nn": nn}
    choices = {"nn": nn.lambdas}
    if ideal:
        truth = ideal_tune(plant, system.params, system.x0, weights, sigma_n=system.sigma_n, seed=seed + 1)
        out["ideal"], out["bandwidth"] = truth, bandwidth_choice(truth)
        choices |= {"ideal": truth.lambdas, "bandwidth": out["bandwidth"].lambdas}
    if rng is not None:
        choices["random"] = np.asarray(bandwidth(random_omega0(rng, design), plant.order))
    names = list(choices)
    final = simulate(
        plant,
        system.params,
        np.stack([choices[k] for k in names]),
        system.x0,
        sigma_n=system.sigma_n,
        seed=seed + 1,
        common_noise=True,
    )
    j = np.asarray(cost(final.criteria, weights))
    out["lambdas"] = choices
    out["J"] = dict(zip(names, j.tolist(), strict=True))
    rows = zip(names, final.criteria_array, strict=True)
    out["criteria"] = {name: dict(zip(CRITERIA, row.tolist(), strict=True)) for name, row in rows}
    return out


def transients(plant: Plant, system: System, lambdas, seed: int):
    _, record = trajectory(plant, system.params, lambdas, system.x0, sigma_n=system.sigma_n, seed=seed)
    return record
