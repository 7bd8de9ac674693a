"""Paper Fig. 1: the piecewise external disturbance d*(t) of M1D."""

from __future__ import annotations

from pathlib import Path

import jax.numpy as jnp
import numpy as np
from omegaconf import OmegaConf

from esojax.io import atomic_write
from esojax.plants import get_plant
from esojax.plotting import subplots

__all__ = ["run"]


def run(cfg, out: Path) -> str:
    plant = get_plant(cfg.plant)
    p = OmegaConf.to_container(cfg.params)
    params = plant.params_type(**{k: jnp.float32(v) for k, v in p.items()})
    t = np.arange(0, 10.0, 1e-3)
    d = np.asarray(plant.disturbance(params, jnp.asarray(t, jnp.float32)))
    fig, ax = subplots(figsize=(8, 3.2))
    ax.plot(t, d)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("d*(t)")
    ax.set_title("M1D external disturbance (paper Fig. 1)")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    atomic_write(out / "disturbance.png", lambda f: fig.savefig(f, format="png", dpi=110))
    pieces = [(0.0, 2.5), (2.5, 5.0), (5.0, 7.5), (7.5, 10.0)]
    rows = ["| t [s] | min d* | max d* | mean d* |", "|---|---|---|---|"]
    for a, b in pieces:
        seg = d[(t >= a) & (t < b)] + 0.0  # no "-0" in the table
        rows.append(f"| [{a}, {b}) | {seg.min():.4g} | {seg.max():.4g} | {seg.mean():.4g} |")
    table = "\n".join(rows) + "\n"
    atomic_write(out / "table.md", lambda f: f.write(table.encode()))
    return table
