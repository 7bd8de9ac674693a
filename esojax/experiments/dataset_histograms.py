"""Paper Figs. 6-7: the criteria's distributions over the training sets."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from esojax import data
from esojax.commands import option
from esojax.criteria import CRITERIA
from esojax.io import atomic_write
from esojax.plotting import subplots

#: The output normalisers of SPEC §3: the values the paper maps to 1.
NORMALISERS = {
    "ns": {"IAE": 3.7, "IAC": 80, "IACD": 4 + np.exp(11), "IADEE": 50},
    "m1d": {"IAE": 8, "IAC": 10, "IACD": 4000, "IADEE": 100},
}


def run(cfg, out: Path) -> str:
    rows = [
        "| plant | criterion | median | 95th pct | max | share above the SPEC normaliser |",
        "|---|---|---|---|---|---|",
    ]
    for plant in cfg.plants:
        path = Path(cfg.data_root) / plant
        data.generate(plant, "train", data.PAPER_SIZES["train"], option(cfg, "seed", int), path)
        c = np.asarray(data.load(path, "train")["criteria"])
        fig, axes = subplots(1, 4, figsize=(16, 3.4))
        for i, (ax, name) in enumerate(zip(axes, CRITERIA, strict=True)):
            ax.hist(c[:, i], bins=option(cfg, "bins", int), range=(0, np.percentile(c[:, i], 99.5)))
            ax.set_title(name)
            ax.set_yscale("log")
            ax.grid(alpha=0.3)
            top = NORMALISERS[plant][name]
            rows.append(
                f"| {plant} | {name} | {np.median(c[:, i]):.4g} | "
                f"{np.percentile(c[:, i], 95):.4g} | "
                f"{c[:, i].max():.4g} | {100 * np.mean(c[:, i] > top):.2f} % |"
            )
        fig.suptitle(f"{plant}: criteria over the training set (n = {len(c)}), 99.5 % range")
        fig.tight_layout()
        atomic_write(
            out / f"{plant}_histograms.png", lambda f, fig=fig: fig.savefig(f, format="png", dpi=100)
        )
    table = "\n".join(rows) + "\n"
    atomic_write(out / "table.md", lambda f: f.write(table.encode()))
    return table
