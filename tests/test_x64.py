"""float64 runs: the whole pipeline with ``jax_enable_x64`` on, against the float64 reference.

Selected by ``-m x64`` and run by ``.ci/run`` in a process of its own with ``JAX_ENABLE_X64=1``
(the flag is process-wide, so these cannot share a process with the float32 tests).
"""

import json
import os
import subprocess
import sys
import zlib
from pathlib import Path

import jax
import numpy as np
import pytest

import esojax
from esojax import data
from esojax.criteria import CRITERIA
from esojax.noise import unit_noise
from esojax.simulation import loop_keys
from esojax.training import TrainConfig, train
from tests import pinned
from tests.reference import M1D_REF, NS_REF, simulate_ref
from tests.test_simulation import FIRST_ORDER, draw_cases, draw_first_order_cases, reference_run

pytestmark = pytest.mark.x64
REPO = Path(__file__).resolve().parents[1]
PLANTS = {"m1d": (esojax.M1D, M1D_REF), "ns": (esojax.NS, NS_REF)}


@pytest.fixture(autouse=True)
def _float64_process():
    assert jax.config.jax_enable_x64, "the x64 tests run with JAX_ENABLE_X64=1 (see .ci/run)"


def worst_relative_error(result, ref) -> float:
    """Over every criterion and ẑ sample (ẑ relative to each channel's largest value)."""
    assert not ref["diverged"].any() and not result.diverged.any()
    errors = [
        np.max(np.abs(result.criteria[n] - ref["criteria"][n]) / np.abs(ref["criteria"][n])) for n in CRITERIA
    ]
    scale = np.abs(ref["z_hat"]).max(axis=1, keepdims=True)
    errors.append(np.max(np.abs(result.z_hat - ref["z_hat"]) / scale))
    return float(max(errors))


@pytest.mark.pinned
@pytest.mark.parametrize("name", sorted(PLANTS))
def test_noise_free_runs_match_the_reference_to_1e_9(name):
    plant, ref_plant = PLANTS[name]
    params, lambdas, x0 = draw_cases(plant, 12, np.random.default_rng(zlib.crc32(name.encode())))
    assert (lambdas[0] == -80.0).all()
    result = esojax.simulate(plant, params, lambdas, x0)
    assert result.z_hat.dtype == np.float64 and result.criteria["IAE"].dtype == np.float64
    ref = simulate_ref(ref_plant, dict(zip(plant.param_names, params.T, strict=True)), lambdas, x0)
    assert worst_relative_error(result, ref) <= pinned.FLOAT64_RTOL


@pytest.mark.pinned
@pytest.mark.parametrize("name", sorted(PLANTS))
def test_noisy_runs_match_the_reference_fed_the_same_float64_noise(name):
    plant, ref_plant = PLANTS[name]
    params, lambdas, x0 = draw_cases(plant, 6, np.random.default_rng(7))
    sigma = np.full(6, 0.02)
    result = esojax.simulate(plant, params, lambdas, x0, sigma_n=sigma, seed=3)
    xi = np.stack([np.asarray(unit_noise(key, 10_000, np.float64)) for key in loop_keys(3, np.arange(6))])
    assert xi.dtype == np.float64 and np.abs(xi).max() <= 3.0
    assert 0.9 < xi.std() < 1.0  # the truncated normal's σ (0.986)
    ref = simulate_ref(
        ref_plant, dict(zip(plant.param_names, params.T, strict=True)), lambdas, x0, noise=sigma[:, None] * xi
    )
    assert worst_relative_error(result, ref) <= pinned.FLOAT64_RTOL


def test_tune_and_ideal_tune_round_trip():
    params = dict(b1=-12.0, b2=-20.0, b3=0.5, b4=0.5, b5=1.0, b6=0.5, b7=1.0)
    basic = esojax.simulate(
        "m1d", params, esojax.bandwidth(25.0, order=2), [-0.5, -0.5], sigma_n=0.01, seed=1
    )
    weights = {"IAE": 1.0, "IAC": 1.0}
    nn = esojax.tune(
        esojax.load_estimator("m1d"), basic.z_hat, [-0.5, -0.5], [0.5, 0.5], weights, sigma_n=0.01
    )
    assert np.isfinite(nn.J) and (nn.lambdas < 0).all() and np.isfinite(nn.gains).all()
    ideal = esojax.ideal_tune("m1d", params, [0.5, 0.5], weights, sigma_n=0.01, seed=2)
    again = esojax.simulate("m1d", params, ideal.lambdas, [0.5, 0.5], sigma_n=0.01, seed=2)
    assert esojax.cost(again.criteria, weights) == pytest.approx(ideal.J, rel=1e-12)
    final = esojax.simulate("m1d", params, nn.lambdas, [0.5, 0.5], sigma_n=0.01, seed=2)
    assert esojax.cost(final.criteria, weights) >= ideal.J * (1 - 1e-12)  # the ideal is the grid's best


def test_generate_records_float64_and_a_float32_process_cannot_finish_it(tmp_path):
    out = tmp_path / "d"
    part = data.generate("m1d", "train", 64, 0, out, shard_size=32, shard_range=(0, 1), progress=False)
    assert part["complete"] is False and part["config"]["precision"] == "float64"
    script = (
        "from esojax import data; "
        f"data.generate('m1d', 'train', 64, 0, {str(out)!r}, shard_size=32, progress=False)"
    )
    env = dict(os.environ, JAX_ENABLE_X64="0", PYTHONPATH=str(REPO))
    run = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True)
    assert run.returncode != 0
    assert "was made in float64; this process simulates in float32" in run.stderr.splitlines()[-1]
    manifest = data.generate("m1d", "train", 64, 0, out, shard_size=32, progress=False)
    assert manifest["complete"] and manifest["precision"] == "float64"
    data.generate("m1d", "validation", 32, 0, out, shard_size=32, progress=False)
    cfg = TrainConfig.paper(calibration_systems=0, epochs=1, batch_size=16)
    estimator = train("m1d", out, tmp_path / "run", model="tiny", config=cfg, progress=False)
    assert np.isfinite(estimator.info["best_val_loss"])
    line = json.loads((tmp_path / "run" / "metrics.jsonl").read_text())
    assert np.isfinite(line["val_mape"])


@pytest.mark.parametrize("command", [("demo",), ("simulate", "plant=ns")])
def test_commands_run_in_float64(command, tmp_path):
    env = dict(os.environ, JAX_ENABLE_X64="1", PYTHONPATH=str(REPO))
    run = subprocess.run(
        [sys.executable, "-m", "esojax", *command],
        env=env,
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=300,
    )
    assert run.returncode == 0, run.stderr
    assert "IAE" in run.stdout


@pytest.mark.pinned
@pytest.mark.parametrize("name", sorted(FIRST_ORDER))
def test_first_order_loops_match_the_reference_to_1e_9(name):
    plant, ref_plant = FIRST_ORDER[name]
    params, lambdas, x0 = draw_first_order_cases(plant, 6, np.random.default_rng(zlib.crc32(name.encode())))
    sigma = np.linspace(0.0, plant.sigma_n_range[1], 6)
    result = esojax.simulate(plant, params, lambdas, x0, sigma_n=sigma, seed=2)
    assert result.z_hat.dtype == np.float64 and result.z_hat.shape[-1] == 2
    m = plant.design.decimation
    xi = np.stack(
        [
            np.asarray(unit_noise(key, plant.design.n_steps, np.float64, size=m))
            for key in loop_keys(2, np.arange(6))
        ]
    )
    ref = reference_run(plant, ref_plant, params, lambdas, x0, noise=sigma[:, None] * xi)
    assert worst_relative_error(result, ref) <= pinned.FLOAT64_RTOL
