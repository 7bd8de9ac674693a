"""``esojax tune``: λ, gains and predicted criteria for a recorded basic experiment."""

from __future__ import annotations

import functools
import json
import warnings
from pathlib import Path

import numpy as np
from omegaconf import DictConfig

from esojax import plotting, recording
from esojax.cli import UserError
from esojax.config import criteria_values, criterion_weights, estimator_path, option, state
from esojax.criteria import CRITERIA
from esojax.estimator import load_estimator, read_estimator
from esojax.export import FILES, sample_period
from esojax.io import atomic_write
from esojax.plants import get_plant
from esojax.tuning import require_canonical, tune, tune_in_units
from esojax.units import LoopUnits

#: ``plant=universal``: a loop in its own units, tuned by the universal estimator of its order.
UNIVERSAL = "universal"
#: What ``tune_result.json`` holds of docs/method.md §8 (``null`` without a calibration).
TRUST_KEYS = ("level", "interval", "J_interval", "novelty", "novelty_threshold", "familiar")


class UnfamiliarRecording(UserWarning):
    """The recording's novelty is above the estimator's threshold (docs/method.md §8.2)."""


def run(cfg: DictConfig) -> dict:
    # The options first: a mistyped one is named before any file is read.
    weights = criterion_weights(cfg)
    constraints = criteria_values(cfg, "constraints") or None
    smooth = option(cfg, "smooth", float, 0.0, optional=True)
    refine = option(cfg, "refine", bool)
    level = option(cfg, "level", float)
    export_dir, export_dt = _export_options(cfg)
    given = {
        key: (option(cfg, key, float, 0.0) if key == "sigma_n" else state(cfg[key], key))
        for key in recording.METADATA
        if cfg[key] is not None
    }
    name, estimator, design, order, tuner, units = _loop(cfg)
    z_hat, meta = recording.read(cfg.recording, design, order)
    inputs = _experiment_inputs(cfg, given, meta)
    smooth = estimator.smooth if smooth is None else smooth
    result = tuner(
        z_hat,
        inputs["x_test0"],
        inputs["x0"],
        weights,
        sigma_n=inputs["sigma_n"],
        constraints=constraints,
        smooth=smooth,
        refine=refine,
        level=level,
    )
    _report(cfg, result, weights, estimator)
    summary = {
        "plant": name,
        "experiment": str(cfg.recording),
        "weights": weights,
        "constraints": constraints or {},
        "smooth": smooth,
        "lambdas": result.lambdas.tolist(),
        "gains": result.gains.tolist(),
        "predicted": result.predicted,
        "J": result.J,
        **{key: _json_bounds(getattr(result, key)) for key in TRUST_KEYS},
        **inputs,
    }
    if units is not None:  # the loop the eigenvalues are in the units of
        summary["loop"] = {"order": units.order, "k": units.k, "g_hat": units.g_hat, "x_scale": units.x_scale}
    atomic_write(cfg.out, lambda f: f.write(json.dumps(summary, indent=2).encode()))
    if cfg.plot:
        fig = plotting.landscape(result, title=f"{name}: predicted J")
        atomic_write(cfg.plot, lambda f: fig.savefig(f, format="png", dpi=110))
    if export_dir is not None:
        observer = result.export(export_dir, export_dt)
        files = ", ".join(str(Path(export_dir) / name) for name in FILES)
        print(f"observer at dt = {observer['dt']:.6g}: {files}")
    return summary


def _experiment_inputs(cfg: DictConfig, given: dict, meta: dict) -> dict:
    """σn, x_test0 and x0 of the basic experiment: the command line's, else the recording's."""
    inputs = {}
    for key in recording.METADATA:
        if key in given:
            inputs[key] = given[key]
            continue
        value = meta.get(key)
        if value is None:
            raise UserError(f"{key} is neither in {cfg.recording} nor given as {key}=...")
        # A first-order state may be one number, in the file as on the command line.
        inputs[key] = float(value) if key == "sigma_n" else state(value, key)
    return inputs


def _report(cfg: DictConfig, result, weights: dict, estimator) -> None:
    """The choice on stdout: λ, gains, predictions, J, the intervals; one warning line for an
    unfamiliar recording."""
    # Significant digits, not decimals: a loop in slow time units has gains like 3e-4 and 1e-6.
    print(f"λ = {_significant(result.lambdas)}")
    print(f"l = {_significant(result.gains)}")
    print("predicted: " + ", ".join(f"{n} = {result.predicted[n]:.4g}" for n in CRITERIA))
    print(f"J = {result.J:.6g}  (weights {weights})")
    if result.interval is not None:
        percent = f"{100 * result.level:g} %"
        bounds = ", ".join(f"{n} in [{a:.4g}, {b:.4g}]" for n, (a, b) in result.interval.items())
        print(f"{percent} intervals: {bounds}")
        print(f"{percent} interval of J: [{result.J_interval[0]:.6g}, {result.J_interval[1]:.6g}]")
        if not np.isfinite(result.J_interval).all():
            systems = estimator.calibration.systems
            print(
                f"(an unbounded side: the estimator's calibration holds {systems} systems, too few for "
                f"a {percent} interval; esojax.trust.calibrate measures more)"
            )
    if result.familiar is False:
        warnings.warn(
            f"{cfg.recording} is unlike the recordings the estimator of {estimator.plant!r} was trained "
            f"on (novelty {result.novelty:.3g} > threshold {result.novelty_threshold:.3g}): its choice "
            "and intervals may not hold for this loop",
            UnfamiliarRecording,
            stacklevel=3,
        )


def _significant(values, digits: int = 6) -> list[float]:
    return [float(f"{v:.{digits}g}") for v in np.asarray(values, np.float64)]


def _json_bounds(value):
    """An interval's unbounded side (too few calibration systems for the level) as ``null``:
    JSON has no infinity."""
    if isinstance(value, dict):
        return {k: _json_bounds(v) for k, v in value.items()}
    if isinstance(value, tuple):
        return [v if np.isfinite(v) else None for v in value]
    return value


def _export_options(cfg: DictConfig) -> tuple[str | None, float | None]:
    """``export=DIR`` and ``export_dt=`` (the rig's sample period; null: the design's)."""
    export_dir = cfg.get("export")
    if cfg.get("export_dt") is None:
        return export_dir, None
    if export_dir is None:
        raise UserError("export_dt is the sample period of the exported observer: give export=DIR too")
    return export_dir, sample_period(cfg.export_dt, "export_dt")


def _loop(cfg: DictConfig):
    """``(name, estimator, design, order, tuner, units)`` for the plant family (units ``None``), or
    for a loop in its own units (``plant=universal``: order, g_hat, k and x_scale; docs/method.md §7.3).

    The estimator is read before the recording, so that one of another design is named first.
    """
    if cfg.plant.name != UNIVERSAL:
        given = [key for key in ("order", "g_hat", "k") if cfg.get(key) is not None]
        if given or option(cfg, "x_scale", float) != 1.0:
            raise UserError(f"{', '.join(given) or 'x_scale'} describe a loop for plant=universal only")
        plant = get_plant(cfg.plant.name)
        estimator = load_estimator(plant, estimator_path(cfg))

        def tuner(*args, **kwargs):  # the family's ĝ, also where tune cannot look it up by name
            return tune(estimator, *args, **kwargs).replace(g_hat=plant.g_hat)

        return plant.name, estimator, plant.design, plant.order, tuner, None
    try:
        units = LoopUnits(
            option(cfg, "order", int),
            option(cfg, "k", float),
            option(cfg, "g_hat", float),
            option(cfg, "x_scale", float),
        )
    except ValueError as exc:
        raise UserError(f"plant=universal: {exc}") from None
    path = estimator_path(cfg)
    estimator = load_estimator(f"universal{units.order}") if path is None else read_estimator(path)
    require_canonical(estimator, units.order, f"estimator {path}")  # before the recording is read
    tuner = functools.partial(tune_in_units, estimator, units)
    return f"universal{units.order}", estimator, units.design(), units.order, tuner, units
