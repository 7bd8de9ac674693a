"""esojax fit on a user's plant family, as a user runs it: killed, rerun, then tune a rig's recording."""

import json
import os
import re
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

import esojax
from esojax import recording
from tests.script import esojax_command, run_processes, user_env

REPO = Path(__file__).resolve().parents[1]
PLANT = "benchmarks.plants.pendulum:PENDULUM_SHORT"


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
    ledger = json.loads((out / "stages.json").read_text())
    assert ledger["runs"] == 2 and "running" not in ledger and "over 2 run(s)" in second.stdout
    # The final line once, on stdout, with what the fit keeps and its size.
    assert (second.stdout + second.stderr).count(" done in ") == 1
    assert re.search(r"kept in .*: [0-9.]+ MB \(estimator/ [0-9.]+ MB, .*data/ [0-9.]+ MB", second.stdout)
    lines = [json.loads(x) for x in (out / "train" / "metrics.jsonl").read_text().splitlines()]
    assert [x["epoch"] for x in lines] == list(range(len(lines))) and len(lines) >= epochs_before
    report = (out / "report.md").read_text()
    for heading in ("## Accuracy on the test split", "## Tuning on", "## Budget curve", "| **all** |"):
        assert heading in report
    assert "## How far to trust a choice" in report and "flagged unfamiliar" in report
    for figure in ("scatter.png", "regret.png", "budget.png", "calibration.png"):
        assert (out / figure).stat().st_size > 5_000
    record = json.loads((out / "report.json").read_text())
    assert record["design"]["horizon"] == 2.0 and set(record["tuning"]) >= {"regret_median", "beats_random"}
    estimator = esojax.load_estimator(PLANT, out / "estimator")
    assert estimator.design == esojax.get_plant(PLANT).design and estimator.plant == "pendulum_short"
    assert estimator.criteria_normaliser.maps[0].log  # fitted on the family's own labels
    # The report's systems calibrate the fitted estimator; the report says how well, both ways.
    trust = record["trust"]
    assert estimator.calibration.systems == record["plan"]["report_systems"]
    assert len(trust["coverage"]) == len(trust["levels"]) and 0.0 <= trust["coverage"][3][0] <= 1.0
    assert trust["threshold"] == estimator.calibration.threshold and trust["other_family"] == "ns"
    # The report's study runs before there is a calibration, on features that may never move: silent.
    assert "carries no calibration" not in second.stderr and "invalid value" not in second.stderr
    assert "inf %" not in report  # an interval too few systems bound is said to be unbounded
    assert ("too few to bound" in report) == (trust["half_systems"] < 39)


def test_tune_a_recording_logged_at_the_rigs_rate_with_the_fitted_estimator(fitted, tmp_path):
    out = fitted[0]
    plant = esojax.get_plant(PLANT)
    params = {"c1": 4.0, "c2": 0.4, "c3": 6.0, "c4": 1.0, "c5": 0.4}
    # The rig logs ẑ at 1 kHz: the same noise-free basic experiment, recorded every step.
    import dataclasses

    rig = dataclasses.replace(plant, design=dataclasses.replace(plant.design, record_rate=1000.0))
    z_fine = esojax.simulate(rig, params, esojax.bandwidth(25.0, order=2), [0.3, 0.0]).z_hat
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
        esojax.fit("benchmarks.plants.pendulum:PENDULUM", tmp_path / "y", init=out / "estimator")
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


def test_a_first_order_family_fits_over_two_processes(tmp_path):
    # Two local processes on the loopback, as on two hosts: both time the train step and train,
    # process 0 alone plans, makes the data and reports; both end with the one estimator.
    out = tmp_path / "fit"
    command = esojax_command() + [
        "fit",
        "plant=benchmarks.plants.heater:HEATER",
        f"out={out}",
        "minutes=0.25",
    ]
    results = run_processes(command + ["model=tiny", "progress=false"], 2, env=user_env(), cwd=tmp_path)
    for returncode, stdout, stderr in results:
        assert returncode == 0, stderr
        assert f"estimator: {out}/estimator" in stdout
    record = json.loads((out / "report.json").read_text())
    assert set(record["tuning"]) >= {"regret_median", "regret_p90"}
    assert json.loads((out / "train" / "run.json").read_text())["info"]["processes"] == 2
    estimator = esojax.load_estimator("benchmarks.plants.heater:HEATER", out / "estimator")
    assert estimator.order == 1 and estimator.plant == "heater"
    assert estimator.smooth == 0.75  # the fit's estimator tunes with its blur by default
    assert "| **all** |" in (out / "report.md").read_text()
    ledger = json.loads((out / "stages.json").read_text())
    assert sorted(ledger) == ["complete", "data", "plan", "report", "train"] and ledger["complete"] is True


def test_an_init_of_another_order_design_or_model_is_refused_before_any_work(tmp_path):
    # A user's first-order family under the paper's design: m1d's estimator differs in order only.
    (tmp_path / "my_temp.py").write_text(
        "import dataclasses\nfrom esojax import Design\nfrom benchmarks.plants.heater import HEATER\n"
        "TEMP = dataclasses.replace(HEATER, name='temp', design=Design())\n"
        "SLOW = dataclasses.replace(HEATER, name='slow', design=Design(horizon=20.0))\n"
    )
    for plant, init, message in (
        ("TEMP", "m1d", "init=m1d is an estimator of an order-2 family; plant 'temp' is of order 1"),
        ("TEMP", "motor_speed", "init=motor_speed was made with another experiment design"),
        ("TEMP", str(tmp_path / "nowhere"), "nowhere/estimator.json is missing"),
        (
            "SLOW",
            "universal",
            "init=universal: the design of plant 'slow' is not the canonical one in its units (order 1, k=4, "
            "g_hat=5, x_scale=1): horizon is 20.0, not 10.0",
        ),
    ):
        proc = subprocess.run(
            esojax_command() + ["fit", f"plant=my_temp:{plant}", f"out={tmp_path / 'fit'}", f"init={init}"],
            cwd=tmp_path,
            env=user_env(),
            capture_output=True,
            text=True,
        )
        lines = proc.stderr.strip().splitlines()
        assert proc.returncode == 2 and len(lines) == 1 and message in lines[0], proc.stderr
        assert not (tmp_path / "fit").exists()  # nothing planned, nothing generated
    with pytest.raises(ValueError, match=r"init=ns holds the model .*, not the one asked for"):
        esojax.fit("m1d", tmp_path / "m", init="ns", model="tiny")
    assert not (tmp_path / "m").exists()


@pytest.mark.parametrize(
    "kw, message",
    [
        (dict(minutes="abc"), "minutes must be a number, got 'abc'"),
        (dict(minutes=None), "minutes must be a number, got None"),
        (dict(minutes=float("nan")), "minutes must be finite"),
        (dict(minutes=-1), "minutes must be a positive number, got -1"),
        (dict(seed="x"), "seed must be an integer, got 'x'"),
        (dict(seed=1.5), "seed must be an integer, got 1.5"),
        (dict(seed=-3), "seed must be >= 0, got -3"),
        (dict(model="huge"), "model must be one of"),
        (dict(minutes=1e308), "minutes must be a number of minutes a fit can take"),
        (dict(init=3), "init must be an estimator directory, a shipped family's name or 'universal', got 3"),
    ],
)
def test_fit_names_a_bad_argument_before_any_work(kw, message, tmp_path):
    with pytest.raises(ValueError, match=re.escape(message)):
        esojax.fit("benchmarks.plants.heater:HEATER", tmp_path / "fit", **kw)
    assert not (tmp_path / "fit").exists()


def test_fit_names_a_bad_out_before_any_work(tmp_path):
    (tmp_path / "a_file").write_text("not a fit")
    for out, message in (
        (None, "out must be a directory path, got None"),
        (tmp_path / "a_file", "is a file"),
    ):
        with pytest.raises(ValueError, match=re.escape(message)):
            esojax.fit("benchmarks.plants.heater:HEATER", out)
    assert (tmp_path / "a_file").read_text() == "not a fit"


def test_a_budget_below_the_smallest_plan_is_said(tmp_path, monkeypatch):
    from esojax import fitting

    # Rates the test sets: 200 loops/s, 500 groups/s; the plan stage "took" 3 s.
    monkeypatch.setattr(fitting, "_simulator_rate", lambda plant: 200.0)
    heater = esojax.get_plant("benchmarks.plants.heater:HEATER")
    asked = dict(plant="heater", minutes=0.1, seed=0, init=None, model="tiny")
    t0 = time.perf_counter() - 3.0
    with pytest.warns(fitting.BudgetWarning, match=r"minutes=0.1 is below the [0-9.]+ min"):
        small = fitting._new_plan(heater, tmp_path, dict(asked), None, 500.0, t0, False)
    assert small.train_groups == fitting.RECIPE.min_train_groups
    assert fitting._smallest_fit_seconds(small, 0.0) > 6.0  # what the warning compared
    # A budget that buys more than the smallest plan: no warning, and what it plans fits it.
    asked["minutes"] = 5.0
    with warnings.catch_warnings():
        warnings.simplefilter("error", fitting.BudgetWarning)
        plan = fitting._new_plan(heater, tmp_path, asked, None, 500.0, t0, False)
    data_seconds = (
        (plan.train_groups + plan.validation_groups) * (1 + fitting.RECIPE.group) / plan.loops_per_s
    )
    assert data_seconds + plan.train_seconds <= (1 - fitting.RECIPE.report_share) * 300
    assert fitting._epochs(plan, plan.train_seconds) * fitting._epoch_seconds(plan) <= plan.train_seconds


def test_a_killed_stage_keeps_its_time_in_the_ledger(tmp_path):
    from esojax import fitting

    (tmp_path / "data").mkdir()
    ledger = {"plan": 5.0, "running": {"stage": "data", "since": 1000.0}}
    (tmp_path / "stages.json").write_text(json.dumps(ledger))
    shard = tmp_path / "data" / "shard.npy"
    shard.write_bytes(b"x")
    os.utime(shard, (1012.0, 1012.0))  # the killed data stage's last shard, 12 s after its start
    fitting._resume_ledger(tmp_path)
    assert json.loads((tmp_path / "stages.json").read_text()) == {"plan": 5.0, "data": 12.0, "runs": 2}
    assert fitting._spent(tmp_path) == 17.0


#: A 1-minute plan of the heater at rates the tests set, but for ``grid_share`` and ``smooth``.
HEATER_PLAN = dict(
    plant="heater", minutes=1.0, seed=0, init=None, model="tiny", loops_per_s=200.0,
    groups_per_s=500.0, train_groups=256, validation_groups=64, test_samples=128, epochs=7,
    train_seconds=30.0, report_systems=8, lr=1e-3, shard_size=64,
)  # fmt: skip


def test_a_resumed_fit_trains_for_what_the_ledger_leaves_of_the_budget(tmp_path):
    from esojax import fitting

    # A 1-minute fit killed in training: plan and data took 25 s over its runs; the report keeps
    # a tenth. Training's own clock counts the seconds it trained before the kill, so the fit
    # passes it the whole of training's share over every run: 60 - 6 - 25 = 29 s, however little
    # time this run has used so far.
    (tmp_path / "train").mkdir()
    (tmp_path / "train" / "run.json").write_text("{}")  # training had started
    (tmp_path / "stages.json").write_text(json.dumps({"plan": 5.0, "data": 20.0, "train": 13.0, "runs": 2}))
    plan = fitting.Plan(**HEATER_PLAN, grid_share=0.5, smooth=0.75)
    assert fitting._training_time(tmp_path, plan, time.perf_counter()) == pytest.approx(29.0)
    # A fresh fit whose own clock says 40 s have gone: the time left binds, not the ledger.
    assert fitting._training_time(tmp_path, plan, time.perf_counter() - 40.0) == pytest.approx(14.0, abs=0.5)
    assert not (tmp_path / "plan.json").exists()  # a started training keeps its schedule


@pytest.mark.parametrize("version, shown", [(None, "format 0 (none recorded)"), (2, "format 2")])
def test_a_plan_of_another_format_or_of_none_is_refused_before_any_work(tmp_path, version, shown):
    from esojax import fitting

    # A plan as fits wrote it before plans recorded a format (and before grid_share and smooth).
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(HEATER_PLAN | ({} if version is None else {"format": version})))
    with pytest.raises(ValueError) as refused:
        esojax.fit(
            "benchmarks.plants.heater:HEATER", tmp_path, minutes=1, init=None, model="tiny", progress=False
        )
    assert str(refused.value) == (
        f"{path} is a fit plan of {shown}; this esojax reads format {fitting.FORMAT_VERSION} only: "
        "use another out, or the esojax that planned it"
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan.json"]  # nothing written


def test_init_auto_starts_from_the_universal_estimator_only_where_it_can():
    import dataclasses

    from benchmarks.plants.heater import HEATER
    from benchmarks.plants.pendulum import PENDULUM
    from esojax.fitting import _init_path

    assert _init_path(PENDULUM, "auto", "lean") == "universal"  # the canonical design at k = 4
    assert _init_path(PENDULUM, "auto", "tiny") is None  # another model than the universal one's
    assert _init_path(HEATER, "auto", "lean") is None  # a 2 s horizon: not the canonical protocol
    slow = dataclasses.replace(PENDULUM, design=dataclasses.replace(PENDULUM.design, horizon=20.0))
    assert _init_path(slow, "auto", "lean") is None


def test_a_finished_fit_drops_its_data_on_request_and_rerun_says_it_is_complete(fitted, tmp_path, capsys):
    import shutil

    out = tmp_path / "fit"
    shutil.copytree(fitted[0], out)
    estimator = (out / "estimator" / "estimator.json").read_bytes()
    for _ in range(2):  # dropped once; the second rerun has nothing to drop and regenerates nothing
        esojax.fit(PLANT, out, minutes=0.5, model="tiny", keep_data=False)
        err = capsys.readouterr().err
        assert f"the fit in {out} is complete: nothing to redo" in err and "[2/4] data" not in err
        assert "data/ dropped (keep_data=false)" in err.splitlines()[-1]
        assert not (out / "data").exists() and not (out / ".data.dropped").exists()
        assert (out / "estimator" / "estimator.json").read_bytes() == estimator
    assert json.loads((out / "stages.json").read_text())["runs"] == 2  # the reruns resumed nothing


def test_a_damaged_ledger_is_named_with_what_to_do(fitted, tmp_path):
    import shutil

    out = tmp_path / "fit"
    shutil.copytree(fitted[0], out, ignore=shutil.ignore_patterns("data"))
    (out / "stages.json").write_text("{not json")
    with pytest.raises(ValueError) as refused:
        esojax.fit(PLANT, out, minutes=0.5, model="tiny", progress=False)
    assert str(refused.value) == (
        f"{out / 'stages.json'} is not an esojax fit ledger (damaged?): delete it to resume the fit "
        f"(the stages' times so far are then forgotten), or delete {out} to start over"
    )
    assert (out / "stages.json").read_text() == "{not json"


def test_an_out_that_cannot_be_written_is_refused_before_the_timing(tmp_path, monkeypatch):
    from esojax import fitting

    def timed(*args, **kw):
        raise AssertionError("timed before the out was checked")

    monkeypatch.setattr(fitting, "_train_rate", timed)
    monkeypatch.setattr(fitting, "_simulator_rate", timed)
    (tmp_path / "a_file").write_text("x")
    with pytest.raises(ValueError, match=re.escape(f"out={tmp_path / 'a_file' / 'fit'} cannot be made")):
        esojax.fit("benchmarks.plants.heater:HEATER", tmp_path / "a_file" / "fit", init=None, model="tiny")


def test_the_documented_stages_are_the_printed_ones():
    from esojax import fitting

    text = (REPO / "docs" / "commands.md").read_text()
    section = text.split("## `esojax fit`, step by step")[1].split("\n## ")[0]
    documented = re.findall(r"^(\d+)\. \*\*(\w+)\*\*", section, re.M)
    assert [name.lower() for _, name in documented] == list(fitting.STAGES)
    assert [int(i) for i, _ in documented] == list(range(1, len(fitting.STAGES) + 1))
