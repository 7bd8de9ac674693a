from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import esojax
from esojax.estimator import MODEL_PRESETS, build_model, init_params, load_estimator
from tests import pinned


@pytest.mark.parametrize("preset", ["paper", "lean", "tiny"])
def test_shapes_and_output_range(preset):
    model = build_model(preset)
    params = init_params(model, jax.random.key(0), 1000, 2)
    z = jax.random.normal(jax.random.key(1), (5, 1000, 3))
    y = model.apply({"params": params}, z, jnp.full((5, 3), 0.3), jnp.full((5, 5), 0.5))
    assert y.shape == (5, 4)
    assert ((y > 0) & (y < 1)).all()
    embedding = model.apply({"params": params}, z, method=type(model).encode)
    assert embedding.shape == (5, MODEL_PRESETS[preset].get("embedding", 512))


def test_paper_architecture_size():
    params = init_params(build_model("paper"), jax.random.key(0), 1000, 2)
    convs = [params[f"convs_{i}"]["kernel"].shape for i in range(8)]
    assert [c[-1] for c in convs] == [8, 16, 32, 64, 128, 256, 512, 1024]
    assert all(c[0] == 3 for c in convs)
    assert params["encoder_out"]["kernel"].shape == (3 * 1024, 512)
    assert params["head_out"]["kernel"].shape[-1] == 4
    n = sum(x.size for x in jax.tree.leaves(params))
    assert n * 4 < 20e6  # ships within 20 MB


def test_permutation_invariance_is_exact():
    model = build_model("tiny")
    params = init_params(model, jax.random.key(0), 1000, 2)
    rng = np.random.default_rng(0)
    z = jnp.asarray(rng.normal(size=(64, 1000, 3)), jnp.float32)
    lam = jnp.asarray(rng.uniform(size=(64, 3)), jnp.float32)
    extras = jnp.asarray(rng.uniform(size=(64, 5)), jnp.float32)
    y = model.apply({"params": params}, z, lam, extras)
    for order in ([0, 2, 1], [1, 0, 2], [2, 1, 0], [1, 2, 0]):
        np.testing.assert_array_equal(model.apply({"params": params}, z, lam[:, order], extras), y)


def test_save_load_round_trip_gives_identical_predictions(tiny_run, tiny_dataset, tmp_path):
    _, estimator = tiny_run
    estimator.save(tmp_path / "copy")
    loaded = load_estimator("m1d", tmp_path / "copy")
    d = esojax.data.load(tiny_dataset, "test")
    args = (d["z_hat_test"][0], d["lambdas"][:7], d["sigma_n"][0], d["x_test0"][0], d["x0"][0])
    a, b = estimator.predict(*args), loaded.predict(*args)
    for name in esojax.CRITERIA:
        np.testing.assert_array_equal(a[name], b[name])
        assert a[name].shape == (7,)


def test_predict_broadcasts_over_a_grid_of_lambdas(tiny_run, tiny_dataset):
    _, estimator = tiny_run
    d = esojax.data.load(tiny_dataset, "test")
    grid = -np.stack(np.meshgrid(*(np.linspace(1, 80, 4),) * 3, indexing="ij"), -1)  # (4, 4, 4, 3)
    out = estimator.predict(d["z_hat_test"][0], grid, d["sigma_n"][0], d["x_test0"][0], d["x0"][0])
    assert out["IAE"].shape == (4, 4, 4)
    rest = (d["sigma_n"][0], d["x_test0"][0], d["x0"][0])
    single = estimator.predict(d["z_hat_test"][0], grid[1, 2, 3], *rest)
    np.testing.assert_allclose(single["IAE"], out["IAE"][1, 2, 3], rtol=1e-6)


@pytest.mark.parametrize(
    "change, argument",
    [
        ({"z_hat_test": np.zeros((999, 3))}, "z_hat_test"),
        ({"lambdas": [-1.0, 0.0, -3.0]}, "lambdas"),
        ({"sigma_n": -1.0}, "sigma_n"),
        ({"x0": [np.nan, 0.0]}, "x0"),
    ],
)
def test_predict_rejects_bad_input(tiny_run, change, argument):
    _, estimator = tiny_run
    args = (
        dict(
            z_hat_test=np.zeros((1000, 3)),
            lambdas=[-10.0] * 3,
            sigma_n=0.01,
            x_test0=[0.0, 0.0],
            x0=[0.0, 0.0],
        )
        | change
    )
    with pytest.raises(ValueError, match=argument):
        estimator.predict(**args)


def test_load_estimator_errors(tiny_run, tmp_path):
    run_dir, estimator = tiny_run
    with pytest.raises(ValueError, match="incomplete"):
        load_estimator("m1d", tmp_path / "nothing")
    with pytest.raises(ValueError, match="not 'ns'"):
        load_estimator("ns", run_dir / "estimator")
    estimator.save(tmp_path / "broken")
    blob = (tmp_path / "broken" / "params.msgpack").read_bytes()
    (tmp_path / "broken" / "params.msgpack").write_bytes(blob[: len(blob) // 2])
    with pytest.raises(ValueError, match="corrupt or truncated"):
        load_estimator("m1d", tmp_path / "broken")
    with pytest.raises(ValueError, match="unknown plant"):
        load_estimator("cartpole")


def test_parts_dense_and_pooling_compute_the_textbook_layers():
    import flax.linen as nn

    from esojax.estimator import PartsDense, _max_pool_2

    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(6, 1, 5)).astype(np.float32), rng.normal(size=(6, 4, 3)).astype(np.float32)
    params = PartsDense(7).init(jax.random.key(0), a, b)
    dense = nn.Dense(7).init(jax.random.key(0), np.zeros((1, 8), np.float32))
    assert jax.tree.map(np.shape, params) == jax.tree.map(np.shape, dense)
    np.testing.assert_array_equal(params["params"]["kernel"], dense["params"]["kernel"])  # same init
    concat = np.concatenate([np.broadcast_to(a, (6, 4, 5)), b], axis=-1)
    np.testing.assert_allclose(
        PartsDense(7).apply(params, a, b), nn.Dense(7).apply(params, concat), rtol=1e-5, atol=1e-6
    )
    for t in (8, 7):  # an odd length drops its last sample, as the windowed max pool does
        x = rng.normal(size=(3, t, 4)).astype(np.float32)
        np.testing.assert_array_equal(_max_pool_2(x), nn.max_pool(x, (2,), strides=(2,)))


def test_the_grid_path_predicts_what_the_candidates_do():
    from esojax.tuning import _grid

    estimator = load_estimator("m1d")
    z = esojax.simulate(
        "m1d",
        {n: (lo + hi) / 2 for n, (lo, hi) in esojax.M1D.param_ranges.items()},
        esojax.bandwidth(25.0, order=2),
        [0.3, -0.2],
        sigma_n=0.005,
    ).z_hat
    axis, index = _grid(None, estimator.design, estimator.order + 1)
    e = estimator.embed(z)
    grid = estimator.predict_on_grid(e, axis, index, 0.005, np.array([0.3, -0.2]), np.array([0.1, 0.2]))
    direct = estimator.predict_from_embedding(
        e, axis[index], 0.005, np.array([0.3, -0.2]), np.array([0.1, 0.2])
    )
    assert grid.shape == (1540, 4)
    np.testing.assert_allclose(grid, direct, rtol=1e-5)


@pytest.mark.pinned
@pytest.mark.parametrize("plant", sorted(pinned.SHIPPED_PREDICTIONS))
def test_shipped_estimators_predict_what_they_did(plant):
    pred = pinned.shipped_predictions(plant)
    np.testing.assert_allclose(pred, pinned.SHIPPED_PREDICTIONS[plant], rtol=pinned.SHIPPED_RTOL)


def _shipped_copy(tmp_path, **changes):
    """The shipped m1d estimator copied to ``tmp_path/e``, its record's fields changed (None: removed)."""
    import json
    import shutil

    shutil.copytree(Path(esojax.__file__).parent / "pretrained" / "m1d", tmp_path / "e")
    meta = json.loads((tmp_path / "e" / "estimator.json").read_text())
    meta |= changes
    meta = {k: v for k, v in meta.items() if v is not None}
    (tmp_path / "e" / "estimator.json").write_text(json.dumps(meta))
    return tmp_path / "e"


def test_an_estimator_of_another_design_is_refused(tmp_path):
    path = _shipped_copy(tmp_path, design=esojax.Design(horizon=5.0).to_dict())
    with pytest.raises(ValueError, match="another experiment design than plant 'm1d': horizon is 5.0"):
        load_estimator("m1d", path)


def test_an_estimator_record_without_a_format_is_refused_in_one_line(tmp_path):
    path = _shipped_copy(tmp_path, format=None)
    with pytest.raises(ValueError) as refused:
        load_estimator("m1d", path)
    assert str(refused.value) == (
        f"{path / 'estimator.json'} is an estimator record of format 0 (none recorded); this esojax reads "
        "format 1 only: use the esojax that wrote it, or train it again with this one (esojax train or "
        "esojax fit)"
    )


def test_an_estimator_record_of_another_format_is_refused(tmp_path):
    path = _shipped_copy(tmp_path, format=2)
    with pytest.raises(ValueError, match=r"estimator.json is an estimator record of format 2; .* 1 only"):
        load_estimator("m1d", path)
    with pytest.raises(ValueError, match=r"estimator record of format 2"):  # nor given a calibration
        esojax.estimator.attach_calibration(path, load_estimator("m1d").calibration)


def test_an_estimator_record_lacking_a_field_is_named(tmp_path):
    path = _shipped_copy(tmp_path, criteria_normaliser=None, design=None)
    with pytest.raises(ValueError, match="estimator record: it lacks criteria_normaliser, design$"):
        load_estimator("m1d", path)
    design = {k: v for k, v in esojax.Design().to_dict().items() if k != "grid_points"}
    path = _shipped_copy(tmp_path / "2", design=design)
    with pytest.raises(ValueError, match=r"design: the record lacks \['grid_points'\]"):
        load_estimator("m1d", path)


def test_the_shipped_estimators_are_of_the_current_format_and_save_to_the_same_bytes(tmp_path):
    from esojax.estimator import FORMAT_VERSION, read_estimator

    for name in ("m1d", "motor_speed", "ns", "universal1", "universal2"):
        shipped = Path(esojax.__file__).parent / "pretrained" / name
        read_estimator(shipped).save(tmp_path / name)
        for file in ("estimator.json", "params.msgpack"):
            assert (tmp_path / name / file).read_bytes() == (shipped / file).read_bytes(), (name, file)
        assert f'"format": {FORMAT_VERSION},' in (shipped / "estimator.json").read_text()


def test_predict_rows_is_predict_row_by_row_grouped_or_not(tiny_run, tiny_dataset):
    from esojax import data
    from esojax.evaluation import predict_split

    _, estimator = tiny_run
    d = {k: np.asarray(v[:7]) for k, v in data.load(tiny_dataset, "test").items()}  # 7: padded on 2 devices

    def one(i, lam):
        pred = estimator.predict(d["z_hat_test"][i], lam, d["sigma_n"][i], d["x_test0"][i], d["x0"][i])
        return np.stack(list(pred.values()), -1)

    rows = estimator.predict_rows(d["z_hat_test"], d["lambdas"], d["sigma_n"], d["x_test0"], d["x0"])
    np.testing.assert_allclose(rows, [one(i, d["lambdas"][i]) for i in range(7)], rtol=1e-5)
    groups = np.stack([d["lambdas"], d["lambdas"][::-1]], axis=1)  # (7, 2, 3)
    grouped = estimator.predict_rows(d["z_hat_test"], groups, d["sigma_n"], d["x_test0"], d["x0"], size=16)
    assert grouped.shape == (7, 2, 4)
    np.testing.assert_allclose(grouped[:, 0], rows, rtol=1e-5)
    np.testing.assert_allclose(grouped[:, 1], [one(i, d["lambdas"][6 - i]) for i in range(7)], rtol=1e-5)
    np.testing.assert_allclose(predict_split(estimator, d, batch_size=4), rows, rtol=1e-5)


def test_a_first_order_estimator_round_trips_and_is_refused_for_another_order(first_order_run, tmp_path):
    import dataclasses

    from benchmarks.plants.heater import HEATER

    root, estimator = first_order_run
    assert estimator.order == 1 and len(estimator.scaler.z_low) == 2
    loaded = load_estimator(HEATER, root / "run" / "estimator")
    d = esojax.data.load(root / "data", "test")
    args = (d["z_hat_test"][0], d["lambdas"][0], float(d["sigma_n"][0]), d["x_test0"][0], d["x0"][0])
    pred = loaded.predict(*args)
    assert pred["IAE"].shape == (4,)
    np.testing.assert_array_equal(
        np.stack([pred[n] for n in esojax.CRITERIA], -1),
        np.stack(list(estimator.predict(*args).values()), -1),
    )
    rows = loaded.predict_rows(
        d["z_hat_test"][:3], d["lambdas"][:3], d["sigma_n"][:3], d["x_test0"][:3], d["x0"][:3]
    )
    assert rows.shape == (3, 4, 4)
    second_order = dataclasses.replace(
        HEATER, order=2, f=lambda p, x1, x2, t: -x2, g=lambda p, x1, x2, t: 1.0
    )
    with pytest.raises(ValueError, match="reads ẑ of 2 channels; plant 'heater' is of order 2"):
        load_estimator(second_order, root / "run" / "estimator")
    with pytest.raises(ValueError, match=r"lambdas must have shape \(\.\.\., 2\)"):
        loaded.predict(args[0], [-25.0, -25.0, -25.0], *args[2:])
