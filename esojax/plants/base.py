"""The plant protocol: a chain of integrators of order n = 1 or 2 driven by ``f + g u + d*``.

Order 2 (the paper's, the default): ``x1' = x2, x2' = f + g u + d*``; order 1 (a speed, a
temperature, a level): ``x1' = f + g u + d*`` (docs/method.md §1.1). ``f`` and ``g`` take the
n state components, ``f(p, x1, x2, e)`` or ``f(p, x1, e)``.

A plant is a frozen, hashable description (so it can be a static argument of
``jax.jit``) that bundles pure JAX functions of a parameter pytree with the
sampling ranges the dataset draws from. Adding a plant is one file that builds a
:class:`Plant` plus one Hydra config naming it (``conf/plant/<name>.yaml``).

Time enters ``f``, ``g`` and ``d*`` only through ``e = exogenous(params, t)``, a pytree
of whatever depends on time alone (by default ``e`` is ``t`` itself). The simulator
evaluates ``exogenous`` for all RK4 stage times of a sample in one vectorised op,
outside the chain of steps: put ``sin(ω t)`` there, not in ``f``, and it costs a
fraction as much.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import math
import os
import sys
import traceback
from collections.abc import Callable, Mapping

import jax
import jax.numpy as jnp
import numpy as np

from esojax.design import Design
from esojax.normalisation import CriteriaNormaliser

__all__ = ["Plant", "check_plant", "get_plant", "known_plants", "register"]

Array = jax.Array
#: The plant orders the loop is defined for (docs/method.md §1).
ORDERS = (1, 2)
#: ``f(p, x1, x2, e)``, ``g(p, x1, x2, e)`` (order 2) or ``f(p, x1, e)`` (order 1): per-loop
#: scalars (vmapped by the simulator).
StateFn = Callable[[object, Array, Array, object], Array]
#: ``exogenous(p, t) -> e`` and ``d*(p, e)``: functions of time alone.
TimeFn = Callable[[object, Array], object]


def time_itself(params, t):
    """The default :attr:`Plant.exogenous`: ``e = t``."""
    return t


@dataclasses.dataclass(frozen=True)
class Plant:
    """A plant family of order 1 or 2 with its nominal input gain and sampling ranges.

    Attributes:
      name: registry name, e.g. ``"m1d"``.
      params_type: a ``flax.struct.dataclass`` whose fields are the parameters, in order.
      f, g: drift and input gain, ``(params, x1, x2, e) -> scalar`` (order 1: ``(params, x1, e)``).
      d_star: external disturbance, ``(params, e) -> scalar``.
      g_hat: the controller's and observer's nominal input gain.
      param_ranges: ``{name: (low, high)}`` uniform sampling range of each parameter.
      x0_range: ``(low, high)`` for each component of ``x_test0`` and ``x0`` ``(order,)``.
      sigma_n_range: ``(low, high)`` of the measurement-noise standard deviation.
      exogenous: ``(params, t) -> e``, the time-only signals ``f``, ``g`` and ``d*`` read.
      design: the family's experiment protocol (time scale, basic experiment, λ range, grid);
        the paper's by default.
      criteria_normaliser: how the estimator maps this family's criteria to [0, 1]; ``None``
        (the usual case) fits it on the training split (docs/method.md §6.2).
      order: n, the plant's relative degree: 2 (``x1'' = f + g u + d*``) or 1 (``x1' = …``).
        The ESO has n + 1 states and eigenvalues, ẑ is ``(T, n + 1)``, x0 ``(n,)``.
      u_limits: ``(low, high)``, the actuator's range: the applied input is
        ``clip(u, low, high)`` (docs/method.md §1.9); ``None``: no magnitude limit.
      du_max: the actuator's rate limit, input units per second: the applied input moves by at
        most ``du_max · dt`` per step; ``None``: no rate limit. Plant and observer both receive
        the applied input, and IAC, IACD are of it.
    """

    name: str
    params_type: type
    f: StateFn
    g: StateFn
    d_star: TimeFn
    g_hat: float
    param_ranges: Mapping[str, tuple[float, float]] = dataclasses.field(hash=False)
    x0_range: tuple[float, float]
    sigma_n_range: tuple[float, float]
    exogenous: TimeFn = time_itself
    design: Design = Design()
    criteria_normaliser: CriteriaNormaliser | None = None
    order: int = 2
    u_limits: tuple[float, float] | None = None
    du_max: float | None = None

    def __post_init__(self):
        _check_limits(self)
        if self.order not in ORDERS:
            raise ValueError(f"plant {self.name!r}: order must be one of {ORDERS}, got {self.order!r}")
        if not isinstance(self.design, Design):
            raise ValueError(
                f"plant {self.name!r}: design must be an esojax.Design, got {type(self.design).__name__}"
            )
        names = tuple(f.name for f in dataclasses.fields(self.params_type))
        if tuple(self.param_ranges) != names:
            raise ValueError(
                f"plant {self.name!r}: param_ranges keys {tuple(self.param_ranges)} "
                f"must list the parameters {names} in order"
            )
        if self.g_hat == 0:
            raise ValueError(f"plant {self.name!r}: g_hat must be non-zero")
        ranges = {f"param_ranges[{k!r}]": v for k, v in self.param_ranges.items()}
        ranges |= {"x0_range": self.x0_range, "sigma_n_range": self.sigma_n_range}
        for field, value in ranges.items():
            _check_range(self.name, field, value)
        if self.sigma_n_range[0] < 0:
            raise ValueError(
                f"plant {self.name!r}: sigma_n_range must not be negative, got {self.sigma_n_range}"
            )

    @property
    def limited(self) -> bool:
        """Whether the actuator limits the input (static: the loop is traced without the limiter
        when not, so a family without limits computes what it did before limits existed)."""
        return self.u_limits is not None or self.du_max is not None

    @property
    def n_lambdas(self) -> int:
        """n + 1: the ESO's states, eigenvalues and gains (ẑ channels)."""
        return self.order + 1

    @property
    def param_names(self) -> tuple[str, ...]:
        return tuple(self.param_ranges)

    @property
    def n_params(self) -> int:
        return len(self.param_ranges)

    def disturbance(self, params, t) -> Array:
        """``d*(t)`` for a parameter pytree and times ``t`` (any shape)."""
        return self.d_star(params, self.exogenous(params, t))

    def params_from_array(self, array: Array):
        """``(..., P)`` array in ``param_names`` order -> parameter pytree of ``(...)`` leaves."""
        return self.params_type(*(array[..., i] for i in range(self.n_params)))

    def params_to_array(self, params) -> Array:
        """Parameter pytree -> ``(..., P)`` array."""
        return jnp.stack([getattr(params, n) for n in self.param_names], axis=-1)

    def param_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """``(low (P,), high (P,))`` of the sampling box."""
        lo, hi = zip(*self.param_ranges.values(), strict=True)
        return np.asarray(lo, np.float64), np.asarray(hi, np.float64)


def _check_range(plant: str, field: str, value) -> None:
    """A sampling range: two finite numbers, low <= high; else one line naming the field."""
    try:
        low, high = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"plant {plant!r}: {field} must be two numbers (low, high), got {value!r}") from None
    if not (math.isfinite(low) and math.isfinite(high)) or low > high:
        raise ValueError(f"plant {plant!r}: {field} must be finite with low <= high, got {tuple(value)}")


def _check_limits(plant: Plant) -> None:
    """Validate and normalise ``u_limits`` (a tuple of two floats) and ``du_max`` (a float).

    Raises:
      ValueError: one line naming the plant and the field: not two finite numbers with
        low < high, or a rate limit that is not a finite number > 0.
    """
    if plant.u_limits is not None:
        try:
            low, high = (float(b) for b in plant.u_limits)
        except (TypeError, ValueError):
            raise ValueError(
                f"plant {plant.name!r}: u_limits must be (low, high), two numbers, got {plant.u_limits!r}"
            ) from None
        if not (math.isfinite(low) and math.isfinite(high)):
            raise ValueError(f"plant {plant.name!r}: u_limits must be finite, got {(low, high)}")
        if low >= high:
            raise ValueError(f"plant {plant.name!r}: u_limits must have low < high, got {(low, high)}")
        # Floats in a tuple: hashable (the plant is a static argument of jax.jit) and one repr.
        object.__setattr__(plant, "u_limits", (low, high))
    if plant.du_max is not None:
        try:
            du_max = float(plant.du_max)
        except (TypeError, ValueError):
            raise ValueError(f"plant {plant.name!r}: du_max must be a number, got {plant.du_max!r}") from None
        if not (math.isfinite(du_max) and du_max > 0):
            raise ValueError(f"plant {plant.name!r}: du_max must be a finite number > 0, got {du_max}")
        object.__setattr__(plant, "du_max", du_max)


@functools.lru_cache(maxsize=64)
def check_plant(plant: Plant) -> Plant:
    """Evaluate ``f``, ``g``, ``d*`` at a few points of the plant's ranges: each must give one
    finite value per loop. Catches a user's plant file that is wrong before any long job runs.

    Raises:
      ValueError: naming the plant, the function and what it returned.
    """
    n = 8
    rng = np.random.default_rng(0)
    lo, hi = plant.param_bounds()
    params = plant.params_from_array(jnp.asarray(rng.uniform(lo, hi, (n, plant.n_params)), jnp.float32))
    x = jnp.asarray(rng.uniform(*plant.x0_range, (n, plant.order)), jnp.float32)
    t = jnp.asarray(rng.uniform(0.0, plant.design.horizon, n), jnp.float32)

    def one(p, x, t):
        e = plant.exogenous(p, t)
        return [jnp.asarray(fn) for fn in (plant.f(p, *x, e), plant.g(p, *x, e), plant.d_star(p, e))]

    try:
        values = jax.vmap(one)(params, x, t)
    except Exception as exc:  # whatever the user's code raises, named as the plant's
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        state = ", ".join(f"x{i + 1}" for i in range(plant.order))
        raise ValueError(
            f"plant {plant.name!r}: evaluating f, g and d* failed: {first} (an order-"
            f"{plant.order} plant's f and g take (params, {state}, e))"
        ) from None
    for name, value in zip(("f", "g", "d_star"), values, strict=True):
        if value.shape != (n,):
            raise ValueError(
                f"plant {plant.name!r}: {name} must return one scalar per loop, "
                f"it returned shape {value.shape[1:]}"
            )
        bad = np.flatnonzero(~np.isfinite(np.asarray(value)))
        if bad.size:
            i = int(bad[0])
            at = {
                k: round(float(v), 4)
                for k, v in zip(plant.param_names, np.asarray(plant.params_to_array(params))[i], strict=True)
            }
            raise ValueError(
                f"plant {plant.name!r}: {name} returned {float(value[i])} at params {at}, "
                f"x = {np.round(np.asarray(x[i]), 4).tolist()}, t = {float(t[i]):.4g}"
            )
    return plant


_REGISTRY: dict[str, Plant] = {}


def register(plant: Plant) -> Plant:
    """Make ``plant`` available by name to :func:`get_plant` (and so to the CLI).

    Raises:
      ValueError: another plant is registered under its name (the same object again is a no-op).
    """
    taken = _REGISTRY.get(plant.name)
    if taken is not None and taken is not plant:
        raise ValueError(f"a plant named {plant.name!r} is registered already: give yours another name")
    _REGISTRY[plant.name] = plant
    return plant


def get_plant(plant: str | Plant) -> Plant:
    """Resolve a registered name (``"ns"``), a ``"module:attribute"`` path, or a Plant.

    A plant that is not a registered one is checked once (:func:`check_plant`).

    Raises:
      ValueError: naming the plant when it is unknown, cannot be imported, or is wrong.
    """
    if isinstance(plant, Plant):
        return plant if _REGISTRY.get(plant.name) is plant else check_plant(plant)
    if not isinstance(plant, str):
        raise ValueError(f"plant must be a name or a Plant, got {type(plant).__name__}")
    if plant in _REGISTRY:
        return _REGISTRY[plant]
    if ":" in plant:
        module_name, _, attr = plant.partition(":")
        try:
            found = getattr(importlib.import_module(module_name), attr)
        except Exception as exc:  # no such module or attribute, or the file fails as Python runs it
            hint = _file_path_hint(plant, module_name, attr)
            if hint:
                raise ValueError(hint) from None
            raise ValueError(f"plant {plant!r} cannot be imported: {_import_failure(exc)}") from None
        if not isinstance(found, Plant):
            raise ValueError(f"plant {plant!r} is of type {type(found).__name__}, not an esojax.Plant")
        return check_plant(found)
    if plant == "universal":
        raise ValueError(
            "plant=universal is a loop without a model, for esojax tune plant=universal order= g_hat= k= "
            "(docs/method.md §7.3); its families are universal1 and universal2"
        )
    known = ", ".join(sorted(_REGISTRY))
    raise ValueError(f"unknown plant {plant!r}; known plants: {known} (or 'module:attribute')")


def _file_path_hint(plant: str, module_name: str, attr: str) -> str | None:
    """``plant=my_arm.py:ARM`` (or ``plant=examples/my_arm.py:ARM``) names a file, which Python
    does not import by its path: one line saying what to write instead; ``None`` otherwise."""
    if not module_name.endswith(".py") and "/" not in module_name and os.sep not in module_name:
        return None
    folder, file = os.path.split(os.path.normpath(module_name))
    module = file.removesuffix(".py")
    hint = f"plant={plant} names a file; write plant={module}:{attr}, the module name, run from the folder"
    if not folder:
        return f"{hint} holding {module}.py"
    dotted = folder.replace(os.sep, ".")
    also = "" if os.path.isabs(folder) or ".." in folder else f", or plant={dotted}.{module}:{attr} from here"
    return f"{hint} holding {module}.py ({folder}){also}"


def known_plants() -> tuple[str, ...]:
    return tuple(sorted(_REGISTRY))


def _import_failure(exc: Exception) -> str:
    """``"SyntaxError in my_plant.py line 3: invalid syntax"``: what failed, and where in the user's
    code (the innermost frame outside Python, its packages and esojax; a syntax error's own line)."""
    if isinstance(exc, SyntaxError):
        filename, line = exc.filename, exc.lineno
        message = exc.msg
    else:
        filename, line = None, None
        outside = (sys.prefix, sys.base_prefix, os.path.dirname(os.path.dirname(__file__)) + os.sep, "<")
        for frame, lineno in traceback.walk_tb(exc.__traceback__):
            if not frame.f_code.co_filename.startswith(outside):
                filename, line = frame.f_code.co_filename, lineno
        message = str(exc)
    where = ""
    if filename:
        shown = os.path.relpath(filename) if filename.startswith(os.getcwd() + os.sep) else filename
        where = f" in {shown}" + (f" line {line}" if line else "")
    first = message.strip().splitlines()[0] if message.strip() else ""
    if not where and isinstance(exc, ImportError | AttributeError):
        return first  # "No module named 'x'": the module or attribute named on the command line
    return f"{type(exc).__name__}{where}" + (f": {first}" if first else "")
