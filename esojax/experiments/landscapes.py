"""Paper Fig. 14: true and predicted cost landscapes over λ1 and λ2 = λ3."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

from esojax.config import option
from esojax.estimator import load_estimator
from esojax.experiments.common import compare
from esojax.io import atomic_write
from esojax.plotting import landscape
from esojax.systems import System


def run(cfg, out: Path) -> str:
    weights = OmegaConf.to_container(cfg.weights)
    rows = [
        "| setup | NN Λ | NN true J | ideal Λ | ideal J | best bandwidth J | regret | "
        "rank corr. (pred vs true J) | valley: λ1,2 + λ3 spread |",
        "|---" * 9 + "|",
    ]
    for index, s in enumerate(cfg.setups):
        estimator = load_estimator(s.estimator_plant, cfg.checkpoints.get(s.estimator_plant))
        system = System(np.asarray(s.params), float(s.sigma_n), np.asarray(s.x_test0), np.asarray(s.x0))
        r = compare(s.plant, estimator, system, weights, option(cfg, "seed", int))
        fig = landscape(r["nn"], title="predicted J", truth=r["ideal"])
        fig.suptitle(s.label)
        fig.tight_layout()
        atomic_write(
            out / f"landscape_{'abc'[index]}.png", lambda f, fig=fig: fig.savefig(f, format="png", dpi=100)
        )
        pred, true = r["nn"].landscape, r["ideal"].landscape
        finite = np.isfinite(true)
        ranks = lambda a: np.argsort(np.argsort(a))  # noqa: E731
        corr = np.corrcoef(ranks(pred[finite]), ranks(true[finite]))[0, 1]
        # The paper's valley: near-optimal candidates lie along λ1,2 + λ3 = c.
        near = true <= 1.02 * true.min()
        sums = r["ideal"].candidates[near].sum(axis=1)
        j = r["J"]
        rows.append(
            f"| {s.label} | {np.round(r['lambdas']['nn'], 1).tolist()} | {j['nn']:.4g} | "
            f"{np.round(r['lambdas']['ideal'], 1).tolist()} | {j['ideal']:.4g} | {j['bandwidth']:.4g} | "
            f"{100 * (j['nn'] / j['ideal'] - 1):.2f} % | {corr:.3f} | "
            f"{near.sum()} candidates within 2 %: Σλ in [{sums.min():.0f}, {sums.max():.0f}] |"
        )
    table = "\n".join(rows) + "\n"
    atomic_write(out / "table.md", lambda f: f.write(table.encode()))
    return table
