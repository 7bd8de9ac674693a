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
from esojax.criteria import CRITERIA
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
    (tmp_path / "figures.png").mkdir()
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


#: ``plant=universal`` loops and the canonical family run for each: the README's servo (order 2)
#: and a first-order loop of negative ĝ, slow time, large states, noise and a 2x faster log.
LOOPS = {
    "the README's servo": (
        ["order=2", "g_hat=40", "k=8", "x_scale=0.5", "record=servo.csv"],
        ["plant=universal2", "record=canon.csv"],
    ),
    "a first-order loop": (
        ["order=1", "g_hat=-3", "k=2", "x_scale=10", "sigma_n=0.1", "record_rate=100", "record=servo.csv"],
        ["plant=universal1", "sigma_n=0.01", "record_rate=200", "record=canon.csv"],
    ),
}


@pytest.mark.parametrize("case", list(LOOPS))
def test_a_loop_in_its_own_units_records_what_tune_reads_and_tune_chooses_the_canonical_lambdas(
    workdir, capfd, case
):
    """docs/method.md §7.1 through the CLI: ``simulate plant=universal`` writes the canonical
    family's reference loop in the loop's units, and tune's choice on it, mapped back by s, is
    tune's on the canonical recording of the same system under the same cost."""
    loop_args, canonical_args = LOOPS[case]
    given = dict(a.split("=") for a in loop_args)
    units = esojax.LoopUnits(
        int(given["order"]), float(given["k"]), float(given["g_hat"]), float(given["x_scale"])
    )
    out = _main(capfd, "simulate", "plant=universal", *loop_args, "plot=null")
    assert (
        f"recording: servo.csv (basic experiment of universal{units.order} in the loop's units (k = " in out
    )
    canonical_out = _main(capfd, "simulate", *canonical_args, "plot=null")
    design = units.design()
    z_hat, meta = recording.read("servo.csv", design, units.order)  # t at 25 k per time unit: no note
    canonical, canonical_meta = recording.read("canon.csv", PAPER, units.order)
    np.testing.assert_allclose(units.z_hat_to_canonical(z_hat), canonical, rtol=1e-12, atol=1e-300)
    notes = [[n.split(" kept ")[1] for n in m.pop("notes", [])] for m in (meta, canonical_meta)]
    assert notes[0] == notes[1]  # the same decimation said, if any ("every 2nd row (2000 rows -> ...")
    assert meta == {
        "sigma_n": pytest.approx(float(units.sigma_n_from_canonical(canonical_meta["sigma_n"]))),
        "x_test0": pytest.approx(units.states_from_canonical(canonical_meta["x_test0"]).tolist()),
        "x0": pytest.approx(units.states_from_canonical(canonical_meta["x0"]).tolist()),
    }
    # the criteria printed are the canonical loop's in the loop's units (to the 6 digits printed)
    printed = [
        [float(o.split(f"{name} = ")[1].split()[0]) for name in CRITERIA] for o in (out, canonical_out)
    ]
    np.testing.assert_allclose(printed[0], units.criteria_from_canonical(printed[1]), rtol=1e-5)
    # The README's tune command, as pasted (its order, ĝ, k and X), and the canonical one.
    loop = [f"{key}={given[key]}" for key in ("order", "g_hat", "k", "x_scale")]
    tuned = _main(
        capfd, "tune", "plant=universal", *loop, "experiment=servo.csv", "weights.IAE=1", "weights.IAC=1"
    )
    weights = units.weights_to_canonical({"IAE": 1.0, "IAC": 1.0})  # the same cost, in canonical units
    _main(
        capfd,
        "tune",
        "plant=universal",
        f"order={units.order}",
        "g_hat=1",
        "k=4",
        "x_scale=1",
        "experiment=canon.csv",
        *(f"weights.{name}={w!r}" for name, w in weights.items()),
        "out=canonical.json",
        "plot=null",
    )
    result = json.loads((workdir / "tune_result.json").read_text())
    reference = json.loads((workdir / "canonical.json").read_text())
    assert f"λ = {[float(f'{v:.6g}') for v in result['lambdas']]}" in tuned
    assert result["plant"] == reference["plant"] == f"universal{units.order}"
    np.testing.assert_allclose(np.asarray(result["lambdas"]) / units.s, reference["lambdas"], rtol=1e-9)
    assert result["J"] == pytest.approx(reference["J"], rel=1e-6)
    assert (workdir / "tune_landscape.png").exists()


def test_the_default_figure_keeps_an_earlier_runs_a_named_one_is_replaced_and_a_pdf_is_a_pdf(workdir, capfd):
    (workdir / "simulate.png").write_bytes(b"an earlier run's figure")
    out = _main(capfd, "simulate", "plant=motor_speed")  # plot=auto
    assert "figure: simulate_2.png" in out and (workdir / "simulate_2.png").read_bytes()[:4] == b"\x89PNG"
    assert (workdir / "simulate.png").read_bytes() == b"an earlier run's figure"
    assert "figure: simulate_3.png" in _main(capfd, "simulate", "plant=motor_speed", "plot=auto")
    assert "figure: simulate.png" in _main(capfd, "simulate", "plant=motor_speed", "plot=simulate.png")
    assert (workdir / "simulate.png").read_bytes()[:4] == b"\x89PNG"  # named: replaced, as asked
    # A loop in its own units, plotted in them, as a PDF (the suffix's format).
    out = _main(
        capfd, "simulate", "plant=universal", "order=1", "g_hat=2", "k=8", "x_scale=3", "plot=plots/loop.pdf"
    )
    assert "figure: plots/loop.pdf" in out and (workdir / "plots" / "loop.pdf").read_bytes()[:5] == b"%PDF-"
    assert sorted(p.name for p in workdir.glob("simulate*")) == [
        "simulate.png",
        "simulate_2.png",
        "simulate_3.png",
    ]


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
    "an unwritable recording": (
        ["record=/proc/rec.csv"],
        "record=/proc/rec.csv cannot be made: /proc is not writable",
    ),
    "an unwritable plot": (
        ["record=rec.csv", "plot=/proc/x.png"],
        "plot=/proc/x.png cannot be made: /proc is not writable",
    ),
    "a folder": (["record=folder.csv"], "record=folder.csv is a directory, not a file"),
    "a plot of no format": (
        ["plot=loop.pgn"],
        "plot=loop.pgn: the suffix names the figure's format; use one of",
    ),
    "a plot that is a folder": (["plot=figures.png"], "plot=figures.png is a directory, not a file"),
    "one file twice": (["record=r.csv", "plot=r.csv"], "plot=r.csv: the suffix names the figure's format"),
    "the model-free loop": (
        ["plant=universal", "record=r.csv"],
        "plant=universal is a loop without a model, for esojax tune plant=universal order= g_hat= k= "
        "x_scale= (docs/method.md §7.3): give its order= g_hat= k= (and x_scale=) to simulate it",
    ),
    "the model-free loop without k": (
        ["plant=universal", "order=2", "g_hat=40", "record=r.csv"],
        "missing: k); plant=universal2 (or universal1) simulates its family in canonical units",
    ),
    "a loop of order 3": (
        ["plant=universal", "order=3", "g_hat=40", "k=8", "record=r.csv"],
        "plant=universal: order must be 1 or 2, got 3",
    ),
    "a loop of no gain": (["plant=universal", "order=2", "g_hat=0", "k=8"], "plant=universal: g_hat must be"),
    "a loop's lambdas with record": (
        ["plant=universal", "order=2", "g_hat=40", "k=8", "record=r.csv", "lambdas=[-50,-50,-50]"],
        "every eigenvalue at -50, the basic_omega0 of universal2 in the loop's units (k = 8, ĝ = 40, X = 1))",
    ),
    "a loop's rate off its steps": (
        ["plant=universal", "order=2", "g_hat=40", "k=8", "record=r.csv", "record_rate=250"],
        "record_rate must be universal2 in the loop's units (k = 8, ĝ = 40, X = 1)'s record rate "
        "(200/time unit) times a whole number that divides its 10 steps of dt = 0.0005 per record period: "
        "one of 200, 400, 1000, 2000/time unit, got 250",
    ),
    "a loop's state of the wrong size": (
        ["plant=universal", "order=1", "g_hat=2", "k=8", "x0=[1,2]"],
        "x0 must have shape (..., 1), got (2,)",
    ),
    "order for another plant": (
        ["order=2", "record=r.csv"],
        "order describes a loop for plant=universal only (plant=m1d is in its family's units; its k= is",
    ),
    "g_hat and x_scale for a universal family": (
        ["plant=universal2", "g_hat=40", "x_scale=0.5"],
        "g_hat, x_scale describe a loop for plant=universal only (plant=universal2 is in its family's units",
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
