"""Accuracy of an estimator on a dataset split, in the criteria's own units (SPEC §3)."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from esojax.criteria import CRITERIA
from esojax.estimator import Estimator

#: The paper's Table 3 (test split): mean MAPE in % per plant.
PAPER_MEAN_MAPE = {"m1d": 2.43, "ns": 3.98}


def predict_split(estimator: Estimator, arrays: Mapping[str, np.ndarray], batch_size: int = 512):
    """Predicted criteria ``(n, 4)`` for every sample of a split."""
    n = len(arrays["sigma_n"])
    out = []
    for a in range(0, n, batch_size):
        sl = slice(a, a + batch_size)
        emb = estimator.embed(np.asarray(arrays["z_hat_test"][sl]))
        out.append(np.asarray(estimator.predict_from_embedding(
            emb, np.asarray(arrays["lambdas"][sl]), np.asarray(arrays["sigma_n"][sl]),
            np.asarray(arrays["x_test0"][sl]), np.asarray(arrays["x0"][sl]))))
    return np.concatenate(out)


def accuracy(pred: np.ndarray, true: np.ndarray) -> dict[str, dict[str, float]]:
    """``{criterion: {"MAE", "MAPE"}}`` plus ``"mean"`` MAPE; MAPE in %."""
    err = np.abs(pred - true)
    relative = err / np.abs(true)
    table = {name: {"MAE": float(err[:, i].mean()), "MAPE": float(100 * relative[:, i].mean())}
             for i, name in enumerate(CRITERIA)}
    table["mean"] = {"MAPE": float(np.mean([table[n]["MAPE"] for n in CRITERIA]))}
    return table


def markdown_table(table: Mapping, plant: str) -> str:
    rows = ["| criterion | MAE | MAPE [%] |", "|---|---|---|"]
    rows += [f"| {n} | {table[n]['MAE']:.4g} | {table[n]['MAPE']:.2f} |" for n in CRITERIA]
    paper = PAPER_MEAN_MAPE.get(plant)
    rows.append(f"| mean | | {table['mean']['MAPE']:.2f} (paper: {paper}) |")
    return "\n".join(rows) + "\n"


def scatter_figure(pred: np.ndarray, true: np.ndarray, title: str):
    from esojax import plotting

    return plotting.predicted_vs_true(pred, true, CRITERIA, title)
