"""``esojax generate``: simulate a dataset split, resumably (see :mod:`esojax.data`)."""

from __future__ import annotations

import time

from omegaconf import DictConfig, OmegaConf

from esojax import data
from esojax.cli import UserError
from esojax.config import option
from esojax.jobs import interruptible
from esojax.plants import get_plant

__all__ = ["run"]


@interruptible()
def run(cfg: DictConfig) -> list[dict]:
    splits = list(data.SPLITS) if cfg.split == "all" else [cfg.split]
    if cfg.split == "all" and cfg.n is not None:
        raise UserError("split=all generates the paper's sizes: leave n unset")
    if cfg.split != "all" and cfg.split not in data.SPLITS:
        raise UserError(f"split must be one of {sorted(data.SPLITS)} or all, got {cfg.split!r}")
    shard_range = None
    if cfg.shard_range is not None:
        if not OmegaConf.is_list(cfg.shard_range) or len(cfg.shard_range) != 2:
            raise UserError(f"shard_range must be two shard indices [first, stop], got {cfg.shard_range}")
        shard_range = tuple(option(cfg, f"shard_range.{i}", int, 0) for i in range(2))
    plant = get_plant(cfg.plant.name)
    manifests = []
    for split in splits:
        n = data.PAPER_SIZES[split] if cfg.n is None else option(cfg, "n", int)
        start = time.perf_counter()
        manifest = data.generate(
            plant,
            split,
            n,
            option(cfg, "seed", int),
            cfg.out,
            shard_size=option(cfg, "shard_size", int),
            chunk_size=option(cfg, "chunk_size", int),
            shard_range=shard_range,
            group=option(cfg, "group", int, 1),
            grid_share=option(cfg, "grid_share", float, 0.0),
            log_share=option(cfg, "log_share", float, 0.0),
            keep_diverged=option(cfg, "keep_diverged", bool),
            grid_log=option(cfg, "grid_log", bool),
            progress=option(cfg, "progress", bool),
            n_steps=option(cfg, "n_steps", int, 1, optional=True),
        )
        elapsed = time.perf_counter() - start
        if manifest.get("complete"):
            kept = manifest.get("diverged_kept")
            kept = "" if kept is None else f", {kept} diverged loops kept"
            print(
                f"{plant.name} {split}: {manifest['count']} samples in {cfg.out}/{split} "
                f"({manifest['diverged_redrawn']} diverged and redrawn{kept}; {elapsed:.1f} s)"
            )
        else:
            print(
                f"{plant.name} {split}: shards {shard_range} done; the split is assembled "
                "when every shard exists"
            )
        manifests.append(manifest)
    return manifests
