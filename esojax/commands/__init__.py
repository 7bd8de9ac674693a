"""One module per ``esojax`` sub-command: ``run(cfg)`` takes the composed Hydra config."""

from __future__ import annotations

from omegaconf import DictConfig, OmegaConf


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
        if not isinstance(value, bool):
            raise ValueError(f"{key} must be true or false, got {value!r}")
        return value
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
