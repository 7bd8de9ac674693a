"""``esojax generate``: simulate a dataset split, resumably (see :mod:`esojax.data`)."""

from __future__ import annotations

import time

from omegaconf import DictConfig

from esojax import data
from esojax.cli import UserError


def run(cfg: DictConfig) -> list[dict]:
    splits = list(data.SPLITS) if cfg.split == "all" else [cfg.split]
    if cfg.split == "all" and cfg.n is not None:
        raise UserError("split=all generates the paper's sizes: leave n unset")
    if cfg.split != "all" and cfg.split not in data.SPLITS:
        raise UserError(f"split must be one of {sorted(data.SPLITS)} or all, got {cfg.split!r}")
    shard_range = tuple(cfg.shard_range) if cfg.shard_range is not None else None
    manifests = []
    for split in splits:
        n = data.PAPER_SIZES[split] if cfg.n is None else cfg.n
        start = time.perf_counter()
        manifest = data.generate(
            cfg.plant.name, split, n, int(cfg.seed), cfg.out, shard_size=int(cfg.shard_size),
            chunk_size=int(cfg.chunk_size), shard_range=shard_range, progress=bool(cfg.progress),
            n_steps=int(cfg.n_steps),
        )
        elapsed = time.perf_counter() - start
        if manifest.get("complete"):
            print(f"{cfg.plant.name} {split}: {manifest['count']} samples in {cfg.out}/{split} "
                  f"({manifest['diverged_redrawn']} diverged and redrawn; {elapsed:.1f} s)")
        else:
            print(f"{cfg.plant.name} {split}: shards {shard_range} done; the split is assembled "
                  "when every shard exists")
        manifests.append(manifest)
    return manifests
