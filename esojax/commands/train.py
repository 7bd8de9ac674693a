"""``esojax train``: fit the estimator (resumes from ``out/latest`` when it exists)."""

from __future__ import annotations

from omegaconf import DictConfig

from esojax.config import join_distributed, option
from esojax.plants import get_plant
from esojax.training import TrainConfig, train


def run(cfg: DictConfig):
    join_distributed(cfg)
    estimator = train(
        get_plant(cfg.plant.name),
        cfg.data,
        cfg.out,
        model=cfg.model.name,
        config=TrainConfig.from_config(cfg),
        init=cfg.init,
        validation=cfg.validation,
        progress=option(cfg, "progress", bool),
        devices=cfg.get("devices", "auto"),
        log=True,
    )  # progress=false hides the bars only
    print(
        f"best validation loss {estimator.info['best_val_loss']:.6f} at epoch "
        f"{estimator.info['best_epoch']}; estimator: {cfg.out}/estimator"
    )
    return estimator
