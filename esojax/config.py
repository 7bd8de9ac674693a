"""Reading a composed Hydra config (a command's or an experiment's): typed options, each bad one
named in one line before any work."""

from __future__ import annotations

import numpy as np
from omegaconf import DictConfig, OmegaConf

from esojax import distributed
from esojax.plants import Plant

# Internal: what the commands and experiments read from a Hydra config; importable, not for users.
__all__: list[str] = []


def option(cfg: DictConfig, key: str, kind: type, minimum=None, optional: bool = False):
    """``cfg[key]`` (a dotted key) as ``kind`` (int, float or bool), at least ``minimum``.

    An unset value is ``None`` where ``optional``.

    Raises:
      ValueError: naming the override, for a missing, unconvertible or out-of-range value.
    """
    value = OmegaConf.select(cfg, key)
    if value is None:
        if optional:
            return None
        raise ValueError(f"{key} must be set")
    if kind is bool:
        # 1 and 0 as well: YAML and Hydra read them as integers.
        if isinstance(value, bool) or (type(value) is int and value in (0, 1)):
            return bool(value)
        raise ValueError(f"{key} must be true or false (or 1 or 0), got {value!r}")
    try:
        if kind is int and (isinstance(value, bool) or float(value) != int(float(value))):
            raise ValueError
        converted = kind(float(value)) if kind is int else kind(value)
    except (TypeError, ValueError):
        what = "an integer" if kind is int else "a number"
        raise ValueError(f"{key} must be {what}, got {value!r}") from None
    if minimum is not None and converted < minimum:
        raise ValueError(f"{key} must be >= {minimum}, got {value!r}")
    return converted


def criteria_values(cfg: DictConfig, key: str, minimum=None) -> dict[str, float]:
    """``weights`` / ``constraints``: ``{criterion: number}`` of the criteria given (not null),
    each parsed as :func:`option` does (``weights.IAE=abc`` names ``weights.IAE``)."""
    given = OmegaConf.to_container(cfg[key]) if cfg.get(key) is not None else {}
    return {name: option(cfg, f"{key}.{name}", float, minimum) for name, v in given.items() if v is not None}


def criterion_weights(cfg: DictConfig) -> dict[str, float]:
    """``weights``: the criteria J weighs, each a number >= 0; those weighted 0 left out."""
    return {name: value for name, value in criteria_values(cfg, "weights", 0.0).items() if value}


def state(value, name: str) -> list:
    """A plant state given on the command line or in a recording: a list, or one number (a
    first-order plant's ``x0=0.5``) -> a list of floats.

    Raises:
      ValueError: naming ``name`` for anything not numeric.
    """
    value = OmegaConf.to_container(value) if OmegaConf.is_config(value) else value
    try:
        return np.atleast_1d(np.asarray(value, dtype=float)).tolist()
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number or a list of numbers, got {value!r}") from None


def reference_inputs(plant: Plant, cfg: DictConfig) -> tuple[dict, float, list, list]:
    """``(params, sigma_n, x_test0, x0)`` of the configured case, gaps filled from the family.

    A parameter left out is the midpoint of its sampling range; ``x_test0`` / ``x0`` left null
    start at half the top of the x0 range in x1 and at 0 in x2 (order 2); σn null is 0.
    """
    params = OmegaConf.to_container(cfg.params) if cfg.get("params") is not None else {}
    unknown = sorted(set(params) - set(plant.param_names))
    if unknown:
        raise ValueError(
            f"params: unknown parameters {unknown} of plant {plant.name!r}; it has {list(plant.param_names)}"
        )
    params = {n: params.get(n, float(np.mean(plant.param_ranges[n]))) for n in plant.param_names}
    start = [0.5 * float(plant.x0_range[1])] + [0.0] * (plant.order - 1)
    x_test0 = state(cfg.x_test0, "x_test0") if cfg.get("x_test0") is not None else start
    x0 = state(cfg.x0, "x0") if cfg.get("x0") is not None else start
    sigma_n = option(cfg, "sigma_n", float, 0.0, optional=True) or 0.0
    return params, sigma_n, x_test0, x0


def loop_units(cfg: DictConfig):
    """``plant=universal``'s loop from ``order``, ``k``, ``g_hat`` and ``x_scale`` (docs/method.md §7.1).

    Raises:
      ValueError: ``"plant=universal: <what is wrong>"``, naming the option.
    """
    from esojax.units import LoopUnits

    try:
        return LoopUnits(
            option(cfg, "order", int),
            option(cfg, "k", float),
            option(cfg, "g_hat", float),
            option(cfg, "x_scale", float),
        )
    except ValueError as exc:
        raise ValueError(f"plant=universal: {exc}") from None


def estimator_path(cfg: DictConfig):
    """``estimator=DIR`` (or its older name ``checkpoint=DIR``); ``None``: the shipped one."""
    return cfg.get("estimator") or cfg.get("checkpoint")


def join_distributed(cfg: DictConfig) -> bool:
    """``distributed=``, ``coordinator=``, ``num_processes=``, ``process_id=`` (see
    :func:`esojax.distributed.initialize`): join a multi-process run before JAX starts."""

    mode = cfg.get("distributed", "auto")
    mode = {True: "true", False: "false"}.get(mode, mode)
    return distributed.initialize(
        mode,
        coordinator=cfg.get("coordinator"),
        num_processes=option(cfg, "num_processes", int, 1, optional=True),
        process_id=option(cfg, "process_id", int, 0, optional=True),
    )
