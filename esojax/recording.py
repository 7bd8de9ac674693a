"""Reading a recorded basic experiment from a file (for ``esojax tune``).

Formats (SPEC §1.2: ẑ at 100 Hz for 10 s, i.e. 1000 rows of ``ẑ1, ẑ2, ẑ3``):

* **NPZ**: key ``z_hat`` ``(1000, 3)``; optional scalars/arrays ``sigma_n``, ``x_test0 (2,)``,
  ``x0 (2,)`` and ``t (1000,)``.
* **CSV**: a header row naming the columns ``z1, z2, z3`` (optionally ``t``, in seconds), then
  1000 data rows; optional metadata as leading comment lines ``# sigma_n = 0.01``,
  ``# x_test0 = -0.5, -0.5``, ``# x0 = 0.5, 0.5``.

A ``t`` column, when present, must start at 0 and step by 10 ms. Command-line overrides
take precedence over metadata in the file.
"""

from __future__ import annotations

import io
import zipfile
from pathlib import Path

import numpy as np

N_SAMPLES = 1000
SAMPLE_PERIOD = 0.01
METADATA = ("sigma_n", "x_test0", "x0")


class RecordingError(ValueError):
    """A recording that cannot be used: the message names the file and the problem."""


def read(path: str | Path) -> tuple[np.ndarray, dict]:
    """``(z_hat (1000, 3), metadata)`` from a CSV or NPZ file, validated."""
    path = Path(path)
    if not path.is_file():
        raise RecordingError(f"experiment file {path} does not exist")
    suffix = path.suffix.lower()
    if suffix == ".npz":
        z, t, meta = _read_npz(path)
    elif suffix in (".csv", ".txt"):
        z, t, meta = _read_csv(path)
    else:
        raise RecordingError(f"experiment file {path}: unknown format {suffix!r} (use .csv or .npz)")
    if z.ndim != 2 or z.shape[1] != 3:
        raise RecordingError(f"{path}: z_hat must have 3 columns (z1, z2, z3), got shape {z.shape}")
    if z.shape[0] != N_SAMPLES:
        raise RecordingError(f"{path}: expected {N_SAMPLES} samples (10 s at 100 Hz), got {z.shape[0]}")
    if not np.isfinite(z).all():
        bad = int(np.flatnonzero(~np.isfinite(z).all(axis=1))[0])
        raise RecordingError(f"{path}: non-finite value in sample {bad}")
    if t is not None:
        expected = np.arange(N_SAMPLES) * SAMPLE_PERIOD
        if t.shape != (N_SAMPLES,) or not np.allclose(t, expected, atol=1e-6):
            raise RecordingError(f"{path}: column t must be 0, 0.01, ..., 9.99 s (100 Hz from 0)")
    return z, meta


def _read_npz(path: Path):
    try:
        with np.load(path, allow_pickle=False) as f:
            files = {k: f[k] for k in f.files}
    except (zipfile.BadZipFile, ValueError, OSError, EOFError) as exc:
        raise RecordingError(f"{path} is not a readable NPZ file: {exc}") from None
    if "z_hat" not in files:
        raise RecordingError(f"{path}: no array 'z_hat' (found {sorted(files)})")
    meta = {k: files[k].astype(np.float64).tolist() for k in METADATA if k in files}
    t = files["t"].astype(np.float64) if "t" in files else None
    return files["z_hat"].astype(np.float64), t, meta


def _read_csv(path: Path):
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
            if sep and key in METADATA:
                try:
                    values = [float(v) for v in value.replace(",", " ").split()]
                except ValueError:
                    message = f"{path}: metadata {key!r} is not numeric: {value.strip()!r}"
                    raise RecordingError(message) from None
                meta[key] = values[0] if key == "sigma_n" else values
        elif stripped:
            body.append(stripped)
    if not body:
        raise RecordingError(f"{path} is empty")
    header = [h.strip().lower() for h in body[0].split(",")]
    if not {"z1", "z2", "z3"} <= set(header):
        raise RecordingError(f"{path}: the header must name columns z1, z2, z3 (got {body[0]!r})")
    try:
        table = np.loadtxt(io.StringIO("\n".join(body[1:])), delimiter=",", ndmin=2)
    except ValueError as exc:
        raise RecordingError(f"{path}: malformed CSV data: {exc}") from None
    if table.size == 0 or table.shape[1] != len(header):
        raise RecordingError(f"{path}: rows must have {len(header)} columns like the header")
    z = table[:, [header.index(c) for c in ("z1", "z2", "z3")]]
    t = table[:, header.index("t")] if "t" in header else None
    return z, t, meta


def write_csv(path: str | Path, z_hat: np.ndarray, **meta) -> None:
    """Write a recording in the CSV format this module reads (``t, z1, z2, z3``)."""
    from esojax.io import atomic_write

    lines = [f"# {k} = {', '.join(map(repr, np.atleast_1d(v).tolist()))}" for k, v in meta.items()]
    lines.append("t,z1,z2,z3")
    t = np.arange(len(z_hat)) * SAMPLE_PERIOD
    lines += [f"{ti:.2f},{a!r},{b!r},{c!r}" for ti, (a, b, c) in zip(t, np.asarray(z_hat, float).tolist(),
                                                                    strict=True)]
    atomic_write(path, lambda f: f.write(("\n".join(lines) + "\n").encode()))
