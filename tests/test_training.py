import json

import numpy as np
import pytest

from esojax import data
from esojax.estimator import load_estimator
from esojax.training import TrainConfig, train


def test_training_lowers_the_loss(tiny_run):
    run_dir, estimator = tiny_run
    lines = [json.loads(x) for x in (run_dir / "metrics.jsonl").read_text().splitlines()]
    assert [x["epoch"] for x in lines] == [0, 1, 2]
    assert lines[-1]["train_loss"] < lines[0]["train_loss"]
    assert estimator.info["best_val_loss"] == min(x["val_loss"] for x in lines)
    assert (run_dir / "latest").is_dir() and (run_dir / "best").is_dir()


def test_resume_continues_the_same_run(tiny_dataset, tmp_path):
    cfg = dict(lr=3e-3, batch_size=32)
    straight = train("m1d", tiny_dataset, tmp_path / "a", "tiny", TrainConfig(epochs=3, **cfg),
                     progress=False)
    # An interrupted run: one epoch, stop, then the same command with the full budget.
    train("m1d", tiny_dataset, tmp_path / "b", "tiny", TrainConfig(epochs=1, **cfg), progress=False)
    resumed = train("m1d", tiny_dataset, tmp_path / "b", "tiny", TrainConfig(epochs=3, **cfg), progress=False)
    metrics = lambda d: [json.loads(x) for x in (d / "metrics.jsonl").read_text().splitlines()]  # noqa: E731
    a, b = metrics(tmp_path / "a"), metrics(tmp_path / "b")
    assert [x["epoch"] for x in b] == [0, 1, 2]
    np.testing.assert_allclose([x["train_loss"] for x in a], [x["train_loss"] for x in b], rtol=1e-6)
    np.testing.assert_allclose([x["val_loss"] for x in a], [x["val_loss"] for x in b], rtol=1e-6)
    d = data.load(tiny_dataset, "test")
    args = (d["z_hat_test"][0], d["lambdas"][:5], d["sigma_n"][0], d["x_test0"][0], d["x0"][0])
    pa, pb = straight.predict(*args), load_estimator("m1d", tmp_path / "b" / "estimator").predict(*args)
    for name in pa:
        np.testing.assert_allclose(pa[name], pb[name], rtol=1e-5)
    assert resumed.info["best_epoch"] == straight.info["best_epoch"]


@pytest.mark.slow
def test_sigkill_mid_training_then_rerun_continues_the_same_run(tiny_dataset, tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    repo = Path(__file__).resolve().parents[1]
    args = [sys.executable, "-m", "esojax", "train", "model=tiny", f"data={tiny_dataset}", "epochs=4",
            "lr=3e-3", "batch_size=32", "progress=false"]
    env = dict(os.environ, PYTHONPATH=str(repo))
    straight = tmp_path / "straight"
    subprocess.run([*args, f"out={straight}"], env=env, check=True, capture_output=True)
    killed = tmp_path / "killed"
    proc = subprocess.Popen([*args, f"out={killed}"], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline:
        path = killed / "metrics.jsonl"
        lines = path.read_text().splitlines() if path.exists() else []
        if len(lines) >= 2:
            break
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not (killed / "estimator").exists(), "the kill must land before the run finished"
    subprocess.run([*args, f"out={killed}"], env=env, check=True, capture_output=True)
    metrics = lambda d: [json.loads(x) for x in (d / "metrics.jsonl").read_text().splitlines()]  # noqa: E731
    a, b = metrics(straight), metrics(killed)
    assert [x["epoch"] for x in b] == [0, 1, 2, 3]
    np.testing.assert_allclose([x["val_loss"] for x in a], [x["val_loss"] for x in b], rtol=1e-6)
