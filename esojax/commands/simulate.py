"""``esojax simulate``: one closed loop of the configured case, its criteria and a plot; with
``record=FILE``, the basic experiment written as a recording ``esojax tune experiment=FILE`` reads."""

from __future__ import annotations

import dataclasses
import os
import tempfile
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf

from esojax import plotting, recording
from esojax.config import option, reference_inputs
from esojax.criteria import CRITERIA
from esojax.io import atomic_write
from esojax.observer import bandwidth, observer_gains
from esojax.plants import Plant, get_plant
from esojax.simulation import trajectory

#: ``plant=universal``: esojax tune's loop without a model (docs/method.md §7.3); nothing to simulate.
UNIVERSAL = "universal"


def run(cfg: DictConfig) -> dict:
    if cfg.plant.name == UNIVERSAL:
        raise ValueError(
            "plant=universal is a loop without a model, for esojax tune plant=universal order= g_hat= k= "
            "(docs/method.md §7.3): it has no plant to simulate; plant=universal2 (or universal1) simulates "
            "its family in canonical units (with record=FILE, a basic experiment for esojax tune "
            "plant=universal order=2 g_hat=1 k=4 x_scale=1)"
        )
    plant = get_plant(cfg.plant.name)
    params, sigma_n, x_test0, x0 = reference_inputs(plant, cfg)
    record = cfg.get("record")
    k = option(cfg, "k", float, optional=True)
    if record is not None:  # every check before the loop runs: nothing is written on a refusal
        recording.recording_format(record)
        _basic_experiment_only(cfg, plant, k)
        rate = _record_rate(cfg, plant)
        x_start = x_test0
    elif cfg.get("record_rate") is not None:
        raise ValueError("record_rate is the rate of a recording's rows: give record=FILE too")
    else:
        x_start = x0
    outputs = {key: cfg[key] for key in ("record", "plot") if cfg.get(key)}
    for key, path in outputs.items():
        _check_writable(path, key)
    if len(outputs) == 2 and Path(outputs["record"]).resolve() == Path(outputs["plot"]).resolve():
        raise ValueError(f"record and plot both name {outputs['plot']}: give each its own file")
    if cfg.lambdas is None:  # the basic experiment's observer (record= refuses any other)
        lambdas = np.asarray(bandwidth(plant.design.basic_omega0, plant.order)).tolist()
    else:
        lambdas = OmegaConf.to_container(cfg.lambdas) if OmegaConf.is_config(cfg.lambdas) else cfg.lambdas
    if np.ndim(lambdas) != 1:  # one loop, traced and plotted; batches are esojax.simulate's
        names = ", ".join(f"λ{i + 1}" for i in range(plant.n_lambdas))
        what = {2: "pair", 3: "triple"}[plant.n_lambdas]
        raise ValueError(
            f"lambdas must be one {what} [{names}], got {lambdas}; "
            "to simulate many loops at once call esojax.simulate"
        )
    # A recording faster than the design's rate: the same loop with ẑ handed on more often (its
    # noise is drawn per record period, so it is another realisation of the same experiment).
    loop = plant if record is None or rate == plant.design.record_rate else _at_rate(plant, rate)
    rollout, trace = trajectory(
        loop, params, lambdas, x_start, sigma_n=sigma_n, seed=option(cfg, "seed", int), k=k
    )
    gains = observer_gains(lambdas)  # float64, from the λ as given
    print(f"plant {plant.name}  λ = {lambdas}  l = {[float(f'{g:.10g}') for g in gains]}")
    if rollout.diverged:
        print(f"the loop DIVERGED (|x| > {plant.design.divergence_bound:g}): criteria are +inf")
    for name in CRITERIA:
        print(f"{name:>6} = {float(rollout.criteria[name]):.6g}")
    if record is not None:
        _write_recording(record, plant, rollout.z_hat, rate, sigma_n=sigma_n, x_test0=x_test0, x0=x0)
    if cfg.plot:  # missing folders are made, as for tune and evaluate
        title = f"{plant.name}, λ = {lambdas}" + (" (basic experiment)" if record is not None else "")
        fig = plotting.transient(trace, title=title, dt=plant.design.dt)
        atomic_write(cfg.plot, lambda f: fig.savefig(f, format="png", dpi=120))
        print(f"figure: {cfg.plot}")
    return {name: float(rollout.criteria[name]) for name in CRITERIA}


def _basic_experiment_only(cfg: DictConfig, plant: Plant, k: float | None) -> None:
    """``record=`` writes the basic experiment, whose observer and controller the design fixes:
    ``lambdas=`` or ``k=`` with it is refused in one line."""
    design = plant.design
    if cfg.lambdas is not None:
        raise ValueError(
            f"lambdas: record=FILE writes the basic experiment, whose observer is fixed (every eigenvalue "
            f"at -{design.basic_omega0:g}, {plant.name}'s basic_omega0): drop lambdas= to record it"
        )
    if k is not None:
        raise ValueError(
            f"k: record=FILE writes the basic experiment, which runs {plant.name}'s controller gain "
            f"(k = {design.k:g}): drop k= to record it"
        )


def _record_rate(cfg: DictConfig, plant: Plant) -> float:
    """``record_rate=``: the design's record rate (null) or a whole multiple of it at which the
    loop's steps of dt fall (a rig-like 1 kHz log of the paper's design)."""
    design = plant.design
    rate = option(cfg, "record_rate", float, optional=True)
    if rate is None:
        return design.record_rate
    multiples = [m for m in range(1, design.decimation + 1) if design.decimation % m == 0]
    m = round(rate / design.record_rate) if rate > 0 else 0
    if m not in multiples or abs(rate - m * design.record_rate) > 1e-9 * rate:
        accepted = ", ".join(f"{m * design.record_rate:g}" for m in multiples)
        raise ValueError(
            f"record_rate must be {plant.name}'s record rate ({design.record_rate:g} Hz) times a whole "
            f"number that divides its {design.decimation} steps of dt = {design.dt:g} s per record "
            f"period: one of {accepted} Hz, got {cfg.record_rate!r}"
        )
    return m * design.record_rate


def _at_rate(plant: Plant, rate: float) -> Plant:
    """``plant`` with ẑ handed on at ``rate`` (a whole multiple of its design's record rate)."""
    return dataclasses.replace(plant, design=dataclasses.replace(plant.design, record_rate=rate))


def _write_recording(path, plant: Plant, z_hat, rate: float, **meta) -> None:
    """The basic experiment's ẑ as the recording at ``path`` (CSV or NPZ, by its suffix) with
    ``t`` and the metadata ``esojax tune`` reads, and one line saying what was written."""
    design = plant.design
    recording.write(
        path,
        np.asarray(z_hat, np.float64),
        period=1.0 / rate,
        **meta,
        basic_omega0=design.basic_omega0,
        k=design.k,
    )
    rows = len(z_hat)
    faster = f", {round(rate / design.record_rate)}x the record rate" if rate != design.record_rate else ""
    print(
        f"recording: {path} (basic experiment of {plant.name}: ω0 = {design.basic_omega0:g} from "
        f"x_test0 = {meta['x_test0']}, σn = {meta['sigma_n']:g}, {rows} samples at {rate:g} Hz{faster})"
    )


def _check_writable(path, key: str) -> None:
    """Refuse, before any work, an output ``key=path`` that cannot be written: a folder, or a place
    where no file can be made (the missing folders atomic_write would make are not made here)."""
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{key}={path} is a folder: name a file")
    folder = path.parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    if not folder.is_dir():
        raise OSError(f"cannot write {path}: {folder} is not a folder")
    try:
        fd, probe = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".probe", dir=folder)
    except OSError as exc:
        raise OSError(f"cannot write {path}: {exc.strerror}") from None
    os.close(fd)
    os.unlink(probe)
