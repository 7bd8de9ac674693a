"""Beyond the paper: training recipes (model size, learning rate, loss) on one equal budget.

Every recipe trains on the same first ``train_samples`` of the train split for ``epochs``
epochs and is judged by its mean MAPE on the first ``validation_samples`` of the validation
split (the paper's metric; losses of different kinds are not comparable with each other).
"""

from __future__ import annotations

import json
from pathlib import Path

from esojax import data, evaluation
from esojax.config import option
from esojax.estimator import load_estimator
from esojax.experiments.common import paper_split
from esojax.io import atomic_write
from esojax.plants import get_plant
from esojax.plotting import subplots
from esojax.training import TrainConfig, train

__all__ = ["run"]


def run(cfg, out: Path) -> str:
    plant, seed = get_plant(cfg.plant), option(cfg, "seed", int)
    path = Path(cfg.data_root) / plant.name
    for split in ("train", "validation"):
        paper_split(plant, split, path, seed)
    rows = [
        "| recipe | model | lr | schedule | loss | validation MAPE per epoch [%] | samples/s |",
        "|---|---|---|---|---|---|---|",
    ]
    fig, ax = subplots(figsize=(6, 4))
    for name, recipe in cfg.recipes.items():
        config = TrainConfig(
            lr=float(recipe.lr),
            epochs=option(cfg, "epochs", int, 1),
            seed=seed,
            loss=recipe.loss,
            schedule=recipe.schedule,
            max_train=option(cfg, "train_samples", int, 1),
            max_validation=option(cfg, "validation_samples", int, 1),
            calibration_systems=0,  # the table compares validation MAPE; intervals are not used
        )
        run_dir = Path(cfg.runs_root) / name
        train(plant, path, run_dir, model=recipe.model, config=config, progress=False)
        lines = [json.loads(x) for x in (run_dir / "metrics.jsonl").read_text().splitlines()]
        mape = [x["val_mape"] for x in lines]
        speed = sum(x["samples_per_s"] for x in lines) / len(lines)
        rows.append(
            f"| {name} | {recipe.model} | {recipe.lr:g} | {recipe.schedule} | {recipe.loss} | "
            + " → ".join(f"{m:.2f}" for m in mape)
            + f" | {speed:.0f} |"
        )
        ax.plot(range(1, len(mape) + 1), mape, marker="o", label=name)
    ax.set(
        xlabel="epoch",
        ylabel="validation mean MAPE [%]",
        yscale="log",
        title=f"{plant.name}: {cfg.train_samples} train samples, equal epochs",
    )
    ax.legend()
    atomic_write(out / f"{plant.name}_validation_mape.png", lambda f: fig.savefig(f, format="png", dpi=90))
    text = "\n".join(rows) + "\n"
    if cfg.shipped:
        estimator = load_estimator(plant)
        arrays = data.load(path, "validation")
        table = evaluation.accuracy(evaluation.predict_split(estimator, arrays), arrays["criteria"][:])
        info = estimator.info
        text += (
            f"\nShipped {plant.name} estimator ({info['train_config']['loss']} loss, {_stages(info)}): "
            f"mean MAPE {table['mean']['MAPE']:.2f} % on the whole validation split "
            f"({len(arrays['sigma_n'])} samples).\n"
        )
    atomic_write(out / "table.md", lambda f: f.write(text.encode()))
    return text


def _stages(info: dict) -> str:
    """How an estimator was trained, fine-tuning parents first."""
    stage = f"{info['train_config']['epochs']} epochs on {info['train_samples']} train samples"
    if info.get("group", 1) > 1:
        stage += (
            f" of {info['group']} final experiments each (rank_weight "
            f"{info['train_config']['rank_weight']:g})"
        )
    parent = info.get("init")
    return f"{_stages(parent['info'])}, then {stage}" if isinstance(parent, dict) else stage
