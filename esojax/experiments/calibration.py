"""Calibrations of the shipped estimators (docs/method.md §8): each measured on fresh systems of
its family by ``esojax.trust.calibrate`` and attached beside its weights, which stay as they are.
The table says what each holds; ``benchmarks/trust.py`` measures how well the intervals cover and
how the familiarity score separates families."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from esojax import trust
from esojax.config import option
from esojax.estimator import attach_calibration, read_estimator
from esojax.io import atomic_write
from esojax.plants import get_plant

__all__ = ["run"]

#: The table's header lines (table.md).
HEADER = ("| estimator | systems | candidates | novelty threshold |", "|---|---|---|---|")


def run(cfg, out: Path) -> str:
    systems = option(cfg, "systems", int, 2)
    novelty_systems = option(cfg, "novelty_systems", int, 2)
    seed = option(cfg, "seed", int)
    root = Path(cfg.get("pretrained_dir") or str(resources.files("esojax") / "pretrained"))
    families = [get_plant(name) for name in cfg.families]  # an unknown family is named before any run
    counts = {p.name: option(cfg, f"systems_of.{p.name}", int, 2, optional=True) or systems for p in families}
    rows = _table_rows(out / "table.md")  # the estimators calibrated before keep their rows
    for plant in families:
        path = root / plant.name
        estimator = read_estimator(path, of=plant)
        if cfg.get("familiarity_only") and estimator.calibration is not None:
            # The familiarity score anew, the intervals' arrays (the costly part) kept.
            calibration = trust.with_familiarity(
                estimator.calibration, trust.familiarity(estimator, plant, novelty_systems, seed + 1)
            )
        else:
            n = counts[plant.name]
            calibration = trust.calibrate(
                estimator, plant, systems=n, novelty_systems=novelty_systems, seed=seed, progress=True
            )
        attach_calibration(path, calibration)
        shape, threshold = calibration.predicted.shape, calibration.threshold
        rows[plant.name] = f"| {plant.name} | {shape[0]} | {shape[1]} | {threshold:.3g} |"
        table = "\n".join([*HEADER, *rows.values()]) + "\n"
        atomic_write(out / "table.md", lambda f, t=table: f.write(t.encode()))  # each family as it lands
    return table


def _table_rows(path: Path) -> dict[str, str]:
    """``{estimator: row}`` of the table at ``path`` (none if there is none yet)."""
    if not path.is_file():
        return {}
    lines = [line for line in path.read_text().splitlines() if line.startswith("| ")]
    return {line.split("|")[1].strip(): line for line in lines if line not in HEADER}
