"""``esojax simulate record=FILE``: the basic experiment written as a recording ``esojax tune`` reads,
run in-process (``cli.main``) in a fresh working directory."""

import json
import shutil
import sys

import numpy as np
import pytest
from absl import logging as absl_logging

import esojax
from esojax import cli, recording
from esojax.design import PAPER
from tests.script import REPO

M1D_REFERENCE = dict(b1=-12.0, b2=-20.0, b3=0.5, b4=0.5, b5=1.0, b6=0.5, b7=1.0)


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("HYDRA_FULL_ERROR", "1")  # main() sets it; restored after the test
    # As in tests/test_cli_errors.py: Hydra's logging set-up would close absl's stream otherwise.
    monkeypatch.setattr(absl_logging.get_absl_handler().python_handler, "stream", sys.__stderr__)
    monkeypatch.setattr(sys, "path", list(sys.path))  # esojax puts the working directory on it
    shutil.copy(REPO / "examples" / "my_arm.py", tmp_path / "my_arm.py")
    (tmp_path / "folder.csv").mkdir()
    return tmp_path


def _main(capfd, *argv) -> str:
    cli.main(list(argv))
    captured = capfd.readouterr()
    assert "error" not in captured.err, captured.err
    return captured.out


def test_simulate_records_the_basic_experiment_and_tune_reads_it(workdir, capfd):
    out = _main(capfd, "simulate", "plant=m1d", "record=rec.csv", "plot=loop.png")
    assert (
        "recording: rec.csv (basic experiment of m1d: ω0 = 25 from x_test0 = [-0.5, -0.5], σn = 0.01, "
        "1000 samples at 100 Hz)"
    ) in out
    assert "figure: loop.png" in out and (workdir / "loop.png").stat().st_size > 10_000
    z_hat, meta = recording.read("rec.csv", PAPER, 2)
    basic = esojax.simulate(
        "m1d", M1D_REFERENCE, esojax.bandwidth(25.0, 2), [-0.5, -0.5], sigma_n=0.01, seed=0
    )
    np.testing.assert_array_equal(z_hat, basic.z_hat)
    assert meta == {"sigma_n": 0.01, "x_test0": [-0.5, -0.5], "x0": [0.5, 0.5]}
    assert f"IAE = {float(basic.criteria['IAE']):.6g}" in out  # the criteria are the basic experiment's
    # The README's command, as pasted.
    _main(capfd, "tune", "plant=m1d", "experiment=rec.csv", "x0=[0.5,0.5]", "weights.IAE=1", "weights.IAC=1")
    result = json.loads((workdir / "tune_result.json").read_text())
    assert result["sigma_n"] == 0.01 and result["x_test0"] == [-0.5, -0.5] and result["x0"] == [0.5, 0.5]
    assert len(result["lambdas"]) == 3 and all(-80 <= v <= -1 for v in result["lambdas"])


def test_a_first_order_recording_as_npz(workdir, capfd):
    out = _main(capfd, "simulate", "plant=motor_speed", "record=speed_loop.npz", "plot=null")
    assert (
        "basic experiment of motor_speed: ω0 = 50 from x_test0 = [3.0], σn = 0.05, 800 samples at 200 Hz"
        in out
    )
    z_hat, meta = recording.read("speed_loop.npz", esojax.MOTOR_SPEED.design, 1)
    assert z_hat.shape == (800, 2) and meta == {"sigma_n": 0.05, "x_test0": [3.0], "x0": [4.0]}
    assert not (workdir / "simulate.png").exists()


def test_a_rig_like_1khz_log_of_a_plant_file_reduces_to_the_recording(workdir, capfd):
    out = _main(capfd, "simulate", "plant=my_arm:ARM", "record=rig_1khz.csv", "record_rate=1000", "plot=null")
    assert "10000 samples at 1000 Hz, 10x the record rate" in out
    _main(capfd, "simulate", "plant=my_arm:ARM", "record=rig.csv", "plot=null")
    fine, meta = recording.read("rig_1khz.csv", PAPER, 2)
    coarse, _ = recording.read("rig.csv", PAPER, 2)
    assert len((workdir / "rig_1khz.csv").read_text().splitlines()) == 6 + 10_000
    np.testing.assert_allclose(fine, coarse, rtol=1e-5, atol=1e-6)  # σn = 0: the same loop at 10x the rate
    assert meta["notes"] == [
        "rig_1khz.csv: t runs at 1000 Hz, 10x the design's record rate of 100 Hz: kept "
        "every 10th row (10000 rows -> 1000 samples)"
    ]


def test_a_universal_family_records_what_tune_plant_universal_reads_in_canonical_units(workdir, capfd):
    _main(capfd, "simulate", "plant=universal2", "record=servo.csv", "plot=null")
    _main(
        capfd,
        "tune",
        "plant=universal",
        "order=2",
        "g_hat=1",
        "k=4",
        "x_scale=1",
        "experiment=servo.csv",
        "weights.IAE=1",
        "weights.IAC=1",
        "plot=null",
    )
    result = json.loads((workdir / "tune_result.json").read_text())
    assert result["plant"] == "universal2" and np.all(np.asarray(result["lambdas"]) < 0)


REFUSED = {
    "another suffix": (["record=rec.parquet"], "rec.parquet: a recording is written as .csv, .txt, .npz"),
    "lambdas too": (
        ["record=rec.csv", "lambdas=[-40,-40,-10]"],
        "lambdas: record=FILE writes the basic experiment, whose observer is fixed (every eigenvalue at -25",
    ),
    "k too": (["record=rec.csv", "k=3"], "k: record=FILE writes the basic experiment, which runs m1d's"),
    "a rate off the steps": (
        ["record=rec.csv", "record_rate=250"],
        "record_rate must be m1d's record rate (100 Hz) times a whole number that divides its 10 steps",
    ),
    "a rate without a file": (["record_rate=1000"], "record_rate is the rate of a recording's rows"),
    "an unwritable recording": (["record=/proc/rec.csv"], "cannot write /proc/rec.csv"),
    "an unwritable plot": (["record=rec.csv", "plot=/proc/x.png"], "cannot write /proc/x.png"),
    "a folder": (["record=folder.csv"], "record=folder.csv is a folder: name a file"),
    "one file twice": (["record=r.csv", "plot=r.csv"], "record and plot both name r.csv"),
    "the model-free loop": (
        ["plant=universal", "record=r.csv"],
        "plant=universal2 (or universal1) simulates",
    ),
    "a plant file's path": (
        ["plant=my_arm.py:ARM", "record=r.csv"],
        "plant=my_arm.py:ARM names a file; write plant=my_arm:ARM, the module name, run from the folder "
        "holding my_arm.py",
    ),
}


@pytest.mark.parametrize("case", list(REFUSED))
def test_a_refused_recording_is_one_line_before_the_loop_runs_and_writes_nothing(workdir, capfd, case):
    args, message = REFUSED[case]
    before = sorted(workdir.rglob("*"))
    with pytest.raises(SystemExit) as info:
        cli.main(["simulate", *args])
    captured = capfd.readouterr()
    lines = captured.err.strip().splitlines()
    assert info.value.code == 2 and len(lines) == 1, captured.err
    assert lines[0].startswith("esojax simulate: error: ") and message in lines[0]
    assert "IAE" not in captured.out  # refused before the loop ran
    assert sorted(workdir.rglob("*")) == before
