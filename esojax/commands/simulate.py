"""``esojax simulate``: one closed loop of the configured case, its criteria and a plot; with
``record=FILE``, the basic experiment written as a recording ``esojax tune experiment=FILE`` reads.

``plant=universal order= g_hat= k= x_scale=`` simulates a loop in its own units: the reference
system of ``universal{order}`` run in canonical units, which is that loop by the exact map of
docs/method.md §7.1, with every input (λ, x_test0, x0, σn, record_rate) read and every output
(criteria, ẑ, the recording's t and metadata, the plot) written in the loop's units."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf

from esojax import plotting, recording
from esojax.config import loop_units, option, reference_inputs
from esojax.criteria import CRITERIA
from esojax.design import Design
from esojax.io import require_writable_file, unused_path
from esojax.observer import bandwidth, observer_gains
from esojax.plants import Plant, get_plant
from esojax.simulation import StepRecord, trajectory
from esojax.units import LoopUnits

__all__ = ["run"]

#: ``plant=universal``: esojax tune's loop without a model (docs/method.md §7.3), simulated here as
#: its family's reference system in the loop's units (order=, g_hat=, k=, x_scale=).
UNIVERSAL = "universal"
#: The options that describe a ``plant=universal`` loop (``k`` is every plant's controller gain too).
LOOP_OPTIONS = ("order", "g_hat", "k")
#: ``plot=auto`` (the default): this name in the current folder, numbered so as to keep earlier runs'.
AUTO, DEFAULT_PLOT = "auto", "simulate.png"


def run(cfg: DictConfig) -> dict:
    plant, units = _plant(cfg)
    design = plant.design if units is None else units.design()  # the loop's, in its units
    name = plant.name if units is None else _loop_name(plant, units)
    params, sigma_n, x_test0, x0 = _inputs(plant, units, cfg)
    record = cfg.get("record")
    k = None if units is not None else option(cfg, "k", float, optional=True)
    if record is not None:  # every check before the loop runs: nothing is written on a refusal
        recording.recording_format(record)
        _basic_experiment_only(cfg, name, design, k)
        multiple = _record_multiple(cfg, name, design, _hz(units))
        x_start = x_test0
    elif cfg.get("record_rate") is not None:
        raise ValueError("record_rate is the rate of a recording's rows: give record=FILE too")
    else:
        multiple, x_start = 1, x0
    # Both outputs checked before any work (a recording's suffix is never a figure's: never one file).
    record_path = None if record is None else require_writable_file(record, "record")
    plot_path = _plot_path(cfg.get("plot"))
    if cfg.lambdas is None:  # the basic experiment's observer (record= refuses any other)
        lambdas = np.asarray(bandwidth(design.basic_omega0, plant.order)).tolist()
    else:
        lambdas = OmegaConf.to_container(cfg.lambdas) if OmegaConf.is_config(cfg.lambdas) else cfg.lambdas
    if np.ndim(lambdas) != 1:  # one loop, traced and plotted; batches are esojax.simulate's
        names = ", ".join(f"λ{i + 1}" for i in range(plant.n_lambdas))
        what = {2: "pair", 3: "triple"}[plant.n_lambdas]
        raise ValueError(
            f"lambdas must be one {what} [{names}], got {lambdas}; "
            "to simulate many loops at once call esojax.simulate"
        )
    if units is None:
        sim_lambdas, sim_start, sim_sigma_n = lambdas, x_start, sigma_n
    else:  # the canonical loop that is this one (docs/method.md §7.1)
        sim_lambdas = units.lambdas_to_canonical(lambdas)
        sim_start = units.states_to_canonical(x_start, "x_test0" if record is not None else "x0")
        sim_sigma_n = float(units.sigma_n_to_canonical(sigma_n))
    # A recording faster than the design's rate: the same loop with ẑ handed on more often (its
    # noise is drawn per record period, so it is another realisation of the same experiment).
    loop = plant if multiple == 1 else _at_rate(plant, multiple * plant.design.record_rate)
    rollout, trace = trajectory(
        loop, params, sim_lambdas, sim_start, sigma_n=sim_sigma_n, seed=option(cfg, "seed", int), k=k
    )
    criteria = np.array([float(rollout.criteria[c]) for c in CRITERIA])
    z_hat = np.asarray(rollout.z_hat, np.float64)
    if units is not None:  # back in the loop's units
        criteria = units.criteria_from_canonical(criteria)
        z_hat = units.z_hat_from_canonical(z_hat)
        trace = _trace_in_units(trace, units)
    gains = observer_gains(lambdas)  # float64, from the λ as given (in the loop's units)
    print(f"plant {name}  λ = {lambdas}  l = {[float(f'{g:.10g}') for g in gains]}")
    if rollout.diverged:
        print(f"the loop DIVERGED (|x| > {design.divergence_bound:g}): criteria are +inf")
    for criterion, value in zip(CRITERIA, criteria, strict=True):
        print(f"{criterion:>6} = {float(value):.6g}")
    if record_path is not None:
        meta = dict(sigma_n=sigma_n, x_test0=x_test0, x0=x0)
        _write_recording(record_path, name, design, z_hat, multiple, _hz(units), **meta)
    if plot_path is not None:  # missing folders are made, as for tune and evaluate
        title = f"{name},{' ' if units is None else chr(10)}λ = {lambdas}"  # a loop's long name: 2 lines
        title += " (basic experiment)" if record is not None else ""
        fig = plotting.transient(trace, title=title, dt=design.dt)
        if units is not None:
            fig.axes[-1].set_xlabel("t [the loop's time unit]")
        plotting.save(fig, plot_path, dpi=120)
        print(f"figure: {plot_path}")
    return {criterion: float(value) for criterion, value in zip(CRITERIA, criteria, strict=True)}


def _plant(cfg: DictConfig) -> tuple[Plant, LoopUnits | None]:
    """The plant simulated and, for ``plant=universal``, the loop's units (else ``None``)."""
    given = [key for key in ("order", "g_hat") if cfg.get(key) is not None]
    scaled = option(cfg, "x_scale", float) != 1.0
    if cfg.plant.name != UNIVERSAL:
        if given or scaled:
            shown = given + ["x_scale"] * scaled
            verb = "describes" if len(shown) == 1 else "describe"
            raise ValueError(
                f"{', '.join(shown)} {verb} a loop for plant=universal only (plant={cfg.plant.name} is in "
                "its family's units; its k= is the controller gain)"
            )
        return get_plant(cfg.plant.name), None
    missing = [key for key in LOOP_OPTIONS if cfg.get(key) is None]
    if missing:
        raise ValueError(
            "plant=universal is a loop without a model, for esojax tune plant=universal order= g_hat= k= "
            "x_scale= (docs/method.md §7.3): give its order= g_hat= k= (and x_scale=) to simulate it, "
            "as the reference system of its universal family in its units (esojax simulate plant=universal "
            f"order=2 g_hat=40 k=8 x_scale=0.5 record=servo.csv; missing: {', '.join(missing)}); "
            "plant=universal2 (or universal1) simulates its family in canonical units"
        )
    units = loop_units(cfg)
    return get_plant(f"universal{units.order}"), units


def _loop_name(plant: Plant, units: LoopUnits) -> str:
    """``universal2 in the loop's units (k = 8, ĝ = 40, X = 0.5)``: what the output lines call it."""
    return f"{plant.name} in the loop's units (k = {units.k:g}, ĝ = {units.g_hat:g}, X = {units.x_scale:g})"


def _inputs(plant: Plant, units: LoopUnits | None, cfg: DictConfig) -> tuple[dict, float, list, list]:
    """``(params, sigma_n, x_test0, x0)`` of the case; for a loop in its own units, σn and the
    states given are the loop's, and those left out the canonical reference's mapped to them."""
    params, sigma_n, x_test0, x0 = reference_inputs(plant, cfg)
    if units is None:
        return params, sigma_n, x_test0, x0
    for key, value in (("x_test0", x_test0), ("x0", x0)):
        units.states_to_canonical(value, key)  # a state of the wrong size, named as given
    if cfg.get("x_test0") is None:
        x_test0 = units.states_from_canonical(x_test0).tolist()
    if cfg.get("x0") is None:
        x0 = units.states_from_canonical(x0).tolist()
    return params, sigma_n, x_test0, x0


def _plot_path(plot) -> Path | None:
    """``plot=``, checked before any work: ``auto`` is ``simulate.png`` in the current folder, or
    the first of ``simulate_2.png``, … not there (an earlier run's figure is kept); a name given
    is replaced; null: none."""
    if not plot:
        return None
    if plot == AUTO:
        (plot,) = unused_path(DEFAULT_PLOT)
    return plotting.figure_path(plot, "plot")


def _trace_in_units(trace: StepRecord, units: LoopUnits) -> StepRecord:
    """A canonical loop's x1, u, d and d̂ in the loop's units (d and d̂ as ẑ_{n+1})."""
    x1, u, d, d_hat = (np.asarray(r, np.float64) for r in trace)
    top = units.z_scales[-1]
    return StepRecord(x1 * units.x_scale, units.input_from_canonical(u), d * top, d_hat * top)


def _basic_experiment_only(cfg: DictConfig, name: str, design: Design, k: float | None) -> None:
    """``record=`` writes the basic experiment, whose observer and controller the design fixes:
    ``lambdas=`` or ``k=`` with it is refused in one line (a ``plant=universal`` loop's k is its
    design's)."""
    if cfg.lambdas is not None:
        raise ValueError(
            f"lambdas: record=FILE writes the basic experiment, whose observer is fixed (every eigenvalue "
            f"at -{design.basic_omega0:g}, the basic_omega0 of {name}): drop lambdas= to record it"
        )
    if k is not None:
        raise ValueError(
            f"k: record=FILE writes the basic experiment, which runs {name}'s controller gain "
            f"(k = {design.k:g}): drop k= to record it"
        )


def _hz(units: LoopUnits | None) -> str:
    """The unit of a rate: Hz, or per time unit of a loop in its own units."""
    return " Hz" if units is None else "/time unit"


def _record_multiple(cfg: DictConfig, name: str, design: Design, hz: str) -> int:
    """``record_rate=`` over the design's record rate (both in the loop's units): 1 for null,
    else a whole number that divides the steps of dt per record period (a rig-like 1 kHz log of
    the paper's design: 10)."""
    rate = option(cfg, "record_rate", float, optional=True)
    if rate is None:
        return 1
    multiples = [m for m in range(1, design.decimation + 1) if design.decimation % m == 0]
    m = round(rate / design.record_rate) if rate > 0 else 0
    if m not in multiples or abs(rate - m * design.record_rate) > 1e-9 * rate:
        accepted = ", ".join(f"{m * design.record_rate:g}" for m in multiples)
        seconds = " s" if hz == " Hz" else ""
        raise ValueError(
            f"record_rate must be {name}'s record rate ({design.record_rate:g}{hz}) times a whole "
            f"number that divides its {design.decimation} steps of dt = {design.dt:g}{seconds} per "
            f"record period: one of {accepted}{hz}, got {cfg.record_rate!r}"
        )
    return m


def _at_rate(plant: Plant, rate: float) -> Plant:
    """``plant`` with ẑ handed on at ``rate`` (a whole multiple of its design's record rate)."""
    return dataclasses.replace(plant, design=dataclasses.replace(plant.design, record_rate=rate))


def _write_recording(path, name: str, design: Design, z_hat, multiple: int, hz: str, **meta) -> None:
    """The basic experiment's ẑ as the recording at ``path`` (CSV or NPZ, by its suffix) with
    ``t`` and the metadata ``esojax tune`` reads, all in the units of ``design``, and one line
    saying what was written."""
    rate = multiple * design.record_rate
    recording.write(
        path,
        np.asarray(z_hat, np.float64),
        period=1.0 / rate,
        **meta,
        basic_omega0=design.basic_omega0,
        k=design.k,
    )
    faster = f", {multiple}x the record rate" if multiple != 1 else ""
    print(
        f"recording: {path} (basic experiment of {name}: ω0 = {design.basic_omega0:g} from x_test0 = "
        f"{meta['x_test0']}, σn = {meta['sigma_n']:g}, {len(z_hat)} samples at {rate:g}{hz}{faster})"
    )
