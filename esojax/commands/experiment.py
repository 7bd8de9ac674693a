"""``esojax experiment NAME``: run one paper reproduction into ``experiments/NAME/``."""

from __future__ import annotations

import importlib
from pathlib import Path

from omegaconf import DictConfig


def run(cfg: DictConfig) -> str:
    name = cfg.experiment.name
    module = importlib.import_module(f"esojax.experiments.{name}")
    out = Path(cfg.out_root) / name
    table = module.run(cfg.experiment, out)
    print(table)
    print(f"written under {out}/")
    return table
