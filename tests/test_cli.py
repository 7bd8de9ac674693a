"""The console script, run as a user runs it: a subprocess from outside the repository."""

import subprocess
import sys

import numpy as np
import pytest

import esojax
from tests.script import REPO, esojax_command, user_env


def run_cli(*args, cwd, tests_importable=True):
    return subprocess.run(
        [*esojax_command(), *args], capture_output=True, text=True, cwd=cwd, env=user_env(tests_importable)
    )


def test_simulate_prints_criteria_and_saves_plot(tmp_path):
    proc = run_cli(
        "simulate",
        "plant=m1d",
        "lambdas=[-30,-30,-20]",
        "sigma_n=0.005",
        f"plot={tmp_path / 'loop.png'}",
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    for name in ("IAE", "IAC", "IACD", "IADEE"):
        assert f"{name} = " in proc.stdout
    assert (tmp_path / "loop.png").stat().st_size > 10_000
    assert not (tmp_path / "outputs").exists()


def test_simulate_user_plant_from_its_own_config(tmp_path):
    proc = run_cli(
        "simulate",
        "plant=pendulum",
        f"hydra.searchpath=[file://{REPO / 'tests/conf'}]",
        "plot=null",
        "params.c1=7.5",
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    assert "IAE = " in proc.stdout


@pytest.mark.parametrize(
    "override, message",
    [("lambdas=[-25,2,-25]", "lambdas"), ("sigma_n=-1", "sigma_n"), ("x0=[1,2,3]", "x0")],
)
def test_bad_override_is_one_line_without_traceback(tmp_path, override, message):
    proc = run_cli("simulate", override, f"plot={tmp_path / 'x.png'}", cwd=tmp_path)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in proc.stderr
    assert not (tmp_path / "x.png").exists()


@pytest.mark.parametrize("family", ["universal1", "universal2"])
def test_a_family_without_a_reference_case_simulates_its_midpoint_loop(tmp_path, family):
    proc = run_cli("simulate", f"plant={family}", "plot=null", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    plant = esojax.get_plant(family)
    params = {n: float(np.mean(r)) for n, r in plant.param_ranges.items()}
    x0 = [0.5 * plant.x0_range[1]] + [0.0] * (plant.order - 1)
    lambdas = esojax.bandwidth(plant.design.basic_omega0, plant.order)
    iae = esojax.simulate(plant, params, lambdas, x0, sigma_n=0.0, seed=0).criteria["IAE"]
    assert f"IAE = {float(iae):.6g}" in proc.stdout


def test_unknown_command(tmp_path):
    from esojax.cli import COMMANDS

    proc = run_cli("fly", cwd=tmp_path)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1 and "unknown command 'fly'" in lines[0]
    assert ", ".join(COMMANDS) in lines[0]


def test_tune_round_trip_on_a_recorded_file(tmp_path, tiny_run):
    import json

    import numpy as np

    import esojax
    from esojax import recording

    run_dir, _ = tiny_run
    basic = esojax.simulate(
        "m1d",
        dict(b1=-12.0, b2=-20.0, b3=0.5, b4=0.5, b5=1.0, b6=0.5, b7=1.0),
        esojax.bandwidth(25.0, order=2),
        [-0.5, -0.5],
        sigma_n=0.01,
    )
    recording.write_csv(tmp_path / "rec.csv", basic.z_hat, period=0.01, sigma_n=0.01, x_test0=[-0.5, -0.5])
    proc = run_cli(
        "tune",
        f"experiment={tmp_path / 'rec.csv'}",
        "x0=[0.5,0.5]",
        "weights.IAE=1",
        "weights.IAC=2",
        "smooth=1.0",
        f"checkpoint={run_dir / 'estimator'}",
        f"out={tmp_path / 'r.json'}",
        f"plot={tmp_path / 'l.png'}",
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    result = json.loads((tmp_path / "r.json").read_text())
    assert len(result["lambdas"]) == 3 and all(-80 <= v <= -1 for v in result["lambdas"])
    assert result["x0"] == [0.5, 0.5] and result["sigma_n"] == 0.01 and result["smooth"] == 1.0
    estimator = esojax.load_estimator("m1d", run_dir / "estimator")
    direct = esojax.tune(
        estimator, basic.z_hat, [-0.5, -0.5], [0.5, 0.5], {"IAE": 1, "IAC": 2}, sigma_n=0.01, smooth=1.0
    )
    np.testing.assert_allclose(result["lambdas"], direct.lambdas)
    assert "λ = " in proc.stdout and (tmp_path / "l.png").stat().st_size > 5000


@pytest.mark.parametrize(
    "content, override, message",
    [
        (None, "", "does not exist"),
        ("t,z1,z2,z3\n0,1,2,3\n", "", "expected 1000 samples"),
        ("garbage\x00\x01", "", "header must name"),
    ],
)
def test_tune_bad_file_is_one_line_and_writes_nothing(tmp_path, content, override, message):
    path = tmp_path / "rec.csv"
    if content is not None:
        path.write_text(content)
    args = [
        "tune",
        f"experiment={path}",
        "sigma_n=0.01",
        "x_test0=[0,0]",
        "x0=[0,0]",
        f"out={tmp_path / 'r.json'}",
        f"plot={tmp_path / 'l.png'}",
    ]
    proc = run_cli(*args, cwd=tmp_path)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in proc.stderr
    assert not (tmp_path / "r.json").exists() and not (tmp_path / "l.png").exists()


def test_tune_missing_metadata(tmp_path):
    import numpy as np

    from esojax import recording

    recording.write_csv(tmp_path / "rec.csv", np.zeros((1000, 3)), period=0.01)
    proc = run_cli("tune", f"experiment={tmp_path / 'rec.csv'}", cwd=tmp_path)
    assert proc.returncode == 2 and "sigma_n is neither in" in proc.stderr


def test_demo_runs_with_a_given_estimator(tmp_path, tiny_run):
    run_dir, _ = tiny_run
    proc = run_cli(
        "demo", f"checkpoint={run_dir / 'estimator'}", f"plot={tmp_path / 'demo.png'}", cwd=tmp_path
    )
    assert proc.returncode == 0, proc.stderr
    for row in ("NN-tuned", "ideal", "best bandwidth", "ω0 = 25"):
        assert row in proc.stdout
    assert "   0.00%" in proc.stdout  # the ideal row
    assert (tmp_path / "demo.png").stat().st_size > 10_000


def test_a_user_family_by_import_path_through_every_sub_command(tmp_path):
    """plant=module:attribute, no config file: simulate, generate, train, evaluate, tune."""
    import json

    import numpy as np

    import esojax
    from esojax import recording

    plant = "plant=benchmarks.plants.pendulum:PENDULUM_SHORT"
    proc = run_cli("simulate", plant, "plot=null", "params.c1=7.5", cwd=tmp_path)
    assert proc.returncode == 0 and "IAE = " in proc.stdout, proc.stderr
    for split, n in (("train", 128), ("validation", 64), ("test", 64)):
        proc = run_cli(
            "generate",
            plant,
            f"split={split}",
            f"n={n}",
            "group=2",
            "shard_size=64",
            "out=data",
            "progress=false",
            cwd=tmp_path,
        )
        assert proc.returncode == 0, proc.stderr
    proc = run_cli(
        "train",
        plant,
        "data=data",
        "model=tiny",
        "epochs=2",
        "batch_size=32",
        "lr=3e-3",
        "loss=log_mse",
        "rank_weight=1",
        "calibration_systems=20",
        "out=run",
        "progress=false",
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    # progress=false hides the bars, not the epoch summaries.
    assert "epoch 1/2: train" in proc.stderr and "batch/s" not in proc.stderr
    proc = run_cli("evaluate", plant, "data=data", "estimator=run/estimator", "out=eval", cwd=tmp_path)
    assert proc.returncode == 0 and "| mean |" in proc.stdout, proc.stderr
    params = {"c1": 3, "c2": 0.5, "c3": 5, "c4": 1, "c5": 0.5}
    z = esojax.simulate(
        "benchmarks.plants.pendulum:PENDULUM_SHORT",
        params,
        esojax.bandwidth(25.0, order=2),
        [0.2, 0.0],
        sigma_n=0.002,
        seed=1,
    ).z_hat
    recording.write_csv(
        tmp_path / "rec.csv", z, period=0.01, sigma_n=0.002, x_test0=[0.2, 0.0], x0=[0.1, 0.0]
    )
    proc = run_cli(
        "tune",
        plant,
        "estimator=run/estimator",
        "experiment=rec.csv",
        "weights.IAE=1",
        "plot=null",
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    assert "90 % interval of J: [" in proc.stdout
    result = json.loads((tmp_path / "tune_result.json").read_text())
    assert result["plant"] == "pendulum_short" and np.all(np.asarray(result["lambdas"]) < 0)
    # The estimator train wrote carries its calibration: the intervals and familiarity are recorded.
    low, high = result["J_interval"]
    assert result["level"] == 0.9 and low <= result["J"] <= high
    assert set(result["interval"]) == set(esojax.CRITERIA)
    assert isinstance(result["familiar"], bool) and result["novelty"] >= 0 and result["novelty_threshold"] > 0


def test_a_user_yaml_naming_a_missing_module_is_one_line(tmp_path):
    proc = run_cli(
        "generate",
        "plant=missing_module",
        f"hydra.searchpath=[file://{REPO / 'tests/conf'}]",
        "split=train",
        "n=8",
        "out=data",
        cwd=tmp_path,
    )
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1
    assert "No module named 'no_such_module_anywhere'" in lines[0]
    assert not (tmp_path / "data").exists()


@pytest.mark.parametrize(
    "plant, message",
    [
        ("tests.plants.broken:NAN_F", "plant 'nan_f': f returned nan at params"),
        ("tests.plants.broken:WRONG_SHAPE", "f must return one scalar per loop, it returned shape (2,)"),
    ],
)
def test_a_wrong_plant_file_is_one_line_and_nothing_is_written(tmp_path, plant, message):
    proc = run_cli("generate", f"plant={plant}", "split=train", "n=8", "out=data", cwd=tmp_path)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1 and message in lines[0], proc.stderr
    assert not (tmp_path / "data").exists()


def test_a_reader_that_stops_early_is_not_an_error(tmp_path):
    # `esojax simulate ... | head -1`: the pipe closes before esojax writes.
    import subprocess

    env = user_env()
    proc = subprocess.Popen(
        [*esojax_command(), "simulate", "plant=m1d", "plot=null"],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=300) == 0, err
    assert "Broken pipe" not in err and "BrokenPipeError" not in err


@pytest.mark.parametrize("args", [["tune", "--help"], ["--help"], ["simulate", "--cfg", "job"]])
def test_every_answer_survives_a_reader_that_stops_early(tmp_path, args):
    # `esojax tune --help | head -2`: the reader closes the pipe before esojax flushes.
    proc = subprocess.Popen(
        [*esojax_command(), *args],
        cwd=tmp_path,
        env=user_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=300) == 0 and err == "", err


def test_a_plant_file_that_fails_to_import_is_one_line_in_esojaxs_words(tmp_path):
    (tmp_path / "my_bad.py").write_text("import math\n\nPLANT = (\n")
    proc = run_cli("tune", "plant=my_bad:PLANT", "experiment=rec.csv", cwd=tmp_path, tests_importable=False)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1, proc.stderr
    assert lines[0].startswith(
        "esojax tune: error: plant 'my_bad:PLANT' cannot be imported: SyntaxError in my_bad.py"
    )
    assert "recording" not in proc.stderr and "overrides" not in proc.stderr


def test_train_into_a_run_of_another_family_is_one_line_and_changes_nothing(tmp_path, tiny_run):
    import shutil

    from benchmarks.plants.pendulum import PENDULUM_SHORT
    from esojax import data

    for split in ("train", "validation"):
        data.generate(PENDULUM_SHORT, split, 32, 0, tmp_path / "data", shard_size=32, progress=False)
    shutil.copytree(tiny_run[0], tmp_path / "run")
    before = _snapshot(tmp_path / "run")
    proc = run_cli(
        "train",
        "plant=benchmarks.plants.pendulum:PENDULUM_SHORT",
        "data=data",
        "out=run",
        "model=tiny",
        "batch_size=32",
        "lr=3e-3",
        "epochs=4",
        cwd=tmp_path,
    )
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1, proc.stderr  # no Orbax tracebacks at exit
    assert "holds a run made with plant='m1d'" in lines[0] and "use another out" in lines[0]
    assert _snapshot(tmp_path / "run") == before, "the run's files were touched"


def _snapshot(folder):
    """Every file under ``folder``: its bytes and modification time."""
    return {
        p.relative_to(folder): (p.read_bytes(), p.stat().st_mtime_ns)
        for p in folder.rglob("*")
        if p.is_file()
    }


def test_help_names_what_is_installed_and_claims_no_fixed_design(capsys):
    from esojax import cli

    shipped = sorted(p.parent.name for p in (REPO / "esojax" / "pretrained").glob("*/estimator.json"))
    with pytest.raises(SystemExit):
        cli.main(["fit", "--help"])
    assert f"({', '.join(shipped)})" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        cli.main(["tune", "--help"])
    out = capsys.readouterr().out
    assert "ω0 = 25" not in out and "state [x1, x2]" not in out
    for command in cli.COMMANDS:  # each summary one whole sentence, as esojax --help lists it
        assert cli._summary(command).endswith("."), command


def test_version_prints_the_installed_version(capsys):
    from importlib import metadata

    from esojax import cli

    with pytest.raises(SystemExit):
        cli.main(["--version"])
    assert capsys.readouterr().out.strip() == f"esojax {metadata.version('esojax')}"


def test_help_lists_every_command_with_an_example(capsys):
    from esojax import cli

    with pytest.raises(SystemExit) as info:
        cli.main(["--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    for command in cli.COMMANDS:
        assert f"  {command} " in out and cli.EXAMPLES[command][0] in out


@pytest.mark.parametrize(
    "command", ["tune", "train", "generate", "fit", "simulate", "evaluate", "demo", "experiment"]
)
def test_command_help_is_in_the_projects_words(command, capsys):
    from esojax import cli

    with pytest.raises(SystemExit) as info:
        cli.main([command, "--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith(f"esojax {command}: ") and "examples:" in out
    assert all(example in out for example in cli.EXAMPLES[command])
    if command == "tune":  # the key users type, its meaning, and the choices of a group
        assert "experiment     ???" in out and "a CSV or NPZ" in out and "recording" not in out
        assert "m1d | m1d_limited | motor_speed | ns" in out and "plant=module:ATTRIBUTE" in out
    if command == "train":  # the options of TrainConfig and of the shared distributed block too
        assert "log_mse" in out and "model          lean | paper | tiny" in out
        assert "max_seconds    null" in out and "lr             0.001 " in out and "coordinator" in out
        assert "seed           0 " in out and "rank_weight    0.0 " in out  # not "false"
    if command == "fit":
        assert "num_processes" in out and "minutes" in out


def test_a_first_order_family_through_simulate_and_tune(tmp_path, first_order_run):
    """plant=module:attribute of order 1: two eigenvalues, a scalar x0, recordings of z1, z2
    (generate, train, evaluate and fit of order 1 run in tests/test_data.py, conftest and test_fit)."""
    import json

    import numpy as np

    import esojax
    from esojax import recording

    plant = "plant=benchmarks.plants.heater:HEATER"
    estimator = f"estimator={first_order_run[0] / 'run' / 'estimator'}"
    proc = run_cli("simulate", plant, "plot=loop.png", "x0=0.5", cwd=tmp_path)  # the basic observer
    assert proc.returncode == 0 and "λ = [-25.0, -25.0]" in proc.stdout, proc.stderr
    assert "IAE = " in proc.stdout and (tmp_path / "loop.png").exists()
    params = {"c1": 1.0, "c2": 0.2, "c3": 4.0, "c4": 1.0, "c5": 1.0}
    z = esojax.simulate(
        "benchmarks.plants.heater:HEATER",
        params,
        esojax.bandwidth(25.0, order=1),
        [0.4],
        sigma_n=0.002,
        seed=1,
    ).z_hat
    recording.write_csv(tmp_path / "rec.csv", z, period=0.01, sigma_n=0.002, x_test0=[0.4], x0=[0.3])
    proc = run_cli(
        "tune",
        plant,
        estimator,
        "experiment=rec.csv",
        "weights.IAE=1",
        "weights.IAC=1",
        "plot=landscape.png",
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    result = json.loads((tmp_path / "tune_result.json").read_text())
    assert len(result["lambdas"]) == len(result["gains"]) == 2 and np.all(np.asarray(result["lambdas"]) < 0)
    assert (tmp_path / "landscape.png").stat().st_size > 5_000
    # An NPZ whose first-order states are plain numbers, as the command line allows.
    np.savez(tmp_path / "rec.npz", z_hat=z, sigma_n=0.002, x_test0=0.4, x0=0.3)
    proc = run_cli(
        "tune",
        plant,
        estimator,
        "experiment=rec.npz",
        "weights.IAE=1",
        "weights.IAC=1",
        "plot=null",
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    again = json.loads((tmp_path / "tune_result.json").read_text())
    assert again["x_test0"] == [0.4] and again["x0"] == [0.3] and again["lambdas"] == result["lambdas"]


def test_demo_of_the_shipped_first_order_family(tmp_path):
    proc = run_cli("demo", "plant=motor_speed", "plot=demo.png", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "over 210 distinct candidates" in proc.stdout and "ω0 = 50" in proc.stdout
    names = ("NN-tuned", "ideal", "best bandwidth")
    rows = [line for line in proc.stdout.splitlines() if line.startswith(names)]
    assert len(rows) == 3 and all(float(row.rsplit(maxsplit=1)[1].rstrip("%")) < 5.0 for row in rows)
    assert (tmp_path / "demo.png").stat().st_size > 10_000


@pytest.mark.parametrize("args", [["--help"], ["tune", "--help"], ["--version"], []])
def test_help_and_version_answer_without_loading_jax(args, tmp_path):
    script = (
        "import sys; from esojax import cli\n"
        f"try:\n    cli.main({args!r})\nexcept SystemExit:\n    pass\n"
        "heavy = ('jax', 'hydra', 'flax')\n"
        "print('loaded:', sorted(m for m in heavy if m in sys.modules), file=sys.stderr)"
    )
    proc = subprocess.run(
        [sys.executable, "-c", script],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env=user_env(tests_importable=False),
    )
    assert "loaded: []" in proc.stderr, proc.stderr
    assert run_cli(*args, cwd=tmp_path).returncode == (2 if not args else 0)


def test_a_plant_file_beside_the_shell_imports_without_pythonpath(tmp_path):
    """The README's own-plant route through the installed script: my_pendulum.py in the working
    directory, plant=my_pendulum:PENDULUM_SHORT, nothing on PYTHONPATH."""
    (tmp_path / "my_pendulum.py").write_text((REPO / "benchmarks/plants/pendulum.py").read_text())
    proc = run_cli(
        "simulate", "plant=my_pendulum:PENDULUM_SHORT", "plot=null", cwd=tmp_path, tests_importable=False
    )
    assert proc.returncode == 0 and "IAE = " in proc.stdout, proc.stderr


def test_a_log_of_generate_holds_its_summary_once_and_no_bar(tmp_path):
    """stderr not a terminal (a log file, a pipe): no progress bar redrawn into it."""
    proc = run_cli("generate", "split=test", "n=64", "shard_size=64", "out=d", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "100%" not in proc.stderr and "sample/s" not in proc.stderr
    assert proc.stdout.count("m1d test: 64 samples in d/test") == 1


def test_tune_numbers_its_default_outputs_instead_of_replacing_them_and_writes_the_suffixs_format(tmp_path):
    from esojax import recording

    params = dict(b1=-12.0, b2=-20.0, b3=0.5, b4=0.5, b5=1.0, b6=0.5, b7=1.0)
    basic = esojax.simulate("m1d", params, esojax.bandwidth(25.0, order=2), [-0.5, -0.5], sigma_n=0.01)
    recording.write_csv(
        tmp_path / "rec.csv", basic.z_hat, period=0.01, sigma_n=0.01, x_test0=[-0.5, -0.5], x0=[0.5, 0.5]
    )
    (tmp_path / "tune_landscape.png").write_bytes(b"an earlier run's figure")
    first = run_cli("tune", "experiment=rec.csv", cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    # The landscape's name is taken, so both defaults move on together.
    assert "written: tune_result_2.json; tune_landscape_2.png" in first.stdout
    assert (tmp_path / "tune_landscape.png").read_bytes() == b"an earlier run's figure"
    assert not (tmp_path / "tune_result.json").exists()
    second = run_cli("tune", "experiment=rec.csv", "plot=land.pdf", "out=null", cwd=tmp_path)
    assert second.returncode == 0, second.stderr
    assert "written: land.pdf" in second.stdout
    assert (tmp_path / "land.pdf").read_bytes().startswith(b"%PDF")
    assert not (tmp_path / "tune_result_3.json").exists()


def test_demo_says_whether_the_recording_is_familiar(tmp_path):
    proc = run_cli("demo", "case=m1d_ood", "plot=null", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "familiarity: UNFAMILIAR" in proc.stdout
    # The out-of-range noise is named in the one warning line.
    warning = [line for line in proc.stderr.splitlines() if "warning" in line]
    assert len(warning) == 1 and "sigma_n = 0.03 above the training range's top 0.02" in warning[0]
