import re

import numpy as np
import pytest

from esojax import recording
from esojax.design import PAPER, Design


def z():
    return np.random.default_rng(0).normal(size=(1000, 3))


def test_csv_round_trip_with_metadata(tmp_path):
    recording.write_csv(
        tmp_path / "r.csv", z(), period=0.01, sigma_n=0.01, x_test0=[-0.5, -0.5], x0=[0.5, 0.5]
    )
    got, meta = recording.read(tmp_path / "r.csv", PAPER, 2)
    np.testing.assert_array_equal(got, z())
    assert meta == {"sigma_n": 0.01, "x_test0": [-0.5, -0.5], "x0": [0.5, 0.5]}


def test_npz_with_and_without_metadata(tmp_path):
    np.savez(tmp_path / "a.npz", z_hat=z(), sigma_n=0.02, x0=np.array([1.0, 0.0]))
    got, meta = recording.read(tmp_path / "a.npz", PAPER, 2)
    np.testing.assert_array_equal(got, z())
    assert meta == {"sigma_n": 0.02, "x0": [1.0, 0.0]}


def csv_text(rows, header="t,z1,z2,z3"):
    return header + "\n" + "\n".join(",".join(map(str, r)) for r in rows) + "\n"


GOOD_ROWS = [[i / 100, 0.1, 0.2, 0.3] for i in range(1000)]


@pytest.mark.parametrize(
    "name, content, message",
    [
        ("missing.csv", None, "does not exist"),
        ("empty.csv", "", "is empty"),
        ("short.csv", csv_text(GOOD_ROWS[:999]), "expected 1000 samples"),
        ("cols.csv", csv_text([r[:3] for r in GOOD_ROWS], "t,z1,z2"), "names z1, z2, an order-1 recording"),
        (
            "nan.csv",
            csv_text(GOOD_ROWS[:10] + [[0.1, "nan", 0, 0]] + GOOD_ROWS[11:]),
            "non-finite value in sample 10",
        ),
        ("garbage.csv", "t,z1,z2,z3\nhello,world,1,2\n", "data row 1: 'hello' is not a number"),
        ("ragged.csv", "t,z1,z2,z3\n0,1,2\n", "data row 1 has 3 values; the header names 4 columns"),
        ("truncated.csv", csv_text(GOOD_ROWS)[:-9], "data row 1000 has 2 values.*truncated"),
        ("rate.csv", csv_text([[i / 1000, 0.1, 0.2, 0.3] for i in range(1000)]), "100 Hz"),
        (
            "unit.csv",  # t in seconds where the design's unit is the millisecond, say
            csv_text([[i / 100_000, 0.1, 0.2, 0.3] for i in range(1000)]),
            r"got 1: t runs at 100000 Hz, 1000x the record rate, so every 1000th of its 1000 rows was kept",
        ),
        ("meta.csv", "# sigma_n = abc\n" + csv_text(GOOD_ROWS), "not numeric"),
        ("bad.npz", b"PK\x03\x04 definitely not a zip", "not an NPZ archive"),
        ("text.npz", csv_text(GOOD_ROWS), "not an NPZ archive .* needs the .csv suffix"),
        ("data.parquet", "x", "unknown format"),
        ("binary.csv", b"\xff\xfe\x00\x81" * 10, "not a text CSV"),
        (
            "repeated.csv",
            csv_text([r + [0.1] for r in GOOD_ROWS], "t,z1,z2,z3,Z1"),
            "the header names 'z1' more than once",
        ),
    ],
)
def test_bad_files_are_rejected_with_one_clear_message(tmp_path, name, content, message):
    path = tmp_path / name
    if isinstance(content, bytes):
        path.write_bytes(content)
    elif content is not None:
        path.write_text(content)
    with pytest.raises(recording.RecordingError, match=message) as info:
        recording.read(path, PAPER, 2)
    for foreign in ("pickle", "usecols", "allow_pickle"):  # no other library's words
        assert foreign not in str(info.value)


def test_a_directory_or_a_device_is_not_a_recording(tmp_path):
    with pytest.raises(recording.RecordingError, match="is a directory, not a file"):
        recording.read(tmp_path, PAPER, 2)
    with pytest.raises(recording.RecordingError, match="is not a regular file"):
        recording.read("/dev/null", PAPER, 2)


def test_npz_without_z_hat_or_with_wrong_shape(tmp_path):
    np.savez(tmp_path / "a.npz", other=z())
    with pytest.raises(recording.RecordingError, match="no array 'z_hat'"):
        recording.read(tmp_path / "a.npz", PAPER, 2)
    np.savez(tmp_path / "b.npz", z_hat=z()[:, :2])
    with pytest.raises(recording.RecordingError, match="3 columns"):
        recording.read(tmp_path / "b.npz", PAPER, 2)


def test_a_recording_at_a_whole_multiple_of_the_record_rate_keeps_every_mth_sample(tmp_path):
    fine = np.random.default_rng(1).normal(size=(10_000, 3))  # a rig logging ẑ at 1 kHz
    recording.write_csv(tmp_path / "khz.csv", fine, period=1e-3, sigma_n=0.01)
    got, meta = recording.read(tmp_path / "khz.csv", PAPER, 2)
    np.testing.assert_array_equal(got, fine[::10])
    assert meta == {
        "sigma_n": 0.01,
        "notes": [
            f"{tmp_path / 'khz.csv'}: t runs at 1000 Hz, 10x the design's record rate of 100 Hz: kept "
            "every 10th row (10000 rows -> 1000 samples)"
        ],
    }
    np.savez(tmp_path / "khz.npz", z_hat=fine[:5000], t=np.arange(5000) / 500.0)  # 500 Hz
    np.testing.assert_array_equal(recording.read(tmp_path / "khz.npz", PAPER, 2)[0], fine[:5000:5])


def test_other_rates_lengths_and_designs_are_named(tmp_path):
    rows = np.zeros((2500, 3))
    recording.write_csv(tmp_path / "250.csv", rows, period=1 / 250)
    with pytest.raises(recording.RecordingError, match=r"sampled at 250 Hz; accepted: 100 Hz or a whole"):
        recording.read(tmp_path / "250.csv", PAPER, 2)
    recording.write_csv(tmp_path / "long.csv", np.zeros((10_001, 3)), period=1e-3)
    with pytest.raises(
        recording.RecordingError,
        match=r"expected 1000 samples \(10 s at 100 Hz, in the .* got 1001: t runs at 1000 Hz, 10x the "
        r"record rate, so every 10th of its 10001 rows was kept",
    ):
        recording.read(tmp_path / "long.csv", PAPER, 2)
    recording.write_csv(tmp_path / "w0.csv", np.zeros((1000, 3)), period=0.01, basic_omega0=30.0)
    with pytest.raises(recording.RecordingError, match="basic_omega0 = 30; the design's basic experiment"):
        recording.read(tmp_path / "w0.csv", PAPER, 2)
    recording.write_csv(tmp_path / "w25.csv", np.zeros((1000, 3)), period=0.01, basic_omega0=25.0)
    assert recording.read(tmp_path / "w25.csv", PAPER, 2)[1] == {}
    with pytest.raises(recording.RecordingError, match="is a directory"):
        recording.read(tmp_path, PAPER, 2)


def test_a_recording_of_another_design(tmp_path):
    design = Design(dt=5e-4, horizon=5.0, record_rate=200.0, lambda_bounds=(-200.0, -5.0))
    rows = np.random.default_rng(2).normal(size=(1000, 3))
    recording.write_csv(tmp_path / "r.csv", rows, period=1 / 200)
    np.testing.assert_array_equal(recording.read(tmp_path / "r.csv", design, 2)[0], rows)
    with pytest.raises(
        recording.RecordingError,
        match=r"expected 1000 samples \(10 s at 100 Hz, in the design's time unit\), got 500: t runs at "
        r"200 Hz, 2x the record rate, so every 2nd of its 1000 rows was kept \(1000 rows at 200 Hz span "
        r"5 s; the design's 10 s at 200 Hz are 2000 rows\)$",
    ):
        recording.read(tmp_path / "r.csv", PAPER, 2)  # 200 Hz is twice the paper's rate, but 5 s short


def test_a_first_order_recording_has_columns_z1_z2(tmp_path):
    z2 = np.random.default_rng(1).normal(size=(1000, 2))
    recording.write_csv(tmp_path / "r.csv", z2, period=0.01, sigma_n=0.01, x_test0=[-0.5], x0=[0.5])
    assert (tmp_path / "r.csv").read_text().splitlines()[3] == "t,z1,z2"
    got, meta = recording.read(tmp_path / "r.csv", PAPER, 1)
    np.testing.assert_array_equal(got, z2)
    assert meta == {"sigma_n": 0.01, "x_test0": [-0.5], "x0": [0.5]}
    np.savez(tmp_path / "r.npz", z_hat=z2)
    np.testing.assert_array_equal(recording.read(tmp_path / "r.npz", PAPER, 1)[0], z2)
    with pytest.raises(recording.RecordingError, match=r"3 columns \(z1, z2, z3\) for an order-2 plant"):
        recording.read(tmp_path / "r.npz", PAPER, 2)
    with pytest.raises(recording.RecordingError, match="names z1, z2, an order-1 recording, but an order-2"):
        recording.read(tmp_path / "r.csv", PAPER, 2)
    (tmp_path / "z13.csv").write_text("t,z1,z3\n" + "0,1,2\n" * 1000)
    with pytest.raises(recording.RecordingError, match=r"must name columns z1, z2, z3 \(got 't,z1,z3'\)"):
        recording.read(tmp_path / "z13.csv", PAPER, 2)
    recording.write_csv(tmp_path / "z3.csv", np.zeros((1000, 3)), period=0.01)
    with pytest.raises(recording.RecordingError, match="names z3, but a recording of an order-1 plant"):
        recording.read(tmp_path / "z3.csv", PAPER, 1)
    recording.write_csv(tmp_path / "x.csv", z2, period=0.01, x0=[0.5, 0.0])
    with pytest.raises(recording.RecordingError, match=r"x0 must hold 1 value"):
        recording.read(tmp_path / "x.csv", PAPER, 1)


def test_an_npz_holding_one_name_twice_is_refused(tmp_path):
    import warnings
    import zipfile

    with zipfile.ZipFile(tmp_path / "twice.npz", "w") as archive, warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # zipfile's "Duplicate name": the point here
        for scale in (1.0, 2.0):
            with archive.open("z_hat.npy", "w") as f:
                np.save(f, scale * z())
    with pytest.raises(recording.RecordingError, match="more than one array named 'z_hat'"):
        recording.read(tmp_path / "twice.npz", PAPER, 2)


def _object_npz(path, **arrays):
    np.savez(path, **arrays)  # allow_pickle is numpy.savez's default


#: Bad metadata and arrays, each refused in one line naming the file and the field.
BAD_INPUTS = {
    "npz sigma_n text": (
        "a.npz",
        lambda p: np.savez(p, z_hat=z(), sigma_n="abc"),
        r"sigma_n must be numeric, got text \('abc'\)",
    ),
    "npz z_hat text": (
        "a.npz",
        lambda p: np.savez(p, z_hat=z().astype(str)),
        "z_hat must be numeric, got text",
    ),
    "npz object z_hat": (
        "a.npz",
        lambda p: _object_npz(p, z_hat=np.array([z(), "x"], dtype=object)),
        "the archive holds an object array 'z_hat', which esojax does not read: save numeric arrays",
    ),
    "npz object sigma_n": (
        "a.npz",
        lambda p: _object_npz(p, z_hat=z(), sigma_n=np.array([0.01, None], dtype=object)),
        "the archive holds an object array 'sigma_n'",
    ),
    "npz sigma_n of three": (
        "a.npz",
        lambda p: np.savez(p, z_hat=z(), sigma_n=np.ones(3)),
        r"sigma_n must be one number, got 3 values \[1.0, 1.0, 1.0\]",
    ),
    "npz x0 of three": (
        "a.npz",
        lambda p: np.savez(p, z_hat=z(), x0=np.ones(3)),
        r"x0 must hold 2 value\(s\) \(the plant's state\), got \[1.0, 1.0, 1.0\]",
    ),
    "npz negative sigma_n": (
        "a.npz",
        lambda p: np.savez(p, z_hat=z(), sigma_n=-0.01),
        "sigma_n = -0.01: the measurement noise's standard deviation must be >= 0",
    ),
    "npy as npz": (
        "a.npz",
        lambda p: np.save(open(p, "wb"), z()),
        "is a single .npy array, not an NPZ archive",
    ),
    "csv negative sigma_n": (
        "r.csv",
        lambda p: p.write_text("# sigma_n = -0.01\n" + csv_text(GOOD_ROWS)),
        "sigma_n = -0.01: the measurement noise's standard deviation must be >= 0",
    ),
    "csv nan sigma_n": (
        "r.csv",
        lambda p: p.write_text("# sigma_n = nan\n" + csv_text(GOOD_ROWS)),
        "sigma_n must be finite, got nan",
    ),
    "csv two sigma_n": (
        "r.csv",
        lambda p: p.write_text("# sigma_n = 0.01, 0.02\n" + csv_text(GOOD_ROWS)),
        r"sigma_n must be one number, got 2 values \[0.01, 0.02\]",
    ),
    "csv empty sigma_n": (
        "r.csv",
        lambda p: p.write_text("# sigma_n =\n" + csv_text(GOOD_ROWS)),
        "sigma_n must be one number, got no value",
    ),
    "csv infinite x_test0": (
        "r.csv",
        lambda p: p.write_text("# x_test0 = inf, 0\n" + csv_text(GOOD_ROWS)),
        r"x_test0 must be finite, got \[inf, 0.0\]",
    ),
    "csv x0 of one": (
        "r.csv",
        lambda p: p.write_text("# x0 = 0.5\n" + csv_text(GOOD_ROWS)),
        r"x0 must hold 2 value\(s\) \(the plant's state\), got \[0.5\]",
    ),
    "csv basic_omega0 of two": (
        "r.csv",
        lambda p: p.write_text("# basic_omega0 = 25, 25\n" + csv_text(GOOD_ROWS)),
        "basic_omega0 must be one number, got 2 values",
    ),
    "t jitter above a tenth": (
        "r.csv",
        lambda p: p.write_text(
            csv_text([[i / 100 + (0.0015 if i == 500 else 0.0), 0, 0, 0] for i in range(1000)])
        ),
        r"column t strays from an even step of 0.01 s by up to 0.0015 s \(15 % of it, at data row 501\); "
        r"accepted: jitter up to a tenth of the sample period \(0.001 s\)",
    ),
    "t going back": (
        "r.csv",
        lambda p: p.write_text(csv_text([[-i / 100, 0, 0, 0] for i in range(1000)])),
        "column t must increase from row to row",
    ),
    "a row missing": (
        "r.csv",
        lambda p: p.write_text(
            csv_text([r for i, r in enumerate(GOOD_ROWS + [[10.0, 0, 0, 0]]) if i != 300])
        ),
        "strays from an even step .* a gap, or rows out of order",
    ),
    "utf-16": (
        "r.csv",
        lambda p: p.write_bytes(csv_text(GOOD_ROWS).encode("utf-16")),
        "is not a text CSV file in UTF-8 .it starts with a UTF-16 byte-order mark: save it as UTF-8 CSV.",
    ),
    "a fast log without t": (
        "r.csv",
        lambda p: p.write_text(csv_text([r[1:] for r in GOOD_ROWS] * 10, "z1,z2,z3")),
        r"got 10000 \(a log at 10x the record rate\? without a t column every row is taken as one sample; "
        r"give the t column, in seconds, and every 10th row is kept\)",
    ),
}


@pytest.mark.parametrize("case", list(BAD_INPUTS))
def test_bad_metadata_and_arrays_are_one_line_naming_the_file_and_field(tmp_path, case):
    name, make, message = BAD_INPUTS[case]
    path = tmp_path / name
    make(path)
    with pytest.raises(recording.RecordingError, match=message) as info:
        recording.read(path, PAPER, 2)
    text = str(info.value)
    assert text.startswith(str(path)) and "\n" not in text
    for foreign in ("pickle", "could not convert", "allow_pickle"):
        assert foreign not in text


def _rig_rows(rows, rate, *, jitter=0.0, offset=0.0, seed=3):
    """A rig's log: ẑ (rows, 3) and its t column at ``rate`` with uniform jitter (a share of the
    period) and a clock offset."""
    rng = np.random.default_rng(seed)
    t = offset + np.arange(rows) / rate + jitter / rate * rng.uniform(-1, 1, rows)
    return t, rng.normal(size=(rows, 3))


def _log(path, t, z_hat, bom=False, meta="# sigma_n = 0.01\n"):
    rows = zip(t.tolist(), z_hat.tolist(), strict=True)
    text = meta + "t,z1,z2,z3\n" + "".join(f"{ti:.7f},{a!r},{b!r},{c!r}\n" for ti, (a, b, c) in rows)
    path.write_bytes((b"\xef\xbb\xbf" if bom else b"") + text.encode())


@pytest.mark.parametrize(
    "bom, jitter, offset, rate, notes",
    [
        (True, 0.0, 0.0, 100, ["skipped the UTF-8 byte-order mark at its start"]),
        (False, 0.06, 0.0, 100, [r"column t jitters by up to 0.000[56]\d* s about an even step of 0.01 s"]),
        (False, 0.0, 1234.5, 100, ["column t starts at 1234.5 s: the clock's offset is shifted to 0"]),
        (
            False,
            0.0,
            0.0,
            1000,
            [r"t runs at 1000 Hz, 10x the design's record rate of 100 Hz: kept every 10th row"],
        ),
        (
            True,
            0.09,
            17.25,
            1000,
            ["byte-order mark", "jitters by up to 9", "starts at 17.25", "kept every 10th row"],
        ),
    ],
)
def test_what_a_rig_writes_is_read_and_what_was_done_is_said(tmp_path, bom, jitter, offset, rate, notes):
    rows = 10 * rate
    t, fine = _rig_rows(rows, rate, jitter=jitter, offset=offset)
    _log(tmp_path / "rig.csv", t, fine, bom=bom)
    got, meta = recording.read(tmp_path / "rig.csv", PAPER, 2)
    np.testing.assert_array_equal(got, fine[:: rate // 100])
    assert meta["sigma_n"] == 0.01 and len(meta["notes"]) == len(notes)
    for note, expected in zip(meta["notes"], notes, strict=True):
        assert note.startswith(f"{tmp_path / 'rig.csv'}: ") and re.search(expected, note), note


def test_a_clean_recording_has_no_notes(tmp_path):
    recording.write_csv(tmp_path / "r.csv", z(), period=0.01, sigma_n=0.01)
    assert "notes" not in recording.read(tmp_path / "r.csv", PAPER, 2)[1]
    t = np.round(np.arange(1000) / 100, 6)  # a log's printed times: rounding, not jitter
    _log(tmp_path / "printed.csv", t, z())
    assert "notes" not in recording.read(tmp_path / "printed.csv", PAPER, 2)[1]


def test_write_npz_and_write_by_suffix_read_back(tmp_path):
    meta = dict(sigma_n=0.01, x_test0=[-0.5, -0.5], x0=[0.5, 0.5], basic_omega0=25.0, k=4.0)
    for name in ("r.npz", "r.csv", "R.TXT"):
        recording.write(tmp_path / name, z(), period=0.01, **meta)
        got, read_meta = recording.read(tmp_path / name, PAPER, 2)
        np.testing.assert_array_equal(got, z())
        assert read_meta == {"sigma_n": 0.01, "x_test0": [-0.5, -0.5], "x0": [0.5, 0.5]}
    with np.load(tmp_path / "r.npz") as f:
        np.testing.assert_allclose(f["t"], np.arange(1000) * 0.01)
    with pytest.raises(
        recording.RecordingError, match=r"r.parquet: a recording is written as .csv, .txt, .npz"
    ):
        recording.write(tmp_path / "r.parquet", z(), period=0.01)
    assert not (tmp_path / "r.parquet").exists()
