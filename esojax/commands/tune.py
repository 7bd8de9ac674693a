"""``esojax tune``: λ, gains and predicted criteria for a recorded basic experiment."""

from __future__ import annotations

import functools
import json
import sys
import warnings
from pathlib import Path

import numpy as np
from omegaconf import DictConfig

from esojax import plotting, recording
from esojax.choice import ChoiceRule
from esojax.cli import UserError
from esojax.config import criteria_values, criterion_weights, estimator_path, loop_units, option, state
from esojax.criteria import CRITERIA
from esojax.estimator import load_estimator, read_estimator
from esojax.export import sample_period
from esojax.export import write as write_observer
from esojax.io import atomic_write, require_writable_dir, require_writable_file, unused_path
from esojax.plants import get_plant
from esojax.tuning import require_canonical, tune, tune_in_units
from esojax.warning_categories import (
    EsojaxWarning,
    UnfamiliarRecording,  # noqa: F401  (its old home)
)

__all__ = ["run"]

#: ``plant=universal``: a loop in its own units, tuned by the universal estimator of its order.
UNIVERSAL = "universal"
#: What ``tune_result.json`` holds of docs/method.md §8 (``null`` without a calibration).
TRUST_KEYS = ("level", "interval", "J_interval", "novelty", "novelty_threshold", "familiar")
#: ``out=auto``, ``plot=auto``: these names in the current folder, numbered so as to keep earlier runs'.
AUTO, DEFAULT_OUT, DEFAULT_PLOT = "auto", "tune_result.json", "tune_landscape.png"


def run(cfg: DictConfig) -> dict:
    # The options first: a mistyped one is named before any file is read, and every output is
    # checked before any work, so a refusal leaves nothing written.
    weights = criterion_weights(cfg)
    constraints = criteria_values(cfg, "constraints") or None
    smooth = option(cfg, "smooth", float, 0.0, optional=True)
    refine = option(cfg, "refine", bool)
    level = option(cfg, "level", float)
    out_path, plot_path = _outputs(cfg)
    export_dir, export_dt = _export_options(cfg)
    given = {
        key: (option(cfg, key, float, 0.0) if key == "sigma_n" else state(cfg[key], key))
        for key in recording.METADATA
        if cfg[key] is not None
    }
    name, estimator, design, order, tuner, units = _loop(cfg)
    z_hat, meta = recording.read(cfg.recording, design, order)
    for note in meta.pop("notes", ()):  # what was done to read a rig's log, each naming the file
        print(f"esojax tune: note: {note}", file=sys.stderr)
    inputs = _experiment_inputs(cfg, given, meta)
    smooth = estimator.smooth if smooth is None else smooth
    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("always", EsojaxWarning)
        rule = ChoiceRule(weights, constraints=constraints, smooth=smooth, refine=refine)
        result = tuner(
            z_hat, inputs["x_test0"], inputs["x0"], sigma_n=inputs["sigma_n"], rule=rule, level=level
        )
    for warning in said:  # the library's warnings, naming the file they are about
        warnings.warn(f"{cfg.recording}: {warning.message}", warning.category, stacklevel=1)
    observer = None if export_dir is None else result.observer(export_dt)  # a dt refused, first
    _report(result, weights, estimator)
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
    written = []
    if out_path is not None:
        atomic_write(out_path, lambda f: f.write(json.dumps(summary, indent=2).encode()))
        written.append(str(out_path))
    if plot_path is not None:
        plotting.save(plotting.landscape(result, title=f"{name}: predicted J"), plot_path)
        written.append(str(plot_path))
    if observer is not None:
        paths = write_observer(export_dir, observer)
        written.append(f"the observer at dt = {observer['dt']:.6g} in {', '.join(map(str, paths))}")
    if written:
        print(f"written: {'; '.join(written)}")
    return summary


def _outputs(cfg: DictConfig) -> tuple[Path | None, Path | None]:
    """``out=`` and ``plot=``, checked writable: ``auto`` (the default) is ``tune_result.json``
    and ``tune_landscape.png`` in the current folder, numbered (``tune_result_2.json``, …) where
    an earlier run's files are there; a name given is replaced; ``null``: not written."""
    out, plot = cfg.get("out"), cfg.get("plot")
    auto = [default for value, default in ((out, DEFAULT_OUT), (plot, DEFAULT_PLOT)) if value == AUTO]
    fresh = dict(zip(auto, unused_path(*auto), strict=True)) if auto else {}
    out = fresh.get(DEFAULT_OUT, out) if out == AUTO else out
    plot = fresh.get(DEFAULT_PLOT, plot) if plot == AUTO else plot
    out_path = None if out is None else require_writable_file(out, "out")
    plot_path = None if plot is None else plotting.figure_path(plot, "plot")
    if out_path is not None and plot_path is not None and out_path.absolute() == plot_path.absolute():
        raise UserError(f"out and plot name the same file {out_path}")
    return out_path, plot_path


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


def _report(result, weights: dict, estimator) -> None:
    """The choice on stdout: λ, gains, predictions, J, the intervals (an unfamiliar recording is
    warned of by :func:`esojax.tune`, in one line)."""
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
    if export_dir is not None:
        export_dir = require_writable_dir(export_dir, "export")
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
    units = loop_units(cfg)
    path = estimator_path(cfg)
    estimator = load_estimator(f"universal{units.order}") if path is None else read_estimator(path)
    require_canonical(estimator, units.order, f"estimator {path}")  # before the recording is read
    tuner = functools.partial(tune_in_units, estimator, units)
    return f"universal{units.order}", estimator, units.design(), units.order, tuner, units
