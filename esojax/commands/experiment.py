"""``esojax experiment NAME``: run one paper reproduction into ``out_root/NAME/``."""

from __future__ import annotations

import importlib
from pathlib import Path

from omegaconf import DictConfig

from esojax.cli import UserError
from esojax.config import option
from esojax.io import require_writable_dir

__all__ = ["run"]


def run(cfg: DictConfig) -> str:
    name = cfg.experiment.name
    out = require_writable_dir(Path(cfg.out_root) / name, "out_root")
    # A folder with a README is a committed reproduction (this repository's experiments/NAME/):
    # run from the repository's root, the default out_root would replace its shipped results.
    if (out / "README.md").is_file() and not option(cfg, "overwrite", bool):
        raise UserError(
            f"{out} holds committed results (its README.md): give out_root=DIR to write elsewhere, "
            "or overwrite=true to replace them"
        )
    module = importlib.import_module(f"esojax.experiments.{name}")
    table = module.run(cfg.experiment, out)
    print(table)
    print(f"written under {out}/")
    return table
