"""First-order ADRC (docs/method.md §1): the shipped ``motor_speed`` family tuned over many random
systems against a random ω0 and the ideal, and one landscape over λ1 × λ2 with the NN, ideal and
best-bandwidth choices."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

from esojax.config import option
from esojax.estimator import load_estimator
from esojax.experiments import monte_carlo
from esojax.experiments.common import compare, setup_plants
from esojax.io import atomic_write
from esojax.plotting import landscape
from esojax.systems import System

__all__ = ["run"]


def run(cfg, out: Path) -> str:
    plants = setup_plants([*cfg.setups, cfg.landscape])
    rows = monte_carlo.HEADER + [
        monte_carlo.setup_row(cfg, s, i, out, plants) for i, s in enumerate(cfg.setups)
    ]
    table = "\n".join(rows) + "\n\n" + _landscape(cfg, cfg.landscape, plants[cfg.landscape.plant], out) + "\n"
    atomic_write(out / "table.md", lambda f: f.write(table.encode()))
    return table


def _landscape(cfg, s, plant, out: Path) -> str:
    weights = OmegaConf.to_container(s.weights)
    estimator = load_estimator(plant, s.get("checkpoint") or cfg.checkpoints.get(s.plant))
    system = System(np.asarray(s.params), float(s.sigma_n), np.asarray(s.x_test0), np.asarray(s.x0))
    r = compare(plant, estimator, system, weights, option(cfg, "seed", int))
    choices = {
        "NN": r["lambdas"]["nn"],
        "ideal": r["lambdas"]["ideal"],
        "best bandwidth": r["lambdas"]["bandwidth"],
    }
    fig = landscape(r["nn"], title="predicted J", truth=r["ideal"], choices=choices)
    fig.suptitle(s.label)
    fig.tight_layout()
    atomic_write(out / "landscape.png", lambda f: fig.savefig(f, format="png", dpi=100))
    j = r["J"]
    lines = [
        f"Landscape, {s.label} (J = {' + '.join(f'{v:g} {k}' for k, v in weights.items())}):",
        "",
        "| choice | Λ | true J | regret |",
        "|---|---|---|---|",
    ]
    for name, key in (("NN", "nn"), ("ideal", "ideal"), ("best bandwidth", "bandwidth")):
        lines.append(
            f"| {name} | {np.round(r['lambdas'][key], 1).tolist()} | {j[key]:.5g} | "
            f"{100 * (j[key] / j['ideal'] - 1):.2f} % |"
        )
    return "\n".join(lines)
