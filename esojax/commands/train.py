"""``esojax train``: fit the estimator (resumes from ``out/latest`` when it exists)."""

from __future__ import annotations

from omegaconf import DictConfig

from esojax.training import TrainConfig, train


def run(cfg: DictConfig):
    config = TrainConfig(lr=float(cfg.lr), batch_size=int(cfg.batch_size), epochs=int(cfg.epochs),
                         seed=int(cfg.seed), loss=cfg.loss, schedule=cfg.schedule,
                         max_train=cfg.max_train, max_validation=cfg.max_validation)
    estimator = train(cfg.plant.name, cfg.data, cfg.out, cfg.model.name, config, progress=bool(cfg.progress))
    print(f"best validation loss {estimator.info['best_val_loss']:.6f} at epoch "
          f"{estimator.info['best_epoch']}; estimator: {cfg.out}/estimator")
    return estimator
