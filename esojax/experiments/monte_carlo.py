"""Paper Figs. 9-12 (and 14 via ``cross_plant``): tuned vs random-ω0 transients over many systems."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

from esojax.config import option
from esojax.estimator import load_estimator
from esojax.experiments.common import compare, setup_plants, transients
from esojax.io import atomic_write
from esojax.plants import Plant
from esojax.plotting import subplots
from esojax.systems import draw_systems

__all__ = ["run"]

HEADER = [
    "| setup | systems | NN beats random ω0 | regret median | regret 90th pct | regret max |",
    "|---|---|---|---|---|---|",
]


def run(cfg, out: Path) -> str:
    plants = setup_plants(cfg.setups)
    rows = HEADER + [setup_row(cfg, setup, index, out, plants) for index, setup in enumerate(cfg.setups)]
    table = "\n".join(rows) + "\n"
    atomic_write(out / "table.md", lambda f: f.write(table.encode()))
    return table


def setup_row(cfg, setup, index: int, out: Path, plants: dict[str, Plant]) -> str:
    """``cfg.systems`` fresh systems of ``setup.plant`` tuned for ``setup.weights``: their table row;
    ``transients_<index>_<family>.png`` and ``regret_<index>_<family>.png`` written under ``out``.
    ``plants``: the families by the names the setups give (``common.setup_plants``)."""
    family = plants[setup.plant]  # a family given as module:attribute names its files by its name
    est_plant = setup.get("estimator_plant", setup.plant)
    # A setup may name its estimator directory (a user family's fit); else the table's, or shipped.
    estimator = load_estimator(plants[est_plant], setup.get("checkpoint") or cfg.checkpoints.get(est_plant))
    weights = OmegaConf.to_container(setup.weights)
    systems = draw_systems(family, option(cfg, "systems", int), option(cfg, "seed", int) * 1000 + index)
    rng = np.random.default_rng([option(cfg, "seed", int), index])
    regrets, beats, records = [], [], {"nn": [], "random": []}
    for i, system in enumerate(systems):
        r = compare(family, estimator, system, weights, seed=2 * i, rng=rng)
        regrets.append(r["J"]["nn"] / r["J"]["ideal"] - 1)
        beats.append(r["J"]["nn"] <= r["J"]["random"])
        for name in records:
            records[name].append(transients(family, system, r["lambdas"][name], seed=2 * i + 1))
    reg = 100 * np.asarray(regrets)
    fig = _transients_figure(records, setup.label, family.design.dt)
    atomic_write(
        out / f"transients_{index}_{family.name}.png", lambda f: fig.savefig(f, format="png", dpi=90)
    )
    fig, ax = subplots(figsize=(5, 3.2))
    ax.hist(reg, bins=30)
    ax.set_xlabel("regret J_NN / J_ideal - 1 [%]")
    ax.set_ylabel("systems")
    ax.set_title(setup.label, fontsize=8)
    fig.tight_layout()
    atomic_write(out / f"regret_{index}_{family.name}.png", lambda f: fig.savefig(f, format="png", dpi=100))
    return (
        f"| {setup.label} | {len(systems)} | {100 * np.mean(beats):.0f} % | {np.median(reg):.2f} % | "
        f"{np.percentile(reg, 90):.2f} % | {reg.max():.1f} % |"
    )


def _transients_figure(records, title, dt: float):
    fig, axes = subplots(2, 2, figsize=(12, 6), sharex=True, sharey="col")
    for row, name in enumerate(("nn", "random")):
        for rec in records[name]:
            t = np.arange(rec.x1.shape[-1]) * dt
            axes[row, 0].plot(t, rec.x1, lw=0.4, alpha=0.5)
            axes[row, 1].plot(t, rec.u, lw=0.3, alpha=0.4)
        axes[row, 0].set_ylabel(("NN-tuned" if name == "nn" else "random ω0") + "\nx1")
        axes[row, 1].set_ylabel("u")
    for ax in axes[1]:
        ax.set_xlabel("t [s]")
    lo, hi = np.percentile(np.concatenate([r.u for r in records["nn"]]), [0.5, 99.5])
    axes[0, 1].set_ylim(lo - 0.2 * (hi - lo), hi + 0.2 * (hi - lo))
    fig.suptitle(title)
    fig.tight_layout()
    return fig
