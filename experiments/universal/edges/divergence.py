"""How many systems diverge under fixed observers: universal2 against its variants
(benchmarks/plants/universal2_wide.py by default; docs/method.md §7.2's count).

    python experiments/universal/edges/divergence.py [--systems 2048] [--seed 0] [--families F ...]
"""

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[3]))

import esojax  # noqa: E402
from esojax.simulation import simulate  # noqa: E402
from esojax.systems import draw_systems  # noqa: E402


def diverged_shares(plant, systems: int, seed: int) -> dict[str, float]:
    drawn = draw_systems(plant, systems, seed)
    params = np.stack([s.params for s in drawn])
    x0 = np.stack([s.x_test0 for s in drawn])
    sigma = np.array([s.sigma_n for s in drawn])
    low, high = plant.design.lambda_bounds
    rng = np.random.default_rng(seed)
    observers = {f"omega0 = {w:g}": np.full((systems, 3), -w) for w in (25.0, 80.0, 1.0)}
    observers["uniform Λ"] = rng.uniform(low, high, (systems, 3))
    return {
        name: float(np.mean(simulate(plant, params, lam, x0, sigma_n=sigma, seed=seed).diverged))
        for name, lam in observers.items()
    }


if __name__ == "__main__":
    p = argparse.ArgumentParser()
    p.add_argument("--systems", type=int, default=2048)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--families", nargs="+", default=["universal2", "benchmarks.plants.universal2_wide:UNIVERSAL2_WIDE"]
    )
    a = p.parse_args()
    for name in a.families:
        plant = esojax.get_plant(name)
        shares = diverged_shares(plant, a.systems, a.seed)
        print(f"{plant.name}: " + ", ".join(f"{k} {100 * v:.1f} %" for k, v in shares.items()))
