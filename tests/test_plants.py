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
        ("tests.plants.broken:NOT_A_PLANT", "is a dict, not a Plant"),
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
    assert get_plant("tests.plants.pendulum:PENDULUM").name == "pendulum"
