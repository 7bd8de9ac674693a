import os
import subprocess
import sys

import jax
import numpy as np
import pytest

from esojax import parallel


def test_training_uses_one_cpu_device_per_process_unless_told_all():
    assert jax.device_count() == len(os.sched_getaffinity(0))  # what conftest's use_every_core set up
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


def test_import_esojax_loads_no_jax_changes_no_environment_and_its_submodules_load_on_use():
    script = (
        "import os, sys; before = dict(os.environ); import esojax; "
        "print('jax' in sys.modules, dict(os.environ) == before, end=' '); "
        "esojax.simulation.trajectory, esojax.tuning.tune; import jax; print(jax.device_count())"
    )
    assert _devices_of(script) == "False True 1"


def test_use_every_core_asks_for_a_device_per_core_before_jax_starts():
    cores = len(os.sched_getaffinity(0))
    script = "import esojax; print(esojax.use_every_core(), end=' '); import jax; print(jax.device_count())"
    assert _devices_of(script) == f"{cores} {cores}"
    # With JAX imported but not started, through its config.
    script = "import jax, esojax; print(esojax.use_every_core(), end=' '); print(jax.device_count())"
    assert _devices_of(script) == f"{cores} {cores}"


def test_use_every_core_keeps_a_choice_already_made():
    script = "import esojax; print(esojax.use_every_core(), end=' '); import jax; print(jax.device_count())"
    assert _devices_of(script, JAX_NUM_CPU_DEVICES="1") == "None 1"
    assert _devices_of(script, XLA_FLAGS="--xla_force_host_platform_device_count=1") == "None 1"
    script = (
        "import jax; jax.config.update('jax_num_cpu_devices', 1); import esojax; "
        "print(esojax.use_every_core(), end=' '); print(jax.device_count())"
    )
    assert _devices_of(script) == "None 1"
    # A process started after it inherits the choice as an exported XLA_FLAGS, and keeps its own.
    child = "import jax; print(jax.device_count())"
    script = (
        "import os, subprocess, sys, esojax; esojax.use_every_core(); "
        "env = dict(os.environ, XLA_FLAGS='--xla_force_host_platform_device_count=1'); "
        f"run = subprocess.run([sys.executable, '-c', {child!r}], env=env, capture_output=True, text=True); "
        "print(run.stdout)"
    )
    assert _devices_of(script) == "1"
