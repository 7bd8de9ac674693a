"""Damaged checkpoints are detected, never silently used; a run resumes from the last good one."""

import gc
import json

import numpy as np
import pytest

from esojax.training import TrainConfig, export, train
from tests.script import esojax_command, user_env

#: A constant schedule: these runs resume with a larger epoch count, which a cosine one would follow.
CFG = dict(lr=3e-3, batch_size=32, calibration_systems=0, loss="mse", schedule="constant")


def _metrics(run_dir):
    return [json.loads(x) for x in (run_dir / "metrics.jsonl").read_text().splitlines()]


def _truncate_largest_file(step_dir):
    victim = max((p for p in step_dir.rglob("*") if p.is_file()), key=lambda p: p.stat().st_size)
    victim.write_bytes(victim.read_bytes()[: victim.stat().st_size // 2])
    return victim


def test_a_truncated_latest_checkpoint_is_skipped_and_its_epoch_rerun(tiny_dataset, tmp_path):
    run = tmp_path / "damaged"
    train("m1d", tiny_dataset, run, model="tiny", config=TrainConfig(epochs=2, **CFG), progress=False)
    _truncate_largest_file(run / "latest" / "1")
    with pytest.warns(UserWarning, match="truncated or corrupt"):
        train("m1d", tiny_dataset, run, model="tiny", config=TrainConfig(epochs=3, **CFG), progress=False)
    config = TrainConfig(epochs=3, **CFG)
    train("m1d", tiny_dataset, tmp_path / "straight", model="tiny", config=config, progress=False)
    straight, resumed = _metrics(tmp_path / "straight"), _metrics(run)  # the same config, straight
    assert [x["epoch"] for x in resumed] == [0, 1, 2]
    np.testing.assert_allclose([x["val_loss"] for x in resumed], [x["val_loss"] for x in straight], rtol=1e-6)


def test_every_checkpoint_damaged_is_an_error_not_a_silent_restart(tiny_dataset, tmp_path):
    run = tmp_path / "run"
    train("m1d", tiny_dataset, run, model="tiny", config=TrainConfig(epochs=2, **CFG), progress=False)
    for step in ("0", "1"):
        _truncate_largest_file(run / "latest" / step)
    with pytest.raises(ValueError, match="every checkpoint .* truncated or corrupt"):
        train("m1d", tiny_dataset, run, model="tiny", config=TrainConfig(epochs=3, **CFG), progress=False)
    assert len(_metrics(run)) == 2, "nothing may be overwritten"


def test_a_truncated_best_checkpoint_is_not_exported(tiny_run, tmp_path):
    import shutil

    run = tmp_path / "copy"
    shutil.copytree(tiny_run[0], run)
    (step,) = [p for p in (run / "best").iterdir() if p.name.isdigit()]
    _truncate_largest_file(step)
    with pytest.raises(ValueError, match="truncated or corrupt"):
        export(run)


OTHER_MODEL = {
    "conv_features": [4, 8],
    "embedding": 8,
    "lambda_features": [8, 8],
    "extras_features": [8, 8],
    "head_features": [16],
}


def test_a_run_of_another_model_is_named_as_such(tiny_dataset, tmp_path):
    run = tmp_path / "run"
    train("m1d", tiny_dataset, run, model="tiny", config=TrainConfig(epochs=1, **CFG), progress=False)
    with pytest.raises(ValueError, match="holds a run made with model='tiny'"):
        train(
            "m1d", tiny_dataset, run, model=OTHER_MODEL, config=TrainConfig(epochs=2, **CFG), progress=False
        )


# Orbax's reads of arrays that do not fit fail in coroutines that are dropped, each an "unraisable"
# traceback when collected: the misfit must be found before Orbax reads.
@pytest.mark.filterwarnings("error::pytest.PytestUnraisableExceptionWarning")
def test_a_checkpoint_of_another_model_is_named_before_it_is_read(tiny_run):
    import jax

    from esojax import checkpointing
    from esojax.estimator import build_model, init_params

    run_dir, estimator = tiny_run
    params = init_params(build_model(OTHER_MODEL), jax.random.key(0), estimator.design.n_samples, 2)
    with checkpointing.manager(run_dir / "best", keep=1) as best:
        with pytest.raises(ValueError, match=r"does not fit this model .*: \S+ has shape \(\d+,\), not"):
            checkpointing.restore(best, best.latest_step(), {"params": params})
    gc.collect()


def test_the_command_line_says_it_in_one_line(tiny_dataset, tmp_path):
    import subprocess

    run = tmp_path / "run"
    train("m1d", tiny_dataset, run, model="tiny", config=TrainConfig(epochs=2, **CFG), progress=False)
    _truncate_largest_file(run / "latest" / "1")
    command = [
        "train",
        "plant=m1d",
        f"data={tiny_dataset}",
        f"out={run}",
        "model=tiny",
        "epochs=3",
        "lr=3e-3",
        "batch_size=32",
        "calibration_systems=0",
        "loss=mse",
        "schedule=constant",
        "progress=false",
    ]
    proc = subprocess.run([*esojax_command(), *command], capture_output=True, text=True, env=user_env())
    assert proc.returncode == 0, proc.stderr
    warning = [x for x in proc.stderr.splitlines() if "warning" in x]
    assert len(warning) == 1 and warning[0].startswith("esojax train: warning: checkpoint ")
    assert "warnings.warn" not in proc.stderr and "UserWarning" not in proc.stderr
