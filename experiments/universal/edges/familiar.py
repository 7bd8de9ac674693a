"""The share of a family's basic experiments that universal2 flags unfamiliar (docs/method.md
§8), on benchmarks/universal.py's systems (100, seed 7): does tune warn where it is off?

    python experiments/universal/edges/familiar.py [--families ns ...]
"""

import argparse
import sys
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[3]))

import esojax  # noqa: E402
from benchmarks.universal import family_in_units  # noqa: E402
from esojax.trust import basic_experiments  # noqa: E402

FAMILIES = [
    "ns",
    "benchmarks.plants.friction_arm:FRICTION_ARM",
    "benchmarks.plants.ship_heading:SHIP_HEADING",
    "benchmarks.plants.quad_altitude:QUAD_ALTITUDE",
]


def unfamiliar_share(name: str, systems: int = 100, seed: int = 7) -> float:
    plant, units, in_units, drawn = family_in_units(name, systems, seed)
    z_hat = basic_experiments(in_units, drawn, seed)[0]
    estimator = esojax.load_estimator(f"universal{plant.order}")
    familiar = [
        esojax.tune_in_units(
            estimator, units, z, s.x_test0, s.x0, {"IAE": 1.0, "IAC": 1.0}, sigma_n=s.sigma_n
        ).familiar
        for z, s in zip(np.asarray(z_hat), drawn, strict=True)
    ]
    return 100.0 * (1.0 - np.mean(familiar))


if __name__ == "__main__":
    p = argparse.ArgumentParser()
    p.add_argument("--families", nargs="+", default=FAMILIES)
    a = p.parse_args()
    warnings.simplefilter("ignore")  # a tune's own notes on each recording
    for name in a.families:
        print(f"{esojax.get_plant(name).name}: {unfamiliar_share(name):.0f} % flagged unfamiliar", flush=True)
