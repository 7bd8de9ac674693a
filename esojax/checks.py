"""Input checks shared by the public API: every failure is a ``ValueError`` naming the argument."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

# Internal: the argument checks esojax's own entry points make; importable, not for users.
__all__: list[str] = []

if TYPE_CHECKING:  # checks imports nothing of esojax: the criteria table and the plants both use it
    from esojax.plants import Plant


def finite_array(name: str, value, trailing: tuple[int, ...] = ()) -> np.ndarray:
    """``value`` as a float64 array whose last axes are ``trailing``, all entries finite."""
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be numeric: {exc}") from None
    if trailing and array.shape[array.ndim - len(trailing) :] != trailing:
        want = "(..., " + ", ".join(map(str, trailing)) + ")"
        raise ValueError(f"{name} must have shape {want}, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} contains NaN or inf")
    return array


def exact_array(name: str, value, shape: tuple[int, ...]) -> np.ndarray:
    """``value`` as a finite float64 array of exactly ``shape`` (no batch axes)."""
    array = finite_array(name, value, shape)
    if array.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {array.shape}")
    return array


def hurwitz_lambdas(value, name: str = "lambdas", size: int | None = 3) -> np.ndarray:
    """Observer eigenvalues ``(..., size)``, each real and strictly negative.

    ``size``: n + 1 for a plant of order n; ``None`` accepts either order's, 3 or 2.
    """
    if size is None:
        lambdas = finite_array(name, value)
        if lambdas.ndim == 0 or lambdas.shape[-1] not in (2, 3):
            raise ValueError(
                f"{name} must have shape (..., 3) or (..., 2) (the n + 1 eigenvalues of "
                f"an order-2 or order-1 ESO), got {lambdas.shape}"
            )
    else:
        lambdas = finite_array(name, value, (size,))
    if lambdas.size == 0:
        raise ValueError(f"{name} is an empty batch: shape {lambdas.shape}")
    if np.any(lambdas >= 0):
        bad = lambdas[lambdas >= 0].ravel()[:3]
        raise ValueError(f"{name} must all be < 0 for a stable (Hurwitz) observer, got {bad.tolist()}")
    return lambdas


def non_negative(name: str, value) -> np.ndarray:
    array = finite_array(name, value)
    if np.any(array < 0):
        raise ValueError(f"{name} must be >= 0, got {array[array < 0].ravel()[:3].tolist()}")
    return array


def positive(name: str, value) -> np.ndarray:
    array = finite_array(name, value)
    if np.any(array <= 0):
        raise ValueError(f"{name} must be > 0, got {array[array <= 0].ravel()[:3].tolist()}")
    return array


def plant_params(plant: Plant, params) -> np.ndarray:
    """A mapping ``{name: (...)}`` or an array ``(..., P)`` -> ``(..., P)`` float64."""
    names = plant.param_names
    if isinstance(params, Mapping):
        missing = [n for n in names if n not in params]
        unknown = [n for n in params if n not in names]
        if missing or unknown:
            raise ValueError(
                f"params for plant {plant.name!r} need exactly {list(names)}; "
                f"missing {missing}, unknown {unknown}"
            )
        columns = [finite_array(f"params[{n!r}]", params[n]) for n in names]
        try:
            columns = np.broadcast_arrays(*columns)
        except ValueError:
            raise ValueError(f"params: shapes {[c.shape for c in columns]} do not broadcast") from None
        return np.stack(columns, axis=-1)
    if hasattr(params, "__dataclass_fields__"):
        return plant_params(plant, {n: getattr(params, n) for n in names})
    return finite_array("params", params, (len(names),))


def batch_shape(**shapes: tuple[int, ...]) -> tuple[int, ...]:
    """The broadcast of the named batch shapes, or a ``ValueError`` listing them."""
    try:
        shape = np.broadcast_shapes(*shapes.values())
    except ValueError:
        listed = ", ".join(f"{k} {v}" for k, v in shapes.items())
        raise ValueError(f"batch shapes do not broadcast: {listed}") from None
    if 0 in shape:
        raise ValueError(f"empty batch: shapes {shapes}")
    return shape


def real_number(name: str, value) -> float:
    """``value`` as one finite float; a string, ``None`` or a bool is refused, naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ValueError(f"{name} must be a number, got {value!r}")
    number = float(value)
    if not np.isfinite(number):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return number


def whole_number(name: str, value, *, minimum: int | None = None) -> int:
    """``value`` as an int (a float only where it is whole), at least ``minimum``."""
    if isinstance(value, float | np.floating) and float(value).is_integer():
        value = int(value)
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if minimum is not None and value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value}")
    return int(value)


def criterion_numbers(name: str, value, known: tuple[str, ...]) -> dict[str, float]:
    """A mapping ``{criterion: number}`` over ``known`` criteria, each entry checked, naming
    ``name[criterion]`` (``weights["IAE"] must be a number, got 'abc'``)."""
    if not isinstance(value, Mapping):
        raise ValueError(f"{name} must be a mapping criterion -> number, got {type(value).__name__}")
    for key in value:
        if key not in known:
            raise ValueError(f"{name}: unknown criterion {key!r}; known: {', '.join(known)}")
    return {k: real_number(f"{name}[{k!r}]", v) for k, v in value.items()}
