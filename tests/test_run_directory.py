"""A training run's directory (esojax.run_directory): its record's format, its checkpoints' digests."""

import json
import shutil

import pytest

from esojax.run_directory import FORMAT_VERSION
from esojax.training import TrainConfig, export, train


def _copy(tiny_run, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(tiny_run[0], run)
    return run


def test_a_run_records_its_format(tiny_run):
    assert json.loads((tiny_run[0] / "run.json").read_text())["format"] == FORMAT_VERSION


@pytest.mark.parametrize("version, shown", [(None, "format 0 (none recorded)"), (2, "format 2")])
def test_a_run_of_another_format_or_of_none_neither_resumes_nor_exports(
    tiny_run, tiny_dataset, tmp_path, version, shown
):
    run = _copy(tiny_run, tmp_path)
    record = json.loads((run / "run.json").read_text())
    record = {k: v for k, v in record.items() if k != "format"}
    record |= {} if version is None else {"format": version}
    (run / "run.json").write_text(json.dumps(record))
    line = (
        f"{run / 'run.json'} is a run record of {shown}; this esojax reads format {FORMAT_VERSION} only: "
        "use another out, or the esojax that started the run"
    )
    with pytest.raises(ValueError) as refused:
        export(run)
    assert str(refused.value) == line
    config = TrainConfig(epochs=4, lr=3e-3, batch_size=32, calibration_systems=0)
    with pytest.raises(ValueError) as refused:
        train("m1d", tiny_dataset, run, model="tiny", config=config, progress=False)
    assert str(refused.value) == line


def test_a_directory_without_a_run_record_or_with_a_broken_one_does_not_export(tiny_run, tmp_path):
    with pytest.raises(ValueError, match=r"empty holds no run.json: no training run was started there$"):
        export(tmp_path / "empty")
    run = _copy(tiny_run, tmp_path)
    (run / "run.json").write_text("{not json")
    with pytest.raises(ValueError, match=r"run.json is not an esojax run record"):
        export(run)
    (run / "run.json").unlink()
    with pytest.raises(ValueError, match=r"holds checkpoints but no run.json"):
        export(run)


def test_a_checkpoint_without_its_digest_is_not_restored(tiny_run, tmp_path):
    run = _copy(tiny_run, tmp_path)
    shutil.rmtree(run / "best.digests")
    with pytest.raises(ValueError, match=r"checkpoint .*best/\d+ is unverified"):
        export(run)


def test_latest_checkpoints_whose_digests_are_gone_are_refused_not_discarded(
    tiny_run, tiny_dataset, tmp_path
):
    run = _copy(tiny_run, tmp_path)
    shutil.rmtree(run / "latest.digests")
    steps = sorted(p.name for p in (run / "latest").iterdir())
    config = TrainConfig(
        epochs=4, lr=3e-3, batch_size=32, calibration_systems=0, loss="mse", schedule="constant"
    )  # tiny_run's settings
    with pytest.raises(ValueError) as refused:
        train("m1d", tiny_dataset, run, model="tiny", config=config, progress=False)
    shown = ", ".join(str(int(s) + 1) for s in steps)
    assert str(refused.value) == (
        f"{run / 'latest'} holds the checkpoints of epochs {shown} without their digests "
        f"({run / 'latest.digests'} is missing or lacks them), so they cannot be verified: restore "
        f"latest.digests, or delete {run} to start the run over"
    )
    assert sorted(p.name for p in (run / "latest").iterdir()) == steps  # nothing discarded
    assert len((run / "metrics.jsonl").read_text().splitlines()) == 3
