"""Reading a recorded basic experiment from a file (for ``esojax tune``), docs/method.md §5.1, §6.3.

A recording is ẑ of the basic experiment of the plant family's design (the paper's: ESO with
every eigenvalue at −25, 10 s, ẑ at 100 Hz: 1000 rows of ``ẑ1, ẑ2, ẑ3``). A family of order n
records n + 1 columns: ``z1, z2`` at order 1. Formats:

* **NPZ**: key ``z_hat`` ``(rows, n + 1)``; optional ``t (rows,)`` and scalars/arrays ``sigma_n``,
  ``x_test0 (n,)``, ``x0 (n,)``, and design fields ``basic_omega0``, ``k``.
* **CSV**: a header row naming the columns ``z1, z2, z3`` (order 1: ``z1, z2``; optionally ``t``,
  in seconds), then the data rows; optional metadata as leading comment lines ``# sigma_n = 0.01``,
  ``# x_test0 = -0.5, -0.5``, ``# x0 = 0.5, 0.5``, ``# basic_omega0 = 25``.

A ``t`` column must start at 0 and step evenly at the design's record rate or a whole multiple
m of it (a rig logging at 1 kHz, say): the recording is then reduced to its samples 0, m, 2m,
…, as the simulator samples ẑ, and must hold T samples after that. Design fields given in the
file must equal the design's. Command-line overrides take precedence over metadata.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

from esojax.design import Design
from esojax.io import atomic_write

METADATA = ("sigma_n", "x_test0", "x0")
#: Design fields a recording may state; each must equal the design's.
DESIGN_METADATA = ("basic_omega0", "k")


class RecordingError(ValueError):
    """A recording that cannot be used: the message names the file and the problem."""


def read(path: str | Path, design: Design, order: int) -> tuple[np.ndarray, dict]:
    """``(z_hat (T, n + 1), metadata)`` from a CSV or NPZ file of ``design``'s basic experiment
    of a family of ``order`` n.

    Raises:
      RecordingError: one line naming the file and the problem (format, columns, length,
        rate, non-finite values, a design field that differs).
    """
    path = Path(path)
    if not path.is_file():
        what = (
            "is a directory, not a file"
            if path.is_dir()
            else "is not a regular file"
            if path.exists()
            else "does not exist"
        )
        raise RecordingError(f"experiment file {path} {what}")
    suffix = path.suffix.lower()
    columns = _columns(order)
    if suffix == ".npz":
        z, t, meta = _read_npz(path)
    elif suffix in (".csv", ".txt"):
        z, t, meta = _read_csv(path, columns)
    else:
        raise RecordingError(f"experiment file {path}: unknown format {suffix!r} (use .csv or .npz)")
    if z.ndim != 2 or z.shape[1] != len(columns):
        raise RecordingError(
            f"{path}: z_hat must have {len(columns)} columns ({', '.join(columns)}) for "
            f"an order-{order} plant family, got shape {z.shape}"
        )
    for name in ("x_test0", "x0"):
        if name in meta and np.size(meta[name]) != order:
            raise RecordingError(
                f"{path}: {name} must hold {order} value(s) (the plant's state), got {meta[name]}"
            )
    for name in DESIGN_METADATA:
        stated = meta.pop(name, None)
        if stated is not None and not np.isclose(stated, getattr(design, name), rtol=1e-9):
            raise RecordingError(
                f"{path}: the recording states {name} = {stated:g}; the design's "
                f"basic experiment has {name} = {getattr(design, name):g}"
            )
    m = 1 if t is None else _rate_multiple(path, t, len(z), design)
    z = z[::m]
    if z.shape[0] != design.n_samples:
        # A t column in another time unit than the design's reads as a whole multiple of its rate.
        kept = f" (one row in {m} of {len(t)}: t steps at {m}x the record rate)" if m > 1 else ""
        raise RecordingError(
            f"{path}: expected {design.n_samples} samples ({design.horizon:g} s at "
            f"{design.record_rate:g} Hz, in the design's time unit), got {len(z)}{kept}"
        )
    if not np.isfinite(z).all():
        bad = int(np.flatnonzero(~np.isfinite(z).all(axis=1))[0])
        raise RecordingError(f"{path}: non-finite value in sample {bad}")
    return z, meta


def _rate_multiple(path: Path, t: np.ndarray, rows: int, design: Design) -> int:
    """m, where column ``t`` runs at ``m · record_rate`` from 0; else one line naming the rate."""
    rate = design.record_rate
    accepted = f"{rate:g} Hz or a whole multiple of it ({2 * rate:g}, {3 * rate:g}, … Hz)"
    if t.shape != (rows,) or not np.isfinite(t).all():
        raise RecordingError(f"{path}: column t must hold one finite time per row")
    if rows < 2:
        return 1  # no rate to read off: the length check names what is wrong
    step = (t[-1] - t[0]) / (rows - 1)
    if abs(t[0]) > 1e-6 * max(step, 1e-12) + 1e-9:
        raise RecordingError(f"{path}: column t must start at 0 s, it starts at {t[0]:g} s")
    if not step > 0 or np.abs(np.diff(t) - step).max() > 1e-3 * step + 1e-9:
        raise RecordingError(f"{path}: column t must step evenly (a constant sample period)")
    found = 1.0 / step
    m = round(found / rate)
    if m < 1 or abs(found - m * rate) > 1e-4 * found:
        raise RecordingError(f"{path}: t is sampled at {found:g} Hz; accepted: {accepted}")
    return m


def _read_npz(path: Path):
    try:
        with np.load(path, allow_pickle=False) as f:
            names = list(f.files)
            files = {k: f[k] for k in names}
    except (zipfile.BadZipFile, ValueError, OSError, EOFError):
        raise RecordingError(
            f"{path} is not an NPZ archive (a zip of .npy arrays, as numpy.savez "
            "writes); a text recording needs the .csv suffix"
        ) from None
    # A zip may hold one name twice (numpy reads the last): which array is meant is unknowable.
    repeated = _repeated(names)
    if repeated:
        raise RecordingError(
            f"{path}: the archive holds more than one array named {', '.join(map(repr, repeated))}"
        )
    if "z_hat" not in files:
        raise RecordingError(f"{path}: no array 'z_hat' (found {sorted(files)})")
    meta = {k: files[k].astype(np.float64).tolist() for k in METADATA + DESIGN_METADATA if k in files}
    t = files["t"].astype(np.float64) if "t" in files else None
    return files["z_hat"].astype(np.float64), t, meta


def _columns(order: int) -> tuple[str, ...]:
    """The ẑ columns of a recording of an order-n family: ``z1 … z{n+1}``."""
    return tuple(f"z{i + 1}" for i in range(order + 1))


def _read_csv(path: Path, columns: tuple[str, ...]):
    try:
        text = path.read_text()
    except UnicodeDecodeError:
        raise RecordingError(f"{path} is not a text CSV file") from None
    meta, body = {}, []
    for line in text.splitlines():
        stripped = line.strip()
        if stripped.startswith("#"):
            key, sep, value = stripped.lstrip("#").partition("=")
            key = key.strip()
            if sep and key in METADATA + DESIGN_METADATA:
                try:
                    values = [float(v) for v in value.replace(",", " ").split()]
                except ValueError:
                    message = f"{path}: metadata {key!r} is not numeric: {value.strip()!r}"
                    raise RecordingError(message) from None
                meta[key] = values if key in ("x_test0", "x0") else values[0]
        elif stripped:
            body.append(stripped)
    if not body:
        raise RecordingError(f"{path} is empty")
    header = [h.strip().lower() for h in body[0].split(",")]
    repeated = _repeated(header)
    if repeated:
        raise RecordingError(
            f"{path}: the header names {', '.join(map(repr, repeated))} more than once (got {body[0]!r})"
        )
    if not set(columns) <= set(header):
        named = [c for c in _columns(len(columns) - 1) if c in header]
        order = len(named) - 1
        if order >= 1 and set(_columns(order)) <= set(header):  # ẑ of an observer of fewer states
            raise RecordingError(
                f"{path}: the header names {', '.join(named)}, an order-{order} recording, but an "
                f"order-{len(columns) - 1} plant family's holds {', '.join(columns)}"
            )
        raise RecordingError(f"{path}: the header must name columns {', '.join(columns)} (got {body[0]!r})")
    extra = sorted(set(header) & {f"z{i}" for i in range(len(columns) + 1, 10)})
    if extra:  # ẑ of an observer of more states: another order's recording
        raise RecordingError(
            f"{path}: the header names {', '.join(extra)}, but a recording of an order-"
            f"{len(columns) - 1} plant family holds {', '.join(columns)} only"
        )
    rows = [line.split(",") for line in body[1:]]
    for number, row in enumerate(rows, start=1):  # data row 1 is the line after the header
        if len(row) != len(header):
            raise RecordingError(
                f"{path}: data row {number} has {len(row)} values; the header names "
                f"{len(header)} columns ({', '.join(header)}) — a truncated file?"
            )
    try:
        table = np.array(rows, dtype=np.float64).reshape(len(rows), len(header))
    except ValueError:
        number, value = next((i, v) for i, row in enumerate(rows, start=1) for v in row if not _is_number(v))
        raise RecordingError(f"{path}: data row {number}: {value.strip()!r} is not a number") from None
    if table.size == 0:
        raise RecordingError(f"{path}: no data rows after the header")
    z = table[:, [header.index(c) for c in columns]]
    t = table[:, header.index("t")] if "t" in header else None
    return z, t, meta


def write_csv(path: str | Path, z_hat: np.ndarray, *, period: float, **meta) -> None:
    """Write a recording in the CSV format this module reads (``t, z1, …, z{n+1}`` for ẑ
    ``(rows, n + 1)``, one row every ``period`` seconds: ``1 / design.record_rate`` for a
    recording at the design's rate)."""

    z_hat = np.asarray(z_hat, float)
    lines = [f"# {k} = {', '.join(map(repr, np.atleast_1d(v).tolist()))}" for k, v in meta.items()]
    lines.append(",".join(("t",) + _columns(z_hat.shape[1] - 1)))
    t = np.arange(len(z_hat)) * period
    rows = zip(t.tolist(), z_hat.tolist(), strict=True)
    lines += [",".join(map(repr, [ti] + zi)) for ti, zi in rows]
    atomic_write(path, lambda f: f.write(("\n".join(lines) + "\n").encode()))


def _repeated(names: list[str]) -> list[str]:
    return sorted({n for n in names if names.count(n) > 1})


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True
