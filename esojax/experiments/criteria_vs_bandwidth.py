"""Paper Fig. 2: criteria against ω0 for the M1D case of docs/method.md §4.4."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

from esojax.config import option
from esojax.criteria import CRITERIA, N_CRITERIA
from esojax.io import atomic_write
from esojax.observer import bandwidth
from esojax.plants import get_plant
from esojax.plotting import subplots
from esojax.simulation import simulate

__all__ = ["run"]


def run(cfg, out: Path) -> str:
    plant = get_plant(cfg.plant)
    omega = np.linspace(cfg.omega0.start, cfg.omega0.stop, option(cfg, "omega0.num", int))
    params = OmegaConf.to_container(cfg.params)
    seeds = option(cfg, "seeds", int)
    # (seeds, ω0): each row one noise realisation shared by every ω0 (common random numbers).
    lambdas = bandwidth(omega, plant.order)
    runs = np.stack(
        [
            simulate(
                plant, params, lambdas, cfg.x0, sigma_n=cfg.sigma_n, seed=s, common_noise=True
            ).criteria_array
            for s in range(seeds)
        ]
    )
    mean, std = runs.mean(axis=0), runs.std(axis=0)
    fig, axes = subplots(1, N_CRITERIA, figsize=(4 * N_CRITERIA, 3.6))
    for i, (ax, name) in enumerate(zip(axes, CRITERIA, strict=True)):
        ax.plot(omega, mean[:, i])
        ax.fill_between(omega, mean[:, i] - std[:, i], mean[:, i] + std[:, i], alpha=0.3)
        ax.set_xlabel("ω0")
        ax.set_title(name)
        ax.grid(alpha=0.3)
    fig.suptitle(f"M1D (docs/method.md §4.4), σn = {cfg.sigma_n}: mean ± std over {seeds} noise realisations")
    fig.tight_layout()
    atomic_write(out / "criteria_vs_bandwidth.png", lambda f: fig.savefig(f, format="png", dpi=110))
    # The rows nearest these ω0 (every one of them on the shipped grid of 1 ... 80).
    pick = sorted({int(np.argmin(abs(omega - w))) for w in (1, 5, 10, 25, 40, 60, 80)})
    rows = ["| ω0 | " + " | ".join(CRITERIA) + " |", "|---" * (1 + N_CRITERIA) + "|"]
    rows += [f"| {omega[j]:.0f} | " + " | ".join(f"{x:.4g}" for x in mean[j]) + " |" for j in pick]
    iae = mean[:, 0]
    checks = [
        f"- IAE falls monotonically with ω0: {bool(np.all(np.diff(iae) <= 1e-9))} "
        f"(largest rise between neighbours {max(np.diff(iae).max(), 0):.2g})",
        *(
            f"- {n} at ω0 = 80 vs its minimum over ω0: {mean[-1, i]:.4g} vs {mean[:, i].min():.4g} "
            f"(minimum at ω0 = {omega[np.argmin(mean[:, i])]:.0f})"
            for i, n in enumerate(CRITERIA)
            if n != "IAE"
        ),
    ]
    table = "\n".join(rows) + "\n\n" + "\n".join(checks) + "\n"
    atomic_write(out / "table.md", lambda f: f.write(table.encode()))
    return table
