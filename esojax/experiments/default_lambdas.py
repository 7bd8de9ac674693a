"""The fixed eigenvalues for a loop that runs no experiment (docs/method.md §7.4): every canonical
grid candidate simulated on fresh systems of each universal family, the table ``esojax.defaults``
ships (``esojax/pretrained/defaults/``), and per weighting the default's mean regret beside the
best single bandwidth ω0's on the grid."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from esojax import defaults
from esojax.config import option
from esojax.io import atomic_write
from esojax.plants import Plant, get_plant
from esojax.simulation import simulate
from esojax.systems import draw_systems
from esojax.tuning import PAPER_WEIGHTINGS, candidates
from esojax.units import CANONICAL

__all__ = ["run"]


def run(cfg, out: Path) -> str:
    seed = option(cfg, "seed", int)
    # The package's own table unless told: what esojax.default_lambdas reads.
    table_dir = Path(cfg.get("table_dir") or defaults.TABLE_DIR)
    lines = [
        "| order | weighting | default Λ (in k) | mean regret | best one ω0 (in k) | its regret |",
        "|---|---|---|---|---|---|",
    ]
    systems_of = {
        order: option(cfg, f"systems_order{order}", int, 1) for order in (1, 2)
    }  # named before any run
    families = {order: get_plant(f"universal{order}") for order in systems_of}
    for order, systems in systems_of.items():
        arrays = build_table(families[order], systems, seed)
        atomic_write(table_dir / f"universal{order}.npz", lambda f, a=arrays: np.savez_compressed(f, **a))
        cands = arrays["candidates"]
        bandwidth = np.flatnonzero(np.ptp(cands, axis=1) == 0)  # λ1 = … = λ_{n+1}: one ω0
        for weights in PAPER_WEIGHTINGS:
            regret = defaults.mean_regret_on(arrays["criteria"].astype(np.float64), weights)
            best, best_bw = int(np.argmin(regret)), int(bandwidth[np.argmin(regret[bandwidth])])
            label = " + ".join(f"{v:g} {k}" for k, v in weights.items())
            lines.append(
                f"| {order} | {label} | {np.round(cands[best] / CANONICAL.k, 3).tolist()} | "
                f"{100 * regret[best]:.1f} % | {-cands[best_bw, 0] / CANONICAL.k:.3g} | "
                f"{100 * regret[best_bw]:.1f} % |"
            )
    table = "\n".join(lines) + "\n"
    atomic_write(out / "table.md", lambda f: f.write(table.encode()))
    return table


def build_table(plant: Plant, systems: int, seed: int) -> dict[str, np.ndarray]:
    """Every canonical candidate on ``systems`` fresh systems of ``plant`` (a universal family),
    one noise realisation per system (common random numbers): the arrays ``esojax.defaults`` reads."""
    cands = candidates(None, CANONICAL, plant.n_lambdas)
    rows = [
        simulate(
            plant, s.params, cands, s.x0, sigma_n=s.sigma_n, seed=seed + 1 + i, common_noise=True
        ).criteria_array
        for i, s in enumerate(draw_systems(plant, systems, seed))
    ]
    return {
        "candidates": cands,
        "criteria": np.stack(rows).astype(np.float32),
        "systems": systems,
        "seed": seed,
    }
