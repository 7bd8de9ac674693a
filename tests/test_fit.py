"""esojax fit on a user's plant family, as a user runs it: killed, rerun, then tune a rig's recording."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import esojax
from esojax import recording

REPO = Path(__file__).resolve().parents[1]
PLANT = "tests.plants.pendulum:PENDULUM_SHORT"


def cli(*args, cwd):
    env = dict(os.environ, PYTHONPATH=str(REPO))
    return [sys.executable, "-m", "esojax", *args], dict(cwd=cwd, env=env)


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    """A half-minute fit of the short pendulum, SIGKILLed once it has trained an epoch, then rerun."""
    root = tmp_path_factory.mktemp("fit")
    out = root / "fit"
    args = ("fit", f"plant={PLANT}", f"out={out}", "minutes=0.5", "model=tiny")
    command, kw = cli(*args, cwd=root)
    first = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, **kw)
    metrics = out / "train" / "metrics.jsonl"
    deadline = time.monotonic() + 300
    while not metrics.exists() and first.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert first.poll() is None, "the fit ended before it could be killed: " + first.stderr.read().decode()
    data_files = {p: p.stat().st_mtime_ns for p in (out / "data").rglob("*.npy")}
    os.kill(first.pid, signal.SIGKILL)
    first.wait()
    epochs_before = len(metrics.read_text().splitlines())
    second = subprocess.run(command, capture_output=True, text=True, **kw)
    assert second.returncode == 0, second.stderr
    return out, data_files, epochs_before, second


def test_a_killed_fit_continues_without_redoing_finished_work(fitted):
    out, data_files, epochs_before, second = fitted
    assert "resuming the fit planned in" in second.stderr
    for stage in ("[1/4] plan", "[2/4] data", "[3/4] train", "[4/4] report"):
        assert stage in second.stderr  # progress on stderr, stage by stage
    assert {p: p.stat().st_mtime_ns for p in data_files} == data_files  # the data were not remade
    lines = [json.loads(x) for x in (out / "train" / "metrics.jsonl").read_text().splitlines()]
    assert [x["epoch"] for x in lines] == list(range(len(lines))) and len(lines) >= epochs_before
    report = (out / "report.md").read_text()
    for heading in ("## Accuracy on the test split", "## Tuning on", "## Budget curve", "| **all** |"):
        assert heading in report
    for figure in ("scatter.png", "regret.png", "budget.png"):
        assert (out / figure).stat().st_size > 5_000
    record = json.loads((out / "report.json").read_text())
    assert record["design"]["horizon"] == 2.0 and set(record["tuning"]) >= {"regret_median", "beats_random"}
    estimator = esojax.load_estimator(PLANT, out / "estimator")
    assert estimator.design == esojax.get_plant(PLANT).design and estimator.plant == "pendulum_short"
    assert estimator.criteria_normaliser.maps[0].log  # fitted on the family's own labels


def test_tune_a_recording_logged_at_the_rigs_rate_with_the_fitted_estimator(fitted, tmp_path):
    out = fitted[0]
    plant = esojax.get_plant(PLANT)
    params = {"c1": 4.0, "c2": 0.4, "c3": 6.0, "c4": 1.0, "c5": 0.4}
    # The rig logs ẑ at 1 kHz: the same noise-free basic experiment, recorded every step.
    import dataclasses

    rig = dataclasses.replace(plant, design=dataclasses.replace(plant.design, record_rate=1000.0))
    z_fine = esojax.simulate(rig, params, esojax.bandwidth(25.0), [0.3, 0.0]).z_hat
    recording.write_csv(
        tmp_path / "rig.csv", z_fine, period=1e-3, sigma_n=0.0, x_test0=[0.3, 0.0], x0=[0.2, 0.0]
    )
    command, kw = cli(
        "tune",
        f"plant={PLANT}",
        f"estimator={out / 'estimator'}",
        f"experiment={tmp_path / 'rig.csv'}",
        "weights.IAE=1",
        "weights.IAC=1",
        f"out={tmp_path / 'result.json'}",
        "plot=null",
        cwd=tmp_path,
    )
    proc = subprocess.run(command, capture_output=True, text=True, **kw)
    assert proc.returncode == 0, proc.stderr
    result = json.loads((tmp_path / "result.json").read_text())
    expected = esojax.tune(
        esojax.load_estimator(PLANT, out / "estimator"),
        z_fine[::10],
        [0.3, 0.0],
        [0.2, 0.0],
        {"IAE": 1, "IAC": 1},
        sigma_n=0.0,
    )
    np.testing.assert_array_equal(result["lambdas"], expected.lambdas)

    # A 250 Hz log, and the estimator under the family's 10 s design: one line each, nothing written.
    recording.write_csv(
        tmp_path / "r250.csv", z_fine[::4], period=4e-3, sigma_n=0.0, x_test0=[0.3, 0.0], x0=[0.2, 0.0]
    )
    for plant_arg, file, message in (
        (PLANT, "r250.csv", "sampled at 250 Hz; accepted: 100 Hz or a whole multiple"),
        (
            "tests.plants.broken:ANOTHER_DESIGN",
            "rig.csv",
            "another experiment design than plant 'pendulum_short': horizon is 2.0, not 3.0",
        ),
    ):
        command, kw = cli(
            "tune",
            f"plant={plant_arg}",
            f"estimator={out / 'estimator'}",
            f"experiment={tmp_path / file}",
            f"out={tmp_path / 'bad.json'}",
            f"plot={tmp_path / 'bad.png'}",
            cwd=tmp_path,
        )
        proc = subprocess.run(command, capture_output=True, text=True, **kw)
        lines = proc.stderr.strip().splitlines()
        assert proc.returncode == 2 and len(lines) == 1 and message in lines[0], proc.stderr
        assert not (tmp_path / "bad.json").exists() and not (tmp_path / "bad.png").exists()


def test_fit_refuses_an_out_holding_another_fit_and_a_bad_budget(fitted, tmp_path):
    out = fitted[0]
    with pytest.raises(ValueError, match=r"holds a fit made with minutes=0.5"):
        esojax.fit(PLANT, out, minutes=1.0, model="tiny", progress=False)
    with pytest.raises(ValueError, match="minutes must be a positive number"):
        esojax.fit(PLANT, tmp_path / "x", minutes=0)
    with pytest.raises(ValueError, match="another experiment design"):
        esojax.fit("tests.plants.pendulum:PENDULUM", tmp_path / "y", init=out / "estimator")
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()


def test_the_monte_carlo_experiment_runs_on_a_fitted_user_family(fitted, tmp_path):
    from omegaconf import OmegaConf

    from esojax.experiments import monte_carlo

    cfg = OmegaConf.create(
        {
            "name": "monte_carlo",
            "systems": 2,
            "seed": 0,
            "checkpoints": {},
            "setups": [
                {
                    "plant": PLANT,
                    "checkpoint": str(fitted[0] / "estimator"),
                    "weights": {"IAE": 1.0},
                    "label": "short pendulum, J = IAE",
                }
            ],
        }
    )
    table = monte_carlo.run(cfg, tmp_path)
    assert "| short pendulum, J = IAE | 2 |" in table
    assert (tmp_path / "transients_0_pendulum_short.png").exists()


def test_a_first_order_family_fits_within_its_budget(tmp_path):
    out = tmp_path / "fit"
    command, kw = cli(
        "fit",
        "plant=tests.plants.heater:HEATER",
        f"out={out}",
        "minutes=0.25",
        "model=tiny",
        "progress=false",
        cwd=tmp_path,
    )
    start = time.monotonic()
    proc = subprocess.run(command, capture_output=True, text=True, **kw)
    assert proc.returncode == 0, proc.stderr
    assert time.monotonic() - start < 0.25 * 60 * 1.1 + 30  # the budget (+10 %), process start-up aside
    record = json.loads((out / "report.json").read_text())
    assert set(record["tuning"]) >= {"regret_median", "regret_p90"}
    estimator = esojax.load_estimator("tests.plants.heater:HEATER", out / "estimator")
    assert estimator.order == 1 and estimator.plant == "heater"
    assert estimator.smooth == 0.75  # the fit's estimator tunes with its blur by default
    assert "| **all** |" in (out / "report.md").read_text()
