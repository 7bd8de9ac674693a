"""Paper Table 2 and Figs. 7-8: the estimators' accuracy on the test splits, mean ± std."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from esojax import data, evaluation
from esojax.config import option
from esojax.criteria import CRITERIA, N_CRITERIA, relative_error
from esojax.estimator import load_estimator
from esojax.experiments.common import paper_split
from esojax.io import atomic_write
from esojax.plants import get_plant

__all__ = ["run"]

#: The paper's Table 2 as printed, in its layout: each row M1D's (MAE, MAPE) then NS's, each cell
#: (mean, std), MAPE in %; its MEAN row has MAPE only ("Mean for MAE was omitted due to the
#: different units of each criterion").
PAPER_TABLE = {
    "IAE": ((0.02, 0.04), (1.74, 3.48), (0.01, 0.02), (2.48, 6.47)),
    "IAC": ((0.05, 0.06), (1.38, 1.68), (0.36, 0.5), (3.15, 3.82)),
    "IACD": ((6.11, 9.42), (3.15, 12.46), (52.21, 87.95), (1.88, 5.90)),
    "IADEE": ((0.79, 1.27), (3.43, 3.72), (0.53, 0.89), (8.40, 12.29)),
    "MEAN": ((None, None), (2.43, 6.84), (None, None), (3.98, 8.20)),
}
#: The plants of its column pairs.
PAPER_PLANTS = ("m1d", "ns")


def spread(pred, true) -> dict[str, dict[str, tuple[float, float]]]:
    """``{criterion: {"MAE": (mean, std), "MAPE": (mean, std)}}`` plus ``"MEAN": {"MAPE": ...}``.

    The std is that of the per-sample errors over the test samples (``np.std``, ``ddof = 0``):
    ``|ĉ − c|`` for MAE, ``100 |ĉ − c| / |c|`` for MAPE. MEAN pools the four criteria's
    per-sample percentage errors: its mean is the average of the four MAPE, its std that of all
    ``4 n`` errors together, which reproduces the paper's MEAN row from its criterion rows.
    Labels ``(..., C)``; a grouped split's ``(n, K, C)`` counts every label.
    """
    pred, true = np.reshape(pred, (-1, N_CRITERIA)), np.reshape(true, (-1, N_CRITERIA))
    err, pct = np.abs(pred - true), 100 * relative_error(pred, true)
    table = {
        name: {"MAE": (err[:, i].mean(), err[:, i].std()), "MAPE": (pct[:, i].mean(), pct[:, i].std())}
        for i, name in enumerate(CRITERIA)
    }
    table["MEAN"] = {"MAPE": (pct.mean(), pct.std())}
    return {row: {k: tuple(map(float, v)) for k, v in cells.items()} for row, cells in table.items()}


def _pm(mean, std, fmt: str) -> str:
    return "" if mean is None else f"{mean:{fmt}} ± {std:{fmt}}"


def rows(plant: str, table: dict) -> list[str]:
    """Markdown rows ``| plant | criterion | MAE | MAPE [%] | paper MAE | paper MAPE [%] |``."""
    column = PAPER_PLANTS.index(plant) if plant in PAPER_PLANTS else None
    out = []
    for name in (*CRITERIA, "MEAN"):
        mae = _pm(*table[name].get("MAE", (None, None)), ".3g")
        mape = _pm(*table[name]["MAPE"], ".2f")
        theirs = "— | —"
        if column is not None:
            p_mae, p_mape = PAPER_TABLE[name][2 * column : 2 * column + 2]
            theirs = f"{_pm(*p_mae, 'g')} | {_pm(*p_mape, '.2f')}"
        out.append(f"| {plant} | {name} | {mae} | {mape} | {theirs} |")
    return out


def run(cfg, out: Path) -> str:
    lines = [
        "| plant | criterion | MAE | MAPE [%] | paper MAE | paper MAPE [%] |",
        "|---|---|---|---|---|---|",
    ]
    plants = {name: get_plant(name) for name in cfg.plants}  # an unknown family is named before any run
    for name, plant in plants.items():
        path = Path(cfg.data_root) / plant.name
        paper_split(plant, "test", path, option(cfg, "seed", int))
        arrays = data.load(path, "test")
        estimator = load_estimator(plant, cfg.checkpoints.get(name))
        pred = evaluation.predict_split(estimator, arrays)
        true = arrays["criteria"][:]
        lines += rows(plant.name, spread(pred, true))
        fig = evaluation.scatter_figure(
            pred, true, f"{plant.name}: predicted vs true on the test split (n = {len(true)})"
        )
        atomic_write(
            out / f"{plant.name}_scatter.png", lambda f, fig=fig: fig.savefig(f, format="png", dpi=90)
        )
    text = "\n".join(lines) + "\n"
    atomic_write(out / "table.md", lambda f: f.write(text.encode()))
    return text
