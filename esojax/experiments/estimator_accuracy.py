"""Paper Table 3 and Figs. 8-9: the estimators' accuracy on the test splits."""

from __future__ import annotations

from pathlib import Path

from esojax import data, evaluation
from esojax.config import option
from esojax.criteria import CRITERIA
from esojax.estimator import load_estimator
from esojax.experiments.common import paper_split
from esojax.io import atomic_write


def run(cfg, out: Path) -> str:
    rows = [
        "| plant | "
        + " | ".join(f"{n} MAE | {n} MAPE" for n in CRITERIA)
        + " | mean MAPE | paper mean MAPE |",
        "|---" * (2 + 2 * len(CRITERIA) + 1) + "|",
    ]
    for plant in cfg.plants:
        path = Path(cfg.data_root) / plant
        paper_split(plant, "test", path, option(cfg, "seed", int))
        arrays = data.load(path, "test")
        estimator = load_estimator(plant, cfg.checkpoints.get(plant))
        pred = evaluation.predict_split(estimator, arrays)
        true = arrays["criteria"][:]
        table = evaluation.accuracy(pred, true)
        cells = " | ".join(f"{table[n]['MAE']:.4g} | {table[n]['MAPE']:.2f} %" for n in CRITERIA)
        paper = evaluation.PAPER_MEAN_MAPE.get(plant, "—")
        rows.append(f"| {plant} | {cells} | {table['mean']['MAPE']:.2f} % | {paper} % |")
        fig = evaluation.scatter_figure(
            pred, true, f"{plant}: predicted vs true on the test split (n = {len(true)})"
        )
        atomic_write(out / f"{plant}_scatter.png", lambda f, fig=fig: fig.savefig(f, format="png", dpi=90))
    text = "\n".join(rows) + "\n"
    atomic_write(out / "table.md", lambda f: f.write(text.encode()))
    return text
