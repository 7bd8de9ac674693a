"""Data-parallel training without a cluster: two local CPU processes (gloo collectives over the
loopback) against one process with two devices and against one device."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from esojax import data, distributed
from tests.script import run_processes

REPO = Path(__file__).resolve().parents[1]
#: Odd batch of 14 groups: two devices hold 7 each; an epoch of 72 groups ends on a batch of 2
#: that validation pads (72 validation groups in batches of 512 -> one padded batch).
TRAIN = (
    "model=tiny",
    "batch_size=14",
    "lr=3e-3",
    "loss=log_mse",
    "schedule=constant",  # a run resumed with more epochs follows the same rates
    "rank_weight=1.0",
    "progress=false",
    "calibration_systems=0",
)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("distributed_data")
    for split, n in (("train", 72), ("validation", 38)):
        data.generate("m1d", split, n, 0, out, n_steps=1000, shard_size=72, group=4, progress=False)
    return out


def train(dataset, out, epochs, layout):
    """``esojax train`` as ``layout``: "1 device", "2 devices" or "2 processes" (one device each)."""
    args = [
        sys.executable,
        "-m",
        "esojax",
        "train",
        "plant=m1d",
        f"data={dataset}",
        f"out={out}",
        f"epochs={epochs}",
        *TRAIN,
    ]
    env = dict(os.environ, PYTHONPATH=str(REPO), JAX_NUM_CPU_DEVICES="2" if layout == "2 devices" else "1")
    env.pop("SLURM_NTASKS", None), env.pop("OMPI_COMM_WORLD_SIZE", None)
    if layout == "2 devices":  # on CPUs one device per process is the default; split anyway
        args.append("devices=all")
    if layout != "2 processes":
        run = subprocess.run(args, env=env, capture_output=True, text=True, timeout=300)
        assert run.returncode == 0, run.stderr
        return run
    results = run_processes(args, 2, env=env, timeout=300)
    for returncode, _, stderr in results:
        assert returncode == 0, stderr
    return results


def metrics(out):
    return [json.loads(x) for x in (out / "metrics.jsonl").read_text().splitlines()]


def losses(out):
    return np.array([[x["train_loss"], x["val_loss"], x["val_mape"]] for x in metrics(out)])


def test_the_same_losses_on_one_device_two_devices_and_two_processes(dataset, tmp_path):
    layouts = ("1 device", "2 devices", "2 processes")
    runs = {layout: tmp_path / layout.replace(" ", "_") for layout in layouts}
    for layout, out in runs.items():
        train(dataset, out, 2, layout)
    reference = losses(runs["1 device"])
    assert reference.shape == (2, 3) and reference[1, 0] < reference[0, 0]  # it learns
    for layout in ("2 devices", "2 processes"):
        np.testing.assert_allclose(losses(runs[layout]), reference, rtol=2e-4, err_msg=layout)
    for layout, (devices, processes) in {"2 devices": (2, 1), "2 processes": (2, 2)}.items():
        info = json.loads((runs[layout] / "run.json").read_text())["info"]
        assert (info["devices"], info["processes"]) == (devices, processes)
    # Process 0 alone wrote the run's files: one metrics line per epoch, one export.
    assert [x["epoch"] for x in metrics(runs["2 processes"])] == [0, 1]
    assert (runs["2 processes"] / "estimator" / "params.msgpack").is_file()


def test_a_run_resumes_under_another_device_count(dataset, tmp_path):
    reference = tmp_path / "reference"
    train(dataset, reference, 3, "1 device")
    out = tmp_path / "resumed"
    for epochs, layout in ((1, "2 processes"), (2, "1 device"), (3, "2 devices")):
        train(dataset, out, epochs, layout)
    assert [x["epoch"] for x in metrics(out)] == [0, 1, 2]
    np.testing.assert_allclose(losses(out), losses(reference), rtol=2e-4)


def test_initialize_is_explicit_or_under_a_cluster_manager(monkeypatch):
    monkeypatch.delenv("SLURM_NTASKS", raising=False)
    monkeypatch.delenv("OMPI_COMM_WORLD_SIZE", raising=False)
    assert not distributed.launched_by_cluster_manager()
    assert distributed.initialize("auto") is False  # a plain process stays one
    monkeypatch.setenv("SLURM_NTASKS", "4")
    assert distributed.launched_by_cluster_manager()
    assert distributed.initialize("false") is False  # never, even under Slurm
    with pytest.raises(ValueError, match="distributed must be one of"):
        distributed.initialize("sometimes")
    with pytest.raises(ValueError, match="go together"):
        distributed.initialize("true", coordinator="127.0.0.1:1234")
