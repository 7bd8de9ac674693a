"""Orbax checkpoints that are verified before they are used.

Orbax marks a step complete once all its files are written, but a file truncated or damaged
afterwards (a full disk, a copy cut short, bit rot) is not noticed on restore, or fails deep
inside TensorStore. Each saved step therefore gets a digest (every file's size and SHA-256)
in ``<manager dir>.digests/<step>.json``, written after Orbax finished the step; a step is
used only if its files still match it.
"""

from __future__ import annotations

import json
from pathlib import Path

import jax
import orbax.checkpoint as ocp
from jax.experimental import multihost_utils

from esojax.io import sha256, write_json
from esojax.jobs import deferred_interrupts

__all__ = ["manager", "restore", "save", "status"]


def manager(directory: str | Path, keep: int) -> ocp.CheckpointManager:
    """An Orbax manager of ``directory`` keeping the newest ``keep`` steps."""
    options = ocp.CheckpointManagerOptions(max_to_keep=keep, create=True)
    return ocp.CheckpointManager(Path(directory), options=options)


def digest_dir(manager: ocp.CheckpointManager) -> Path:
    """``<manager dir>.digests``: where the steps' digests are recorded."""
    return Path(str(manager.directory) + ".digests")


def _step_dir(manager: ocp.CheckpointManager, step: int) -> Path:
    return Path(str(manager.directory)) / str(step)


def _tree_digest(step_dir: Path) -> dict[str, list]:
    return {
        str(p.relative_to(step_dir)): [p.stat().st_size, sha256(p)]
        for p in sorted(step_dir.rglob("*"))
        if p.is_file()
    }


def save(manager: ocp.CheckpointManager, step: int, item) -> None:
    """Save ``item`` (a pytree) as ``step``, wait for it, then record its digest.

    Ctrl-C is held back until all three are done (:func:`esojax.jobs.deferred_interrupts`): a
    KeyboardInterrupt inside Orbax's wait would leave its asynchronous save running as Python
    unwinds, and the step without a digest."""
    with deferred_interrupts():
        manager.save(step, args=ocp.args.StandardSave(item))
        manager.wait_until_finished()
        if jax.process_index() == 0:  # Orbax saved collectively; the digest is written once
            write_json(digest_dir(manager) / f"{step}.json", _tree_digest(_step_dir(manager, step)))
            kept = {str(s) for s in manager.all_steps()}
            for stale in digest_dir(manager).glob("*.json"):
                if stale.stem not in kept:
                    stale.unlink(missing_ok=True)
    if jax.process_count() > 1:  # no process reads the digest before it exists
        multihost_utils.sync_global_devices(f"esojax checkpoint digest {manager.directory} {step}")


def status(manager: ocp.CheckpointManager, step: int) -> str:
    """``"ok"``, ``"corrupt"`` or ``"unrecorded"`` (no digest: killed between Orbax's commit and
    the digest, or written by plain Orbax)."""
    path = digest_dir(manager) / f"{step}.json"
    if not path.exists():
        return "unrecorded"
    try:
        recorded = json.loads(path.read_text())
    except ValueError:
        return "unrecorded"  # the digest is written atomically: unreadable means foreign
    return "ok" if recorded == _tree_digest(_step_dir(manager, step)) else "corrupt"


def restore(manager: ocp.CheckpointManager, step: int, template):
    """Restore ``step`` into the structure of ``template`` after checking its digest.

    Raises:
      ValueError: the step's files do not match its digest (truncated or corrupt), or the
        checkpoint does not fit ``template`` (another model or optimiser wrote it).
    """
    where = _step_dir(manager, step)
    state = status(manager, step)
    if state != "ok":
        what = "truncated or corrupt" if state == "corrupt" else "unverified"
        raise ValueError(
            f"checkpoint {where} is {what} (its files do not match {digest_dir(manager).name}/{step}.json)"
        )
    # Fitted on Orbax's metadata before it reads: reads of arrays that do not fit fail in
    # TensorStore coroutines that are never awaited, each a traceback when Python exits.
    misfit = _misfit(where, template)
    if misfit is None:
        try:
            return manager.restore(step, args=ocp.args.StandardRestore(template))
        except (ValueError, KeyError, TypeError) as exc:
            misfit = str(exc).splitlines()[0]
    raise ValueError(
        f"checkpoint {where} does not fit this model and optimiser "
        f"(was it written by another configuration?): {misfit}"
    )


def _shapes(tree) -> dict[str, tuple]:
    leaves = jax.tree_util.tree_flatten_with_path(tree)[0]
    return {
        jax.tree_util.keystr(path, simple=True, separator="/"): tuple(getattr(leaf, "shape", ()))
        for path, leaf in leaves
    }


def _misfit(step_dir: Path, template) -> str | None:
    """What of ``template`` the arrays saved in ``step_dir`` do not fit, from Orbax's metadata
    alone; None when they fit, or when there is no metadata to tell (Orbax's restore decides)."""
    handler = ocp.StandardCheckpointHandler()
    try:
        saved = _shapes(handler.metadata(step_dir / ocp.checkpoint_manager.DEFAULT_ITEM_NAME))
    except (OSError, ValueError, KeyError, TypeError):
        return None
    finally:
        handler.close()
    wanted = _shapes(template)
    if set(saved) != set(wanted):
        (first, *_) = sorted(set(saved) ^ set(wanted))
        return f"{first} is {'only in the checkpoint' if first in saved else 'not in the checkpoint'}"
    for name in sorted(wanted):
        if saved[name] != wanted[name]:
            return f"{name} has shape {saved[name]}, not {wanted[name]}"
    return None
