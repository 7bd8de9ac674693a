"""``esojax evaluate``: MAE/MAPE per criterion on the test split, as a markdown table + scatter PNG."""

from __future__ import annotations

import json
from pathlib import Path

from omegaconf import DictConfig

from esojax import data, evaluation
from esojax.config import estimator_path, option
from esojax.criteria import N_CRITERIA
from esojax.estimator import load_estimator
from esojax.io import atomic_write
from esojax.plants import get_plant

__all__ = ["run"]


def run(cfg: DictConfig) -> dict:
    max_test = option(cfg, "max_test", int, 1, optional=True)
    plant = get_plant(cfg.plant.name)
    estimator = load_estimator(plant, estimator_path(cfg))
    arrays = data.load(cfg.data, "test", verify=True, plant=plant)
    if max_test is not None:
        arrays = {k: v[:max_test] for k, v in arrays.items()}
    true = arrays["criteria"][:]
    pred = evaluation.predict_split(estimator, arrays)
    table = evaluation.accuracy(pred, true)
    markdown = evaluation.markdown_table(table, plant.name)
    print(markdown)
    out = Path(cfg.out)
    atomic_write(out / "table.md", lambda f: f.write(markdown.encode()))
    atomic_write(out / "metrics.json", lambda f: f.write(json.dumps(table, indent=2).encode()))
    pred, true = pred.reshape(-1, N_CRITERIA), true.reshape(-1, N_CRITERIA)
    fig = evaluation.scatter_figure(pred, true, f"{plant.name}: test split, n = {len(true)}")
    atomic_write(out / "scatter.png", lambda f: fig.savefig(f, format="png", dpi=110))
    print(f"written: {out}/table.md, {out}/scatter.png")
    return table
