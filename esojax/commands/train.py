"""``esojax train``: fit the estimator (resumes from ``out/latest`` when it exists)."""

from __future__ import annotations

from omegaconf import DictConfig

from esojax.config import join_distributed, option
from esojax.jobs import interruptible
from esojax.plants import get_plant
from esojax.training import TrainConfig, train

__all__ = ["run"]


@interruptible()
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
    info = estimator.info  # epochs count from 1 here, as in the epoch lines (from 0 in metrics.jsonl)
    print(
        f"best validation loss {info['best_val_loss']:.6f} at epoch {info['best_epoch'] + 1} "
        f"(of the {info['epochs_run']} run); estimator: {cfg.out}/estimator"
    )
    return estimator
