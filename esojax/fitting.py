"""``esojax fit``: from a plant family to a validated estimator within a CPU budget (docs/method.md §6.4).

Four stages, each leaving its result on disk before the next starts, so a rerun of the same
command after an interruption (SIGKILL included) continues where it stopped:

1. **plan** — time the simulator and the train step on this machine for this family, and
   size the splits, the epochs and the report so the whole command fits the budget
   (``DIR/plan.json``);
2. **data** — a grouped training split (K Λ per basic experiment, common noise), a grouped
   validation split and an ungrouped test split (``DIR/data``; resumable shard by shard);
3. **train** — the best recipe known here: the lean model, the log-ratio loss plus the
   within-group term, a cosine schedule over the planned epochs, validation after every
   epoch, best weights kept, stopped when the training budget is spent (``DIR/train``,
   resumable epoch by epoch);
4. **report** — test-split accuracy and a tuning study against ``ideal_tune`` on fresh
   systems of the family (``DIR/report.md`` and its figures), and ``DIR/estimator/``.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import sys
import time
import warnings
from importlib import resources
from pathlib import Path

import jax
import numpy as np

from esojax import checks, data, evaluation, trust
from esojax.criteria import N_CRITERIA
from esojax.distributed import from_process_0
from esojax.estimator import MODEL_PRESETS, Estimator, InputScaler, build_model, load_estimator
from esojax.io import atomic_write, require_format, write_json
from esojax.jobs import Interrupted, require_writable_dir
from esojax.normalisation import CriteriaNormaliser
from esojax.observer import bandwidth
from esojax.plants import M1D, MOTOR_SPEED, NS, UNIVERSAL1, Plant, get_plant
from esojax.simulation import simulate
from esojax.systems import draw_systems
from esojax.training import TrainConfig, initial_estimator, step_rate, train
from esojax.tuning import PAPER_WEIGHTINGS, TrustUnavailable, candidates

__all__ = ["FORMAT_VERSION", "RECIPE", "STAGES", "BudgetWarning", "FitRecipe", "Plan", "fit", "report"]


@dataclasses.dataclass(frozen=True)
class FitRecipe:
    """Every choice ``esojax fit`` makes in turning a budget into an estimator, once
    (docs/method.md §6.4).

    Attributes:
      group: final experiments per basic experiment in the training and validation splits.
      batch_groups: groups per train step.
      data_share, report_share: the budget's shares for making the data and for the report
        (training gets the rest).
      grid_share: share of the training and validation Λ drawn on the tuning grid: tuning asks
        the estimator about grid points only, the grid's corners and edges included, which a
        uniform draw over the λ box all but misses (on friction_arm the ideal IAE + IAC choice is
        often the slowest corner, where a uniformly trained estimator erred by +30 to +190 %).
      smooth: the blur (grid steps) the fitted estimator tunes with by default
        (``esojax.tune(smooth=)``): on friction_arm, 0.75 took the regret's 90th percentile from
        5.5 % to 4.1 % (docs/performance.md).
      loss, rank_weight, schedule: the training objective (log-ratio loss plus the within-group
        ranking term at this weight) and the learning-rate schedule over the planned epochs.
      lr, lr_from_init: the top learning rate from random weights, and from an ``init``.
      min_train_groups, min_validation_groups, min_test_samples, min_systems, max_systems: the
        sizes a budget buys are kept within these (a tiny budget still gives a usable, if rough,
        estimator).
      novelty_systems: at most this many recordings fit the familiarity score, and as many set
        its threshold (docs/method.md §8.2); five per report system, at least 50.
    """

    group: int = 8
    batch_groups: int = 32
    data_share: float = 0.3
    report_share: float = 0.1
    grid_share: float = 0.5
    smooth: float = 0.75
    loss: str = "log_mse"
    rank_weight: float = 2.0
    schedule: str = "cosine"
    lr: float = 1e-3
    lr_from_init: float = 3e-4
    min_train_groups: int = 256
    min_validation_groups: int = 64
    min_test_samples: int = 128
    min_systems: int = 8
    max_systems: int = 100
    novelty_systems: int = 500


#: The recipe of every fit.
RECIPE = FitRecipe()
#: The fit's stages, in order: their wall seconds are recorded in ``DIR/stages.json``.
STAGES = ("plan", "data", "train", "report")
#: Seeds of the fit's own streams: dataset splits (disjoint by split), and the report's systems.
REPORT_SEED_OFFSET = 1_000_003
#: The layout of ``DIR/plan.json`` this esojax writes and reads, recorded as its ``"format"``. A
#: plan of any other format, or of none (written before formats were recorded), is refused: the
#: fit in that directory is neither resumed nor redone.
FORMAT_VERSION = 1


@dataclasses.dataclass(frozen=True)
class Plan:
    """What a budget buys on this machine, fixed at the first run and reread on resumption."""

    plant: str
    minutes: float
    seed: int
    init: str | None
    model: str
    loops_per_s: float
    groups_per_s: float
    train_groups: int
    validation_groups: int
    test_samples: int
    epochs: int
    train_seconds: float
    report_systems: int
    lr: float
    shard_size: int
    #: Share of the training and validation Λ drawn on the tuning grid.
    grid_share: float
    #: The fitted estimator's tuning blur, ``Estimator.smooth``.
    smooth: float


def fit(
    plant: Plant | str,
    out: str | Path,
    *,
    minutes: float = 20.0,
    seed: int = 0,
    init: str | Path | None = "auto",
    model: str = "lean",
    progress: bool = True,
    keep_data: bool = True,
    summary: bool = True,
) -> Estimator:
    """Fit an estimator for ``plant``'s family in ``minutes`` of wall time, into ``out``.

    Writes ``out/estimator/`` (``esojax.load_estimator(plant, out / "estimator")``),
    ``out/report.md`` with ``out/scatter.png``, ``out/regret.png``, ``out/budget.png``, and
    ``out/report.json``. Rerun with the same arguments after an interruption, it continues.

    In a multi-process run (after ``jax.distributed.initialize``) every process calls it with
    the same arguments and an ``out`` they all see: process 0 plans, makes the data and writes
    the report, every process joins the timing of the train step and the training, and each
    returns the one estimator. A refusal or failure on process 0 ends the others too.

    Args:
      plant: a registered name, ``"module:attribute"`` or a :class:`~esojax.Plant`.
      minutes: the wall-time budget of the whole command, data and report included; a budget
        below what the smallest plan needs on this machine is kept to as closely as it can be,
        with a :class:`BudgetWarning`.
      seed: an integer >= 0, the seed of every stream of the fit.
      init: start from another estimator's weights instead of random ones: a directory, the
        name of a family whose estimator ships (``"m1d"``), or ``"universal"`` (the shipped
        universal estimator of the plant's order, moved to the plant's units: the plant's design
        must be the canonical one in them, docs/method.md §7.5); its design, order and model
        must be the plant's and ``model``'s. Checked before any work. ``"auto"`` (the default):
        ``"universal"`` where the plant's design allows it and ``model`` is the universal
        estimator's, else random weights (``None``).
      model: a model preset (``esojax.estimator.MODEL_PRESETS``).
      progress: stage lines and bars on stderr (bars on a terminal only).
      keep_data: ``False`` removes ``out/data`` (the splits, most of the fit's bytes) once the
        report is written; a finished fit rerun says it is complete and redoes nothing either way
        (rerun with ``keep_data=False`` to drop the data of a fit finished with it).
      summary: with ``progress``, end with :func:`final_line` on stderr (``esojax fit`` prints it
        on stdout instead).

    Ctrl-C raises :class:`esojax.jobs.Interrupted`, saying which stage stopped and what is kept;
    the same call resumes.

    Raises:
      ValueError: a bad argument, an ``out`` holding another fit or a plan of another format
        than :data:`FORMAT_VERSION`, an ``init`` of another design, order or model.
    """
    plant = get_plant(plant)
    minutes, seed, out = _checked_fit_args(minutes, seed, model, out)
    if not isinstance(keep_data, bool):
        raise ValueError(f"keep_data must be true or false, got {keep_data!r}")
    started = time.perf_counter()
    init_path = _init_path(plant, init, model)
    asked = {
        "plant": plant.name,
        "minutes": minutes,
        "seed": seed,
        # What the fit starts from, "auto" resolved: a shipped family's name, a directory or None.
        "init": None if init_path is None else "universal" if init_path == "universal" else str(init),
        "model": model,
    }
    lead = jax.process_index() == 0
    stage = ["plan"]  # the stage running, for the line an interrupt prints
    try:
        plan = _lead(lambda: _recorded_plan(out, asked, progress))
        if from_process_0(bool(_lead(lambda: plan is not None and _complete(out)))):
            # Finished before (its data perhaps dropped): nothing is redone.
            _lead(lambda: _finish_again(out, keep_data, progress, summary))
            return load_estimator(plant, out / "estimator")
        if from_process_0(plan is None):
            t0 = time.perf_counter()
            _stage(progress and lead, 1, "plan", "timing the simulator and the train step on this machine")
            # Every process times the train step: it is data parallel over all of them, as training is.
            groups_per_s = _train_rate(plant, model)
            plan = _lead(lambda: _new_plan(plant, out, asked, init_path, groups_per_s, t0, progress))
        stage[0] = "data"
        _lead(lambda: _make_data(plant, out, plan, progress))
        train_seconds = from_process_0(_lead(lambda: _training_time(out, plan, started)) or 0.0)
        plan = _read_plan(out / "plan.json")  # the epochs fixed by process 0
        stage[0] = "train"
        _stage(
            progress and lead,
            3,
            "train",
            f"{plan.model} model, up to {plan.epochs} epochs or "
            f"{train_seconds / 60:.1f} min, best validation loss kept",
        )
        t0 = _lead(lambda: _open_stage(out, "train"))
        estimator = train(
            plant,
            out / "data",
            out / "train",
            model=plan.model,
            config=_train_config(plan, train_seconds),
            init=init_path,
            progress=progress,
        )
        stage[0] = "report"
        _lead(lambda: _finish(plant, out, plan, estimator, t0, progress))
        _lead(lambda: _drop_data(out, keep_data))
        if progress and summary and lead:
            print(f"esojax fit: {final_line(out)}", file=sys.stderr)
    except KeyboardInterrupt as exc:
        if lead:
            _charge_running_stage(out)
        raise _interrupted(out, stage[0], exc) from None
    return load_estimator(plant, out / "estimator")


def _interrupted(out: Path, stage: str, exc: KeyboardInterrupt) -> Interrupted:
    """Ctrl-C in ``stage``: the line naming it and what the same command resumes from."""
    what = f"in stage {STAGES.index(stage) + 1}/{len(STAGES)} ({stage})"
    kept = f"what was finished is kept in {out}"
    if isinstance(exc, Interrupted):  # the split's shards or the run's checkpoints: said by them
        what, kept = f"{what}, {exc.what}", f"{kept}: {exc.kept}"
    if not (out / "plan.json").exists():
        return Interrupted(what, "nothing was kept", "the same command starts over")
    return Interrupted(what, kept)


def _charge_running_stage(out: Path) -> None:
    """Charge the stage an interrupt stopped with its time so far (``stages.json``): the
    resumed fit keeps to the one budget."""
    try:
        ledger = _read_ledger(out)
    except ValueError:
        return
    running = ledger.pop("running", None)
    if running is None:
        return
    ledger[running["stage"]] = ledger.get(running["stage"], 0.0) + max(0.0, time.time() - running["since"])
    write_json(out / "stages.json", ledger)


def _complete(out: Path) -> bool:
    """The fit in ``out`` has finished: its report written and its estimator published."""
    return _read_ledger(out).get("complete") is True and (out / "estimator" / "estimator.json").exists()


def _finish_again(out: Path, keep_data: bool, progress: bool, summary: bool) -> None:
    """A rerun of a finished fit: drop its data where asked, and say that it is complete."""
    _drop_data(out, keep_data)
    if progress:
        print(f"esojax fit: the fit in {out} is complete: nothing to redo", file=sys.stderr)
        if summary:
            print(f"esojax fit: {final_line(out)}", file=sys.stderr)


def _drop_data(out: Path, keep_data: bool) -> None:
    """``keep_data=False``: remove ``out/data`` once the report is written (renamed first, so
    that a kill while deleting leaves no half dataset under its name), noting it in the ledger."""
    if keep_data or not (out / "data").exists():
        return
    doomed = out / ".data.dropped"
    shutil.rmtree(doomed, ignore_errors=True)
    (out / "data").rename(doomed)
    ledger = _read_ledger(out)
    ledger["data_dropped"] = True
    write_json(out / "stages.json", ledger)
    shutil.rmtree(doomed, ignore_errors=True)


def _size(path: Path) -> int:
    if path.is_file():
        return path.stat().st_size
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file()) if path.exists() else 0


def _megabytes(n: int) -> str:
    return f"{n / 1e6:.1f} MB"


def final_line(out: str | Path) -> str:
    """What a finished fit in ``out`` took, where its estimator and report are, and what it keeps
    on disk (each part's size)."""
    out = Path(out)
    ledger = _read_ledger(out)
    plan = _read_plan(out / "plan.json")
    parts = {name: _size(out / name) for name in ("estimator", "train", "data")}
    parts["report"] = _size(out) - sum(parts.values()) - _size(out / ".data.dropped")
    shown = ", ".join(
        f"{k}/ {_megabytes(v)}" if k != "report" else f"report {_megabytes(v)}" for k, v in parts.items() if v
    )
    if ledger.get("data_dropped"):
        data = "data/ dropped (keep_data=false)"
    else:
        data = "keep_data=false drops data/"
    return (
        f"{plan.plant} done in {_spent(out) / 60:.1f} min of {plan.minutes:g} (over {_runs(out)} run(s)); "
        f"estimator: {out / 'estimator'}; report: {out / 'report.md'}; kept in {out}: "
        f"{_megabytes(sum(parts.values()))} ({shown}); {data}"
    )


def _checked_fit_args(minutes, seed, model, out) -> tuple[float, int, Path]:
    """:func:`fit`'s ``(minutes, seed, out)`` checked (``model`` too), ``out`` made absolute.

    Raises:
      ValueError: naming the argument.
    """
    minutes = checks.real_number("minutes", minutes)
    if minutes <= 0:
        raise ValueError(f"minutes must be a positive number, got {minutes:g}")
    if not np.isfinite(60.0 * minutes):
        raise ValueError(f"minutes must be a number of minutes a fit can take, got {minutes:g}")
    seed = checks.whole_number("seed", seed, minimum=0)
    if not isinstance(model, str) or model not in MODEL_PRESETS:
        raise ValueError(f"model must be one of {sorted(MODEL_PRESETS)}, got {model!r}")
    if not isinstance(out, str | Path) or not str(out):
        raise ValueError(f"out must be a directory path, got {out!r}")
    out = require_writable_dir(out)  # a file, or a read-only place: refused before the timing
    return minutes, seed, out


class BudgetWarning(UserWarning):
    """``esojax fit``'s budget is below what its smallest plan needs on this machine."""


def _lead(work):
    """``work()`` on process 0 alone, its result there (``None`` on the others, which wait).

    A failure on process 0 reaches the others as an error of their own, so that none of them
    waits at the next collective forever.
    """
    if jax.process_index() != 0:
        if not from_process_0(True):
            raise RuntimeError("process 0 of this multi-process fit stopped with an error: see its output")
        return None
    try:
        result = work()
    except BaseException:
        from_process_0(False)
        raise
    from_process_0(True)
    return result


def _make_data(plant: Plant, out: Path, plan: Plan, progress: bool) -> None:
    _stage(
        progress,
        2,
        "data",
        f"{plan.train_groups} training groups of {RECIPE.group}, "
        f"{plan.validation_groups} validation groups, {plan.test_samples} test samples",
    )
    t0 = _open_stage(out, "data")
    splits = (
        ("train", plan.train_groups, RECIPE.group),
        ("validation", plan.validation_groups, RECIPE.group),
        ("test", plan.test_samples, 1),
    )
    for split, n, group in splits:
        data.generate(
            plant,
            split,
            n,
            plan.seed,
            out / "data",
            shard_size=min(plan.shard_size, n),
            group=group,
            grid_share=plan.grid_share if split != "test" else 0.0,
            progress=progress,
        )
    _close_stage(out, "data", t0)


def _training_time(out: Path, plan: Plan, started: float) -> float:
    """The seconds training gets: all the report does not need, what a faster data stage saved
    too. The ledger (summed over resumptions) bounds a resumed fit to the one budget."""
    budget = 60.0 * plan.minutes
    report_reserve = RECIPE.report_share * budget
    left = started + budget - time.perf_counter() - report_reserve
    # Training's own clock counts its time over resumptions (TrainConfig.max_seconds).
    before = _spent(out, ("plan", "data"))
    train_seconds = max(1.0, min(budget - report_reserve - before, left))
    if not (out / "train" / "run.json").exists():
        # Training starts now: fit the epochs (and so the cosine schedule) to the time actually
        # left, which the data stage may have used more or less of than planned. Written to the
        # plan first, so a resumed run keeps the schedule it started with.
        _write_plan(out, dataclasses.replace(plan, epochs=_epochs(plan, train_seconds)))
    return train_seconds


def _finish(plant: Plant, out: Path, plan: Plan, estimator: Estimator, t0: float, progress: bool) -> None:
    """Process 0, after training: publish the estimator, then write the report."""
    _close_stage(out, "train", t0)
    estimator = dataclasses.replace(estimator, smooth=plan.smooth)
    estimator.save(out / "train" / "estimator")
    _publish(out / "train" / "estimator", out / "estimator")
    _stage(progress, 4, "report", f"test split and a tuning study on {plan.report_systems} fresh systems")
    t0 = _open_stage(out, "report")
    _, calibration = report(plant, out, plan, estimator, progress=progress)
    # Published again with what its intervals and familiarity need, measured by the report.
    dataclasses.replace(estimator, calibration=calibration).save(out / "train" / "estimator")
    _publish(out / "train" / "estimator", out / "estimator")
    _close_stage(out, "report", t0)
    write_json(out / "stages.json", _read_ledger(out) | {"complete": True})
    if _spent(out) > 1.1 * 60.0 * plan.minutes:
        # The plan is sized from rates measured at its start; a machine that turned busier, or
        # compilation beyond what the plan stage allowed for, shows here.
        warnings.warn(
            f"the fit took {_spent(out) / 60:.1f} min, more than 1.1 x minutes={plan.minutes:g}: this "
            "machine ran slower than the plan measured (a busier machine, or compilation a small "
            "budget cannot absorb)",
            BudgetWarning,
            stacklevel=4,
        )


def _train_config(plan: Plan, train_seconds: float) -> TrainConfig:
    return TrainConfig(
        lr=plan.lr,
        batch_size=RECIPE.batch_groups,
        epochs=plan.epochs,
        seed=plan.seed,
        loss=RECIPE.loss,
        rank_weight=RECIPE.rank_weight,
        schedule=RECIPE.schedule,
        max_seconds=train_seconds,
        fill_budget=True,
        calibration_systems=0,  # the report's systems calibrate the fit's estimator (report())
    )


# --------------------------------------------------------------------------- plan


def _recorded_plan(out: Path, asked: dict, progress: bool) -> Plan | None:
    """The plan of the fit in ``out`` when it is the one ``asked`` for; ``None`` for a new fit."""
    path = out / "plan.json"
    if not path.exists():
        if out.exists() and any(out.iterdir()):
            raise ValueError(f"out={out} is not empty and holds no fit plan: use another out")
        return None
    plan = _read_plan(path)
    recorded = {k: getattr(plan, k) for k in asked}
    if recorded != asked:
        changed = ", ".join(f"{k}={recorded[k]!r}" for k in asked if recorded[k] != asked[k])
        raise ValueError(f"out={out} holds a fit made with {changed}: rerun it as it was, or use another out")
    if _complete(out):
        return plan  # finished: nothing resumes
    _stage(progress, 1, "plan", f"resuming the fit planned in {path}")
    _resume_ledger(out)
    return plan


def _write_plan(out: Path, plan: Plan) -> None:
    """``out/plan.json``, of :data:`FORMAT_VERSION`."""
    write_json(out / "plan.json", {"format": FORMAT_VERSION} | dataclasses.asdict(plan))


def _read_plan(path: Path) -> Plan:
    """The plan at ``path``, of :data:`FORMAT_VERSION`.

    Raises:
      ValueError: one line naming ``path``: a plan of another format or of none, or a file that
        is not a plan.
    """
    not_a_plan = f"{path} is not an esojax fit plan: remove it or use another out"
    try:
        record = json.loads(path.read_text())
    except ValueError:
        raise ValueError(not_a_plan) from None
    if not isinstance(record, dict):
        raise ValueError(not_a_plan)
    require_format(
        path, record, "a fit plan", FORMAT_VERSION, "use another out, or the esojax that planned it"
    )
    try:
        return Plan(**{k: v for k, v in record.items() if k != "format"})
    except TypeError:
        raise ValueError(not_a_plan) from None


def _new_plan(
    plant: Plant, out: Path, asked: dict, init_path, groups_per_s: float, t0: float, progress
) -> Plan:
    """Size the splits and the report so that the fit takes ``asked["minutes"]`` on this machine;
    ``t0``: when the plan stage started (``time.perf_counter``), the train step timed since."""
    loops_per_s = _simulator_rate(plant)
    budget = 60.0 * asked["minutes"]
    # Compilation of the real shapes (generation, train and eval steps, the report's loops) and
    # process overheads are paid once more: about three times what timing both took.
    overhead = 3.0 * (time.perf_counter() - t0)
    data_seconds = RECIPE.data_share * budget
    # Of the data time, the training split gets nine tenths; validation and test share the rest.
    train_groups = max(RECIPE.min_train_groups, int(0.9 * data_seconds * loops_per_s / (1 + RECIPE.group)))
    validation_groups = max(RECIPE.min_validation_groups, train_groups // 20)
    test_samples = max(RECIPE.min_test_samples, min(4000, int(0.05 * data_seconds * loops_per_s / 2)))
    per_system = (_n_candidates(plant) + 201 + 1) / loops_per_s + 0.05
    systems = int(
        np.clip(0.7 * RECIPE.report_share * budget / per_system, RECIPE.min_systems, RECIPE.max_systems)
    )
    plan = Plan(
        **asked,
        loops_per_s=loops_per_s,
        groups_per_s=groups_per_s,
        train_groups=train_groups,
        validation_groups=validation_groups,
        test_samples=test_samples,
        epochs=2,  # sized when training starts (_training_time), from the time then left
        train_seconds=max((1.0 - RECIPE.data_share - RECIPE.report_share) * budget - overhead, 1.0),
        report_systems=systems,
        lr=RECIPE.lr_from_init if init_path is not None else RECIPE.lr,
        shard_size=_shard_size(train_groups),
        grid_share=RECIPE.grid_share,
        smooth=RECIPE.smooth,
    )
    needed = _smallest_fit_seconds(plan, per_system) + overhead
    if needed > budget:
        warnings.warn(
            f"minutes={asked['minutes']:g} is below the {needed / 60:.1f} min that the smallest fit "
            f"({RECIPE.min_train_groups} training groups, 2 epochs, a report on {RECIPE.min_systems} "
            "systems) needs "
            "on this machine: the fit will take about that long",
            BudgetWarning,
            stacklevel=5,  # fit()'s caller: past _new_plan, fit's lambda, _lead and fit
        )
    _write_plan(out, plan)
    _close_stage(out, "plan", t0)
    if progress:
        print(
            f"  {loops_per_s:.0f} loops/s, {groups_per_s:.0f} groups/s in training: about "
            f"{_epochs(plan, plan.train_seconds)} epochs of {train_groups} groups, a report on "
            f"{systems} systems",
            file=sys.stderr,
        )
    return plan


def _smallest_fit_seconds(plan: Plan, per_system: float) -> float:
    """Seconds of the smallest fit at ``plan``'s measured rates: the minimum splits, two epochs
    and the minimum report, compilation aside."""
    groups = RECIPE.min_train_groups + RECIPE.min_validation_groups
    loops = groups * (1 + RECIPE.group) + 2 * RECIPE.min_test_samples
    smallest = dataclasses.replace(
        plan, train_groups=RECIPE.min_train_groups, validation_groups=RECIPE.min_validation_groups
    )
    return loops / plan.loops_per_s + 2 * _epoch_seconds(smallest) + RECIPE.min_systems * per_system


def _epochs(plan: Plan, seconds: float) -> int:
    """Whole epochs of training and validation that ``seconds`` buy at the measured step rate."""
    return max(2, int(seconds / _epoch_seconds(plan)))


def _epoch_seconds(plan: Plan) -> float:
    return (plan.train_groups + plan.validation_groups / 3) / plan.groups_per_s + 1.5  # + checkpoints


def _n_candidates(plant: Plant) -> int:
    return len(candidates(None, plant.design, plant.n_lambdas))


def _shard_size(n: int) -> int:
    """Shards of about a twentieth of the split: a kill loses little, a shard still fills the devices."""
    return int(np.clip(n // 20, 64, 4096))


def _simulator_rate(plant: Plant, loops: int = 1024) -> float:
    """Closed loops per second of the plant's design on this machine (compiled, full horizon)."""
    rng = np.random.default_rng(0)
    lo, hi = plant.param_bounds()
    args = (
        rng.uniform(lo, hi, (loops, plant.n_params)),
        bandwidth(rng.uniform(5, 50, loops), plant.order),
        rng.uniform(*plant.x0_range, (loops, plant.order)),
    )
    simulate(plant, *args)  # compile
    t0 = time.perf_counter()
    simulate(plant, *args)
    return loops / (time.perf_counter() - t0)


def _train_rate(plant: Plant, model_name: str) -> float:
    """Groups of :attr:`FitRecipe.group` per second through the train step, on synthetic batches of the real
    shapes; a collective in a multi-process fit, as the training's steps are."""
    rng = np.random.default_rng(0)
    n = RECIPE.batch_groups
    order = plant.order
    batch = {
        "z_hat_test": rng.normal(size=(n, plant.design.n_samples, order + 1)).astype(np.float32),
        "lambdas": rng.uniform(*plant.design.lambda_bounds, (n, RECIPE.group, order + 1)).astype(np.float32),
        "sigma_n": np.zeros(n, np.float32),
        "x_test0": np.zeros((n, order), np.float32),
        "x0": np.zeros((n, order), np.float32),
        "criteria": rng.uniform(1, 2, (n, RECIPE.group, N_CRITERIA)).astype(np.float32),
    }
    kw = dict(
        normaliser=CriteriaNormaliser.fit(batch["criteria"]),
        scaler=InputScaler.fit(plant, batch["z_hat_test"]),
        loss=RECIPE.loss,
        rank_weight=RECIPE.rank_weight,
    )
    # A dozen steps: three read 20 % slow on a friction_arm plan (925 groups/s planned, 1 140 run).
    return n * step_rate(build_model(model_name), batch, steps=12, **kw)


def _init_path(plant: Plant, init, model: str) -> str | None:
    """``init=`` as an estimator directory (a path, or a family name whose estimator ships),
    checked against the plant's design and order and against ``model`` before any work starts."""
    if init is None:
        return None
    if isinstance(init, str) and init == "auto":
        # Measured (docs/method.md §7.5): a 5-minute fit from the universal estimator beats one
        # from random weights where the universal estimator can start it.
        try:
            initial_estimator(plant, "universal", model)
        except ValueError:
            return None
        return "universal"
    if not isinstance(init, str | Path):
        raise ValueError(
            f"init must be an estimator directory, a shipped family's name or 'universal', got {init!r}"
        )
    if str(init) == "universal":  # made from the shipped universal estimator when training starts
        initial_estimator(plant, "universal", model)
        return "universal"
    shipped = resources.files("esojax") / "pretrained" / str(init)
    path = Path(str(shipped)) if (shipped / "estimator.json").is_file() else Path(str(init))
    initial_estimator(plant, path, model, label=f"init={init}")
    return str(path)


# --------------------------------------------------------------------------- report


def report(plant: Plant, out: Path, plan: Plan, estimator: Estimator, *, progress: bool = False) -> dict:
    """Test accuracy and the tuning study; writes ``report.md``, ``report.json`` and figures."""
    from esojax import plotting

    test = data.load(out / "data", "test", verify=True)
    true = np.asarray(test["criteria"])
    pred = evaluation.predict_split(estimator, test)
    accuracy = evaluation.accuracy(pred, true)
    fig = evaluation.scatter_figure(pred, true, f"{plant.name}: test split, n = {len(true)}")
    atomic_write(out / "scatter.png", lambda f: fig.savefig(f, format="png", dpi=100))

    systems = draw_systems(plant, plan.report_systems, plan.seed + REPORT_SEED_OFFSET)
    with warnings.catch_warnings():  # the study is what calibrates the estimator (_calibration)
        warnings.simplefilter("ignore", TrustUnavailable)
        study = evaluation.tuning_study(
            estimator,
            plant,
            systems,
            PAPER_WEIGHTINGS,
            seed=2 * (plan.seed + REPORT_SEED_OFFSET),
            progress=progress,
        )
    calibration, trust_record = _calibration(plant, out, plan, estimator, study, test)
    summary = evaluation.tuning_summary(study)
    per_weighting = [
        evaluation.tuning_summary({k: v[:, [w]] for k, v in study.items()})
        for w in range(len(PAPER_WEIGHTINGS))
    ]
    fig = plotting.regret_cdf(
        study["regret"],
        [_weights_label(w) for w in PAPER_WEIGHTINGS],
        title=f"{plant.name}: tuning regret on {len(systems)} fresh systems",
    )
    atomic_write(out / "regret.png", lambda f: fig.savefig(f, format="png", dpi=100))

    ledger = {k: v for k, v in _read_ledger(out).items() if k in STAGES}
    metrics = [json.loads(x) for x in (out / "train" / "metrics.jsonl").read_text().splitlines() if x.strip()]
    offset = ledger.get("plan", 0.0) + ledger.get("data", 0.0)
    curve = [(offset + m["elapsed"], m["val_mape"]) for m in metrics]
    fig = plotting.budget_curve(curve, title=f"{plant.name}: validation MAPE over the fit's wall time")
    atomic_write(out / "budget.png", lambda f: fig.savefig(f, format="png", dpi=100))

    record = {
        "plant": plant.name,
        "design": plant.design.to_dict(),
        "plan": dataclasses.asdict(plan),
        "stages_seconds": ledger,
        "test": accuracy,
        "tuning": summary,
        "smooth": estimator.smooth,
        "tuning_per_weighting": per_weighting,
        "budget_curve": curve,
        "best_epoch": estimator.info.get("best_epoch"),
        "epochs_run": estimator.info.get("epochs_run"),
        "trust": trust_record,
    }
    write_json(out / "report.json", record)
    atomic_write(out / "report.md", lambda f: f.write(_markdown(record, len(systems)).encode()))
    return record, calibration


#: The family a fit's familiarity is checked against: another of the same order.
OTHER_FAMILY = {2: (NS, M1D), 1: (MOTOR_SPEED, UNIVERSAL1)}


def _calibration(plant: Plant, out: Path, plan: Plan, estimator: Estimator, study: dict, test: dict):
    """The fit's calibration (docs/method.md §8) from the report's tuning study, and what the
    report says of it: the coverage of each half's intervals on the other half, and the share of
    the test split's recordings and of another family's flagged unfamiliar."""
    from esojax import plotting

    seed = plan.seed + REPORT_SEED_OFFSET + 1
    # Sized with the report (five recordings a system, at least 50): a budget too small for many
    # report systems is too small for a thousand basic experiments too.
    novelty_systems = int(np.clip(5 * len(study["true"]), 50, RECIPE.novelty_systems))
    familiar = trust.familiarity(estimator, plant, novelty_systems, seed)
    calibration = trust.from_arrays(study["predicted"], study["true"], familiar, {"plant": plant.name})
    cands = candidates(None, plant.design, plant.n_lambdas)
    halves = [np.arange(len(study["true"]))[h::2] for h in (0, 1)]
    coverage = []
    for a, b in (halves, halves[::-1]):
        half = trust.from_arrays(study["predicted"][a], study["true"][a], familiar)
        coverage.append(
            evaluation.interval_coverage(
                half,
                study["predicted"][b],
                study["true"][b],
                cands,
                PAPER_WEIGHTINGS,
                smooth=estimator.smooth,
            )
        )
    # Pooled over both directions, each weighted by the systems it was measured on.
    sizes = len(halves[1]), len(halves[0])
    observed = {
        k: (coverage[0][k] * sizes[0] + coverage[1][k] * sizes[1]) / sum(sizes) for k in ("coverage", "width")
    }
    levels = coverage[0]["levels"]
    fig = plotting.coverage_curve(
        levels,
        observed["coverage"],
        [_weights_label(w) for w in PAPER_WEIGHTINGS],
        title=f"{plant.name}: J intervals of one half of the systems on the other",
    )
    atomic_write(out / "calibration.png", lambda f: fig.savefig(f, format="png", dpi=100))
    recordings = [test[k][:novelty_systems] for k in ("z_hat_test", "sigma_n", "x_test0", "x0")]
    own = calibration.novelty(trust.recording_features(estimator, *recordings))
    other_family = next(p for p in OTHER_FAMILY[plant.order] if p.name != plant.name)
    other = dataclasses.replace(other_family, design=plant.design)
    other_scores = calibration.novelty(
        trust.basic_features(estimator, other, draw_systems(other, novelty_systems, seed + 1), seed + 1)
    )
    return calibration, {
        "levels": levels.tolist(),
        "half_systems": min(sizes),
        "coverage": observed["coverage"].tolist(),
        "width_90": observed["width"].tolist(),
        "threshold": calibration.threshold,
        "test_flagged": float(np.mean(own > calibration.threshold)),
        "other_family": other_family.name,
        "other_flagged": float(np.mean(other_scores > calibration.threshold)),
    }


def _weights_label(weights: dict) -> str:
    return " + ".join(f"{v:g} {k}" for k, v in weights.items())


def _markdown(r: dict, n_systems: int) -> str:
    """``report.md`` from the report's record ``r``: the plan, then its accuracy, tuning, trust and
    budget sections."""
    lines = [
        *_markdown_plan(r),
        *_markdown_accuracy(r["test"], r["plant"]),
        *_markdown_tuning(r, n_systems),
        *_markdown_trust(r["trust"]),
        "## Budget curve",
        "",
        "![validation MAPE over wall time](budget.png)",
        "",
    ]
    return "\n".join(lines)


def _markdown_plan(r: dict) -> list[str]:
    """The title and what the fit did: budget, stage times, design, data and training."""
    plan = r["plan"]
    return [
        f"# esojax fit: {r['plant']}",
        "",
        f"Budget {plan['minutes']:g} min (seed {plan['seed']}, "
        f"init {plan['init'] or 'none: random weights'}); "
        "stage wall times: " + ", ".join(f"{k} {v:.0f} s" for k, v in r["stages_seconds"].items()) + ".",
        f"Design: {', '.join(f'{k} = {v}' for k, v in r['design'].items())}.",
        f"Data: {plan['train_groups']} training groups of {RECIPE.group} Λ, {plan['validation_groups']} "
        f"validation groups, {plan['test_samples']} test samples. Training: model {plan['model']}, "
        f"log-ratio loss + within-group term (weight {RECIPE.rank_weight:g}), lr {plan['lr']:g} "
        f"{RECIPE.schedule} over {plan['epochs']} epochs, "
        f"{r['epochs_run']} run, best validation loss at epoch {r['best_epoch'] + 1} (counted from 1).",
        "",
    ]


def _markdown_accuracy(t: dict, plant: str) -> list[str]:
    """The test split's table (:func:`esojax.evaluation.accuracy`'s ``t``), as ``esojax evaluate``
    writes it, and scatter plot."""
    return [
        "## Accuracy on the test split",
        "",
        *evaluation.markdown_table(t, plant).splitlines(),
        "",
        "![predicted vs true](scatter.png)",
        "",
    ]


def _markdown_tuning(r: dict, n_systems: int) -> list[str]:
    """The tuning study's regret and shares, per weighting and over all, and the regret plot."""
    s = r["tuning"]
    return [
        f"## Tuning on {n_systems} fresh systems of the family",
        "",
        "Regret J_NN / J_ideal − 1 against `ideal_tune` (every grid candidate simulated on one noise "
        "realisation); shares of systems where the NN choice beats a random ω0 (in expectation over "
        "the design's ω range) and the basic experiment's ω0. The NN choice is `esojax.tune`'s "
        f"with the estimator's own blur, smooth = {r.get('smooth', 0.0):g}.",
        "",
        "| weighting | regret median | regret 90th pct | beats random ω0 | beats basic ω0 |",
        "|---|---|---|---|---|",
        *[
            f"| {_weights_label(w)} | {x['regret_median']:.2f} % | {x['regret_p90']:.2f} % | "
            f"{x['beats_random']:.1f} % | {x['beats_basic']:.1f} % |"
            for w, x in zip(PAPER_WEIGHTINGS, r["tuning_per_weighting"], strict=True)
        ],
        f"| **all** | **{s['regret_median']:.2f} %** | **{s['regret_p90']:.2f} %** | "
        f"**{s['beats_random']:.1f} %** | **{s['beats_basic']:.1f} %** |",
        "",
        f"(The ideal choice itself beats a random ω0 in {s['ideal_beats_random']:.1f} %.)",
        "",
        "![regret](regret.png)",
        "",
    ]


def _markdown_trust(trust_r: dict) -> list[str]:
    """The intervals' observed coverage per weighting and level (``trust_r["coverage"] (L, W)``),
    their width, and the familiarity score's flags."""
    levels = trust_r["levels"]
    return [
        "## How far to trust a choice (docs/method.md §8)",
        "",
        "Intervals made from one half of the systems above, checked on the other (both ways): "
        "observed coverage of the true J at the choice against the nominal level, and the 90 % "
        "interval's median relative width.",
        "",
        "| weighting | " + " | ".join(f"{100 * x:g} %" for x in levels) + " | width at 90 % |",
        "|---|" + "---|" * (len(levels) + 1),
        *[
            f"| {_weights_label(w)} | "
            + " | ".join(f"{100 * trust_r['coverage'][i][j]:.0f} %" for i in range(len(levels)))
            + f" | {_width(trust_r['width_90'][j])} |"
            for j, w in enumerate(PAPER_WEIGHTINGS)
        ],
        "",
        *_unbounded_note(levels, trust_r.get("half_systems")),
        "![coverage](calibration.png)",
        "",
        f"Familiarity (threshold {trust_r['threshold']:.3g}, set for a 2 % false alarm on the "
        f"family's own recordings): {100 * trust_r['test_flagged']:.1f} % of the test split's "
        f"recordings flagged unfamiliar, {100 * trust_r['other_flagged']:.1f} % of "
        f"{trust_r['other_family']}'s (run on this design).",
        "",
    ]


def _width(width: float) -> str:
    return f"{100 * width:.1f} %" if np.isfinite(width) else "unbounded"


def _unbounded_note(levels, half_systems: int | None) -> list[str]:
    """Which levels a half of ``half_systems`` systems is too small to bound
    (:func:`esojax.trust.bounded`): those intervals hold the truth always."""
    if half_systems is None:
        return []
    unbounded = [x for x in levels if not trust.bounded(half_systems, x)]
    if not unbounded:
        return []
    return [
        f"A half holds {half_systems} systems, too few to bound an interval at "
        f"{', '.join(f'{100 * x:g} %' for x in unbounded)}: those are unbounded and cover always "
        "(a larger budget buys more report systems).",
        "",
    ]


# --------------------------------------------------------------------------- bookkeeping


def _stage(progress: bool, i: int, name: str, what: str) -> None:
    if progress:
        print(f"esojax fit [{i}/{len(STAGES)}] {name}: {what}", file=sys.stderr, flush=True)


def _open_stage(out: Path, stage: str) -> float:
    """Mark ``stage`` as running in ``stages.json`` (so that a kill does not lose its time) and
    return its start on the ``time.perf_counter`` clock."""
    ledger = _read_ledger(out)
    ledger["running"] = {"stage": stage, "since": time.time()}
    write_json(out / "stages.json", ledger)
    return time.perf_counter()


def _close_stage(out: Path, stage: str, t0: float) -> None:
    """Add the seconds since ``t0`` to ``stage`` (summed over the runs of a resumed fit)."""
    ledger = _read_ledger(out)
    ledger.pop("running", None)
    ledger[stage] = ledger.get(stage, 0.0) + time.perf_counter() - t0
    write_json(out / "stages.json", ledger)


def _resume_ledger(out: Path) -> None:
    """Count one more run, and charge a stage that a kill interrupted from its start to the
    last file it wrote: the least it used of the budget, which the resumed fit must not spend
    again."""
    ledger = _read_ledger(out)
    ledger["runs"] = ledger.get("runs", 1) + 1
    running = ledger.pop("running", None)
    if running is not None:
        files = (p for p in out.rglob("*") if p.is_file() and p.name != "stages.json")
        last = max((p.stat().st_mtime for p in files), default=running["since"])
        ledger[running["stage"]] = ledger.get(running["stage"], 0.0) + max(0.0, last - running["since"])
    write_json(out / "stages.json", ledger)


def _read_ledger(out: Path) -> dict:
    """``out/stages.json`` (empty before the fit's first stage).

    Raises:
      ValueError: naming the file when it is not a ledger, and what to do.
    """
    path = out / "stages.json"
    if not path.exists():
        return {}
    try:
        ledger = json.loads(path.read_text())
    except ValueError:
        ledger = None
    if not isinstance(ledger, dict) or not all(
        isinstance(v, (int, float)) for k, v in ledger.items() if k in STAGES
    ):
        raise ValueError(
            f"{path} is not an esojax fit ledger (damaged?): delete it to resume the fit (the "
            f"stages' times so far are then forgotten), or delete {out} to start over"
        )
    return ledger


def _spent(out: Path, stages: tuple[str, ...] = STAGES) -> float:
    """Seconds the fit in ``out`` has used of its budget in ``stages``, over every run."""
    return sum(v for k, v in _read_ledger(out).items() if k in stages)


def _runs(out: Path) -> int:
    return _read_ledger(out).get("runs", 1)


def _publish(source: Path, target: Path) -> None:
    """Copy the estimator directory to its final name in one rename."""
    tmp = target.with_name(f".{target.name}.tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    shutil.copytree(source, tmp)
    old = target.with_name(f".{target.name}.old")
    shutil.rmtree(old, ignore_errors=True)
    if target.exists():
        target.rename(old)
    tmp.rename(target)
    shutil.rmtree(old, ignore_errors=True)
