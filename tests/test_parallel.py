import os
import subprocess
import sys

import jax
import numpy as np
import pytest

import esojax  # noqa: F401  (sets up one CPU device per core)
from esojax import parallel


def test_training_uses_one_cpu_device_per_process_unless_told_all():
    assert jax.device_count() == len(os.sched_getaffinity(0))  # what import esojax set up
    assert parallel.compute_devices("auto") == [jax.devices()[0]]
    assert parallel.compute_devices("all") == jax.devices()
    assert parallel.data_mesh("all").size == jax.device_count()
    with pytest.raises(ValueError, match="devices must be one of"):
        parallel.compute_devices("gpu")


def test_a_global_batch_pads_with_zero_weight_rows():
    mesh = parallel.data_mesh("all")
    arrays = {"x": np.arange(10.0)[:, None] * np.ones((1, 2))}
    rows = np.array([7, 2, 5])
    batch = parallel.global_batch(lambda r: {k: v[r] for k, v in arrays.items()}, rows, mesh, size=4)
    n = -(-4 // mesh.size) * mesh.size
    assert batch["x"].shape == (n, 2) and batch["weight"].shape == (n,)
    np.testing.assert_array_equal(np.asarray(batch["x"])[:, 0], [7, 2, 5] + [5] * (n - 3))
    np.testing.assert_array_equal(np.asarray(batch["weight"]), [1, 1, 1] + [0] * (n - 3))
    assert batch["x"].sharding.spec == jax.sharding.PartitionSpec(parallel.BATCH_AXIS)


def _devices_of(script: str, **env_vars) -> str:
    env = {k: v for k, v in os.environ.items() if k not in ("JAX_NUM_CPU_DEVICES", "XLA_FLAGS")}
    run = subprocess.run([sys.executable, "-c", script], env=env | env_vars, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    return run.stdout.strip()


def test_import_esojax_loads_no_jax_and_its_submodules_load_on_use():
    script = (
        "import sys, esojax; print('jax' in sys.modules, end=' '); "
        "esojax.simulation.trajectory, esojax.tuning.tune; import jax; print(jax.device_count())"
    )
    assert _devices_of(script) == f"False {len(os.sched_getaffinity(0))}"


def test_a_process_started_after_import_esojax_keeps_its_own_device_choice():
    child = "import esojax, jax; print(jax.device_count())"
    script = (
        "import os, subprocess, sys, esojax; "
        "env = dict(os.environ, XLA_FLAGS='--xla_force_host_platform_device_count=1'); "
        f"run = subprocess.run([sys.executable, '-c', {child!r}], env=env, capture_output=True, text=True); "
        "print(run.stdout)"
    )
    assert _devices_of(script) == "1"


def test_a_device_count_set_through_jax_config_before_import_is_kept():
    script = (
        "import jax; jax.config.update('jax_num_cpu_devices', 1); import esojax; print(jax.device_count())"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("JAX_NUM_CPU_DEVICES", "XLA_FLAGS")}
    run = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True)
    assert run.stdout.strip() == "1"
