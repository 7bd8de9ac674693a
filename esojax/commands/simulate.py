"""``esojax simulate``: one closed loop of the configured case, its criteria and a plot."""

from __future__ import annotations

import numpy as np
from omegaconf import DictConfig, OmegaConf

from esojax import plotting
from esojax.commands import option
from esojax.criteria import CRITERIA
from esojax.observer import observer_gains
from esojax.simulation import trajectory


def run(cfg: DictConfig) -> dict:
    params = OmegaConf.to_container(cfg.params)
    rollout, record = trajectory(
        cfg.plant.name, params, cfg.lambdas, cfg.x0, cfg.sigma_n, seed=option(cfg, "seed", int), k=cfg.k
    )
    gains = np.asarray(observer_gains(np.asarray(cfg.lambdas, np.float64)))
    print(f"plant {cfg.plant.name}  λ = {list(cfg.lambdas)}  l = {np.round(gains, 3).tolist()}")
    if rollout.diverged:
        print("the loop DIVERGED (|x| > 1e3): criteria are +inf")
    for name in CRITERIA:
        print(f"{name:>6} = {float(rollout.criteria[name]):.6g}")
    if cfg.plot:
        plotting.transient(record, title=f"{cfg.plant.name}, λ = {list(cfg.lambdas)}").savefig(
            cfg.plot, dpi=120
        )
        print(f"figure: {cfg.plot}")
    return {name: float(rollout.criteria[name]) for name in CRITERIA}
