"""The estimators shipped inside the package: found without a path, and actually trained."""

import numpy as np
import pytest

import esojax
from esojax import data


@pytest.mark.parametrize("plant", ["m1d", "motor_speed", "ns", "universal1", "universal2"])
def test_shipped_estimator_loads_and_predicts_fresh_systems(plant, tmp_path):
    estimator = esojax.load_estimator(plant)
    stages, info = [], estimator.info
    while isinstance(info, dict):  # the training stages, fine-tuning parents after their children
        if "from_info" in info:  # a parent moved to a loop's units (init=universal): no training
            info = info["from_info"]
        stages.append(info["train_samples"] * info.get("group", 1))  # final experiments
        info = info.get("init", {}).get("info")
    assert estimator.plant == plant and max(stages) >= 80_000  # paper size or more, at some stage
    # Fresh samples from a seed the training data never used.
    data.generate(plant, "test", 64, 12345, tmp_path, progress=False)
    d = data.load(tmp_path, "test")
    pred = np.stack(
        [
            np.asarray(
                estimator.predict_from_embedding(
                    estimator.embed(d["z_hat_test"][i]),
                    d["lambdas"][i],
                    d["sigma_n"][i],
                    d["x_test0"][i],
                    d["x0"][i],
                )
            )
            for i in range(64)
        ]
    )
    true = d["criteria"][:]
    mape = 100 * np.mean(np.abs(pred - true) / true, axis=0)
    # Far from an untrained network (hundreds of %); docs/pretrained.md reports the full test split
    # (mean 1.86 % M1D, 2.59 % NS, 2.33 % motor_speed, 4.87 % universal1, 7.32 % universal2, whose
    # IADEE is 18.0 %): 64 samples give a noisier figure, hence the margins.
    assert np.isfinite(pred).all()
    broad = plant.startswith("universal")  # families of every kind of loop: a harder fit
    assert (mape < (35 if broad else 15)).all() and mape.mean() < (15 if broad else 6), mape


@pytest.mark.parametrize("name", ["m1d", "ns", "motor_speed", "universal1", "universal2"])
def test_every_shipped_estimator_carries_a_calibration_of_its_own_family(name):
    estimator = esojax.load_estimator(name)
    calibration = estimator.calibration
    assert calibration is not None and calibration.info["plant"] == name
    systems = calibration.info["systems"]
    assert systems >= 200 and calibration.info["novelty_systems"] == 6000
    n_candidates = 1540 if estimator.order == 2 else 210
    assert calibration.predicted.shape == (systems, n_candidates, 4) and calibration.threshold > 0
    # The familiarity score finds the nearest of the 6 000 recordings that fitted it (§8.2).
    assert calibration.info["novelty_score"] == "nearest"
    assert calibration.reference.shape == (6000, calibration.mean.shape[0])
