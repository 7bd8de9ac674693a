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
            r"got 1 \(one row in 1000 of 1000: t steps at 1000x the record rate\)$",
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
    assert meta == {"sigma_n": 0.01}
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
        match=r"expected 1000 samples \(10 s at 100 Hz, in the .* got 1001 \(one row in 10 of 10001",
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
        match=r"expected 1000 samples \(10 s at 100 Hz, in the .* got 500 \(one row in 2",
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
