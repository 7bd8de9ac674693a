"""Every sub-command on missing, empty, truncated or garbage inputs and out-of-range overrides:
one line on stderr, exit status 2, no traceback, nothing left behind.

Run in-process (``cli.main``) rather than as subprocesses: one JAX import serves all cases.
"""

import json
import shutil
import sys
import warnings
import zipfile
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest
from absl import logging as absl_logging

import esojax
from esojax import cli, recording


@pytest.fixture
def workdir(tmp_path, monkeypatch, tiny_dataset, tiny_run):
    """A working directory holding good inputs and bad ones; the CLI runs inside it."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("HYDRA_FULL_ERROR", "1")  # main() sets it; restored after the test
    # Hydra's logging set-up closes every handler; absl's (orbax imports absl) then closes its
    # stream unless that is the current sys.stderr, which inside pytest's capture it is not.
    monkeypatch.setattr(absl_logging.get_absl_handler().python_handler, "stream", sys.__stderr__)
    (tmp_path / "empty").mkdir()
    (tmp_path / "garbage" / "train").mkdir(parents=True)
    (tmp_path / "garbage" / "train" / "manifest.json").write_text("{not json")
    (tmp_path / "garbage" / "test").mkdir()
    (tmp_path / "garbage" / "test" / "manifest.json").write_bytes(b"\x00\xff" * 50)
    shutil.copytree(tiny_dataset, tmp_path / "good")
    shutil.copytree(tiny_dataset, tmp_path / "truncated")
    for split in ("train", "test"):
        npy = tmp_path / "truncated" / split / "z_hat_test.npy"
        npy.write_bytes(npy.read_bytes()[:4096])
    shutil.copytree(tiny_run[0] / "estimator", tmp_path / "broken_estimator")
    blob = tmp_path / "broken_estimator" / "params.msgpack"
    blob.write_bytes(blob.read_bytes()[:100])
    # Records of an older esojax, without a format: an estimator's, a run's and a split's (read first).
    for old, record in [
        ("old_estimator", tiny_run[0] / "estimator" / "estimator.json"),
        ("old_run", tiny_run[0] / "run.json"),
        ("old_data/test", tiny_dataset / "test" / "manifest.json"),
    ]:
        meta = json.loads(record.read_text())
        meta.get("config", meta).pop("format")
        (tmp_path / old).mkdir(parents=True)
        (tmp_path / old / record.name).write_text(json.dumps(meta))
    (tmp_path / "garbage_estimator").mkdir()
    (tmp_path / "garbage_estimator" / "estimator.json").write_text("[1, 2")
    (tmp_path / "garbage_estimator" / "params.msgpack").write_bytes(b"x")
    # Plant files that fail as Python runs them. esojax puts the working directory on the path, as
    # the console script finds it; restored, so that no later test imports from this one's.
    monkeypatch.setattr(sys, "path", list(sys.path))
    (tmp_path / "plant_syntax.py").write_text("import math\n\ndef f(:\n    pass\n")
    (tmp_path / "plant_raises.py").write_text(
        "def rig():\n    raise RuntimeError('no rig attached')\n\n\nrig()\n"
    )
    # Recordings naming a column twice.
    (tmp_path / "repeated.csv").write_text("t,z1,z2,z3,z1\n0,0.1,0.2,0.3,0.1\n")
    with zipfile.ZipFile(tmp_path / "repeated.npz", "w") as archive, warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # zipfile's "Duplicate name": the point here
        for _ in range(2):
            with archive.open("z_hat.npy", "w") as f:
                np.save(f, np.zeros((1000, 3)))
    # A loop's basic experiment at k = 8 (docs/method.md §7.1: 1000 samples every 1/(25 k)), and two off it.
    for name, rows, period in (
        ("loop.csv", 1000, 0.005),
        ("short.csv", 999, 0.005),
        ("fast.csv", 1000, 0.003),
    ):
        recording.write_csv(
            tmp_path / name, np.zeros((rows, 3)), period=period, sigma_n=0.0, x_test0=[0, 0], x0=[0, 0]
        )
    # The reference M1D system's basic experiment, a recording tune takes as it is.
    params = dict(b1=-12.0, b2=-20.0, b3=0.5, b4=0.5, b5=1.0, b6=0.5, b7=1.0)
    basic = esojax.simulate("m1d", params, esojax.bandwidth(25.0, order=2), [-0.5, -0.5], sigma_n=0.01)
    recording.write_csv(
        tmp_path / "ref.csv", basic.z_hat, period=0.01, sigma_n=0.01, x_test0=[-0.5, -0.5], x0=[0.5, 0.5]
    )
    (tmp_path / "committed" / "disturbance").mkdir(parents=True)
    (tmp_path / "committed" / "disturbance" / "README.md").write_text("# committed results\n")
    return tmp_path


def _run_expecting_error(workdir, capfd, *argv):
    before = sorted(p.relative_to(workdir) for p in workdir.rglob("*"))
    with pytest.raises(SystemExit) as exit_info:
        cli.main(list(argv))
    captured = capfd.readouterr()
    err = captured.err
    assert exit_info.value.code == 2, err
    assert not captured.out, captured.out  # nothing said as if the work had begun
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"esojax {argv[0]}: error: "), err
    assert "Traceback" not in err
    assert sorted(p.relative_to(workdir) for p in workdir.rglob("*")) == before, "output left behind"
    return lines[0]


TRAIN = ["train", "model=tiny", "out=run"]
#: A loop without a model, tuned by a canonical-design estimator (the shipped m1d one stands in).
LOOP = [
    "tune",
    "plant=universal",
    "order=2",
    "g_hat=40",
    f"estimator={Path(esojax.__file__).parent / 'pretrained' / 'm1d'}",
]
CASES = {
    "train, data unset": (TRAIN, "data"),
    "train, missing data": ([*TRAIN, "data=nope"], "no dataset split 'train'"),
    "train, empty data dir": ([*TRAIN, "data=empty"], "no dataset split 'train'"),
    "train, missing validation data": (
        [*TRAIN, "data=good", "validation=nope"],
        "no dataset split 'validation' at nope",
    ),
    "train, garbage manifest": ([*TRAIN, "data=garbage"], "not a valid esojax manifest"),
    "train, truncated array": ([*TRAIN, "data=truncated"], "missing or truncated"),
    "train, epochs 0": ([*TRAIN, "data=truncated", "epochs=0"], "epochs must be >= 1"),
    "train, lr negative": ([*TRAIN, "data=truncated", "lr=-1"], "lr must be a positive number"),
    "train, batch size text": ([*TRAIN, "data=truncated", "batch_size=abc"], "batch_size must be an integer"),
    "train, unknown loss": ([*TRAIN, "data=truncated", "loss=hinge"], "loss must be one of"),
    "train, missing init": ([*TRAIN, "data=good", "init=nope"], "estimator.json is missing"),
    "train, truncated init": ([*TRAIN, "data=good", "init=broken_estimator"], "corrupt or truncated"),
    "train, init of another model": (
        [*TRAIN, "data=good", "init=pretrained"],
        "init=pretrained holds the model",
    ),
    "train, unknown model": (
        [*TRAIN, "data=truncated", "model=huge"],
        "unknown model 'huge'; choices: lean | paper | tiny",
    ),
    "train, unknown plant": (
        [*TRAIN, "data=truncated", "plant=cartpole"],
        "unknown plant 'cartpole'; choices: m1d | m1d_limited | motor_speed | ns | universal | universal1 | "
        "universal2, or plant=module:ATTRIBUTE",
    ),
    "simulate, case null": (
        ["simulate", "plant=universal2", "case=null", "plot=x.png"],
        "case must name one of: m1d_bandwidth | ",
    ),
    "simulate, the model-free loop": (
        ["simulate", "plant=universal", "plot=x.png"],
        "plant=universal is a loop without a model, for esojax tune",
    ),
    "evaluate, data unset": (["evaluate", "out=ev"], "data"),
    "evaluate, missing data": (["evaluate", "data=nope", "out=ev"], "no dataset split 'test'"),
    "evaluate, garbage manifest": (["evaluate", "data=garbage", "out=ev"], "not a valid esojax manifest"),
    "evaluate, truncated array": (["evaluate", "data=truncated", "out=ev"], "missing or truncated"),
    "evaluate, missing estimator": (
        ["evaluate", "data=truncated", "checkpoint=nope", "out=ev"],
        "estimator.json is missing",
    ),
    "evaluate, empty estimator dir": (
        ["evaluate", "data=truncated", "checkpoint=empty", "out=ev"],
        "estimator.json is missing",
    ),
    "evaluate, truncated weights": (
        ["evaluate", "data=truncated", "checkpoint=broken_estimator", "out=ev"],
        "corrupt or truncated",
    ),
    "evaluate, garbage estimator": (
        ["evaluate", "data=truncated", "checkpoint=garbage_estimator", "out=ev"],
        "not valid JSON",
    ),
    "evaluate, estimator of an older format": (
        ["evaluate", "data=good", "estimator=old_estimator", "out=ev"],
        "old_estimator/estimator.json is an estimator record of format 0 (none recorded); this esojax reads "
        "format 1 only: use the esojax that wrote it, or train it again with this one",
    ),
    "evaluate, data of an older format": (
        ["evaluate", "data=old_data", "out=ev"],
        "old_data/test/manifest.json is a dataset split of format 0 (none recorded); this esojax reads",
    ),
    "train, run of an older format": (
        ["train", "model=tiny", "data=good", "out=old_run", "lr=3e-3", "batch_size=32"],
        "old_run/run.json is a run record of format 0 (none recorded); this esojax reads format 1 only: "
        "use another out",
    ),
    "evaluate, max_test 0": (["evaluate", "data=truncated", "max_test=0", "out=ev"], "max_test must be >= 1"),
    "experiment, unknown": (
        ["experiment", "nosuch", "out_root=ex"],
        "unknown experiment 'nosuch'; choices: ",
    ),
    "experiment, missing estimator": (
        ["experiment", "tuning_table", "experiment.checkpoint=nope", "out_root=ex"],
        "estimator.json is missing",
    ),
    "experiment, seed text": (
        ["experiment", "tuning_table", "experiment.seed=x", "out_root=ex"],
        "seed must be an integer",
    ),
    "experiment, malformed override": (
        ["experiment", "tuning_table", "experiment.seed=[1", "out_root=ex"],
        "malformed override",
    ),
    "simulate, unknown key": (
        ["simulate", "nokey=3", "plot=null"],
        "unknown option 'nokey'; esojax simulate takes: lambdas, seed, k, plot",
    ),
    "tune, unknown criterion": (
        ["tune", "experiment=rec.csv", "weights.FOO=1"],
        "weights: unknown criterion 'FOO'; known: IAE, IAC, IACD, IADEE",
    ),
    "simulate, a batch of λ": (
        ["simulate", "lambdas=[[-25,-25,-25],[-30,-30,-30]]", "plot=null"],
        "lambdas must be one triple",
    ),
    "simulate, unstable λ": (["simulate", "lambdas=[1,-2,-3]", "plot=null"], "must all be < 0"),
    "evaluate, another plant's data": (
        ["evaluate", "plant=ns", "data=good", "out=ev"],
        "data at good is not for plant 'ns'",
    ),
    "fit, zero budget": (["fit", "out=f", "minutes=0"], "minutes must be a positive number"),
    "generate, zero chunk": (
        ["generate", "split=test", "n=64", "out=g", "chunk_size=0"],
        "chunk_size must be a positive integer",
    ),
    "generate, reversed shard range": (
        ["generate", "split=test", "n=64", "shard_size=16", "out=g", "shard_range=[5,2]"],
        r"0 <= first < stop <= 4",
    ),
    # Every typed override is parsed strictly, naming the key and what it accepts.
    "tune, weight text": (["tune", "experiment=rec.csv", "weights.IAE=abc"], "weights.IAE must be a number"),
    "tune, negative weight": (["tune", "experiment=rec.csv", "weights.IAC=-1"], "weights.IAC must be >= 0"),
    "tune, constraint text": (
        ["tune", "experiment=rec.csv", "constraints.IAC=lots"],
        "constraints.IAC must be a number",
    ),
    "tune, sigma_n text": (["tune", "experiment=rec.csv", "sigma_n=abc"], "sigma_n must be a number"),
    "tune, refine yes": (
        ["tune", "experiment=rec.csv", "refine=yes"],
        "refine must be true or false (or 1 or 0), got 'yes'",
    ),
    "tune, refine 2": (["tune", "experiment=rec.csv", "refine=2"], "refine must be true or false"),
    "demo, weight text": (["demo", "weights.IAE=x", "plot=null"], "weights.IAE must be a number"),
    "simulate, sigma_n text": (["simulate", "sigma_n=abc", "plot=null"], "sigma_n must be a number"),
    "simulate, seed float": (["simulate", "seed=1.5", "plot=null"], "seed must be an integer"),
    "generate, shard range text": (
        ["generate", "split=test", "n=64", "out=g", "shard_range=abc"],
        "shard_range must be two shard indices",
    ),
    "generate, shard range floats": (
        ["generate", "split=test", "n=64", "out=g", "shard_range=[0.5,2]"],
        "shard_range.0 must be an integer",
    ),
    "generate, progress maybe": (
        ["generate", "split=test", "n=64", "out=g", "progress=maybe"],
        "progress must be true or false",
    ),
    "train, epochs text": ([*TRAIN, "data=good", "epochs=abc"], "epochs must be an integer, got 'abc'"),
    "train, budget text": ([*TRAIN, "data=good", "max_seconds=soon"], "max_seconds must be a number"),
    "train, fill_budget maybe": (
        [*TRAIN, "data=good", "fill_budget=maybe"],
        "fill_budget must be true or false (or 1 or 0), got 'maybe'",
    ),
    "simulate, unwritable plot": (
        ["simulate", "plot=/proc/x.png"],
        "plot=/proc/x.png cannot be made: /proc is not writable",
    ),
    "train, patience 0": ([*TRAIN, "data=good", "patience=0"], "patience must be >= 1"),
    "train, progress off": ([*TRAIN, "data=good", "progress=off"], "progress must be true or false"),
    "tune, repeated column": (["tune", "experiment=repeated.csv"], "the header names 'z1' more than once"),
    "tune, repeated array": (["tune", "experiment=repeated.npz"], "more than one array named 'z_hat'"),
    "tune universal, k 0": ([*LOOP, "k=0", "experiment=loop.csv"], "plant=universal: k must be > 0, got 0"),
    "tune universal, x_scale -1": (
        [*LOOP, "k=8", "x_scale=-1", "experiment=loop.csv"],
        "plant=universal: x_scale must be > 0, got -1",
    ),
    "tune universal, g_hat 0": ([*LOOP, "k=8", "g_hat=0", "experiment=loop.csv"], "g_hat must be non-zero"),
    "tune universal, order 3": (
        [*LOOP, "k=8", "order=3", "experiment=loop.csv"],
        "order must be 1 or 2, got 3",
    ),
    "tune universal, k a word": ([*LOOP, "k=fast", "experiment=loop.csv"], "k must be a number, got 'fast'"),
    "tune universal, too short": ([*LOOP, "k=8", "experiment=short.csv"], "999"),
    "tune universal, another rate": ([*LOOP, "k=8", "experiment=fast.csv"], "sampled at"),
    "tune, a loop's k for a family": (["tune", "k=8", "experiment=loop.csv"], "for plant=universal only"),
    # Hydra's own flags, spelled in full and with their values checked.
    "tune, --experiment": (
        ["tune", "--experiment", "ref.csv"],
        "unknown flag '--experiment'; options are key=value: experiment=ref.csv",
    ),
    "tune, --cfg jobb": (["tune", "--cfg", "jobb"], "--cfg takes one of job, hydra, all, got 'jobb'"),
    "simulate, --cfg alone": (["simulate", "--cfg"], "--cfg needs a value: one of job, hydra, all"),
    "simulate, --resolve=1": (["simulate", "--resolve=1"], "--resolve takes no value"),
    # Every output checked before any is written: a refusal leaves the ones before it unwritten too.
    "tune, export a file": (
        ["tune", "experiment=ref.csv", "out=t.json", "plot=t.png", "export=ref.csv"],
        "export=ref.csv is a file, not a directory",
    ),
    "tune, export under a file": (
        ["tune", "experiment=ref.csv", "out=t.json", "plot=t.png", "export=ref.csv/rig"],
        "export=ref.csv/rig cannot be made: ref.csv is a file, not a directory",
    ),
    "tune, export_dt too long for the observer": (
        ["tune", "experiment=ref.csv", "out=t.json", "plot=t.png", "export=rig", "export_dt=10"],
        "dt = 10 is too long for this observer",
    ),
    "tune, plot of no format": (
        ["tune", "experiment=ref.csv", "out=t.json", "plot=land.pdfx"],
        "plot=land.pdfx: the suffix names the figure's format; use one of .png, .pdf, .svg",
    ),
    "tune, out a folder": (
        ["tune", "experiment=ref.csv", "out=empty"],
        "out=empty is a directory, not a file",
    ),
    "tune, out and plot one file": (
        ["tune", "experiment=ref.csv", "out=same.png", "plot=same.png"],
        "out and plot name the same file same.png",
    ),
    "tune, hydra.run.dir under a file": (
        ["tune", "experiment=ref.csv", "hydra.run.dir=ref.csv/run"],
        "cannot make Hydra's run folder ref.csv/run: Not a directory",
    ),
    "demo, plot of no format": (["demo", "plot=demo.gif"], "plot=demo.gif: the suffix names"),
    "experiment, over committed results": (
        ["experiment", "disturbance", "out_root=committed"],
        "committed/disturbance holds committed results (its README.md): give out_root=DIR",
    ),
    "train, plant=universal": (
        [*TRAIN, "plant=universal", "data=good"],
        "its families are universal1 and universal2",
    ),
}
# Every command that takes plant=, given a plant file that fails as Python runs it.
PLANT_COMMANDS = {
    "simulate": ["plot=null"],
    "generate": ["split=test", "n=8", "out=g"],
    "train": ["data=good", "model=tiny", "out=run"],
    "fit": ["out=f", "minutes=1"],
    "evaluate": ["data=good", "out=ev"],
    "tune": ["experiment=repeated.csv"],
    "demo": ["plot=null"],
}
PLANT_FILES = {
    "plant_syntax": "SyntaxError in plant_syntax.py line 3: invalid syntax",
    "plant_raises": "RuntimeError in plant_raises.py line 2: no rig attached",
}
for _command, _args in PLANT_COMMANDS.items():
    for _module, _message in PLANT_FILES.items():
        CASES[f"{_command}, {_module}"] = (
            [_command, f"plant={_module}:PLANT", *_args],
            f"plant '{_module}:PLANT' cannot be imported: {_message}",
        )


@pytest.mark.parametrize("case", list(CASES))
def test_bad_input_is_one_line_exit_2_and_leaves_nothing(workdir, capfd, case):
    argv, message = CASES[case]
    line = _run_expecting_error(workdir, capfd, *argv)
    assert message in line
    assert "recording=" not in line and "'recording'" not in line  # tune's internal name of experiment=


@pytest.mark.parametrize(
    "override, recorded",
    [("lr=1e-3", "lr=0.003"), ("batch_size=64", "batch_size=32"), ("loss=mae", "loss='mse'")],
)
def test_train_into_a_run_with_other_settings_is_refused_and_changes_nothing(
    workdir, capfd, tiny_run, override, recorded
):
    shutil.copytree(tiny_run[0], workdir / "run")
    before = {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in (workdir / "run").rglob("*") if p.is_file()}
    # tiny_run's settings, a longer run (epochs may change on resume), and one setting that may not.
    settings = ["lr=3e-3", "batch_size=32", "loss=mse", "schedule=constant", "epochs=5"]
    line = _run_expecting_error(workdir, capfd, *TRAIN, "data=good", *settings, override)
    assert f"holds a run made with {recorded}: resume it with those" in line
    after = {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in (workdir / "run").rglob("*") if p.is_file()}
    assert after == before


def _installed(distribution: str) -> bool:
    try:
        metadata.version(distribution)
    except metadata.PackageNotFoundError:
        return False
    return True


@pytest.mark.skipif(_installed("hydra-submitit-launcher"), reason="the Slurm launcher is installed")
@pytest.mark.parametrize("command, launcher", [("generate", "slurm"), ("train", "slurm_train")])
def test_a_slurm_launcher_without_its_plugin_says_what_to_install(workdir, capfd, command, launcher):
    line = _run_expecting_error(workdir, capfd, command, "-m", f"hydra/launcher={launcher}", "out=x")
    assert line.endswith(
        f"hydra/launcher={launcher} runs the jobs through Hydra's submitit launcher, "
        "which is not installed: pip install hydra-submitit-launcher"
    )


def test_demo_refuses_a_bad_estimator_before_its_first_step(workdir, capfd):
    # _run_expecting_error asserts an empty stdout: no "1. basic experiment" before the refusal.
    assert "estimator.json is missing" in _run_expecting_error(workdir, capfd, "demo", "estimator=nope")
