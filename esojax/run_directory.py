"""A training run's directory: everything ``esojax train`` keeps on disk, in one object.

::

    out/run.json          what the run is (plant, model, scaler, normaliser, design, config)
    out/metrics.jsonl     one line per finished epoch
    out/latest/           Orbax: the whole train state and the run record, the two newest epochs
    out/best/             Orbax: the weights with the best validation loss
    out/estimator/        the export: the best weights as a loadable estimator

Checkpoints are verified by :mod:`esojax.checkpointing` before use. In a multi-process run
every process opens the directory (Orbax saves collectively); only the ``lead`` process
(process 0) writes the files that are not checkpoints.
"""

from __future__ import annotations

import contextlib
import json
import warnings
from pathlib import Path

import jax
import numpy as np
import orbax.checkpoint as ocp

from esojax import checkpointing
from esojax.design import Design
from esojax.estimator import Estimator, InputScaler, build_model, init_params
from esojax.io import atomic_write, require_format, write_json
from esojax.normalisation import CriteriaNormaliser

__all__ = ["FORMAT_VERSION", "RunDirectory"]

#: The layout of ``run.json`` (and of the checkpoints beside it) this esojax writes and reads,
#: recorded as its ``"format"``. A run of any other format, or of none (started before formats were
#: recorded), is refused: it neither resumes nor exports.
FORMAT_VERSION = 1
#: The run record saved with every latest checkpoint, as it starts.
NEW_RECORD = {"epoch": -1, "best_val": float("inf"), "best_epoch": -1, "seconds": 0.0, "resized_epochs": 0}


class RunDirectory:
    """``out/`` of one training run. Use as a context manager to open its checkpoints::

    with RunDirectory(out) as run:
        state, record = run.resume(state)
        ...
        if improved:
            run.save_best(epoch, state.params)
        run.save_epoch(epoch, state, record, line)
    estimator = run.export()
    """

    def __init__(self, path: str | Path, *, lead: bool | None = None):
        self.path = Path(path).absolute()
        self.lead = jax.process_index() == 0 if lead is None else lead
        self._latest: ocp.CheckpointManager | None = None
        self._best: ocp.CheckpointManager | None = None
        self._managers = contextlib.ExitStack()

    # -- the files --------------------------------------------------------------------------

    @property
    def metrics_path(self) -> Path:
        return self.path / "metrics.jsonl"

    def write_run(self, run: dict) -> None:
        """``run.json``, of :data:`FORMAT_VERSION` (lead process only)."""
        if self.lead:
            write_json(self.path / "run.json", {"format": FORMAT_VERSION} | run)

    def read_run(self) -> dict:
        """``run.json``, of :data:`FORMAT_VERSION`.

        Raises:
          ValueError: no run record, one that is not a run record, or one of another format.
        """
        run = self.recorded()
        if run is None:
            raise ValueError(f"{self.path} holds no run.json: no training run was started there")
        return run

    def recorded(self) -> dict | None:
        """``run.json`` of the run started here before; None where none was. Reads only.

        Raises:
          ValueError: the directory holds checkpoints but no run record, or a ``run.json``
            that is not one or is of another format than :data:`FORMAT_VERSION`.
        """
        path = self.path / "run.json"
        if not path.exists():
            if any(any((self.path / name).glob("*")) for name in ("latest", "best")):
                raise ValueError(f"out={self.path} holds checkpoints but no run.json: use another out")
            return None
        try:
            run = json.loads(path.read_text())
        except ValueError:
            run = None
        if not isinstance(run, dict) or not isinstance(run.get("info", {}), dict) or "plant" not in run:
            raise ValueError(f"{path} is not an esojax run record: remove it or use another out")
        _require_format(path, run)
        return run

    def metrics(self) -> list[dict]:
        """The epochs' lines, oldest first (none before the first epoch ends)."""
        if not self.metrics_path.exists():
            return []
        return [json.loads(x) for x in self.metrics_path.read_text().splitlines() if x.strip()]

    def append_metrics(self, line: dict) -> None:
        """Add an epoch's line, replacing a stale one of the same or a later epoch: a run killed
        between its metrics line and its checkpoint repeats that epoch."""
        if not self.lead:
            return
        lines = [x for x in self.metrics() if x["epoch"] < line["epoch"]] + [line]
        atomic_write(
            self.metrics_path, lambda f: f.write("".join(json.dumps(x) + "\n" for x in lines).encode())
        )

    # -- the checkpoints --------------------------------------------------------------------

    def __enter__(self) -> RunDirectory:
        # Two latest steps: if the newest is found damaged, the run resumes one epoch earlier.
        with contextlib.ExitStack() as stack:  # a manager that fails to open closes the other
            self._latest = stack.enter_context(checkpointing.manager(self.path / "latest", keep=2))
            self._best = stack.enter_context(checkpointing.manager(self.path / "best", keep=1))
            self._managers = stack.pop_all()
        return self

    def __exit__(self, *exc) -> None:
        # Closed on every exit, a failed resume or an interrupt included.
        self._managers.close()
        self._latest = self._best = None

    def resume(self, state) -> tuple[object, dict]:
        """``(state, record)`` of the newest verified latest checkpoint, or ``(state, NEW_RECORD)``
        for a new run. Best checkpoints of epochs that will now run again are dropped.

        Raises:
          ValueError: checkpoints exist but every one is truncated or corrupt.
        """
        record = dict(NEW_RECORD)
        restored = self._restore_latest(_latest_item(state, record))
        if restored is not None:
            state = restored["state"]
            record.update({k: v.item() for k, v in restored["record"].items()})
        for step in self._best.all_steps():
            if step > record["epoch"]:  # saved by an epoch that will now run again
                self._best.delete(step)
        return state, record

    def save_best(self, epoch: int, params) -> None:
        """The weights of the best validation loss so far (an epoch's first write)."""
        checkpointing.save(self._best, epoch, {"params": params})

    def save_epoch(self, epoch: int, state, record: dict, line: dict) -> None:
        """Make an epoch final: its metrics line, then the latest checkpoint. After
        :meth:`save_best` and in this order, a kill anywhere repeats the epoch at most."""
        self.append_metrics(line)
        checkpointing.save(self._latest, epoch, _latest_item(state, record))

    def _restore_latest(self, template):
        """The newest verified latest step restored into ``template``, or None for a new run.

        Newer steps that fail verification are deleted (a damaged one with a warning); the run
        then repeats their epochs, which are deterministic.
        """
        latest = self._latest
        steps = sorted(latest.all_steps(), reverse=True)
        status = {step: checkpointing.status(latest, step) for step in steps}
        if steps and "ok" not in status.values() and "corrupt" in status.values():
            raise ValueError(
                f"every checkpoint under {latest.directory} is truncated or corrupt; "
                f"delete {self.path} to start the run over"
            )
        digests = checkpointing.digest_dir(latest)
        if len(steps) > 1 and set(status.values()) == {"unrecorded"}:
            # A kill between Orbax's commit and the digest leaves the newest step alone without
            # one: steps none of which has a digest lost theirs, and cannot be verified.
            shown = ", ".join(str(step + 1) for step in sorted(steps))
            raise ValueError(
                f"{latest.directory} holds the checkpoints of epochs {shown} without their digests "
                f"({digests} is missing or lacks them), so they cannot be verified: restore "
                f"{digests.name}, or delete {self.path} to start the run over"
            )
        for step in steps:
            if status[step] == "ok":
                return checkpointing.restore(latest, step, template)
            if status[step] == "corrupt":
                warnings.warn(
                    f"checkpoint {latest.directory}/{step} is truncated or corrupt: deleted, "
                    "resuming from the one before",
                    stacklevel=4,
                )
            elif step == steps[0] and len(steps) == 1:
                warnings.warn(
                    f"checkpoint {latest.directory}/{step} has no digest in {digests.name} (a run "
                    f"stopped while saving it, or the digest was deleted): not used, epoch {step + 1} "
                    "runs again",
                    stacklevel=4,
                )
            latest.delete(step)
        return None

    # -- the export -------------------------------------------------------------------------

    def export(self) -> Estimator:
        """The estimator of the best checkpoint (also while the run still trains), written to
        ``out/estimator/`` by the lead process. Every process of a multi-host run restores.

        Raises:
          ValueError: no best checkpoint yet.
        """
        run = self.read_run()
        model = build_model(run["model"])
        design = Design.from_dict(run["design"])
        n_samples = run["n_samples"]
        scaler = InputScaler.from_dict(run["scaler"])
        # Restored onto this process's first device: the estimator is a local object.
        local = jax.sharding.SingleDeviceSharding(jax.local_devices()[0])
        shapes = jax.eval_shape(lambda: init_params(model, jax.random.key(0), n_samples, scaler.order))
        template = jax.tree.map(lambda a: jax.ShapeDtypeStruct(a.shape, a.dtype, sharding=local), shapes)
        with ocp.CheckpointManager(self.path / "best") as best:
            step = best.latest_step()
            if step is None:
                raise ValueError(f"{self.path / 'best'} holds no checkpoint yet")
            restored = checkpointing.restore(best, step, {"params": template})
        lines = self.metrics()
        best_line = min(lines, key=lambda x: x["val_loss"])
        info = dict(
            run["info"],
            best_epoch=best_line["epoch"],
            best_val_loss=best_line["val_loss"],
            epochs_run=len(lines),
        )
        normaliser = CriteriaNormaliser.from_dict(run["criteria_normaliser"])
        estimator = Estimator(
            run["plant"], run["model"], scaler, restored["params"], normaliser, design, info
        )
        if self.lead:
            estimator.save(self.path / "estimator")
        return estimator


def _require_format(path: Path, run: dict) -> None:
    remedy = "use another out, or the esojax that started the run"
    require_format(path, run, "a run record", FORMAT_VERSION, remedy)


def _latest_item(state, record: dict) -> dict:
    return {"state": state, "record": {k: np.asarray(v) for k, v in record.items()}}
