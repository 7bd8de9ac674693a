import pytest

import esojax
from esojax.plants import get_plant


@pytest.mark.parametrize(
    "path, message",
    [
        (
            "tests.plants.broken:WRONG_SHAPE",
            "plant 'wrong_shape': f must return one scalar per loop, it returned shape (2,)",
        ),
        ("tests.plants.broken:NAN_F", "plant 'nan_f': f returned nan at params"),
        (
            "tests.plants.broken:NOT_A_PLANT",
            "plant 'tests.plants.broken:NOT_A_PLANT' is of type dict, not an esojax.Plant",
        ),
        ("esojax.plants.universal:friction", "is of type function, not an esojax.Plant"),  # not "a int"
        ("esojax.plants.universal:STEP_RISE", "is of type float, not an esojax.Plant"),
        ("tests.plants.broken:dataclasses", "is of type module, not an esojax.Plant"),
        ("tests.plants.broken:MISSING", "cannot be imported"),
        ("no_such_module_anywhere:PLANT", "cannot be imported: No module named 'no_such_module_anywhere'"),
    ],
)
def test_a_wrong_plant_file_is_named_before_any_work(path, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        get_plant(path)


def test_a_plant_object_is_checked_too():
    from tests.plants.broken import NAN_F

    with pytest.raises(ValueError, match="plant 'nan_f': f returned nan"):
        esojax.simulate(NAN_F, {"c1": 5, "c2": 0.5, "c3": 5, "c4": 1, "c5": 0.5}, [-20.0] * 3, [0.1, 0.0])
    assert get_plant("benchmarks.plants.pendulum:PENDULUM").name == "pendulum"


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(x0_range=(0.2, -0.2)), "plant 'm1d': x0_range must be finite with low <= high"),
        (dict(sigma_n_range=(-0.01, 0.01)), "plant 'm1d': sigma_n_range must not be negative"),
        (dict(param_ranges={"b1": 3.0}), "plant 'm1d': param_ranges['b1'] must be two numbers (low, high)"),
        (dict(param_ranges={"b2": (0.0, float("inf"))}), "plant 'm1d': param_ranges['b2'] must be finite"),
    ],
)
def test_a_sampling_range_that_is_reversed_or_not_two_numbers_is_named(change, message):
    import dataclasses

    if "param_ranges" in change:
        change = {"param_ranges": {**esojax.M1D.param_ranges, **change["param_ranges"]}}
    with pytest.raises(ValueError) as refused:
        dataclasses.replace(esojax.M1D, **change)
    assert str(refused.value).startswith(message)


def test_a_second_plant_under_a_taken_name_is_refused():
    import dataclasses

    from esojax.plants import register

    assert register(esojax.M1D) is esojax.M1D  # the same plant again: nothing changes
    with pytest.raises(ValueError, match="a plant named 'm1d' is registered already: give yours another"):
        register(dataclasses.replace(esojax.M1D, g_hat=-10.0))
    assert esojax.get_plant("m1d") is esojax.M1D


def test_get_plant_imports_a_users_family_without_touching_sys_path(tmp_path, monkeypatch):
    import sys

    (tmp_path / "my_family.py").write_text("from benchmarks.plants.pendulum import PENDULUM as P\n")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "path", [p for p in sys.path if p not in ("", str(tmp_path))])
    before = list(sys.path)
    with pytest.raises(ValueError, match="'my_family:P' cannot be imported: No module named 'my_family'"):
        esojax.get_plant("my_family:P")
    assert sys.path == before
    monkeypatch.syspath_prepend(str(tmp_path))  # the caller's choice, as Python's own '' would be
    assert esojax.get_plant("my_family:P").name == "pendulum"
