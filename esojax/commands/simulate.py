"""``esojax simulate``: one closed loop of the configured case, its criteria and a plot."""

from __future__ import annotations

import numpy as np
from omegaconf import DictConfig, OmegaConf

from esojax import plotting
from esojax.config import option, reference_inputs
from esojax.criteria import CRITERIA
from esojax.io import atomic_write
from esojax.observer import bandwidth, observer_gains
from esojax.plants import get_plant
from esojax.simulation import trajectory


def run(cfg: DictConfig) -> dict:
    plant = get_plant(cfg.plant.name)
    params, sigma_n, _, x0 = reference_inputs(plant, cfg)
    if cfg.lambdas is None:  # the basic experiment's observer
        lambdas = np.asarray(bandwidth(plant.design.basic_omega0, plant.order)).tolist()
    else:
        lambdas = OmegaConf.to_container(cfg.lambdas) if OmegaConf.is_config(cfg.lambdas) else cfg.lambdas
    if np.ndim(lambdas) != 1:  # one loop, traced and plotted; batches are esojax.simulate's
        names = ", ".join(f"λ{i + 1}" for i in range(plant.n_lambdas))
        what = {2: "pair", 3: "triple"}[plant.n_lambdas]
        raise ValueError(
            f"lambdas must be one {what} [{names}], got {lambdas}; "
            "to simulate many loops at once call esojax.simulate"
        )
    k = option(cfg, "k", float, optional=True)
    rollout, record = trajectory(
        plant, params, lambdas, x0, sigma_n=sigma_n, seed=option(cfg, "seed", int), k=k
    )
    gains = observer_gains(lambdas)  # float64, from the λ as given
    print(f"plant {plant.name}  λ = {lambdas}  l = {[float(f'{g:.10g}') for g in gains]}")
    if rollout.diverged:
        print(f"the loop DIVERGED (|x| > {plant.design.divergence_bound:g}): criteria are +inf")
    for name in CRITERIA:
        print(f"{name:>6} = {float(rollout.criteria[name]):.6g}")
    if cfg.plot:  # missing folders are made, as for tune and evaluate
        fig = plotting.transient(record, title=f"{plant.name}, λ = {lambdas}", dt=plant.design.dt)
        atomic_write(cfg.plot, lambda f: fig.savefig(f, format="png", dpi=120))
        print(f"figure: {cfg.plot}")
    return {name: float(rollout.criteria[name]) for name in CRITERIA}
