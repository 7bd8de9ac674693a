"""Ctrl-C in a long command, as a user presses it: one line saying what was kept, exit code 130,
no traceback, and the same command resumes (issue #47, item 2)."""

import json
import signal
import subprocess
import time

import pytest

from esojax import data
from tests.script import esojax_command, user_env


def interrupt_when(command: list[str], ready, cwd, timeout: float = 180) -> subprocess.CompletedProcess:
    """Run ``command``, send SIGINT once ``ready()`` is true (a file the run writes, not a sleep),
    and return the finished process with its output."""
    proc = subprocess.Popen(
        command, cwd=cwd, env=user_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    deadline = time.monotonic() + timeout
    try:
        while not ready() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        assert proc.poll() is None, "the command ended before it could be interrupted: " + proc.stderr.read()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    return subprocess.CompletedProcess(command, proc.returncode, out, err)


def one_line(proc) -> str:
    """The interrupt's line: the last on stderr, after the epoch lines a run prints anyway."""
    *before, last = proc.stderr.strip().splitlines()
    assert proc.returncode == 130 and all(x.startswith("epoch ") for x in before), proc.stderr
    assert "Traceback" not in proc.stderr and "KeyboardInterrupt" not in proc.stderr
    return last


@pytest.fixture(scope="module")
def short_dataset(tmp_path_factory):
    """256 train and 64 validation samples of M1D at a tenth of the horizon (fast epochs)."""
    out = tmp_path_factory.mktemp("short")
    for split, n in (("train", 256), ("validation", 64)):
        data.generate("m1d", split, n, 0, out, n_steps=1000, shard_size=128, progress=False)
    return out


def test_ctrl_c_in_train_is_one_line_and_the_same_command_resumes(short_dataset, tmp_path):
    run = tmp_path / "run"
    command = [
        *esojax_command(),
        "train",
        "model=tiny",
        f"data={short_dataset}",
        "epochs=400",  # far more than run before the signal
        "batch_size=32",
        "calibration_systems=0",
        f"out={run}",
    ]
    metrics = run / "metrics.jsonl"
    proc = interrupt_when(
        command, lambda: metrics.exists() and len(metrics.read_text().splitlines()) >= 2, tmp_path
    )
    line = one_line(proc)
    latest = max(int(p.name) for p in (run / "latest").iterdir() if p.name.isdigit())
    assert line.startswith("esojax train: interrupted ") and " of 400; " in line
    assert line.endswith(f"checkpoints kept in {run} (latest: epoch {latest + 1}); the same command resumes")
    assert not (run / "estimator").exists()
    assert not list(run.rglob("*.tmp")) and not list(
        run.rglob("*orbax-checkpoint-tmp*")
    )  # nothing half-written
    # Every kept checkpoint is whole: the rerun resumes after the latest one, repeating nothing.
    done = len(metrics.read_text().splitlines())
    resumed = subprocess.run(
        [*command[:-4], "epochs=" + str(done + 1), *command[-3:]],
        cwd=tmp_path,
        env=user_env(),
        capture_output=True,
        text=True,
    )
    assert resumed.returncode == 0, resumed.stderr
    assert "warning" not in resumed.stderr and resumed.stderr.splitlines()[0].startswith(
        f"epoch {latest + 2}/"
    )
    epochs = [json.loads(x)["epoch"] for x in metrics.read_text().splitlines()]
    assert epochs == list(range(done + 1))


def test_ctrl_c_in_generate_is_one_line_and_the_same_command_finishes_the_split(tmp_path):
    out = tmp_path / "data"
    command = [
        *esojax_command(),
        "generate",
        "plant=m1d",
        "split=train",
        "n=1024",
        "shard_size=64",
        "n_steps=1000",
        f"out={out}",
    ]
    shards = out / "train" / "shards"
    proc = interrupt_when(command, lambda: shards.exists() and any(shards.glob("0*.json")), tmp_path)
    line = one_line(proc)
    kept = len([p for p in shards.glob("0*.json")])
    assert line.startswith("esojax generate: interrupted generating split 'train' (shard ")
    assert line.endswith(f"{kept} of its 16 shards are done and kept in {shards}; the same command resumes")
    assert not list(out.rglob("*.tmp")) and not (out / "train" / "manifest.json").exists()
    finished = subprocess.run(command, cwd=tmp_path, env=user_env(), capture_output=True, text=True)
    assert finished.returncode == 0, finished.stderr
    assert data.manifest(out, "train")["count"] == 1024
