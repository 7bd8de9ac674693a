import json
import re
from pathlib import Path

import numpy as np
import pytest

import esojax
from esojax import data
from esojax.estimator import load_estimator
from esojax.normalisation import CriteriaNormaliser
from esojax.plants import get_plant
from esojax.training import TrainConfig, train
from esojax.units import LoopUnits


def test_training_lowers_the_loss(tiny_run):
    run_dir, estimator = tiny_run
    lines = [json.loads(x) for x in (run_dir / "metrics.jsonl").read_text().splitlines()]
    assert [x["epoch"] for x in lines] == [0, 1, 2]
    assert lines[-1]["train_loss"] < lines[0]["train_loss"]
    assert estimator.info["best_val_loss"] == min(x["val_loss"] for x in lines)
    assert (run_dir / "latest").is_dir() and (run_dir / "best").is_dir()


def test_resume_continues_the_same_run(tiny_dataset, tmp_path):
    # A constant schedule: a cosine one follows the epoch count, which this resumption raises.
    cfg = dict(lr=3e-3, batch_size=32, loss="mse", schedule="constant")
    straight = train(
        "m1d",
        tiny_dataset,
        tmp_path / "a",
        model="tiny",
        config=TrainConfig(calibration_systems=0, epochs=3, **cfg),
        progress=False,
    )
    # An interrupted run: one epoch, stop, then the same command with the full budget.
    train(
        "m1d",
        tiny_dataset,
        tmp_path / "b",
        model="tiny",
        config=TrainConfig(calibration_systems=0, epochs=1, **cfg),
        progress=False,
    )
    resumed = train(
        "m1d",
        tiny_dataset,
        tmp_path / "b",
        model="tiny",
        config=TrainConfig(calibration_systems=0, epochs=3, **cfg),
        progress=False,
    )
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
    args = [
        sys.executable,
        "-m",
        "esojax",
        "train",
        "model=tiny",
        f"data={tiny_dataset}",
        "epochs=4",
        "lr=3e-3",
        "batch_size=32",
        "calibration_systems=0",
        "progress=false",
    ]
    env = dict(os.environ, PYTHONPATH=str(repo))
    straight = tmp_path / "straight"
    subprocess.run([*args, f"out={straight}"], env=env, check=True, capture_output=True)
    killed = tmp_path / "killed"
    proc = subprocess.Popen(
        [*args, f"out={killed}"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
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


def test_same_config_and_seed_give_the_same_first_epoch_loss(tiny_dataset, tmp_path):
    def first_epoch(name, seed):
        cfg = TrainConfig(calibration_systems=0, epochs=1, seed=seed, lr=3e-3, batch_size=32)
        train("m1d", tiny_dataset, tmp_path / name, model="tiny", config=cfg, progress=False)
        (line,) = [json.loads(x) for x in (tmp_path / name / "metrics.jsonl").read_text().splitlines()]
        return line["train_loss"], line["val_loss"]

    assert first_epoch("a", 0) == first_epoch("b", 0)  # bit for bit
    assert first_epoch("c", 1) != first_epoch("a", 0)


def test_log_loss_is_a_relative_error():
    import jax.numpy as jnp

    from esojax.training import LOSSES

    true = jnp.asarray([[0.1, 1.0, 100.0, 5.0], [2.0, 5.0, 1000.0, 20.0]])
    m1d = esojax.M1D.criteria_normaliser
    for normaliser in (m1d, esojax.NS.criteria_normaliser, CriteriaNormaliser.fit(true)):
        target = normaliser.normalise(true)
        assert (np.asarray(LOSSES["log_mse"](normaliser, target, target)) == 0.0).all()
    # 10 % too high on every criterion costs log(1.1)^2 whatever the criterion's size.
    pred = m1d.normalise(true * 1.1)
    np.testing.assert_allclose(
        LOSSES["log_mse"](m1d, pred, m1d.normalise(true)),  # per row
        [np.log(1.1) ** 2] * 2,
        rtol=1e-4,
    )


def test_within_group_error_sees_only_what_changes_a_ranking():
    import jax.numpy as jnp

    from esojax.training import within_group_error

    m1d = esojax.M1D.criteria_normaliser
    true = jnp.asarray(np.random.default_rng(0).uniform(0.5, 5.0, (6, 4, 4)))
    target = m1d.normalise(true)
    # One factor over a whole group (however it varies between groups) ranks the group's Λ right.
    offsets = jnp.asarray([1.1, 0.8, 1.3, 1.0, 0.95, 1.2])[:, None, None]

    def error(factor, k=4):
        return float(jnp.mean(within_group_error(m1d, m1d.normalise(true[:, :k] * factor), target[:, :k])))

    assert error(offsets) < 1e-10
    assert error(1.3, k=1) == 0.0  # groups of one carry no ranking
    # +10 % on two members, -10 % on the other two: centred log errors of ±log(1.1).
    np.testing.assert_allclose(
        error(jnp.asarray([1.1, 1 / 1.1, 1.1, 1 / 1.1])[None, :, None]), np.log(1.1) ** 2, rtol=1e-3
    )


@pytest.fixture(scope="module")
def grouped_dataset(tmp_path_factory):
    """64 train and 32 validation M1D samples of 4 final experiments each, 1 s horizons."""
    out = tmp_path_factory.mktemp("grouped")
    for split, n in (("train", 64), ("validation", 32)):
        data.generate("m1d", split, n, 0, out, n_steps=1000, shard_size=64, group=4, progress=False)
    return out


def test_a_grouped_batch_is_its_labels_one_by_one(grouped_dataset):
    # Encoding ẑ once per group changes the cost, not the loss: without the ranking term the
    # grouped loss and MAPE are those of the same labels as ungrouped samples.
    import jax

    from esojax.estimator import InputScaler, build_model, init_params
    from esojax.training import eval_step

    d = {k: np.asarray(v[:8]) for k, v in data.load(grouped_dataset, "train").items()}
    flat = {k: np.repeat(v, 4, axis=0) for k, v in d.items() if k not in ("lambdas", "criteria")}
    flat |= {"lambdas": d["lambdas"].reshape(-1, 3), "criteria": d["criteria"].reshape(-1, 4)}
    model = build_model("tiny")
    scaler = InputScaler.fit(get_plant("m1d"), d["z_hat_test"])
    params = init_params(model, jax.random.key(0), 100, 2)
    kw = dict(model=model, normaliser=get_plant("m1d").criteria_normaliser, scaler=scaler, loss="log_mse")
    grouped_loss, grouped_rel, groups, _ = eval_step(params, d, **kw)
    flat_loss, flat_rel, rows, _ = eval_step(params, flat, **kw)
    assert (float(groups), float(rows)) == (8, 32)
    np.testing.assert_allclose(float(grouped_loss) / 8, float(flat_loss) / 32, rtol=1e-5)
    np.testing.assert_allclose(np.asarray(grouped_rel), np.asarray(flat_rel), rtol=1e-5)
    ranked, _, _, _ = eval_step(params, d, **kw, rank_weight=1.0)
    assert float(ranked) > float(grouped_loss)  # an untrained model mis-ranks


def test_a_loop_kept_though_it_diverged_is_a_target_at_the_top_and_no_part_of_the_mape(grouped_dataset):
    # esojax generate keep_diverged=true stores such a loop's criteria as inf: its target is the
    # normaliser's top (the estimator learns the Λ fails) and its relative error is not counted.
    import jax

    from esojax.estimator import InputScaler, build_model, init_params
    from esojax.evaluation import accuracy
    from esojax.training import eval_step, prepare_batch

    d = {k: np.asarray(v[:8]) for k, v in data.load(grouped_dataset, "train").items()}
    lost = {k: v.copy() for k, v in d.items()}
    lost["criteria"][2, 1] = np.inf
    model = build_model("tiny")
    normaliser = get_plant("m1d").criteria_normaliser
    scaler = InputScaler.fit(get_plant("m1d"), d["z_hat_test"])
    params = init_params(model, jax.random.key(0), 100, 2)
    target = np.asarray(prepare_batch(normaliser, scaler, lost)[3])
    np.testing.assert_array_equal(target[2, 1], np.ones(4))
    kw = dict(model=model, normaliser=normaliser, scaler=scaler, loss="log_mse", rank_weight=1.0)
    loss, rel, rows, labels = eval_step(params, lost, **kw)
    _, all_rel, _, all_labels = eval_step(params, d, **kw)
    assert np.isfinite(float(loss)) and float(rows) == 8
    np.testing.assert_array_equal(np.asarray(labels), np.asarray(all_labels) - 1)
    assert np.all(np.asarray(rel) < np.asarray(all_rel)) and np.isfinite(np.asarray(rel)).all()
    # esojax evaluate's table likewise: the errors of the finite labels only.
    table = accuracy(np.ones((3, 4)), np.array([[1.0] * 4, [2.0] * 4, [np.inf] * 4]))
    assert table["IAE"] == {"MAE": 0.5, "MAPE": 25.0} and table["mean"]["MAPE"] == 25.0


def test_training_on_grouped_data_with_the_ranking_term(grouped_dataset, tmp_path):
    cfg = TrainConfig(
        calibration_systems=0, epochs=3, lr=3e-3, batch_size=16, loss="log_mse", rank_weight=1.0
    )
    estimator = train("m1d", grouped_dataset, tmp_path / "g", model="tiny", config=cfg, progress=False)
    lines = [json.loads(x) for x in (tmp_path / "g" / "metrics.jsonl").read_text().splitlines()]
    assert lines[-1]["train_loss"] < lines[0]["train_loss"]
    assert estimator.info["train_config"]["rank_weight"] == 1.0
    d = data.load(grouped_dataset, "validation")
    pred = estimator.predict_from_embedding(
        estimator.embed(d["z_hat_test"][0]), d["lambdas"][0], d["sigma_n"][0], d["x_test0"][0], d["x0"][0]
    )
    assert pred.shape == (4, 4) and np.isfinite(pred).all()  # one experiment's K Λ


def test_validation_from_another_dataset(grouped_dataset, tiny_dataset, tmp_path):
    # A fresh train split on its own, validated on the split of an earlier stage.
    fresh = tmp_path / "fresh"
    data.generate("m1d", "train", 32, 1, fresh, n_steps=1000, shard_size=32, group=4, progress=False)
    cfg = TrainConfig(calibration_systems=0, epochs=1, lr=1e-3, batch_size=16, loss="log_mse")
    with pytest.raises(data.DatasetError, match="no dataset split 'validation'"):
        train("m1d", fresh, tmp_path / "a", model="tiny", config=cfg, progress=False)
    estimator = train(
        "m1d", fresh, tmp_path / "b", model="tiny", config=cfg, validation=grouped_dataset, progress=False
    )
    assert estimator.info["validation_data"] == str(grouped_dataset)
    assert estimator.info["train_samples"] == 32
    # The loss recorded is that of the other dataset's validation split.
    from esojax.estimator import build_model
    from esojax.training import evaluate

    line = json.loads((tmp_path / "b" / "metrics.jsonl").read_text().splitlines()[0])
    loss, _ = evaluate(
        estimator.params,
        data.load(grouped_dataset, "validation"),
        model=build_model("tiny"),
        normaliser=estimator.criteria_normaliser,
        scaler=estimator.scaler,
        loss="log_mse",
    )
    assert line["val_loss"] == pytest.approx(loss, rel=1e-5)
    with pytest.raises(ValueError, match="another horizon"):
        train("m1d", fresh, tmp_path / "d", model="tiny", config=cfg, validation=tiny_dataset, progress=False)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(lr=0.0), "lr"),
        (dict(lr=float("nan")), "lr"),
        (dict(batch_size=0), "batch_size"),
        (dict(epochs=0), "epochs"),
        (dict(loss="hinge"), "loss"),
        (dict(schedule="step"), "schedule"),
        (dict(rank_weight=-1.0), "rank_weight"),
        (dict(rank_weight=float("inf")), "rank_weight"),
    ],
)
def test_bad_train_config_names_the_field(kwargs, message):
    with pytest.raises(ValueError, match=message):
        TrainConfig(**kwargs)


def test_init_fine_tunes_from_an_estimator_keeping_its_scaler(tiny_run, tiny_dataset, tmp_path):
    run_dir, parent = tiny_run
    cfg = TrainConfig(calibration_systems=0, epochs=1, lr=1e-3, batch_size=32, max_train=64)
    parent_dir = run_dir / "estimator"
    tuned = train(
        "m1d", tiny_dataset, tmp_path / "ft", model="tiny", config=cfg, init=parent_dir, progress=False
    )
    assert tuned.scaler == parent.scaler  # refitting on max_train rows would change it
    assert tuned.info["init"] == {"from": str(parent_dir), "plant": "m1d", "info": parent.info}
    d = data.load(tiny_dataset, "validation")
    args = (d["z_hat_test"][0], d["lambdas"][:8], d["sigma_n"][0], d["x_test0"][0], d["x0"][0])
    # One epoch of small steps from the parent stays near the parent; from scratch it would not.
    scratch = train("m1d", tiny_dataset, tmp_path / "scratch", model="tiny", config=cfg, progress=False)

    def near(e):
        return np.mean(
            [np.abs(np.log(e.predict(*args)[k] / parent.predict(*args)[k])).mean() for k in ("IAE", "IAC")]
        )

    assert near(tuned) < near(scratch)


def test_init_with_another_model_is_refused(tiny_run, tiny_dataset, tmp_path):
    run_dir, _ = tiny_run
    with pytest.raises(ValueError, match="init=.*model"):
        train(
            "m1d",
            tiny_dataset,
            tmp_path / "x",
            model="lean",
            config=TrainConfig(calibration_systems=0, epochs=1),
            init=run_dir / "estimator",
            progress=False,
        )


def test_init_from_another_family_keeps_its_scaler_and_takes_the_datas_normaliser(tiny_dataset, tmp_path):
    # A shipped estimator as the start of another family's: same design and model.
    ns_dir = Path(__file__).parents[1] / "esojax" / "pretrained" / "ns"
    ns = load_estimator("ns")
    tuned = train(
        "m1d",
        tiny_dataset,
        tmp_path / "y",
        model="lean",
        config=TrainConfig(calibration_systems=0, epochs=1, max_train=128),
        init=ns_dir,
        progress=False,
    )
    assert tuned.scaler == ns.scaler
    assert tuned.criteria_normaliser == esojax.M1D.criteria_normaliser != ns.criteria_normaliser
    assert tuned.info["init"]["plant"] == "ns"


def test_init_universal_starts_from_the_universal_estimator_in_the_familys_units(tiny_dataset, tmp_path):
    # M1D runs the canonical protocol in its own units (ĝ = -20, X = π): the divergence bound aside.
    moved = load_estimator("universal2").in_units(LoopUnits.of_plant(esojax.M1D), esojax.M1D)
    tuned = train(
        "m1d",
        tiny_dataset,
        tmp_path / "u",
        model="lean",
        config=TrainConfig(calibration_systems=0, epochs=1, max_train=128),
        init="universal",
        progress=False,
    )
    assert tuned.scaler == moved.scaler and tuned.criteria_normaliser == moved.criteria_normaliser
    assert tuned.info["init"]["from"] == "universal"
    assert tuned.info["init"]["info"]["in_units_of"] == "universal2"


def test_a_split_with_damaged_bytes_is_refused_before_training(tiny_dataset, tmp_path):
    import shutil

    damaged = tmp_path / "damaged"
    shutil.copytree(tiny_dataset, damaged)
    path = damaged / "train" / "criteria.npy"
    raw = bytearray(path.read_bytes())
    raw[-7:-5] = b"\x00\x7f"  # two bytes of one label: shapes and headers all still fine
    path.write_bytes(bytes(raw))
    with pytest.raises(data.DatasetError, match="criteria.npy"):
        train(
            "m1d",
            damaged,
            tmp_path / "run",
            model="tiny",
            config=TrainConfig(calibration_systems=0, epochs=1, batch_size=32),
            progress=False,
        )
    assert not (tmp_path / "run").exists()  # nothing written


class EpochClock:
    """Training's clock, set by the test: every epoch takes exactly one second, or
    ``seconds[epoch]``."""

    def __init__(self):
        self.now = 0.0
        self.seconds: dict[int, float] = {}

    def perf_counter(self) -> float:
        return self.now


@pytest.fixture
def epoch_clock(monkeypatch):
    from esojax import training

    clock = EpochClock()
    real_epoch = training.train_epoch

    def one_second_epoch(state, arrays, epoch, **kw):
        clock.now += clock.seconds.get(epoch, 1.0)
        return real_epoch(state, arrays, epoch, **kw)

    monkeypatch.setattr(training, "time", clock)  # training's clock only, not the machine's
    monkeypatch.setattr(training, "train_epoch", one_second_epoch)
    return clock


def elapsed(run: Path) -> list[float]:
    return [json.loads(x)["elapsed"] for x in (run / "metrics.jsonl").read_text().splitlines()]


def test_a_time_budget_stops_training_when_its_clock_says_so(tiny_dataset, tmp_path, epoch_clock):
    # Checked before each epoch: 2.5 s of 1 s epochs is three epochs.
    cfg = TrainConfig(calibration_systems=0, epochs=10, batch_size=32, lr=3e-3, max_seconds=2.5)
    train("m1d", tiny_dataset, tmp_path / "b", model="tiny", config=cfg, progress=False)
    assert elapsed(tmp_path / "b") == [1.0, 2.0, 3.0]
    # The time counts over resumptions: a larger budget buys the two epochs it adds.
    cfg = TrainConfig(calibration_systems=0, epochs=10, batch_size=32, lr=3e-3, max_seconds=4.5)
    train("m1d", tiny_dataset, tmp_path / "b", model="tiny", config=cfg, progress=False)
    assert elapsed(tmp_path / "b") == [1.0, 2.0, 3.0, 4.0, 5.0]


def test_fill_budget_sizes_the_epochs_to_the_time_left(tiny_dataset, tmp_path, epoch_clock):
    # Planned for 2 epochs, but the budget buys more: after epoch 1 (2 s) the 2.5 s left buy two.
    cfg = TrainConfig(
        calibration_systems=0, epochs=2, batch_size=32, lr=3e-3, max_seconds=4.5, fill_budget=True
    )
    train("m1d", tiny_dataset, tmp_path / "f", model="tiny", config=cfg, progress=False)
    assert elapsed(tmp_path / "f") == [1.0, 2.0, 3.0, 4.0]
    # The re-sized count is part of the run: rerun, it is finished, nothing more is trained.
    train("m1d", tiny_dataset, tmp_path / "f", model="tiny", config=cfg, progress=False)
    assert elapsed(tmp_path / "f") == [1.0, 2.0, 3.0, 4.0]


def test_fill_budget_follows_a_machine_that_turns_idle_after_epoch_1(tiny_dataset, tmp_path, epoch_clock):
    # Epochs 0 and 1 take 3 s (a busy machine), the rest 1 s: sized at epoch 1's rate alone, the
    # 4 s left would buy one epoch and leave 3 s unspent; re-sized at each epoch's, they fill 10 s.
    epoch_clock.seconds = {0: 3.0, 1: 3.0}
    cfg = TrainConfig(
        calibration_systems=0, epochs=2, batch_size=32, lr=3e-3, max_seconds=10.0, fill_budget=True
    )
    train("m1d", tiny_dataset, tmp_path / "f", model="tiny", config=cfg, progress=False)
    assert elapsed(tmp_path / "f") == [3.0, 6.0, 7.0, 8.0, 9.0, 10.0]


def test_the_configs_choices_are_the_trainings():
    from esojax.train_config import LOSS_NAMES, SCHEDULE_NAMES
    from esojax.training import LOSSES, SCHEDULES

    assert tuple(LOSSES) == LOSS_NAMES and tuple(SCHEDULES) == SCHEDULE_NAMES


def test_a_run_directory_replaces_the_metrics_of_an_epoch_run_again(tmp_path):
    from esojax.run_directory import RunDirectory

    run = RunDirectory(tmp_path, lead=True)
    for epoch in (0, 1, 2):
        run.append_metrics({"epoch": epoch, "val_loss": 1.0 / (epoch + 1)})
    run.append_metrics({"epoch": 1, "val_loss": 0.7})  # killed after epoch 2's line, before its checkpoint
    assert run.metrics() == [{"epoch": 0, "val_loss": 1.0}, {"epoch": 1, "val_loss": 0.7}]
    follower = RunDirectory(tmp_path / "other", lead=False)
    follower.append_metrics({"epoch": 0, "val_loss": 1.0})
    follower.write_run({"plant": "m1d"})
    assert not (tmp_path / "other").exists()  # only the lead process writes


def test_the_default_recipe_is_the_shipped_estimators_and_the_papers_is_one_override_away():
    from hydra import compose, initialize_config_module

    from esojax import train_config
    from esojax.train_config import PAPER_RECIPE, SHIPPED_RECIPE

    recipe = ("lr", "epochs", "loss", "schedule")
    assert {k: getattr(TrainConfig(), k) for k in recipe} == {k: SHIPPED_RECIPE[k] for k in recipe}
    assert {k: getattr(TrainConfig.paper(), k) for k in recipe} == {k: PAPER_RECIPE[k] for k in recipe}
    train_config.store()
    with initialize_config_module("esojax.conf", version_base="1.3"):
        for overrides, expected in (
            (["data=d"], SHIPPED_RECIPE),
            (["data=d", "recipe=paper"], PAPER_RECIPE),
            # Anything given beside the recipe wins over it.
            (
                ["data=d", "recipe=paper", "model=tiny", "lr=3e-3"],
                PAPER_RECIPE | {"model": "tiny", "lr": 3e-3},
            ),
        ):
            cfg = compose("train", overrides=overrides)
            assert {"model": cfg.model.name} | {k: cfg[k] for k in recipe} == expected, overrides


def test_train_refuses_an_out_it_cannot_write_before_reading_any_data(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    for out, message in ((f, "is a file, not a directory"), (f / "run", f"cannot be made: {f} is a file")):
        with pytest.raises(ValueError, match=re.escape(f"out={out} ") + ".*" + re.escape(message)):
            train("m1d", tmp_path / "no-data", out, model="tiny", config=TrainConfig(epochs=1))
    assert f.read_text() == "x" and sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def test_a_negative_seed_is_refused_by_name():
    with pytest.raises(ValueError, match="seed must be an integer >= 0, got -1"):
        TrainConfig(seed=-1)
