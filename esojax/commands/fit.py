"""``esojax fit``: a plant family to a validated estimator within a budget (see :mod:`esojax.fitting`)."""

from __future__ import annotations

from omegaconf import DictConfig

from esojax.config import join_distributed, option
from esojax.fitting import fit


def run(cfg: DictConfig):
    join_distributed(cfg)
    estimator = fit(
        cfg.plant.name,
        cfg.out,
        minutes=option(cfg, "minutes", float),
        seed=option(cfg, "seed", int),
        init=cfg.init,
        model=cfg.model.name,
        progress=option(cfg, "progress", bool),
    )
    info = estimator.info
    print(
        f"estimator: {cfg.out}/estimator (best validation loss {info['best_val_loss']:.5f} at epoch "
        f"{info['best_epoch']}); report: {cfg.out}/report.md"
    )
    return estimator
