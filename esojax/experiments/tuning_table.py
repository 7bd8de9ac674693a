"""Paper Table 3: NN-based vs ideal vs bandwidth tuning of the NS case of docs/method.md §4.4."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

from esojax import plotting
from esojax.config import option
from esojax.criteria import CRITERIA
from esojax.estimator import load_estimator
from esojax.experiments.common import compare
from esojax.io import atomic_write
from esojax.plants import get_plant
from esojax.systems import System

__all__ = ["run"]


def _fmt(lam):
    return "[" + ", ".join(f"{v:.1f}" for v in np.sort(lam)) + "]"


def run(cfg, out: Path) -> str:
    plant = get_plant(cfg.plant)
    estimator = load_estimator(plant, cfg.checkpoint)
    c = cfg.case
    system = System(np.asarray(c.params), float(c.sigma_n), np.asarray(c.x_test0), np.asarray(c.x0))
    rows = [
        f"| α ({', '.join(CRITERIA)}) | NN J | NN Λ | ideal J | ideal Λ | bandwidth J | ω0 | NN regret "
        "| paper: NN J / ideal J / bandwidth J (NN regret) |",
        "|---" * 9 + "|",
    ]
    labels, ratios, paper_ratios = [], {"NN": [], "best bandwidth": []}, []
    for weights, paper in zip(cfg.weightings, cfg.paper, strict=True):
        w = OmegaConf.to_container(weights)
        r = compare(plant, estimator, system, w, option(cfg, "seed", int))
        j = r["J"]
        alpha = tuple(w.get(k, 0) for k in CRITERIA)
        labels.append(str(alpha))
        ratios["NN"].append(j["nn"] / j["ideal"])
        ratios["best bandwidth"].append(j["bandwidth"] / j["ideal"])
        paper_ratios.append(paper.nn / paper.ideal)
        rows.append(
            f"| {alpha} | {j['nn']:.4g} | {_fmt(r['lambdas']['nn'])} | {j['ideal']:.4g} | "
            f"{_fmt(r['lambdas']['ideal'])} | {j['bandwidth']:.4g} | {-r['lambdas']['bandwidth'][0]:.1f} | "
            f"{100 * (j['nn'] / j['ideal'] - 1):.2f} % | {paper.nn} / {paper.ideal} / {paper.bandwidth} "
            f"({100 * (paper.nn / paper.ideal - 1):.2f} %) |"
        )
    table = "\n".join(rows) + "\n"
    atomic_write(out / "table.md", lambda f: f.write(table.encode()))
    fig = plotting.cost_ratios(
        labels,
        ratios,
        {"paper: NN": paper_ratios},
        title=f"{plant.name}: true J of each choice over the ideal's, per weighting α",
    )
    atomic_write(out / "tuning_table.png", lambda f: fig.savefig(f, format="png", dpi=110))
    return table
