"""Dataset synthesis: determinism, resumption, divergence handling, bad input."""

import dataclasses
import json
import os
import platform
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import esojax
from esojax import data
from esojax.normalisation import CriteriaNormaliser
from tests import pinned
from tests.script import esojax_command, user_env

REPO = Path(__file__).resolve().parents[1]
SHORT = 1000  # 1 s horizons: the data path is the same, ten times faster


def files(path, split):
    return {p.name: p.read_bytes() for p in sorted((Path(path) / split).glob("*.npy"))}


def make(tmp_path, name, **kw):
    args = dict(plant="m1d", split="train", n=150, seed=0, n_steps=SHORT, shard_size=64, progress=False)
    args |= kw
    out = tmp_path / name
    manifest = data.generate(out=out, **args)
    return out, manifest


def test_shapes_ranges_and_manifest(tmp_path):
    out, manifest = make(tmp_path, "a", n=130, n_steps=10_000)
    d = data.load(out, "train", verify=True)
    assert d["z_hat_test"].shape == (130, 1000, 3)
    assert d["lambdas"].shape == (130, 3) and d["criteria"].shape == (130, 4)
    assert d["params"].shape == (130, 7) and d["sigma_n"].shape == (130,)
    assert d["x_test0"].shape == d["x0"].shape == (130, 2)
    assert all(a.dtype == np.float32 for a in d.values())
    lo, hi = esojax.M1D.param_bounds()
    assert (d["params"] >= lo - 1e-6).all() and (d["params"] <= hi + 1e-6).all()
    assert (d["lambdas"] >= -80).all() and (d["lambdas"] <= -1).all()
    assert (np.abs(d["x0"]) <= np.pi).all() and (d["sigma_n"] <= 0.02).all()
    assert np.isfinite(d["criteria"]).all() and (d["criteria"] > 0).all()
    assert manifest["count"] == 130 and manifest["complete"]
    assert set(manifest["versions"]) >= {"jax", "numpy", "esojax"}
    assert not (out / "train" / "shards").exists()


def test_sample_is_its_simulation(tmp_path):
    # A stored sample is what simulate gives for its stored inputs (the basic experiment at
    # ω0 = 25 from x_test0): checked for z_hat statistics-free, on a noise-free plant copy.
    quiet = dataclasses.replace(esojax.M1D, name="m1d_quiet", sigma_n_range=(0.0, 0.0))
    out, _ = make(tmp_path, "q", plant=quiet, n=5)
    d = data.load(out, "train")
    basic = esojax.simulate(quiet, d["params"], esojax.bandwidth(25.0, order=2), d["x_test0"], n_steps=SHORT)
    final = esojax.simulate(quiet, d["params"], d["lambdas"], d["x0"], n_steps=SHORT)
    np.testing.assert_allclose(d["z_hat_test"], basic.z_hat, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(d["criteria"], final.criteria_array, rtol=1e-5)


def test_grouped_sample_is_its_simulation(tmp_path):
    quiet = dataclasses.replace(esojax.M1D, name="m1d_quiet", sigma_n_range=(0.0, 0.0))
    out, manifest = make(tmp_path, "g", plant=quiet, n=5, group=3)
    d = data.load(out, "train", verify=True)
    assert d["lambdas"].shape == (5, 3, 3) and d["criteria"].shape == (5, 3, 4)
    assert manifest["config"]["group"] == 3
    assert len(np.unique(d["lambdas"].reshape(-1, 3), axis=0)) == 15  # K distinct Λ per sample
    basic = esojax.simulate(quiet, d["params"], esojax.bandwidth(25.0, order=2), d["x_test0"], n_steps=SHORT)
    np.testing.assert_allclose(d["z_hat_test"], basic.z_hat, rtol=1e-5, atol=1e-5)
    for k in range(3):
        final = esojax.simulate(quiet, d["params"], d["lambdas"][:, k], d["x0"], n_steps=SHORT)
        np.testing.assert_allclose(d["criteria"][:, k], final.criteria_array, rtol=1e-5)


def test_a_group_shares_one_noise_realisation():
    # With noise on, equal Λ within a group give equal criteria: one noise realisation, which is
    # the one an ungrouped sample's final loop draws from the same key.
    inputs = data.draw_inputs(esojax.M1D, 0, "train", np.arange(4), np.zeros(4), group=3)
    inputs["lambdas"] = np.broadcast_to(inputs["lambdas"][:, :1], inputs["lambdas"].shape).copy()
    inputs["sigma_n"] = np.full(4, 0.02, np.float32)
    _, criteria, diverged = data.simulate_samples(esojax.M1D, inputs, SHORT, 64)
    assert not diverged.any()
    np.testing.assert_array_equal(criteria[:, 0], criteria[:, 1])
    np.testing.assert_array_equal(criteria[:, 0], criteria[:, 2])
    ungrouped = {k: v[:, 0] if k == "lambdas" else v for k, v in inputs.items()}
    _, alone, _ = data.simulate_samples(esojax.M1D, ungrouped, SHORT, 64)
    np.testing.assert_allclose(alone, criteria[:, 0], rtol=1e-5)


def test_same_bytes_across_shard_and_chunk_sizes_and_prefix(tmp_path):
    a, _ = make(tmp_path, "a", n=150, shard_size=64, chunk_size=16_384)
    b, _ = make(tmp_path, "b", n=150, shard_size=150, chunk_size=64)
    c, _ = make(tmp_path, "c", n=70, shard_size=32)
    assert files(a, "train") == files(b, "train")
    da, dc = data.load(a, "train"), data.load(c, "train")
    for name in data.ARRAYS:
        np.testing.assert_array_equal(da[name][:70], dc[name])


def test_splits_are_disjoint(tmp_path):
    out, _ = make(tmp_path, "s", n=64)
    data.generate("m1d", "validation", 64, 0, out, n_steps=SHORT, progress=False)
    train, val = data.load(out, "train"), data.load(out, "validation")
    assert not np.isin(train["params"][:, 0], val["params"][:, 0]).any()
    other_seed, _ = make(tmp_path, "t", n=64, seed=1)
    assert not np.isin(train["params"][:, 0], data.load(other_seed, "train")["params"][:, 0]).any()


def test_diverged_samples_are_redrawn_and_counted(tmp_path):
    # g's sign flips over part of this range, and such loops diverge.
    wild = dataclasses.replace(
        esojax.NS, name="ns_wild", param_ranges=dict(esojax.NS.param_ranges, a4=(-1.5, 1.5))
    )
    out, manifest = make(tmp_path, "w", plant=wild, n=100)
    d = data.load(out, "train")
    assert manifest["diverged_redrawn"] > 0
    assert len(d["criteria"]) == 100 and np.isfinite(d["criteria"]).all()
    assert (d["criteria"] < 1e6).all()


def test_keep_diverged_keeps_a_final_loop_that_diverged_as_inf_and_redraws_a_diverged_basic_one(tmp_path):
    wild = dataclasses.replace(
        esojax.NS, name="ns_wild", param_ranges=dict(esojax.NS.param_ranges, a4=(-1.5, 1.5))
    )
    out, manifest = make(tmp_path, "k", plant=wild, n=100, group=4, log_share=1.0, keep_diverged=True)
    d = data.load(out, "train", verify=True)
    lost = ~np.isfinite(d["criteria"])  # (100, 4, 4)
    # A loop that diverged has no finite criterion; the count is of loops.
    np.testing.assert_array_equal(lost.any(-1), lost.all(-1))
    assert manifest["diverged_kept"] == lost.all(-1).sum() > 0
    assert manifest["diverged_redrawn"] > 0 and np.isfinite(d["z_hat_test"]).all()
    assert manifest["config"]["keep_diverged"] is True
    i, k = np.argwhere(lost.all(-1))[0]
    again = esojax.simulate(wild, d["params"][i], d["lambdas"][i, k], d["x0"][i], n_steps=SHORT)
    assert bool(again.diverged)
    # The default still redraws such samples, and its config has no key for it.
    plain = make(tmp_path, "p", plant=wild, n=100, group=4, log_share=1.0)[1]
    assert "keep_diverged" not in plain["config"] and "diverged_kept" not in plain
    assert np.isfinite(data.load(tmp_path / "p", "train")["criteria"]).all()
    with pytest.raises(ValueError, match="keep_diverged must be true or false, got 'yes'"):
        make(tmp_path, "x", keep_diverged="yes")
    assert not (tmp_path / "x").exists()
    # A union with a split that redrew them keeps them where its source did.
    other = make(tmp_path, "o", plant=wild, n=20, seed=1, group=4, log_share=1.0)[0]
    union = data.concatenate([out, other], tmp_path / "u")
    assert union["config"]["keep_diverged"] is True and union["diverged_kept"] == manifest["diverged_kept"]
    assert [s.get("keep_diverged") for s in union["sources"]] == [True, None]


def esojax_cli(*args, **popen):
    return subprocess.Popen([*esojax_command(), *args], env=user_env(), **popen)


def test_sigkill_then_rerun_gives_identical_bytes(tmp_path):
    args = ["generate", "n=640", "shard_size=64", f"n_steps={SHORT}", "progress=false"]
    reference, _ = make(tmp_path, "ref", n=640, shard_size=64)
    out = tmp_path / "killed"
    proc = esojax_cli(*args, f"out={out}", stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    shard_dir = out / "train" / "shards"
    deadline = time.time() + 120
    while time.time() < deadline and len(list(shard_dir.glob("*.json"))) < 3:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done = len(list(shard_dir.glob("*.json"))) - 1  # config.json
    assert 0 < done < 10, "the kill must land mid-run"
    assert not (out / "train" / "manifest.json").exists()
    with pytest.raises(data.DatasetError, match="did not finish"):
        data.load(out, "train")
    rerun = esojax_cli(*args, f"out={out}", stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert rerun.wait() == 0, rerun.stderr.read()
    assert files(out, "train") == files(reference, "train")


def test_corrupt_shard_is_regenerated_not_loaded(tmp_path):
    out = tmp_path / "c"
    kw = dict(n_steps=SHORT, shard_size=64, progress=False)
    partial = data.generate("m1d", "train", 192, 0, out, shard_range=(0, 2), **kw)
    assert partial["complete"] is False
    shard = out / "train" / "shards" / "00001.npy"
    blob = bytearray(shard.read_bytes())
    blob[-100] ^= 0xFF
    shard.write_bytes(bytes(blob))
    data.generate("m1d", "train", 192, 0, out, **kw)
    reference, _ = make(tmp_path, "r", n=192, shard_size=64)
    assert files(out, "train") == files(reference, "train")


def test_truncated_array_is_detected(tmp_path):
    out, _ = make(tmp_path, "t", n=64)
    path = out / "train" / "z_hat_test.npy"
    path.write_bytes(path.read_bytes()[:-1000])
    with pytest.raises(data.DatasetError, match="z_hat_test"):
        data.load(out, "train")


def test_batches_cover_the_split_once_per_epoch(tmp_path):
    out, _ = make(tmp_path, "b", n=100)
    d = data.load(out, "train")
    seen = [b["sigma_n"] for b in data.batches(d, 32, seed=0, epoch=0)]
    assert len(seen) == 3 and all(len(s) == 32 for s in seen)
    assert len(np.unique(np.concatenate(seen))) == 96
    again = [b["sigma_n"] for b in data.batches(d, 32, seed=0, epoch=0)]
    other = [b["sigma_n"] for b in data.batches(d, 32, seed=0, epoch=1)]
    np.testing.assert_array_equal(np.concatenate(seen), np.concatenate(again))
    assert not np.array_equal(np.concatenate(seen), np.concatenate(other))
    first = next(data.batches(d, 32, seed=0, epoch=0))
    rows = [int(np.flatnonzero(d["sigma_n"] == s)[0]) for s in first["sigma_n"]]
    np.testing.assert_array_equal(first["z_hat_test"], d["z_hat_test"][rows])


def test_same_bytes_on_one_and_two_host_devices(tmp_path):
    outs = []
    for devices in ("1", "2"):
        out = tmp_path / f"dev{devices}"
        env = dict(os.environ, PYTHONPATH=str(REPO), JAX_NUM_CPU_DEVICES=devices)
        code = (
            f"import jax, esojax; assert jax.device_count() == {devices}; "
            f"esojax.data.generate('ns', 'test', 200, 3, {str(out)!r}, n_steps={SHORT}, "
            "shard_size=128, progress=False)"
        )
        subprocess.run([sys.executable, "-c", code], env=env, check=True)
        outs.append(files(out, "test"))
    assert outs[0] == outs[1]


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"plant": "cartpole"}, "unknown plant"),
        ({"n": 0}, "n must be"),
        ({"n": -5}, "n must be"),
        ({"split": "holdout"}, "split must be"),
        ({"group": 0}, "group must be"),
        ({"shard_size": 0}, r"shard_size must be a positive integer \(samples per shard\), got 0"),
        ({"n_steps": 1001}, "n_steps must be a positive multiple of 10"),
    ],
)
def test_bad_arguments_write_nothing(tmp_path, kwargs, message):
    args = dict(plant="m1d", split="train", n=10, seed=0, out=tmp_path / "x", progress=False) | kwargs
    with pytest.raises(ValueError, match=message):
        data.generate(**args)
    assert not (tmp_path / "x").exists()


def test_out_that_is_a_file_or_another_configs_data(tmp_path):
    f = tmp_path / "file"
    f.write_text("hello")
    with pytest.raises(data.DatasetError, match="is a file"):
        data.generate("m1d", "train", 10, 0, f, progress=False)
    out, _ = make(tmp_path, "o", n=64)
    before = files(out, "train")
    with pytest.raises(data.DatasetError, match="'m1d' data"):
        data.generate("ns", "validation", 10, 0, out, n_steps=SHORT, progress=False)
    with pytest.raises(data.DatasetError, match="different n"):
        data.generate("m1d", "train", 65, 0, out, n_steps=SHORT, shard_size=64, progress=False)
    assert files(out, "train") == before and not (out / "validation").exists()


def test_an_out_that_cannot_be_written_is_one_line_before_any_work(tmp_path, monkeypatch):
    from esojax import jobs

    f = tmp_path / "file"
    f.write_text("hello")
    with pytest.raises(
        data.DatasetError, match=f"out={f}/sub cannot be made: {f} is a file, not a directory"
    ):
        data.generate("m1d", "train", 10, 0, f / "sub", progress=False)
    # A read-only directory (or file system): what os.access says of it, whoever runs the tests.
    ro = tmp_path / "ro"
    ro.mkdir()
    real = os.access
    monkeypatch.setattr(jobs.os, "access", lambda p, mode: False if Path(p) == ro else real(p, mode))
    for out, message in (
        (ro, f"out={ro} is not writable (permissions or a read-only file system): use another out"),
        (ro / "d", f"out={ro / 'd'} cannot be made: {ro} is not writable"),
    ):
        with pytest.raises(data.DatasetError, match=re.escape(message)):
            data.generate("m1d", "train", 10, 0, out, progress=False)
    assert f.read_text() == "hello" and list(ro.iterdir()) == []


def _of_format(out, version):
    """A train split's manifest at ``out`` (no arrays) of dataset format ``version`` (None: of none)."""
    config = data.dataset_config(esojax.M1D, "train", 8, 0, SHORT, 64)
    config = {k: v for k, v in config.items() if k != "format"}
    config |= {} if version is None else {"format": version}
    path = out / "train" / "manifest.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"config": config, "files": {}, "design": esojax.Design().to_dict()}))
    return path


def test_a_split_of_another_format_or_of_none_is_refused_in_one_line(tmp_path):
    path = _of_format(tmp_path, 1)
    with pytest.raises(data.DatasetError) as refused:
        data.load(tmp_path, "train")
    assert str(refused.value) == (
        f"{path} is a dataset split of format 1; this esojax reads format {data.FORMAT_VERSION} only: "
        "generate it again with this esojax (the same arrays), or use the esojax that made it"
    )
    with pytest.raises(data.DatasetError, match=rf"split of format 1; .*: remove {tmp_path}/train \("):
        data.generate("m1d", "validation", 10, 0, tmp_path, n_steps=SHORT, progress=False)
    assert not (tmp_path / "validation").exists()
    _of_format(tmp_path, None)
    with pytest.raises(data.DatasetError, match=r"is a dataset split of format 0 \(none recorded\)"):
        data.criteria_normaliser(tmp_path)


def test_cli_generate_and_bad_input(tmp_path):
    ok = esojax_cli(
        "generate",
        "plant=ns",
        "split=test",
        "n=64",
        "group=2",
        f"n_steps={SHORT}",
        f"out={tmp_path / 'd'}",
        "progress=false",
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=tmp_path,
    )
    stdout, stderr = ok.communicate()
    assert ok.returncode == 0, stderr
    assert "64 samples" in stdout
    config = json.loads((tmp_path / "d" / "test" / "manifest.json").read_text())["config"]
    assert config["plant"] == "ns" and config["group"] == 2
    assert data.load(tmp_path / "d", "test")["criteria"].shape == (64, 2, 4)
    bad = esojax_cli(
        "generate",
        "n=-1",
        f"out={tmp_path / 'e'}",
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=tmp_path,
    )
    _, stderr = bad.communicate()
    assert bad.returncode == 2 and len(stderr.strip().splitlines()) == 1 and "n must be" in stderr
    assert not (tmp_path / "e").exists()


@pytest.mark.skipif(platform.machine().lower() not in ("x86_64", "amd64"), reason="x86-64 only")
def test_the_instruction_set_class_is_read_as_xla_reads_its_flags(tmp_path):
    cpuinfo = tmp_path / "cpuinfo"
    cpuinfo.write_text("processor\t: 0\nflags\t\t: sse4_2 avx avx2 fma\n\nprocessor\t: 1\n")
    for flags, expected in (
        ("", "fma"),
        ("--xla_cpu_max_isa=AVX2", "fma"),
        ("--xla_cpu_max_isa=avx", "no fma"),  # XLA takes it in any case
        ("--xla_force_host_platform_device_count=2 --xla_cpu_max_isa=SSE4_2", "no fma"),
        ("--xla_cpu_max_isa=AVX --xla_cpu_max_isa=AVX2", "fma"),  # the last one wins, as in XLA
        ("--xla_cpu_max_isa=AVX2 --xla_cpu_max_isa=AVX", "no fma"),
    ):
        assert pinned.isa_class(flags, cpuinfo) == expected, flags
    cpuinfo.write_text("processor\t: 0\nflags\t\t: sse4_2 avx\n")
    assert pinned.isa_class("--xla_cpu_max_isa=AVX2", cpuinfo) == "no fma"  # a cap is no upgrade
    cpuinfo.write_text("processor\t: 0\nmodel name\t: a VM listing no flags\n")
    assert pinned.isa_class("", cpuinfo) is None
    assert pinned.isa_class("", tmp_path / "absent") is None


@pytest.mark.pinned
@pytest.mark.parametrize("case", pinned.SPLIT_CASES)
def test_the_papers_design_gives_the_bytes_made_before_designs(case, tmp_path):
    digests, isa = pinned.split_digests(case, tmp_path), pinned.isa_class()
    if isa is not None:  # pinned for x86-64 CPUs whose instruction set can be told only
        assert digests == pinned.SPLIT_DIGESTS[isa][case]
    plant = case.split("-g")[0]
    manifest = data.manifest(tmp_path, "train")
    assert "design" not in manifest["config"]  # the paper's design: the config lists what differs
    assert data.design_of(tmp_path, "train") == esojax.Design()
    family = esojax.get_plant(plant)
    assert data.criteria_normaliser(tmp_path, family) == family.criteria_normaliser


def test_a_user_family_gets_its_normaliser_fitted_and_recorded_with_the_train_split(tmp_path):
    from benchmarks.plants.pendulum import PENDULUM_SHORT

    data.generate(PENDULUM_SHORT, "train", 64, 0, tmp_path, shard_size=64, progress=False)
    manifest = data.manifest(tmp_path, "train")
    assert manifest["config"]["design"]["horizon"] == 2.0 and manifest["design"]["horizon"] == 2.0
    normaliser = data.criteria_normaliser(tmp_path, PENDULUM_SHORT)
    assert normaliser == CriteriaNormaliser.fit(data.load(tmp_path, "train")["criteria"])
    assert data.load(tmp_path, "train")["z_hat_test"].shape == (64, 200, 3)


def test_a_first_order_split_holds_its_shapes_and_is_its_simulation(first_order_run):
    from benchmarks.plants.heater import HEATER

    root = first_order_run[0]
    d = data.load(root / "data", "train", verify=True)
    n = 192
    assert d["z_hat_test"].shape == (n, 200, 2) and d["lambdas"].shape == (n, 4, 2)
    assert d["x_test0"].shape == d["x0"].shape == (n, 1) and d["criteria"].shape == (n, 4, 4)
    manifest = json.loads((root / "data" / "train" / "manifest.json").read_text())
    assert manifest["config"]["order"] == 1 and manifest["config"]["design"]["horizon"] == 2.0
    i = 7
    basic = esojax.simulate(
        HEATER, d["params"][i], esojax.bandwidth(25.0, order=1), d["x_test0"][i], sigma_n=d["sigma_n"][i]
    )
    assert basic.z_hat.shape == (200, 2)
    # Noise aside (its stream is the sample's), the stored ẑ is the same experiment's.
    assert np.corrcoef(basic.z_hat[:, 1], d["z_hat_test"][i][:, 1])[0, 1] > 0.99
    quiet = dataclasses.replace(HEATER, name="heater_quiet", sigma_n_range=(0.0, 0.0))
    got, _ = data.generate_shard(quiet, 0, "train", 0, 3, group=2)
    final = esojax.simulate(quiet, got["params"][:, None], got["lambdas"], got["x0"][:, None])
    np.testing.assert_allclose(final.criteria_array, got["criteria"], rtol=1e-6)


def test_grid_share_draws_that_share_of_lambda_on_the_grid_and_leaves_the_rest(tmp_path):
    from esojax.design import PAPER
    from esojax.tuning import candidates

    n, group = 400, 8
    mixed = data.draw_inputs(esojax.M1D, 0, "train", np.arange(n), np.zeros(n), group=group, grid_share=0.5)
    plain = data.draw_inputs(esojax.M1D, 0, "train", np.arange(n), np.zeros(n), group=group)
    grid = {tuple(c) for c in candidates(None, PAPER, 3).astype(np.float32)}
    on = np.array([tuple(lam) in grid for lam in mixed["lambdas"].reshape(-1, 3)]).reshape(n, group)
    assert 0.45 < on.mean() < 0.55
    np.testing.assert_array_equal(mixed["lambdas"][~on], plain["lambdas"][~on])  # the uniform draws stay
    for name in ("params", "sigma_n", "x0", "key_final"):
        np.testing.assert_array_equal(mixed[name], plain[name])
    drawn = {tuple(lam) for lam in mixed["lambdas"][on]}
    assert len(drawn) > 500  # spread over the 1 540 candidates, not a few of them
    manifest = data.generate(
        "m1d", "validation", 8, 0, tmp_path, n_steps=SHORT, group=2, grid_share=0.25, progress=False
    )
    assert manifest["config"]["grid_share"] == 0.25
    with pytest.raises(ValueError, match=r"grid_share must be a share in \[0, 1\]"):
        data.generate("m1d", "train", 8, 0, tmp_path / "x", grid_share=1.5, progress=False)
    assert not (tmp_path / "x").exists()


def test_log_share_draws_that_share_of_the_off_grid_lambda_log_uniform(tmp_path):
    n, group = 400, 8
    args = (esojax.M1D, 0, "train", np.arange(n), np.zeros(n))
    plain = data.draw_inputs(*args, group=group, grid_share=0.5)
    mixed = data.draw_inputs(*args, group=group, grid_share=0.5, log_share=0.5)
    low, high = esojax.M1D.design.lambda_bounds
    assert mixed["lambdas"].min() >= low and mixed["lambdas"].max() <= high
    changed = (mixed["lambdas"] != plain["lambdas"]).any(-1)
    # The grid's draws stay, and half of the rest (a quarter of all) are drawn anew.
    assert 0.2 < changed.mean() < 0.3
    for name in ("params", "sigma_n", "x0", "key_final"):
        np.testing.assert_array_equal(mixed[name], plain[name])
    # log|λ| uniform over [log 1, log 80]: its quartiles at 80^(1/4), 80^(1/2), 80^(3/4).
    redrawn = -mixed["lambdas"][changed].ravel()
    np.testing.assert_allclose(
        np.quantile(redrawn, [0.25, 0.5, 0.75]), [80**0.25, 80**0.5, 80**0.75], rtol=0.1
    )
    manifest = data.generate(
        "m1d", "validation", 8, 0, tmp_path, n_steps=SHORT, log_share=0.25, progress=False
    )
    assert manifest["config"]["log_share"] == 0.25
    assert "log_share" not in make(tmp_path, "plain", n=8)[1]["config"]  # earlier splits' configs stay
    with pytest.raises(ValueError, match=r"log_share must be a share in \[0, 1\]"):
        data.generate("m1d", "train", 8, 0, tmp_path / "x", log_share=-0.1, progress=False)
    assert not (tmp_path / "x").exists()


def test_concatenate_mixes_splits_of_other_log_shares_at_their_row_weighted_share(tmp_path):
    a = make(tmp_path, "a", n=30, shard_size=16)[0]
    b = make(tmp_path, "b", seed=1, n=10, shard_size=16, log_share=1.0)[0]
    manifest = data.concatenate([a, b], tmp_path / "ab")
    assert manifest["config"]["log_share"] == 0.25
    assert [s.get("log_share") for s in manifest["sources"]] == [None, 1.0]
    assert len(data.load(tmp_path / "ab", "train", verify=True)["lambdas"]) == 40


def test_concatenate_appends_the_rows_of_splits_of_other_seeds_and_refuses_mismatches(tmp_path):
    fitted = dataclasses.replace(esojax.M1D, criteria_normaliser=None)  # each split fits its own
    kw = dict(n=20, shard_size=16, plant=fitted, group=2)
    a, b = make(tmp_path, "a", **kw)[0], make(tmp_path, "b", seed=1, **kw)[0]
    manifest = data.concatenate([a, b], tmp_path / "ab")
    both = data.load(tmp_path / "ab", "train", verify=True)
    for name, array in both.items():
        np.testing.assert_array_equal(
            array, np.concatenate([data.load(a, "train")[name], data.load(b, "train")[name]])
        )
    assert [(s["seed"], s["count"]) for s in manifest["sources"]] == [(0, 20), (1, 20)]
    assert [s["range"] for s in manifest["shards"]][1:3] == [[16, 20], [20, 36]]
    # The sources' normalisers differ: the union's is fitted on all 40 rows.
    expected = CriteriaNormaliser.fit(both["criteria"]).to_dict()
    assert data.criteria_normaliser(tmp_path / "ab") == CriteriaNormaliser.from_dict(expected)
    with pytest.raises(data.DatasetError, match="holds a split already"):
        data.concatenate([a, b], tmp_path / "ab")
    with pytest.raises(data.DatasetError, match="repeat a seed"):
        data.concatenate([a, a], tmp_path / "aa")
    other = make(tmp_path, "c", seed=2, n=20, shard_size=16, plant=fitted)[0]  # ungrouped
    with pytest.raises(data.DatasetError, match="differs from .* in group"):
        data.concatenate([a, other], tmp_path / "ac")
    assert not (tmp_path / "aa").exists() and not (tmp_path / "ac").exists()


def test_log_cell_mass_is_the_log_uniform_share_nearest_each_grid_value():
    axis = esojax.M1D.design.grid_axis()  # -80 ... -1, 20 values 4.16 apart
    mass = data.log_cell_mass(axis)
    assert mass.shape == (20,) and np.isclose(mass.sum(), 1.0)
    h = (axis[1] - axis[0]) / 2
    np.testing.assert_allclose(mass[-1], np.log(-(axis[-1] - h)) / np.log(80), rtol=1e-12)  # [-3.08, -1]
    np.testing.assert_allclose(mass[0], np.log(80 / -(axis[0] + h)) / np.log(80), rtol=1e-12)
    assert np.all(np.diff(mass) > 0)  # slower values weigh more


def test_grid_log_weights_the_grid_draw_by_the_log_uniform_mass_of_its_cells(tmp_path):
    n, group = 2000, 8
    args = (esojax.M1D, 0, "train", np.arange(n), np.zeros(n))
    plain = data.draw_inputs(*args, group=group, grid_share=0.5, log_share=0.5)
    logged = data.draw_inputs(*args, group=group, grid_share=0.5, log_share=0.5, grid_log=True)
    axis, index = esojax.M1D.design.grid(3)
    candidates = {tuple(c) for c in axis[index].astype(np.float32)}
    on_grid = np.array([tuple(lam) in candidates for lam in plain["lambdas"].reshape(-1, 3)])
    moved = (logged["lambdas"] != plain["lambdas"]).any(-1).ravel()
    assert not moved[~on_grid].any()  # the off-grid draws stay
    assert 0.4 < on_grid.mean() < 0.6 and moved[on_grid].mean() > 0.9
    drawn = logged["lambdas"].reshape(-1, 3)[on_grid]
    assert all(tuple(lam) in candidates for lam in drawn)  # still the candidates, ascending
    for name in ("params", "sigma_n", "x0", "key_final"):
        np.testing.assert_array_equal(logged[name], plain[name])
    # The slowest corner: each of the three at -1 with the mass of [-3.08, -1], 0.257.
    corner = (drawn == axis[-1]).all(-1).mean()
    assert 0.012 < corner < 0.022, corner  # 1.69 %; uniformly over the 1 540: 0.065 %
    assert (plain["lambdas"].reshape(-1, 3)[on_grid] == axis[-1]).all(-1).mean() < 0.003
    manifest = data.generate(
        "m1d", "validation", 8, 0, tmp_path, n_steps=SHORT, grid_share=0.5, grid_log=True, progress=False
    )
    assert manifest["config"]["grid_log"] is True
    assert "grid_log" not in make(tmp_path, "plain", n=8)[1]["config"]  # earlier splits' configs stay
    with pytest.raises(ValueError, match="grid_log must be true or false"):
        data.generate("m1d", "train", 8, 0, tmp_path / "x", grid_log=1, progress=False)
    assert not (tmp_path / "x").exists()
