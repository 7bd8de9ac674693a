"""Atomic file writes and checksums: nothing half-written is ever left under its final name."""

from __future__ import annotations

import hashlib
import json
import os
import secrets
from pathlib import Path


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
