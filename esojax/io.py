"""Atomic file writes and checksums: nothing half-written is ever left under its final name."""

from __future__ import annotations

import hashlib
import json
import os
import secrets
import tempfile
from pathlib import Path

__all__ = ["atomic_write", "sha256", "write_json"]


def atomic_write(path: str | os.PathLike, write) -> None:
    """``write(file)`` into a temporary file beside ``path``, fsync, then rename onto it.

    The file is created with mode 0666 less the process's umask, as ``open`` would, without
    reading or changing the umask.

    Raises:
      OSError: naming ``path`` (not the temporary file) when its folder cannot be made or written.
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        while True:
            tmp = path.parent / f".{path.name}.{secrets.token_hex(6)}.tmp"
            try:
                fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
                break
            except FileExistsError:
                continue
    except OSError as exc:
        raise OSError(f"cannot write {path}: {exc.strerror}") from None
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def require_writable_file(path: str | os.PathLike, option: str) -> Path:
    """Refuse, before any work, a file output that :func:`atomic_write` could not write: ``path``
    a directory, a folder on its way a file, or a folder that cannot be written (read-only, no
    permission). Nothing is created (:func:`require_writable_dir` on its folder).

    Raises:
      OSError: one line naming ``option``, the path and the problem.
    """
    path = Path(path)
    if path.is_dir():
        raise OSError(f"{option}={path} is a directory, not a file")
    _require_writable_folder(path.parent, option, path)
    return path


def require_writable_dir(path: str | os.PathLike, option: str) -> Path:
    """Refuse, before any work, a folder output whose files could not be written: ``path`` an
    existing file, a folder on its way a file, or not writable. Nothing is created: the nearest
    folder that exists is asked (``os.access``) and probed with a temporary file, which also
    finds what ``os.access`` passes for root (a read-only mount, ``/proc``).

    Raises:
      OSError: one line naming ``option``, the path and the problem.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OSError(f"{option}={path} is a file, not a directory")
    _require_writable_folder(path, option, path)
    return path


def _require_writable_folder(folder: Path, option: str, path: Path) -> None:
    existing = folder
    while not existing.exists():  # atomic_write makes the missing folders below it
        existing = existing.parent
    made = f"{option}={path} is" if existing == path else f"{option}={path} cannot be made: {existing} is"
    if not existing.is_dir():
        raise OSError(f"{made} a file, not a directory")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise OSError(f"{made} not writable (permissions or a read-only file system)")
    try:
        with tempfile.TemporaryFile(dir=existing, prefix=".esojax-probe-"):
            pass
    except OSError as exc:
        raise OSError(f"{made} not writable ({(exc.strerror or str(exc)).lower()})") from None


def unused_path(path: str | os.PathLike, *companions: str | os.PathLike) -> tuple[Path, ...]:
    """``path`` and its ``companions`` (files written with it), or, where any of them exists,
    the first ``stem_N.suffix`` of each (N = 2, 3, …) none of which exists: a default output
    name that never replaces an earlier run's file."""
    paths = [Path(p) for p in (path, *companions)]
    number = 1
    while True:
        named = [p if number == 1 else p.with_name(f"{p.stem}_{number}{p.suffix}") for p in paths]
        if not any(p.exists() for p in named):
            return tuple(named)
        number += 1


def write_json(path: str | os.PathLike, obj) -> None:
    atomic_write(path, lambda f: f.write(json.dumps(obj, indent=2, sort_keys=True).encode()))


def sha256(path: str | os.PathLike) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 22), b""):
            digest.update(block)
    return digest.hexdigest()


def require_format(path: str | os.PathLike, record, kind: str, version: int, remedy: str, error=ValueError):
    """Refuse the ``kind`` record read from ``path`` unless it is of format ``version``: its
    ``"format"`` key, absent from records written before esojax versioned them.

    Raises:
      error: one line naming the file, the format found and the one read, then ``remedy``:
        ``"<path> is <kind> of format 0 (none recorded); this esojax reads format 1 only: <remedy>"``.
    """
    found = record.get("format") if isinstance(record, dict) else None
    if found != version:
        shown = "format 0 (none recorded)" if found is None else f"format {found!r}"
        raise error(f"{path} is {kind} of {shown}; this esojax reads format {version} only: {remedy}")
