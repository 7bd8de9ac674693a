"""Experiments run end to end on tiny settings (the paper-size runs live in experiments/)."""

from pathlib import Path

import pytest
from omegaconf import OmegaConf

from esojax.experiments import estimator_recipes
from tests.script import esojax_command, user_env


def test_estimator_recipes_table(tiny_dataset, tmp_path):
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "m1d").symlink_to(tiny_dataset)
    recipe = {"model": "tiny", "lr": 3e-3, "schedule": "cosine"}
    cfg = OmegaConf.create(
        {
            "plant": "m1d",
            "data_root": str(tmp_path / "data"),
            "runs_root": str(tmp_path / "runs"),
            "train_samples": 128,
            "validation_samples": 64,
            "epochs": 2,
            "seed": 0,
            "shipped": True,
            "recipes": {"mse": recipe | {"loss": "mse"}, "log": recipe | {"loss": "log_mse"}},
        }
    )
    text = estimator_recipes.run(cfg, tmp_path / "out")
    rows = [line for line in text.splitlines() if line.startswith("| mse") or line.startswith("| log")]
    assert len(rows) == 2 and all(row.count("→") == 1 for row in rows)
    assert "Shipped m1d estimator" in text and "on the whole validation split (64 samples)" in text
    assert (tmp_path / "out" / "table.md").read_text() == text
    assert (tmp_path / "out" / "m1d_validation_mape.png").stat().st_size > 5000


def test_tuning_table_writes_its_table_and_figure(tmp_path):
    import subprocess

    command = [*esojax_command(), "experiment", "tuning_table", f"out_root={tmp_path}"]
    proc = subprocess.run(command, capture_output=True, text=True, env=user_env(), timeout=600)
    assert proc.returncode == 0, proc.stderr
    out = tmp_path / "tuning_table"
    assert (out / "table.md").read_text().count("\n| (") == 3  # the paper's three weightings
    assert (out / "tuning_table.png").stat().st_size > 10_000


def test_first_order_writes_its_table_transients_and_landscape(first_order_run, tmp_path):
    from esojax.experiments import first_order

    plant = "benchmarks.plants.heater:HEATER"
    estimator = str(first_order_run[0] / "run" / "estimator")
    cfg = OmegaConf.create(
        {
            "systems": 2,
            "seed": 0,
            "checkpoints": {},
            "setups": [
                {
                    "plant": plant,
                    "estimator_plant": plant,
                    "checkpoint": estimator,
                    "weights": {"IAE": 1.0, "IAC": 1.0},
                    "label": "heater, J = IAE + IAC",
                }
            ],
            "landscape": {
                "label": "heater",
                "plant": plant,
                "checkpoint": estimator,
                "weights": {"IAE": 1.0},
                "params": [1.0, 0.2, 4.0, 1.0, 1.0],
                "sigma_n": 0.005,
                "x_test0": [0.4],
                "x0": [0.3],
            },
        }
    )
    text = first_order.run(cfg, tmp_path)
    assert "| heater, J = IAE + IAC | 2 |" in text and "| best bandwidth |" in text
    for name in ("transients_0_heater.png", "regret_0_heater.png", "landscape.png"):
        assert (tmp_path / name).stat().st_size > 5_000
    assert (tmp_path / "table.md").read_text() == text


#: The shipped configs of the other experiments, shrunk to seconds (docs: experiments/NAME/README.md).
TINY = {
    "criteria_vs_bandwidth": {"omega0": {"start": 5.0, "stop": 60.0, "num": 3}, "seeds": 1},
    "cross_plant": {"systems": 2},
    "dataset_histograms": {"plants": ["m1d"], "bins": 10},
    "disturbance": {},
    "estimator_accuracy": {"plants": ["m1d"]},
    "landscapes": {"keep_setups": 1},
    "monte_carlo": {"systems": 2, "keep_setups": 1},
    "saturation": {"systems": 1, "levels": [None, 1.0], "weights": [{"IAE": 1.0, "IAC": 1.0}]},
}


@pytest.mark.parametrize("name", sorted(TINY))
def test_every_experiment_runs_at_a_tiny_size(name, tiny_dataset, tmp_path):
    import importlib

    conf = Path(__file__).resolve().parents[1] / "conf" / "experiment" / f"{name}.yaml"
    cfg = OmegaConf.load(conf)
    overrides = dict(TINY[name])
    keep = overrides.pop("keep_setups", None)
    if keep is not None:
        cfg.setups = cfg.setups[:keep]
    cfg = OmegaConf.merge(cfg, overrides)
    if "data_root" in cfg:  # the tiny M1D dataset stands in for data/m1d
        (tmp_path / "data").mkdir()
        (tmp_path / "data" / "m1d").symlink_to(tiny_dataset)
        cfg.data_root = str(tmp_path / "data")
    out = tmp_path / "out"
    text = importlib.import_module(f"esojax.experiments.{name}").run(cfg, out)
    assert text.strip() and (out / "table.md").read_text() == text
    figures = list(out.glob("*.png"))
    assert figures and all(f.stat().st_size > 5_000 for f in figures), figures


def test_default_lambdas_writes_its_tables_and_choices(tmp_path):
    import numpy as np

    from esojax.experiments import default_lambdas

    cfg = OmegaConf.create(
        {"systems_order1": 2, "systems_order2": 2, "seed": 0, "table_dir": str(tmp_path / "t")}
    )
    text = default_lambdas.run(cfg, tmp_path / "out")
    assert text.count("\n| 1 |") == 7 and text.count("\n| 2 |") == 7  # the paper's weightings, per order
    with np.load(tmp_path / "t" / "universal2.npz") as z:
        assert z["criteria"].shape == (2, 1540, 4) and z["candidates"].shape == (1540, 3)
    assert (tmp_path / "out" / "table.md").read_text() == text


def test_accuracy_spread_is_the_std_of_the_per_sample_errors():
    import numpy as np

    from esojax.evaluation import accuracy
    from esojax.experiments.estimator_accuracy import rows, spread

    rng = np.random.default_rng(0)
    true = rng.uniform(1.0, 2.0, (50, 4))
    pred = true * rng.uniform(0.9, 1.1, (50, 4))
    table = spread(pred, true)
    err, pct = np.abs(pred - true), 100 * np.abs(pred - true) / true
    for i, name in enumerate(("IAE", "IAC", "IACD", "IADEE")):
        assert np.allclose(table[name]["MAE"], (err[:, i].mean(), err[:, i].std()))
        assert np.allclose(table[name]["MAPE"], (pct[:, i].mean(), pct[:, i].std()))
        assert np.isclose(table[name]["MAPE"][0], accuracy(pred, true)[name]["MAPE"])
    # MEAN: the average of the four MAPE ± the std of all 4 n percentage errors together
    assert np.allclose(table["MEAN"]["MAPE"], (accuracy(pred, true)["mean"]["MAPE"], pct.std()))
    lines = rows("m1d", table)
    mean, std = table["IAE"]["MAPE"]
    assert lines[0].startswith("| m1d | IAE |") and f"| {mean:.2f} ± {std:.2f} |" in lines[0]
    assert lines[-1].endswith("| 2.43 ± 6.84 |")  # the paper's MEAN row beside ours


def test_the_papers_mean_row_is_its_criteria_pooled():
    """The pooled definition of the MEAN ± reproduces the paper's MEAN row from its criterion rows."""
    import numpy as np

    from esojax.experiments.estimator_accuracy import PAPER_PLANTS, PAPER_TABLE

    for column in range(len(PAPER_PLANTS)):
        mean, std = np.array([PAPER_TABLE[n][2 * column + 1] for n in ("IAE", "IAC", "IACD", "IADEE")]).T
        pooled = np.sqrt(np.mean(std**2) + np.var(mean))  # equal n per criterion
        assert np.allclose((mean.mean(), pooled), PAPER_TABLE["MEAN"][2 * column + 1], atol=0.006)


def _sorted_candidates(axis, j_of):
    """Every ascending triple of ``axis`` and ``j_of(q, p)`` on the slice λ2 = λ3 (elsewhere large)."""
    import itertools

    import numpy as np

    cands = np.array(list(itertools.combinations_with_replacement(axis, 3)), float)
    j = []
    for a, b, c in cands:
        if a == b or b == c:  # two equal: q the odd one, p the pair
            q, p = (c, a) if a == b else (a, b)
            j.append(j_of(q, p))
        else:
            j.append(1e3)
    return cands, np.array(j)


@pytest.mark.parametrize("w, slope", [((1.0, 1.0), -1.0), ((1.0, 2.0), -0.5)])
def test_valley_finds_the_line_it_was_built_on(w, slope):
    import numpy as np

    from esojax.experiments.landscapes import READINGS, valley

    axis = np.arange(-30.0, 0.0)  # ascending, as the grid candidates are sorted
    c = -32.0 if w == (1.0, 1.0) else -46.0
    cands, j = _sorted_candidates(axis, lambda q, p: 1.0 + (w[0] * q + w[1] * p - c) ** 2)
    j[0] = np.inf  # a diverged candidate is never the optimum
    v = valley(cands, j)
    assert np.isclose(v["slope"], slope) and v["rms"] < 1e-9
    held = next(name for name, reading in READINGS.items() if reading == w)
    other = next(name for name in READINGS if name != held)
    assert np.isclose(v[held]["c"], c) and v[held]["rms"] < 1e-9 and v[other]["rms"] > 1.0
    # floor points only where the odd eigenvalue is inside the axis, none clipped at its ends
    q, p = v["floor"].T
    assert np.all((q > axis.min()) & (q < axis.max())) and np.allclose(w[0] * q + w[1] * p, c)
    assert v["near"] >= 1 and v["sum_range"][0] <= v["sum_range"][1]


def test_calibration_keeps_the_rows_of_the_estimators_it_did_not_calibrate_again(first_order_run, tmp_path):
    from esojax.estimator import read_estimator
    from esojax.experiments import calibration

    _, estimator = first_order_run
    estimator.save(tmp_path / "pretrained" / "heater")
    out = tmp_path / "out"
    out.mkdir()
    header = "| estimator | systems | candidates | novelty threshold |\n|---|---|---|---|\n"
    (out / "table.md").write_text(header + "| m1d | 1000 | 1540 | 1.14 |\n")
    cfg = OmegaConf.create(
        {
            "families": ["benchmarks.plants.heater:HEATER"],
            "systems": 3,
            "novelty_systems": 4,
            "seed": 5,
            "pretrained_dir": str(tmp_path / "pretrained"),
        }
    )
    for _ in range(2):  # a second run replaces the heater's row, not adds one
        text = calibration.run(cfg, out)
    rows = text.splitlines()[2:]
    assert rows[0] == "| m1d | 1000 | 1540 | 1.14 |" and len(rows) == 2
    assert rows[1].startswith("| heater | 3 | 210 | ")
    back = read_estimator(tmp_path / "pretrained" / "heater")
    assert back.calibration.systems == 3 and back.calibration.predicted.shape == (3, 210, 4)
