"""Reading a recorded basic experiment from a file (for ``esojax tune``), docs/method.md §5.1, §6.3.

A recording is ẑ of the basic experiment of the plant family's design (the paper's: ESO with
every eigenvalue at −25, 10 s, ẑ at 100 Hz: 1000 rows of ``ẑ1, ẑ2, ẑ3``). A family of order n
records n + 1 columns: ``z1, z2`` at order 1. Formats:

* **NPZ**: key ``z_hat`` ``(rows, n + 1)``; optional ``t (rows,)`` and scalars/arrays ``sigma_n``,
  ``x_test0 (n,)``, ``x0 (n,)``, and design fields ``basic_omega0``, ``k``.
* **CSV**: a header row naming the columns ``z1, z2, z3`` (order 1: ``z1, z2``; optionally ``t``,
  in seconds), then the data rows; optional metadata as leading comment lines ``# sigma_n = 0.01``,
  ``# x_test0 = -0.5, -0.5``, ``# x0 = 0.5, 0.5``, ``# basic_omega0 = 25``.

A ``t`` column must step evenly, to within a tenth of its period (jitter), at the design's record
rate or a whole multiple m of it (a rig logging at 1 kHz, say); a clock offset is shifted to 0.
The recording is then reduced to its samples 0, m, 2m, …, as the simulator samples ẑ, and must
hold T samples after that. Design fields given in the file must equal the design's. Command-line
overrides take precedence over metadata. :func:`write` (:func:`write_csv`, :func:`write_npz`)
writes both formats.
"""

from __future__ import annotations

import codecs
import dataclasses
import zipfile
import zlib
from pathlib import Path

import numpy as np

from esojax import checks
from esojax.design import Design
from esojax.io import atomic_write

__all__ = ["Recording", "RecordingError", "read", "write", "write_csv", "write_npz"]

METADATA = ("sigma_n", "x_test0", "x0")
#: Design fields a recording may state; each must equal the design's.
DESIGN_METADATA = ("basic_omega0", "k")
#: The suffixes a recording is read from and written to, and their format.
FORMATS = {".csv": "csv", ".txt": "csv", ".npz": "npz"}
#: How far a ``t`` column may stray from an even step: a share of its sample period.
JITTER = 0.1
#: Below this share of the sample period a ``t`` column's unevenness is rounding, not said.
ROUNDING = 1e-3


class RecordingError(ValueError):
    """A recording that cannot be used: the message names the file and the problem."""


@dataclasses.dataclass(frozen=True, eq=False)
class Recording:
    """A basic experiment as the estimator reads it (docs/method.md §4.2): ``z_hat (..., T, n + 1)``,
    ``sigma_n (...)`` its noise level, ``x_test0 (..., n)`` its initial state and ``x0 (..., n)``
    the final experiment's. One recording has no leading axes; a batch of S (one per system,
    :func:`esojax.trust.basic_recordings`) has ``(S,)`` ahead of each.

    :meth:`checked` makes one for an estimator's design, each field checked with a one-line
    ``ValueError`` naming it; the constructor takes the arrays as given. It unpacks as the
    4-tuple ``(z_hat, sigma_n, x_test0, x0)`` that travelled before it; ``recording[i]`` is the
    batch's i-th recording.
    """

    z_hat: np.ndarray
    sigma_n: float | np.ndarray
    x_test0: np.ndarray
    x0: np.ndarray

    @classmethod
    def checked(cls, design: Design, order: int, z_hat, sigma_n, x_test0, x0, *, z_name: str = "z_hat_test"):
        """One recording for an estimator of ``design`` and ``order`` n: ``z_hat (T, n + 1)`` at
        the design's samples (named ``z_name`` in errors), ``sigma_n`` one number ≥ 0, ``x_test0``
        and ``x0`` ``(n,)``, as finite float64.

        Raises:
          ValueError: one line naming the field that is not so.
        """
        z = checks.exact_array(z_name, z_hat, (design.n_samples, order + 1))
        sigma = float(checks.exact_array("sigma_n", checks.non_negative("sigma_n", sigma_n), ()))
        xt = checks.exact_array("x_test0", x_test0, (order,))
        return cls(z, sigma, xt, checks.exact_array("x0", x0, (order,)))

    @classmethod
    def from_file(cls, path: str | Path, design: Design, order: int, **given) -> Recording:
        """The recording in ``path`` (:func:`read`), ``given`` (``sigma_n=``, ``x_test0=``, ``x0=``)
        taking precedence over what the file states, checked as :meth:`checked`.

        Raises:
          RecordingError: as :func:`read`, or naming a field neither in the file nor given.
        """
        z, meta = read(path, design, order)
        unknown = sorted(set(given) - set(METADATA))
        if unknown:
            raise ValueError(f"Recording.from_file: unknown fields {unknown} (known: {', '.join(METADATA)})")
        values = {}
        for key in METADATA:
            value = given.get(key, meta.get(key))
            if value is None:
                raise RecordingError(f"{key} is neither in {path} nor given")
            values[key] = value
        return cls.checked(design, order, z, **values)

    def in_canonical(self, units) -> Recording:
        """The recording of a loop in ``units`` (:class:`esojax.units.LoopUnits`) in canonical
        units (docs/method.md §7.1), each field named in errors as :func:`esojax.tune_in_units`
        takes it; ``sigma_n`` left an array (:meth:`checked` names one that is not one number)."""
        return Recording(
            units.z_hat_to_canonical(self.z_hat, "z_hat_test"),
            units.sigma_n_to_canonical(self.sigma_n),
            units.states_to_canonical(self.x_test0, "x_test0"),
            units.states_to_canonical(self.x0, "x0"),
        )

    def __iter__(self):
        return iter((self.z_hat, self.sigma_n, self.x_test0, self.x0))

    def __len__(self) -> int:
        """The batch's number of recordings (``TypeError`` for one recording)."""
        if np.ndim(self.z_hat) < 3:
            raise TypeError("one Recording has no len(); a batch has one per system")
        return len(self.z_hat)

    def __getitem__(self, i) -> Recording:
        """The batch's ``i``-th recording (or a sub-batch for a slice or index array)."""
        if np.ndim(self.z_hat) < 3:
            raise TypeError("one Recording cannot be indexed; a batch is indexed by system")
        return Recording(self.z_hat[i], self.sigma_n[i], self.x_test0[i], self.x0[i])


def read(path: str | Path, design: Design, order: int) -> tuple[np.ndarray, dict]:
    """``(z_hat (T, n + 1), metadata)`` from a CSV or NPZ file of ``design``'s basic experiment
    of a family of ``order`` n.

    ``metadata`` holds what the file states of ``sigma_n`` (a float), ``x_test0`` and ``x0``
    (lists of n floats) and, when reading changed anything a user may want to know of (a UTF-8
    byte-order mark skipped, a clock offset shifted to 0, a jittering ``t`` accepted, a faster log
    reduced to every m-th row), ``"notes"``: a list of one-line sentences, each naming the file.

    Raises:
      RecordingError: one line naming the file and the problem (format, columns, length,
        rate, non-finite values, metadata that is not numeric, of the wrong size or out of
        range, a design field that differs).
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
    notes: list[str] = []
    if FORMATS.get(suffix) == "npz":
        z, t, meta = _read_npz(path)
    elif FORMATS.get(suffix) == "csv":
        z, t, meta = _read_csv(path, columns, notes)
    else:
        raise RecordingError(f"experiment file {path}: unknown format {suffix!r} (use .csv or .npz)")
    if z.ndim != 2 or z.shape[1] != len(columns):
        raise RecordingError(
            f"{path}: z_hat must have {len(columns)} columns ({', '.join(columns)}) for "
            f"an order-{order} plant family, got shape {z.shape}"
        )
    meta = _checked_metadata(path, meta, order)
    for name in DESIGN_METADATA:
        stated = meta.pop(name, None)
        if stated is not None and not np.isclose(stated, getattr(design, name), rtol=1e-9):
            raise RecordingError(
                f"{path}: the recording states {name} = {stated:g}; the design's "
                f"basic experiment has {name} = {getattr(design, name):g}"
            )
    rows = len(z)
    m = 1 if t is None else _rate_multiple(path, t, rows, design, notes)
    z = z[::m]
    if z.shape[0] != design.n_samples:
        raise RecordingError(_length_message(path, design, rows, m, t is not None))
    if m > 1:
        rate = design.record_rate
        notes.append(
            f"{path}: t runs at {m * rate:g} Hz, {m}x the design's record rate of {rate:g} Hz: kept "
            f"every {_ordinal(m)} row ({rows} rows -> {len(z)} samples)"
        )
    if not np.isfinite(z).all():
        bad = int(np.flatnonzero(~np.isfinite(z).all(axis=1))[0])
        raise RecordingError(f"{path}: non-finite value in sample {bad}")
    if notes:
        meta["notes"] = notes
    return z, meta


def _length_message(path: Path, design: Design, rows: int, m: int, timed: bool) -> str:
    """Why a recording holds the wrong number of samples, in one line."""
    rate, samples = design.record_rate, rows // m + (rows % m > 0)
    message = (
        f"{path}: expected {design.n_samples} samples ({design.horizon:g} s at "
        f"{rate:g} Hz, in the design's time unit), got {samples}"
    )
    if m > 1:  # a t column in another time unit than the design's reads as a whole multiple too
        fast = m * rate
        return (
            f"{message}: t runs at {fast:g} Hz, {m}x the record rate, so every {_ordinal(m)} of its "
            f"{rows} rows was kept ({rows} rows at {fast:g} Hz span {rows / fast:g} s; the design's "
            f"{design.horizon:g} s at {fast:g} Hz are {design.n_samples * m} rows)"
        )
    if not timed and rows > design.n_samples and rows % design.n_samples == 0:
        times = rows // design.n_samples
        return (
            f"{message} (a log at {times}x the record rate? without a t column every row is "
            f"taken as one sample; give the t column, in seconds, and every {_ordinal(times)} row is kept)"
        )
    return message


def _ordinal(m: int) -> str:
    suffix = "th" if m % 100 in (11, 12, 13) else {1: "st", 2: "nd", 3: "rd"}.get(m % 10, "th")
    return f"{m}{suffix}"


def _checked_metadata(path: Path, meta: dict, order: int) -> dict:
    """The file's metadata as ``{sigma_n: float, x_test0: [n floats], x0: [n floats], design
    fields: float}``: each one numeric, finite, of its size, σn >= 0; else one line naming the
    file and the field."""
    checked = {}
    for name, raw in meta.items():
        values = np.asarray(raw, np.float64).reshape(-1)
        if name in ("x_test0", "x0"):
            if values.size != order:
                got = values.tolist() if values.size > 1 else (values.tolist() or "no value")
                raise RecordingError(
                    f"{path}: {name} must hold {order} value(s) (the plant's state), got {got}"
                )
        elif values.size != 1:
            got = f"{values.size} values {values.tolist()}" if values.size else "no value"
            raise RecordingError(f"{path}: {name} must be one number, got {got}")
        if not np.isfinite(values).all():
            raise RecordingError(f"{path}: {name} must be finite, got {_shown(values)}")
        if name == "sigma_n" and values[0] < 0:
            raise RecordingError(
                f"{path}: sigma_n = {values[0]:g}: the measurement noise's standard deviation must be >= 0"
            )
        if name in ("basic_omega0", "k") and values[0] <= 0:
            raise RecordingError(f"{path}: {name} must be > 0, got {values[0]:g}")
        checked[name] = values.tolist() if name in ("x_test0", "x0") else float(values[0])
    return checked


def _shown(values: np.ndarray):
    return values.tolist() if values.size > 1 else float(values[0])


def _rate_multiple(path: Path, t: np.ndarray, rows: int, design: Design, notes: list[str]) -> int:
    """m, where column ``t`` runs at ``m · record_rate``; else one line naming the rate.

    The step is estimated robustly (the median step over half the recording), a clock offset is
    shifted to 0 and jitter up to :data:`JITTER` of the step is accepted, each said in ``notes``.
    """
    rate = design.record_rate
    accepted = f"{rate:g} Hz or a whole multiple of it ({2 * rate:g}, {3 * rate:g}, … Hz)"
    if t.shape != (rows,) or not np.isfinite(t).all():
        raise RecordingError(f"{path}: column t must hold one finite time per row")
    if rows < 2:
        return 1  # no rate to read off: the length check names what is wrong
    half = max(1, rows // 2)
    step = float(np.median((t[half:] - t[:-half]) / half))
    if not step > 0:
        raise RecordingError(f"{path}: column t must increase from row to row (a constant sample period)")
    index = np.arange(rows)
    offset = float(np.median(t - step * index))
    residual = t - offset - step * index
    worst = int(np.argmax(np.abs(residual)))
    jitter = float(abs(residual[worst]))
    if jitter > JITTER * step:
        raise RecordingError(
            f"{path}: column t strays from an even step of {step:.4g} s by up to {jitter:.3g} s "
            f"({100 * jitter / step:.3g} % of it, at data row {worst + 1}); accepted: jitter up to a "
            f"tenth of the sample period ({JITTER * step:.3g} s) — a gap, or rows out of order?"
        )
    if jitter > ROUNDING * step + 1e-12:
        notes.append(
            f"{path}: column t jitters by up to {jitter:.3g} s about an even step of {step:.4g} s "
            f"({100 * jitter / step:.2g} % of it; accepted up to {100 * JITTER:g} %): rows taken as "
            "evenly spaced"
        )
    if abs(offset) > max(ROUNDING * step + 1e-12, jitter):  # beyond what the jitter explains
        notes.append(f"{path}: column t starts at {offset:.6g} s: the clock's offset is shifted to 0")
    found = 1.0 / step
    m = round(found / rate)
    # The rows kept must stay within JITTER of a sample period of their times over the recording.
    if m < 1 or abs(m * rate * step - 1.0) * max(rows / m, 1.0) > JITTER:
        raise RecordingError(f"{path}: t is sampled at {found:.6g} Hz; accepted: {accepted}")
    return m


def _read_npz(path: Path):
    try:
        archive = np.load(path, allow_pickle=False)
    except (zipfile.BadZipFile, ValueError, OSError, EOFError):
        archive = None
    if not isinstance(archive, np.lib.npyio.NpzFile):
        what = (
            "a single .npy array, not an NPZ archive"
            if isinstance(archive, np.ndarray)
            else "not an NPZ archive"
        )
        raise RecordingError(
            f"{path} is {what} (a zip of .npy arrays, as numpy.savez "
            "writes); a text recording needs the .csv suffix"
        )
    with archive as f:
        names = list(f.files)
        # A zip may hold one name twice (numpy reads the last): which array is meant is unknowable.
        repeated = _repeated(names)
        if repeated:
            raise RecordingError(
                f"{path}: the archive holds more than one array named {', '.join(map(repr, repeated))}"
            )
        if "z_hat" not in names:
            raise RecordingError(f"{path}: no array 'z_hat' (found {sorted(names)})")
        used = [k for k in ("z_hat", "t", *METADATA, *DESIGN_METADATA) if k in names]
        files = {k: _npz_array(path, f, k) for k in used}
    meta = {k: files[k] for k in METADATA + DESIGN_METADATA if k in files}
    t = files["t"].reshape(-1) if "t" in files else None
    return files["z_hat"], t, meta


def _npz_array(path: Path, archive, name: str) -> np.ndarray:
    """Array ``name`` of the archive as float64; one line naming the file and the array when it
    is an object array, not numeric, or cannot be read."""
    try:
        array = archive[name]
    except ValueError as exc:
        if "pickle" in str(exc):  # an object array: numpy would have to unpickle it
            raise RecordingError(
                f"{path}: the archive holds an object array {name!r}, which esojax does not read: "
                "save numeric arrays (numpy.savez(FILE, z_hat=numpy.asarray(z_hat, float), ...))"
            ) from None
        raise RecordingError(f"{path}: array {name!r} cannot be read: it is corrupt") from None
    except (zipfile.BadZipFile, OSError, EOFError, zlib.error):
        raise RecordingError(
            f"{path}: array {name!r} cannot be read: the archive is truncated or corrupt"
        ) from None
    if array.dtype.kind not in "iuf":
        if array.dtype.kind in "US":
            first = array.reshape(-1)[0].item() if array.size else ""
            got = f"text ({first!r})"
        else:
            got = f"an array of {array.dtype}"
        raise RecordingError(f"{path}: {name} must be numeric, got {got}")
    return array.astype(np.float64)


def _columns(order: int) -> tuple[str, ...]:
    """The ẑ columns of a recording of an order-n family: ``z1 … z{n+1}``."""
    return tuple(f"z{i + 1}" for i in range(order + 1))


def _read_csv(path: Path, columns: tuple[str, ...], notes: list[str]):
    raw = path.read_bytes()
    if raw.startswith(codecs.BOM_UTF8):  # what a spreadsheet's "CSV UTF-8" starts with
        raw = raw[len(codecs.BOM_UTF8) :]
        notes.append(f"{path}: skipped the UTF-8 byte-order mark at its start")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        utf16 = raw.startswith((codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE))
        hint = " (it starts with a UTF-16 byte-order mark: save it as UTF-8 CSV)" if utf16 else ""
        raise RecordingError(f"{path} is not a text CSV file in UTF-8{hint}") from None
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
                meta[key] = values  # sizes and ranges: _checked_metadata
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


def write_npz(path: str | Path, z_hat: np.ndarray, *, period: float, **meta) -> None:
    """Write a recording in the NPZ format this module reads: ``z_hat (rows, n + 1)``, ``t
    (rows,)`` (one row every ``period`` seconds) and each metadata field as a float64 array."""
    z_hat = np.asarray(z_hat, np.float64)
    arrays = {"z_hat": z_hat, "t": np.arange(len(z_hat)) * float(period)}
    arrays |= {k: np.asarray(v, np.float64) for k, v in meta.items()}
    atomic_write(path, lambda f: np.savez(f, **arrays))


def recording_format(path: str | Path) -> str:
    """``"csv"`` or ``"npz"``, the format a recording at ``path`` is written in (by its suffix).

    Raises:
      RecordingError: naming the file, for any other suffix.
    """
    found = FORMATS.get(Path(path).suffix.lower())
    if found is None:
        suffix = Path(path).suffix or "no suffix"
        raise RecordingError(
            f"{path}: a recording is written as {', '.join(FORMATS)} (by its suffix), not {suffix!r}"
        )
    return found


def write(path: str | Path, z_hat: np.ndarray, *, period: float, **meta) -> None:
    """Write a recording as :func:`write_csv` or :func:`write_npz`, chosen by the suffix of ``path``
    (``.csv``, ``.txt``, ``.npz``); another suffix is refused before anything is written."""
    writer = {"csv": write_csv, "npz": write_npz}[recording_format(path)]
    writer(path, z_hat, period=period, **meta)


def _repeated(names: list[str]) -> list[str]:
    return sorted({n for n in names if names.count(n) > 1})


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True
