"""Training the performance estimator: a pure jitted step, epochs, validation, checkpoints.

The shipped estimators' recipe is the default (:data:`esojax.train_config.SHIPPED_RECIPE`: the
lean model, Adam at 1e-3 on a cosine schedule, 26 epochs, the log-ratio loss, batch 128, the
weights with the best validation loss kept); ``TrainConfig.paper()`` with ``model="paper"`` is
the paper's. Orbax keeps two checkpoints under ``out/``:
``latest/`` (the whole train state, to resume) and ``best/`` (the best weights). A run killed at
any point resumes from its latest finished epoch and continues as if uninterrupted: epoch e
shuffles with ``(seed, e)`` only.

A grouped dataset (``esojax generate group=K``) holds K final experiments per basic
experiment: a step then encodes each ẑ once for its K labels, and ``rank_weight`` adds the
errors that decide a tuning choice: each group's log errors about their group mean (a
constant error over a group ranks its Λ just as the truth does; a varying one does not).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import sys
import time
from collections.abc import Mapping
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax.training import train_state

from esojax import data, parallel, trust
from esojax.criteria import N_CRITERIA, relative_error
from esojax.distributed import from_process_0
from esojax.estimator import (
    MODEL_PRESETS,
    Estimator,
    InputScaler,
    PerformanceEstimator,
    build_model,
    init_params,
    load_estimator,
    read_estimator,
)
from esojax.jobs import Interrupted, require_writable_dir
from esojax.normalisation import CriteriaNormaliser
from esojax.plants import Plant, get_plant
from esojax.run_directory import RunDirectory
from esojax.train_config import TrainConfig
from esojax.units import LoopUnits

__all__ = [
    "LOSSES",
    "SCHEDULES",
    "create_train_state",
    "eval_step",
    "evaluate",
    "export",
    "initial_estimator",
    "make_optimizer",
    "prepare_batch",
    "step_rate",
    "train",
    "train_epoch",
    "train_step",
    "within_group_error",
]

#: Normalised targets are floored here before the log loss takes their log: a criterion clipped
#: to 0 by the normalisation would otherwise give log 0.
LOG_FLOOR = 1e-5


def _log_criteria(normaliser: CriteriaNormaliser, y):
    return jnp.log(normaliser.denormalise(jnp.maximum(y, LOG_FLOOR)))


def _per_row(x):
    return jnp.mean(x, axis=tuple(range(1, x.ndim)))


def _mse(normaliser, pred, target):
    return _per_row((pred - target) ** 2)


def _mae(normaliser, pred, target):
    return _per_row(jnp.abs(pred - target))


def _log_mse(normaliser, pred, target):
    # Squared log-ratio of the criteria in their own units: a relative error, as MAPE is.
    return _per_row((_log_criteria(normaliser, pred) - _log_criteria(normaliser, target)) ** 2)


#: ``loss=`` choices, each ``(normaliser, pred, target) -> (B,)`` per row of normalised criteria
#: ``(B, K, C)`` (or ``(B, C)``; C = ``N_CRITERIA``): mse and mae on the [0, 1] targets, log_mse on
#: the log of the criteria in their own units. A batch's loss is their mean over its rows. The
#: paper names no loss: the default, mse, is esojax's choice.
LOSSES = {"mse": _mse, "mae": _mae, "log_mse": _log_mse}


#: ``schedule=`` choices: the learning rate over ``(lr, total_steps)``.
SCHEDULES = {
    "constant": lambda lr, total: lr,
    "cosine": lambda lr, total: optax.cosine_decay_schedule(lr, total, alpha=0.05),
}


def make_optimizer(
    cfg: TrainConfig, steps_per_epoch: int, epochs: int | None = None
) -> optax.GradientTransformation:
    """Adam over the schedule of ``epochs`` (default ``cfg.epochs``); the state's structure does
    not depend on ``epochs``, so a re-sized run swaps the optimiser and keeps its state."""
    total = (cfg.epochs if epochs is None else epochs) * steps_per_epoch
    return optax.adam(SCHEDULES[cfg.schedule](cfg.lr, total))


def _grouped(a):
    """Ungrouped Λ or criteria ``(B, C)`` as groups of one, ``(B, 1, C)``."""
    a = jnp.asarray(a, jnp.float32)
    return a[:, None] if a.ndim == 2 else a


def prepare_batch(normaliser: CriteriaNormaliser, scaler: InputScaler, batch: Mapping[str, np.ndarray]):
    """Raw dataset rows -> normalised ``z (B, T, n+1)``, ``λ (B, K, n+1)``, ``extras (B, 1, 2n+1)``,
    ``targets (B, K, C)`` and the true criteria ``(B, K, C)`` (C = ``N_CRITERIA``); K = 1 for
    ungrouped data."""
    criteria = _grouped(batch["criteria"])
    return (
        scaler.z_hat(batch["z_hat_test"]),
        scaler.lambdas(_grouped(batch["lambdas"])),
        scaler.extras(batch["sigma_n"], batch["x_test0"], batch["x0"])[:, None],
        normaliser.normalise(criteria),
        criteria,
    )


def _predict_groups(model: PerformanceEstimator, params, z, lam, extras):
    """Encode each ẑ once and run the head over its group: ``(B, K, C)``."""
    embedding = model.apply({"params": params}, z, method=PerformanceEstimator.encode)[:, None]
    return model.apply({"params": params}, embedding, lam, extras, method=PerformanceEstimator.head)


def within_group_error(normaliser: CriteriaNormaliser, pred, target):
    """Per group ``(B,)``: the mean square of its log errors ``(B, K, C)`` about their mean over K.

    What ranks the Λ of one experiment correctly; zero for groups of one.
    """
    d = _log_criteria(normaliser, pred) - _log_criteria(normaliser, target)
    return _per_row((d - d.mean(axis=-2, keepdims=True)) ** 2)


def _row_objective(normaliser, loss, rank_weight, pred, target):
    value = LOSSES[loss](normaliser, pred, target)
    if rank_weight:
        value = value + rank_weight * within_group_error(normaliser, pred, target)
    return value


def _weighted_mean(value, weight):
    return jnp.sum(weight * value) / jnp.sum(weight)


_STATIC = ("model", "normaliser", "scaler", "loss", "rank_weight")


def _batch_weight(batch):
    return batch["weight"] if "weight" in batch else jnp.ones(batch["sigma_n"].shape[:1], jnp.float32)


@functools.partial(jax.jit, static_argnames=_STATIC, donate_argnums=0)
def train_step(state: train_state.TrainState, batch, *, model, normaliser, scaler, loss, rank_weight=0.0):
    """One Adam step on a raw batch; pure: ``(state, batch) -> (state, loss)``.

    ``batch`` may carry ``"weight"`` ``(B,)`` (0 for rows that only pad it to the device
    count): the loss is the weighted mean over rows. Sharded along its leading axis, with the
    state replicated, the step runs data parallel (:func:`esojax.parallel.global_batch`).
    """
    z, lam, extras, target, _ = prepare_batch(normaliser, scaler, batch)

    def objective(params):
        pred = _predict_groups(model, params, z, lam, extras)
        rows = _row_objective(normaliser, loss, rank_weight, pred, target)
        return _weighted_mean(rows, _batch_weight(batch))

    value, grads = jax.value_and_grad(objective)(state.params)
    return state.apply_gradients(grads=grads), value


@functools.partial(jax.jit, static_argnames=_STATIC)
def eval_step(params, batch, *, model, normaliser, scaler, loss, rank_weight=0.0):
    """Of a batch's (weighted) rows: the summed loss, the summed relative error per criterion
    ``(N_CRITERIA,)`` (original units) over the finite labels, the number of rows and the number
    of finite labels per criterion ``(N_CRITERIA,)`` (a loop kept although it diverged has none)."""
    z, lam, extras, target, true = prepare_batch(normaliser, scaler, batch)
    weight = _batch_weight(batch)
    pred = _predict_groups(model, params, z, lam, extras)
    finite = jnp.isfinite(true)
    relative = relative_error(normaliser.denormalise(pred), jnp.where(finite, true, 1.0), jnp)
    relative = jnp.where(finite, relative, 0.0)
    value = _row_objective(normaliser, loss, rank_weight, pred, target)
    labels = jnp.einsum("b,bkc->c", weight, finite.astype(jnp.float32))
    return jnp.sum(weight * value), jnp.einsum("b,bkc->c", weight, relative), jnp.sum(weight), labels


def create_train_state(
    model: PerformanceEstimator, params, tx: optax.GradientTransformation, mesh: jax.sharding.Mesh
) -> train_state.TrainState:
    """A train state replicated over ``mesh``."""
    return parallel.replicate(train_state.TrainState.create(apply_fn=model.apply, params=params, tx=tx), mesh)


def step_rate(model: PerformanceEstimator, batch, *, steps: int = 3, devices: str = "auto", **kw) -> float:
    """Train steps per second of :func:`train_step` on one raw batch, data parallel over
    ``devices`` as in :func:`train`, compilation excluded.

    ``kw``: ``train_step``'s keywords but ``model``. For planning a budget and for benchmarks.
    """
    mesh = parallel.data_mesh(devices)
    params = init_params(model, jax.random.key(0), batch["z_hat_test"].shape[1], batch["x0"].shape[-1])
    state = create_train_state(model, params, make_optimizer(TrainConfig(), 100), mesh)
    rows = np.arange(len(batch["sigma_n"]))

    def step(state):
        return train_step(
            state, parallel.global_batch(lambda r: data.gather(batch, r), rows, mesh), model=model, **kw
        )

    state, loss = step(state)  # compile
    jax.block_until_ready(loss)
    start = time.perf_counter()
    for _ in range(steps):
        state, loss = step(state)
    jax.block_until_ready(loss)
    return steps / (time.perf_counter() - start)


def train_epoch(
    state: train_state.TrainState,
    arrays,
    epoch: int,
    *,
    config: TrainConfig,
    mesh,
    progress: bool = False,
    label: str | None = None,
    **kw,
) -> tuple[train_state.TrainState, float]:
    """One pass over a split's whole batches in epoch ``epoch``'s order (``(config.seed, epoch)``
    only): ``(state, mean train loss)``. ``progress``: a bar on a terminal, ``label`` its name
    (default ``train, epoch <epoch + 1>``). ``kw``: :func:`train_step`'s keywords."""
    n = len(arrays["sigma_n"])
    losses = []
    batches = data.batch_rows(n, config.batch_size, config.seed, epoch)
    label = f"train, epoch {epoch + 1}" if label is None else label
    for rows in _bar(batches, n // config.batch_size, label, progress):
        batch = parallel.global_batch(lambda r: data.gather(arrays, r), rows, mesh)
        state, value = train_step(state, batch, **kw)
        losses.append(value)
    return state, float(np.mean([float(x) for x in losses]))


def evaluate(params, arrays, *, batch_size=512, mesh=None, **kw) -> tuple[float, float]:
    """Mean loss and mean MAPE (%, averaged over the criteria and every finite label) over a split.

    Data parallel over ``mesh``, where ``params`` are replicated already (default: every device,
    ``params`` replicated here); the last batch is padded: one compilation.
    ``kw``: ``eval_step``'s keywords.
    """
    if mesh is None:
        mesh = parallel.data_mesh()
        params = parallel.replicate(params, mesh)
    n = len(arrays["sigma_n"])
    batch_size = min(batch_size, n)
    total, relative, rows, labels = 0.0, np.zeros(N_CRITERIA), 0.0, np.zeros(N_CRITERIA)
    for a in range(0, n, batch_size):
        batch = parallel.global_batch(
            lambda r: data.gather(arrays, r), np.arange(a, min(a + batch_size, n)), mesh, size=batch_size
        )
        value, rel, count, finite = eval_step(params, batch, **kw)
        total += float(value)
        relative += np.asarray(rel, np.float64)
        rows += float(count)
        labels += np.asarray(finite, np.float64)
    return total / rows, float(100 * np.mean(relative / np.maximum(labels, 1.0)))


def _subset(arrays, limit):
    return arrays if limit is None else {k: v[:limit] for k, v in arrays.items()}


def train(
    plant: Plant | str,
    data_path: str | Path,
    out: str | Path,
    *,
    model: str | Mapping = "lean",
    config: TrainConfig | None = None,
    init: str | Path | None = None,
    validation: str | Path | None = None,
    progress: bool = True,
    devices: str = "auto",
    log: bool | None = None,
) -> Estimator:
    """Train (or resume training) an estimator on ``data_path``'s train/validation splits.

    ``plant``: a registered name, ``"module:attribute"`` or a :class:`~esojax.Plant`; the data
    must be of that family and its design. Writes ``out/latest``, ``out/best`` (Orbax),
    ``out/metrics.jsonl`` (one line per epoch) and, at the end, ``out/estimator/`` (the best
    weights, loadable by ``load_estimator``). The criteria normaliser is the one recorded with
    the train split.

    ``init`` fine-tunes instead of starting from random weights: an estimator directory (or
    ``"pretrained"``, the one shipped for the plant) of the same experiment design and model,
    whose weights start the run and whose input scaler it keeps, since those weights only make
    sense with it. From the same family it keeps the criteria normaliser too; from another
    family (a shipped estimator as the start of a user family's), the data's. A run that has
    a latest checkpoint resumes from that instead.

    ``validation`` takes the validation split from another dataset directory: a fine-tuning
    stage on a fresh train split keeps the validation split of the stage before it, so their
    losses compare.

    ``config.max_seconds`` and ``config.patience`` end the run early (a time budget, early stopping);
    the time counts over resumptions.

    A run resumes (``out/run.json`` exists) only as it was started: the same plant and model,
    the same train and validation splits (their contents; a path may differ) and input scaling
    and normaliser (the data's or ``init``'s), and every :class:`TrainConfig` field but
    :data:`RESUMABLE`, which say how long it trains:
    ``epochs`` (a larger count trains further; under the cosine schedule the rest of the decay
    follows the new count), ``max_seconds``, ``fill_budget`` and ``patience``. Anything else is
    refused before anything is written, naming the run's values.

    ``progress`` shows a bar per epoch and ``log`` (default: ``progress``) a summary line per
    epoch on stderr.

    Steps and validation are data parallel over :func:`esojax.parallel.compute_devices`
    (``devices="auto"``: every device, one per process on CPUs; ``"all"``: every device).
    """
    config = TrainConfig() if config is None else config
    plant = get_plant(plant)
    out = require_writable_dir(out)  # a file, or a read-only place: refused before the data are read
    val_path = data_path if validation is None else validation
    train_arrays, val_arrays = load_splits(plant, data_path, val_path, config)
    network: PerformanceEstimator = build_model(model)
    resolved = _resolved_spec(model if isinstance(model, str) else dict(model))
    steps_per_epoch = _steps_per_epoch(train_arrays, config)
    info = _run_info(config, data_path, validation, train_arrays, devices)
    scaler, params, normaliser = _starting_point(
        plant, init, network, resolved, config, data_path, train_arrays, info
    )
    run_record = _run_record(plant, resolved, train_arrays, scaler, normaliser, info)
    run = RunDirectory(out)
    _require_same_run(run, run_record)
    mesh = parallel.data_mesh(devices)
    state = create_train_state(network, params, make_optimizer(config, steps_per_epoch), mesh)
    kw = dict(
        model=network, normaliser=normaliser, scaler=scaler, loss=config.loss, rank_weight=config.rank_weight
    )
    with run:
        state, record = run.resume(state)
        run.write_run(run_record)  # after every refusal: a refused run keeps the record it had
        state, epochs = _resumed_epochs(state, record, config, steps_per_epoch)
        epoch = record["epoch"]
        first = epoch + 1  # this process's first epoch includes compiling the step: not a rate
        try:
            while (epoch := epoch + 1) < epochs:
                # Process 0's decision: the processes' clocks differ, their epochs must not.
                if from_process_0(_finished(config, record)):
                    break
                state, line, took = _epoch(
                    run, state, record, epoch, epochs, train_arrays, val_arrays, config, mesh, progress, kw
                )
                if epoch > first:
                    state, epochs = _fill_budget(state, record, config, steps_per_epoch, took, epochs, epoch)
                run.save_epoch(epoch, state, record, line)
                if (progress if log is None else log) and run.lead:
                    _log_epoch(line, epochs)
        except KeyboardInterrupt:
            # Checkpoints are saved whole or not at all (checkpointing.save): say what is kept.
            raise _interrupted(run, epoch, epochs) from None
    try:
        return _calibrated(run, plant, run.export(), config, progress)
    except KeyboardInterrupt:
        raise _interrupted(run, epochs, epochs, "while exporting and calibrating the estimator") from None


def _interrupted(run: RunDirectory, epoch: int, epochs: int, what: str | None = None) -> Interrupted:
    """Ctrl-C in epoch ``epoch`` (from 0) of ``epochs`` (or in ``what``): the line saying which
    epoch's checkpoint the same command resumes from. Said from 1, as the epoch lines count."""
    saved = [int(p.name) for p in (run.path / "latest").glob("*") if p.name.isdigit()]
    latest = max(saved, default=-1)
    if what is None:  # an interrupt held back while a checkpoint was saved lands after it
        what = (
            f"after epoch {epoch + 1} of {epochs}" if latest >= epoch else f"in epoch {epoch + 1} of {epochs}"
        )
    if latest < 0:
        return Interrupted(
            what, f"no epoch had finished, no checkpoint kept in {run.path}", "the same command starts over"
        )
    return Interrupted(what, f"checkpoints kept in {run.path} (latest: epoch {latest + 1})")


def _steps_per_epoch(train_arrays: dict, config: TrainConfig) -> int:
    """Whole batches of ``config.batch_size`` rows in the train split (rows ``(N, ...)``).

    Raises:
      ValueError: the split holds fewer rows than one batch.
    """
    steps = len(train_arrays["sigma_n"]) // config.batch_size
    if steps == 0:
        raise ValueError(f"the train split has fewer samples than one batch ({config.batch_size})")
    return steps


def _run_record(plant: Plant, model: dict, train_arrays: dict, scaler, normaliser, info: dict) -> dict:
    """What ``run.json`` holds: the plant, the model spec, ẑ's length (``z_hat_test (N, T, n + 1)``:
    T), the input scaler, criteria normaliser and design, and the ``info`` record."""
    return {
        "plant": plant.name,
        "model": model,
        "n_samples": train_arrays["z_hat_test"].shape[1],
        "scaler": dataclasses.asdict(scaler),
        "criteria_normaliser": normaliser.to_dict(),
        "design": plant.design.to_dict(),
        "info": info,
    }


def _resumed_epochs(state, record: dict, config: TrainConfig, steps_per_epoch: int) -> tuple:
    """``(state, epochs)``: the epoch count of a run, the count a run re-sized to its budget
    (``fill_budget``) fixed, kept over resumptions, with the optimiser's schedule over it."""
    resized = record["resized_epochs"]
    epochs = resized if config.fill_budget and resized else config.epochs
    if epochs != config.epochs:
        state = state.replace(tx=make_optimizer(config, steps_per_epoch, epochs))
    return state, epochs


def _fill_budget(
    state, record: dict, config: TrainConfig, steps_per_epoch: int, took: float, epochs: int, epoch: int
):
    """After a warm epoch (``epoch`` ≥ 1, compiled) of a run with ``fill_budget`` and a time budget:
    ``(state, epochs)`` re-sized to the epochs the time left buys at that epoch's ``took`` seconds,
    recorded in ``record``, the schedule stretched or shrunk over them; unchanged otherwise. Each
    epoch's own time sets the rate, so a machine that becomes busier or idler after epoch 1 neither
    cuts the schedule short nor leaves the budget unspent."""
    if not (config.fill_budget and config.max_seconds is not None):
        return state, epochs
    left = config.max_seconds - record["seconds"]
    resized = from_process_0(epoch + 1 + max(0, int(left / took)))  # those run, and what is left buys
    record["resized_epochs"] = resized
    if resized == epochs:
        return state, epochs
    return state.replace(tx=make_optimizer(config, steps_per_epoch, resized)), resized


def _log_epoch(line: dict, epochs: int) -> None:
    """The summary line of an epoch's metrics ``line`` (of ``epochs``) on stderr; epochs count
    from 1 in what users read (from 0 in ``metrics.jsonl`` and the checkpoints' steps)."""
    print(
        f"epoch {line['epoch'] + 1}/{epochs}: train {line['train_loss']:.5f}  val {line['val_loss']:.5f}  "
        f"val MAPE {line['val_mape']:.2f} %  ({line['samples_per_s']:.0f} samples/s)",
        file=sys.stderr,
        flush=True,
    )


def load_splits(plant: Plant, data_path, val_path, config: TrainConfig) -> tuple[dict, dict]:
    """The train split of ``data_path`` and the validation split of ``val_path``, every checksum
    verified and each checked to be of ``plant``'s family and design and of one horizon;
    ``config.max_train`` / ``max_validation`` take their first rows only.

    Raises:
      ValueError: naming the split for another family, design or horizon, or a damaged file.
    """
    # Every checksum, once per start: a flipped byte in a split would otherwise train silently.
    train_arrays = _subset(data.load(data_path, "train", verify=True, plant=plant), config.max_train)
    val_arrays = _subset(data.load(val_path, "validation", verify=True, plant=plant), config.max_validation)
    n_val, n_train = val_arrays["z_hat_test"].shape[1], train_arrays["z_hat_test"].shape[1]
    if n_val != n_train:
        raise ValueError(
            f"the validation split at {val_path} has another horizon than the train split "
            f"({n_val} vs {n_train} steps of ẑ)"
        )
    return train_arrays, val_arrays


def _run_info(config: TrainConfig, data_path, validation, train_arrays: dict, devices: str) -> dict:
    """The ``info`` record of a run: its config, data (the splits' digests) and machine."""
    val_path = data_path if validation is None else validation
    info = {
        "train_config": dataclasses.asdict(config),
        "data": str(data_path),
        "train_samples": len(train_arrays["sigma_n"]),
        "group": data.group_size(train_arrays),
        "devices": len(parallel.compute_devices(devices)),  # of the latest start
        "processes": jax.process_count(),
    }
    if validation is not None:
        info["validation_data"] = str(validation)
    info["splits"] = {
        "train": _split_digest(data_path, "train"),
        "validation": _split_digest(val_path, "validation"),
    }
    return info


def _starting_point(plant, init, network, resolved, config, data_path, train_arrays, info) -> tuple:
    """``(scaler, params, normaliser)`` a run starts from: fitted to the train split and random,
    or ``init``'s (its scaler, weights, and its normaliser where it is of the same family; the
    data's otherwise), recording ``init`` in ``info``."""
    normaliser = data.criteria_normaliser(data_path, plant)
    if init is None:
        scaler = InputScaler.fit(plant, train_arrays["z_hat_test"])
        n_samples = train_arrays["z_hat_test"].shape[1]
        return scaler, init_params(network, jax.random.key(config.seed), n_samples, plant.order), normaliser
    start = initial_estimator(plant, init, resolved)
    # The parent's own record too: "pretrained" names different weights once they are replaced.
    info["init"] = {"from": str(init), "plant": start.plant, "info": start.info}
    same_family = start.plant == plant.name
    return start.scaler, start.params, start.criteria_normaliser if same_family else normaliser


def _epoch(run, state, record, epoch, epochs, train_arrays, val_arrays, config, mesh, progress, kw):
    """One epoch (of ``epochs``) and its validation: the best weights saved, ``record`` advanced;
    returns the state, the epoch's metrics line and the seconds both took."""
    start = time.perf_counter()
    state, train_loss = train_epoch(
        state,
        train_arrays,
        epoch,
        config=config,
        mesh=mesh,
        progress=progress and run.lead,
        label=f"train, epoch {epoch + 1}/{epochs}",
        **kw,
    )
    elapsed = time.perf_counter() - start
    val_loss, val_mape = evaluate(state.params, val_arrays, mesh=mesh, **kw)
    if val_loss < record["best_val"]:  # saved before the clock stops: the budget counts it
        record.update(best_val=val_loss, best_epoch=epoch)
        run.save_best(epoch, state.params)
    record["epoch"] = epoch
    took = time.perf_counter() - start
    record["seconds"] += took
    line = {
        "epoch": epoch,
        "train_loss": train_loss,
        "val_loss": val_loss,
        "val_mape": val_mape,
        "best_val": record["best_val"],
        "seconds": elapsed,
        "elapsed": record["seconds"],
        "samples_per_s": len(train_arrays["sigma_n"]) // config.batch_size * config.batch_size / elapsed,
    }
    return state, line, took


#: The calibration systems' stream is ``config.seed + CALIBRATION_SEED``: fresh, unlike the data's.
CALIBRATION_SEED = 50_000


def _calibrated(
    run: RunDirectory, plant: Plant, estimator: Estimator, config: TrainConfig, progress
) -> Estimator:
    """``estimator`` with its calibration (docs/method.md §8), measured by the lead process on
    ``config.calibration_systems`` fresh systems and saved with it in ``out/estimator``."""
    if not config.calibration_systems:
        return estimator
    if run.lead:
        if progress:
            print(f"calibrating on {config.calibration_systems} fresh systems", file=sys.stderr, flush=True)
        calibration = trust.calibrate(
            estimator,
            plant,
            systems=config.calibration_systems,
            seed=config.seed + CALIBRATION_SEED,
            progress=progress,
        )
        estimator = dataclasses.replace(estimator, calibration=calibration)
        estimator.save(run.path / "estimator")
    from_process_0(True)  # the others wait for it, then read it
    return estimator if run.lead else read_estimator(run.path / "estimator")


#: TrainConfig fields a resumed run may change: how long it trains, not what an epoch computes.
RESUMABLE = ("epochs", "max_seconds", "fill_budget", "patience", "calibration_systems")
#: What ``run.json`` holds of the data (and ``init``) a run trains on: the input scaling,
#: normaliser and design (at its top), the splits' contents and size (in its ``info``). Weights
#: trained under them make no sense under others.
_RUN_DATA_KEYS = ("scaler", "criteria_normaliser", "design")
_INFO_DATA_KEYS = ("splits", "train_samples", "group")
_DATA_KEYS = _RUN_DATA_KEYS + _INFO_DATA_KEYS


def _split_digest(path, split: str) -> str:
    """The identity of a split's contents: a digest of its manifest's per-array checksums."""
    files = json.dumps(data.manifest(path, split)["files"], sort_keys=True)
    return hashlib.sha256(files.encode()).hexdigest()[:16]


def _settings(run: dict) -> dict:
    """The settings a resumed run must keep, from a run record of ``run_directory.FORMAT_VERSION``
    (a record of another format is refused before it is read)."""
    info = run["info"]
    settings = {
        "plant": run["plant"],
        "model": run["model"],
        **{k: v for k, v in info["train_config"].items() if k not in RESUMABLE},
        **{k: run[k] for k in _RUN_DATA_KEYS},
        **{k: info[k] for k in _INFO_DATA_KEYS},
    }
    return {k: _json(v) for k, v in settings.items()}


def _json(value):
    """``value`` as ``run.json`` holds it (tuples as lists): what a recorded value compares with."""
    return json.loads(json.dumps(value))


def _require_same_run(run: RunDirectory, new: dict) -> None:
    """Refuse to resume the run recorded in ``run`` with settings other than its own.

    Raises:
      ValueError: naming the recorded value of every setting that differs, as ``esojax fit`` does.
    """
    recorded = run.recorded()
    if recorded is None:
        return
    old, now = _settings(recorded), _settings(new)
    changed = [k for k in old if now.get(k) != old[k]]
    if not changed:
        return
    shown = [
        f"{k}={(_shown_model(old[k]) if k == 'model' else old[k])!r}" for k in changed if k not in _DATA_KEYS
    ]
    if set(changed) & set(_DATA_KEYS):
        info = recorded["info"]
        shown.append(f"data={info.get('data')!r}")
        if "validation_data" in info or "validation_data" in new["info"]:
            shown.append(f"validation={info.get('validation_data')!r}")
        if "init" in info or "init" in new["info"]:
            shown.append(f"init={info.get('init', {}).get('from')!r}")
    raise ValueError(
        f"out={run.path} holds a run made with {', '.join(shown)}: resume it with those (only "
        f"{', '.join(RESUMABLE)} may change), or use another out"
    )


def _shown_model(spec: dict):
    """A model preset by its name, any other model by its spec."""
    return next((name for name in MODEL_PRESETS if _json(_resolved_spec(name)) == spec), spec)


def _finished(cfg: TrainConfig, record: dict) -> bool:
    """The time budget is spent, or ``patience`` epochs passed without a better validation loss."""
    if cfg.max_seconds is not None and record["seconds"] >= cfg.max_seconds:
        return True
    return cfg.patience is not None and record["epoch"] - record["best_epoch"] >= cfg.patience


def export(out: str | Path) -> Estimator:
    """``out/estimator/`` from a run's best checkpoint, also while it still trains
    (:meth:`esojax.run_directory.RunDirectory.export`)."""
    return RunDirectory(out).export()


def initial_estimator(
    plant: Plant, init: str | Path, model: str | Mapping, *, label: str | None = None
) -> Estimator:
    """The estimator ``init`` names as the start of a run (``train(init=)``): a directory,
    ``"pretrained"`` (the plant's shipped one) or ``"universal"`` (the shipped universal
    estimator of the plant's order in the plant's units, :meth:`Estimator.in_units`, where its
    design is the canonical one in them), of the plant's design and order and of ``model``.

    Raises:
      ValueError: naming ``label`` (default ``init=<init>``) for a missing or corrupt estimator,
        or one of another design, order or model.
    """
    label = f"init={init}" if label is None else label
    if str(init) == "pretrained":
        start = load_estimator(plant)
    elif str(init) == "universal":
        units = LoopUnits.of_plant(plant)
        try:
            units.require_design(plant.design, f"plant {plant.name!r}")
        except ValueError as exc:
            raise ValueError(f"{label}: {exc}") from None
        start = load_estimator(f"universal{plant.order}").in_units(units, plant)
    else:  # this family's estimator or another's: one read, and the design must be the plant's
        start = read_estimator(init)
        plant.design.require_same(start.design, label, f"plant {plant.name!r}")
    if start.order != plant.order:
        raise ValueError(
            f"{label} is an estimator of an order-{start.order} family; plant "
            f"{plant.name!r} is of order {plant.order}"
        )
    spec = _resolved_spec(model)
    if _json(start.model_spec) != _json(spec):
        raise ValueError(f"{label} holds the model {start.model_spec}, not the one asked for: {spec}")
    return start


def _resolved_spec(spec):
    return dict(MODEL_PRESETS[spec]) if isinstance(spec, str) else dict(spec)


def _bar(iterable, total, desc, enabled):
    from tqdm.auto import tqdm

    # disable=None: no bar where stderr is not a terminal (a log gets the epoch lines instead).
    return tqdm(
        iterable, total=total, desc=desc, unit="batch", disable=None if enabled else True, leave=False
    )
