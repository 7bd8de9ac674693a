"""``esojax fit``: a plant family to a validated estimator within a budget (see :mod:`esojax.fitting`)."""

from __future__ import annotations

from omegaconf import DictConfig

from esojax.config import join_distributed, option
from esojax.fitting import final_line, fit
from esojax.jobs import interruptible

__all__ = ["run"]


@interruptible()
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
        keep_data=option(cfg, "keep_data", bool),
        summary=False,  # the one final line, on stdout:
    )
    print(f"esojax fit: {final_line(cfg.out)}")  # by every process, as each returns the estimator
    return estimator
