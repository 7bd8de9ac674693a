import os
import sys

import pytest

# Example plants and the reference are importable as "tests.<module>" (user-plant path test).
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from esojax.cpu_devices import use_every_core  # noqa: E402  (after the path, before JAX starts)

# The suite shards over a device per core, as the console script does.
use_every_core()


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory):
    """A small full-horizon M1D dataset: 256 train, 64 validation, 64 test samples."""
    from esojax import data

    out = tmp_path_factory.mktemp("tiny_dataset")
    for split, n in (("train", 256), ("validation", 64), ("test", 64)):
        data.generate("m1d", split, n, 0, out, shard_size=256, progress=False)
    return out


@pytest.fixture(scope="session")
def tiny_run(tiny_dataset, tmp_path_factory):
    """A tiny estimator trained for 3 epochs on the tiny dataset."""
    from esojax.training import TrainConfig, train

    out = tmp_path_factory.mktemp("tiny_run")
    estimator = train(
        "m1d",
        tiny_dataset,
        out,
        model="tiny",
        config=TrainConfig(
            epochs=3, lr=3e-3, batch_size=32, calibration_systems=0, loss="mse", schedule="constant"
        ),
        progress=False,
    )
    return out, estimator


@pytest.fixture(scope="session")
def first_order_run(tmp_path_factory):
    """A tiny estimator of the first-order heater family (2 s horizon): 3 epochs on 192 groups of 4."""
    from benchmarks.plants.heater import HEATER
    from esojax import data
    from esojax.training import TrainConfig, train

    root = tmp_path_factory.mktemp("first_order")
    for split, n in (("train", 192), ("validation", 64), ("test", 64)):
        data.generate(HEATER, split, n, 0, root / "data", shard_size=64, group=4, progress=False)
    estimator = train(
        HEATER,
        root / "data",
        root / "run",
        model="tiny",
        config=TrainConfig(
            epochs=3, lr=3e-3, batch_size=32, loss="log_mse", schedule="constant", calibration_systems=60
        ),
        progress=False,
    )
    return root, estimator
