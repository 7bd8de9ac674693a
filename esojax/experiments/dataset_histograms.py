"""Paper Figs. 5-6: the criteria's distributions over the training sets."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from esojax import data
from esojax.config import option
from esojax.criteria import CRITERIA, N_CRITERIA
from esojax.experiments.common import paper_split
from esojax.io import atomic_write
from esojax.plants import get_plant
from esojax.plotting import subplots

__all__ = ["run"]


def run(cfg, out: Path) -> str:
    rows = [
        "| plant | criterion | median | 95th pct | max | share above the normaliser's top |",
        "|---|---|---|---|---|---|",
    ]
    plants = [get_plant(name) for name in cfg.plants]  # an unknown family is named before any run
    for plant in plants:
        path = Path(cfg.data_root) / plant.name
        paper_split(plant, "train", path, option(cfg, "seed", int))
        c = np.asarray(data.load(path, "train")["criteria"])
        # The criteria the estimator's output maps to 1 (the paper's normalisers for m1d and ns).
        tops = np.asarray(data.criteria_normaliser(path, plant).denormalise(np.ones(N_CRITERIA)))
        fig, axes = subplots(1, N_CRITERIA, figsize=(4 * N_CRITERIA, 3.4))
        for i, (ax, name) in enumerate(zip(axes, CRITERIA, strict=True)):
            ax.hist(c[:, i], bins=option(cfg, "bins", int), range=(0, np.percentile(c[:, i], 99.5)))
            ax.set_title(name)
            ax.set_yscale("log")
            ax.grid(alpha=0.3)
            top = tops[i]
            rows.append(
                f"| {plant.name} | {name} | {np.median(c[:, i]):.4g} | "
                f"{np.percentile(c[:, i], 95):.4g} | "
                f"{c[:, i].max():.4g} | {100 * np.mean(c[:, i] > top):.2f} % |"
            )
        fig.suptitle(f"{plant.name}: criteria over the training set (n = {len(c)}), 99.5 % range")
        fig.tight_layout()
        atomic_write(
            out / f"{plant.name}_histograms.png", lambda f, fig=fig: fig.savefig(f, format="png", dpi=100)
        )
    table = "\n".join(rows) + "\n"
    atomic_write(out / "table.md", lambda f: f.write(table.encode()))
    return table
