"""How to train the estimator: one frozen dataclass, the single definition of every option.

``esojax train`` composes it as a structured Hydra config (``train_config`` in
``conf/train.yaml``'s defaults), so ``lr=3e-4`` or ``max_seconds=600`` are typed overrides,
and ``esojax train --help`` lists its fields with their ``help``. Kept free of JAX: the help
is read without loading it.
"""

from __future__ import annotations

import dataclasses
import math

__all__ = ["LOSS_NAMES", "PAPER_RECIPE", "SCHEDULE_NAMES", "SHIPPED_RECIPE", "TrainConfig"]

#: ``loss=`` choices (defined in :data:`esojax.training.LOSSES`).
LOSS_NAMES = ("mse", "mae", "log_mse")
#: ``schedule=`` choices (defined in :data:`esojax.training.SCHEDULES`).
SCHEDULE_NAMES = ("constant", "cosine")


def _option(default, help: str):
    return dataclasses.field(default=default, metadata={"help": help})


#: The paper's recipe (docs/method.md §3.5): its model, Adam at a constant 1e-4 for 100 epochs,
#: here with ``loss=mse`` (the paper names no loss). ``esojax train recipe=paper`` (conf/recipe/).
PAPER_RECIPE = {"model": "paper", "lr": 1e-4, "epochs": 100, "loss": "mse", "schedule": "constant"}
#: The recipe of the shipped estimators' first stage (docs/pretrained.md), :class:`TrainConfig`'s
#: defaults and ``esojax train``'s: the lean model, Adam at 1e-3 on a cosine schedule over 26
#: epochs, the log-ratio loss. 56.6 % against 25.6 % validation MAPE at an equal budget.
SHIPPED_RECIPE = {"model": "lean", "lr": 1e-3, "epochs": 26, "loss": "log_mse", "schedule": "cosine"}


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """The shipped estimators' recipe by default (:data:`SHIPPED_RECIPE`, with ``model="lean"``);
    ``TrainConfig.paper()`` is the paper's (:data:`PAPER_RECIPE`, with ``model="paper"``)."""

    lr: float = _option(1e-3, "Adam's learning rate (the top of the schedule)")
    batch_size: int = _option(128, "samples a step (groups on a grouped split)")
    epochs: int = _option(26, "passes over the train split; the best validation loss is kept")
    seed: int = _option(0, "initial weights and the batch order (an integer >= 0)")
    loss: str = _option(
        "log_mse", "log_mse on log criteria (a relative error, as MAPE is) | mse | mae on the [0, 1] targets"
    )
    rank_weight: float = _option(
        0.0, "grouped data (generate group=K): weight of the within-group log-error term"
    )
    schedule: str = _option("cosine", "cosine (over the epochs) | constant")
    max_train: int | None = _option(None, "first train samples only (quick runs)")
    max_validation: int | None = _option(None, "first validation samples only (quick runs)")
    max_seconds: float | None = _option(None, "time budget: stop after the epoch that passes it")
    fill_budget: bool = _option(
        False,
        "with max_seconds: after each epoch, re-size the epochs (and schedule) to the budget at its rate",
    )
    patience: int | None = _option(None, "stop after this many epochs without a better validation loss")
    calibration_systems: int = _option(
        200, "fresh systems the trained estimator's intervals and familiarity are calibrated on; 0: none"
    )

    def __post_init__(self):
        if not (self.lr > 0 and math.isfinite(self.lr)):
            raise ValueError(f"lr must be a positive number, got {self.lr!r}")
        if not (self.rank_weight >= 0 and math.isfinite(self.rank_weight)):
            raise ValueError(f"rank_weight must be a non-negative number, got {self.rank_weight!r}")
        if isinstance(self.calibration_systems, bool) or not (
            isinstance(self.calibration_systems, int)
            and (self.calibration_systems == 0 or self.calibration_systems >= 2)
        ):
            raise ValueError(
                f"calibration_systems must be 0 or an integer >= 2, got {self.calibration_systems!r}"
            )
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"seed must be an integer >= 0, got {self.seed!r}")
        for name in ("batch_size", "epochs", "max_train", "max_validation", "patience"):
            value = getattr(self, name)
            if value is not None and value < 1:
                raise ValueError(f"{name} must be >= 1, got {value!r}")
        if self.max_seconds is not None and not self.max_seconds > 0:
            raise ValueError(f"max_seconds must be > 0, got {self.max_seconds!r}")
        if self.loss not in LOSS_NAMES:
            raise ValueError(f"loss must be one of {sorted(LOSS_NAMES)}, got {self.loss!r}")
        if self.schedule not in SCHEDULE_NAMES:
            raise ValueError(f"schedule must be one of {list(SCHEDULE_NAMES)}, got {self.schedule!r}")

    @classmethod
    def paper(cls, **changes) -> TrainConfig:
        """The paper's recipe (:data:`PAPER_RECIPE` but its model, which :func:`esojax.train`
        takes as ``model="paper"``), with ``changes``."""
        return cls(**({k: v for k, v in PAPER_RECIPE.items() if k != "model"} | changes))

    @classmethod
    def from_config(cls, cfg) -> TrainConfig:
        """The fields of a composed config (``esojax train``'s), everything else ignored."""
        return cls(**{f.name: cfg[f.name] for f in dataclasses.fields(cls) if f.name in cfg})


def store() -> None:
    """Register :class:`TrainConfig` with Hydra as ``train_config``: typed, every field an override."""
    from hydra.core.config_store import ConfigStore
    from omegaconf import OmegaConf

    node = OmegaConf.structured(TrainConfig)
    OmegaConf.set_readonly(node, False)  # a frozen dataclass; overrides still apply
    ConfigStore.instance().store(name="train_config", node=node)
