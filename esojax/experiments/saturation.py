"""Actuator saturation (docs/method.md §1.9, §2.5): as the amplifier's limit ±U tightens, how the
ideal observer eigenvalues move, what keeping the basic experiment's ω0 = 25 costs, and what the
estimator trained without limits (the shipped M1D one) and one fitted on a limited family cost.

Every level is the same family with ``u_limits = (−U, U)`` (``null``: no limit), tuned on the same
systems with the same noise: per system, one basic experiment (seed ``2i``) and every final
experiment on the common noise of seed ``2i + 1`` (``ideal_tune``'s), so the regrets of a level
compare choices on one realisation.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

from esojax.config import option
from esojax.criteria import finite_cost, weight_vector
from esojax.estimator import load_estimator
from esojax.io import atomic_write
from esojax.observer import bandwidth
from esojax.plants import Plant, get_plant
from esojax.plotting import subplots
from esojax.simulation import simulate, trajectory
from esojax.systems import draw_systems
from esojax.tuning import ideal_tune, tune

__all__ = ["run"]

#: The choice of keeping the basic experiment's observer (every eigenvalue −basic_omega0, 25 at M1D's design).
KEPT = "ω0 = 25 kept"


def run(cfg, out: Path) -> str:
    base = get_plant(cfg.plant)
    fitted = cfg.get("fitted") or {}
    family = get_plant(fitted.plant) if fitted.get("estimator") else None  # the fitted estimator's family
    levels = [None if u is None else float(u) for u in cfg.levels]
    weightings = [OmegaConf.to_container(w) for w in cfg.weights]
    seed = option(cfg, "seed", int)
    systems = draw_systems(base, option(cfg, "systems", int, minimum=1), seed)
    # The estimator trained without limits, at every level; a fitted one at its family's level.
    estimators = {"M1D estimator (no limits)": (load_estimator(base, cfg.get("checkpoint")), None)}
    if family is not None:
        if family.u_limits is None or family.u_limits[0] != -family.u_limits[1]:
            raise ValueError(f"fitted.plant {fitted.plant!r} has no symmetric limit ±U to compare at")
        if family.u_limits[1] not in levels:
            raise ValueError(f"fitted.plant {fitted.plant!r} limits ±{family.u_limits[1]:g}: not a level")
        name = f"fitted on {family.name} ({fitted.get('label', 'esojax fit')})"
        estimators[name] = (load_estimator(family, fitted.estimator), family.u_limits[1])
    results = [_level(limited(base, u), u, systems, weightings, estimators) for u in levels]
    atomic_write(out / "results.json", lambda f: f.write(json.dumps(results, indent=1).encode()))
    fig = _figure(results, weightings, list(estimators))
    atomic_write(out / "saturation.png", lambda f: fig.savefig(f, format="png", dpi=100))
    table = _table(results, weightings, list(estimators), len(systems), base)
    atomic_write(out / "table.md", lambda f: f.write(table.encode()))
    return table


def limited(base: Plant, u_max: float | None) -> Plant:
    """``base`` whose input saturates at ±u_max (``None``: no limit), named for its level."""
    if u_max is None:
        return dataclasses.replace(base, name=f"{base.name}_unlimited", u_limits=None, du_max=None)
    return dataclasses.replace(base, name=f"{base.name}_u{u_max:g}", u_limits=(-u_max, u_max), du_max=None)


def _level(plant: Plant, u_max, systems, weightings, estimators) -> dict:
    """Every system at one level: the ideal choice and J per weighting, and the J of ω0 = 25 and of
    each estimator's choice on the ideal's noise."""
    design = plant.design
    alphas = [weight_vector(w) for w in weightings]
    basic = bandwidth(design.basic_omega0, plant.order)
    kept = np.asarray(basic)
    rows = []
    for i, s in enumerate(systems):
        basic_run, record = trajectory(plant, s.params, basic, s.x_test0, sigma_n=s.sigma_n, seed=2 * i)
        binds = bool(u_max is not None and np.abs(record.u).max() >= u_max * (1 - 1e-6))
        truth = ideal_tune(plant, s.params, s.x0, weightings[0], sigma_n=s.sigma_n, seed=2 * i + 1)
        choices = {KEPT: [kept] * len(weightings)}
        for name, (estimator, at) in estimators.items():
            if at is None or at == u_max:
                choices[name] = [
                    tune(estimator, basic_run.z_hat, s.x_test0, s.x0, w, sigma_n=s.sigma_n).lambdas
                    for w in weightings
                ]
        names = list(choices)
        lam = np.stack([lam for name in names for lam in choices[name]])
        final = simulate(plant, s.params, lam, s.x0, sigma_n=s.sigma_n, seed=2 * i + 1, common_noise=True)
        j_final = np.stack([finite_cost(final.criteria_array.astype(np.float64), a) for a in alphas], -1)
        j_final = j_final.reshape(len(names), len(weightings), len(weightings))
        row = {"binds": binds, "ideal": [], "J": {name: [] for name in names}}
        for w, alpha in enumerate(alphas):
            landscape = finite_cost(truth.criteria, alpha)
            best = int(np.argmin(landscape))
            row["ideal"].append(
                {"lambdas": np.sort(truth.candidates[best]).tolist(), "J": float(landscape[best])}
            )
            for n, name in enumerate(names):
                row["J"][name].append(float(j_final[n, w, w]))
        rows.append(row)
    return {"u_max": u_max, "plant": plant.name, "candidates": len(truth.candidates), "systems": rows}


def _regrets(result: dict, name: str, w: int) -> np.ndarray | None:
    """``(systems,)`` regret in % of choice ``name`` for weighting ``w``; ``None`` if not at this level."""
    rows = result["systems"]
    if name not in rows[0]["J"]:
        return None
    return np.array([100 * (r["J"][name][w] / r["ideal"][w]["J"] - 1) for r in rows])


def _ideal_lambdas(result: dict, w: int) -> np.ndarray:
    """``(systems, n + 1)`` the ideal eigenvalues for weighting ``w``, ascending."""
    return np.array([r["ideal"][w]["lambdas"] for r in result["systems"]])


def _label(u_max) -> str:
    return "none" if u_max is None else f"±{u_max:g}"


def _weights_label(weights: dict) -> str:
    return " + ".join(f"{v:g} {k}" if v != 1 else k for k, v in weights.items())


def _figure(results, weightings, estimators):
    x = np.arange(len(results))
    labels = [_label(r["u_max"]) for r in results]
    fig, axes = subplots(len(weightings), 2, figsize=(11, 3.4 * len(weightings)), squeeze=False)
    for w, weights in enumerate(weightings):
        left, right = axes[w]
        lam = np.stack([_ideal_lambdas(r, w) for r in results])  # (levels, systems, n + 1)
        for i in range(lam.shape[-1]):
            q25, q50, q75 = np.percentile(lam[..., i], [25, 50, 75], axis=1)
            left.plot(x, q50, "o-", label=f"λ{i + 1} (median)")
            left.fill_between(x, q25, q75, alpha=0.2)
        left.axhline(-25.0, color="k", lw=0.8, ls=":", label="ω0 = 25")
        left.set_ylabel("ideal eigenvalue")
        left.set_title(f"J = {_weights_label(weights)}: ideal Λ (median, quartiles)", fontsize=9)
        left.legend(fontsize=7)
        for name in [KEPT, *estimators]:
            pts = [(k, _regrets(r, name, w)) for k, r in enumerate(results)]
            pts = [(k, reg) for k, reg in pts if reg is not None]
            ks = [k for k, _ in pts]
            med = [np.median(reg) for _, reg in pts]
            p90 = [np.percentile(reg, 90) for _, reg in pts]
            line = right.plot(ks, med, "o-", label=f"{name}: median")[0]
            right.plot(ks, p90, "s--", color=line.get_color(), alpha=0.6, label=f"{name}: 90th pct")
        right.set_yscale("symlog", linthresh=1.0)
        right.set_ylabel("regret J / J_ideal − 1 [%]")
        right.set_title(f"J = {_weights_label(weights)}: regret against ideal_tune", fontsize=9)
        right.legend(fontsize=6)
        for ax in (left, right):
            ax.set_xticks(x, labels)
            ax.set_xlabel("amplifier limit U (|u| ≤ U)")
            ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def _table(results, weightings, estimators, n: int, base: Plant) -> str:
    lines = [
        f"Saturation: {base.name} with |u| ≤ U, {n} systems from its ranges, ideal_tune over the "
        f"{results[0]['candidates']} distinct candidates at every level; regret J / J_ideal − 1 "
        "(median / 90th pct).",
        "",
        "| U | systems the limit binds in (basic experiment) | "
        + " | ".join(f"J = {_weights_label(w)}: ideal Λ (median) | ω0 = 25 kept" for w in weightings)
        + " |",
        "|---|---|" + "---|---|" * len(weightings),
    ]
    for r in results:
        binds = np.mean([s["binds"] for s in r["systems"]])
        cells = [_label(r["u_max"]), "—" if r["u_max"] is None else f"{100 * binds:.0f} %"]
        for w in range(len(weightings)):
            lam = np.median(_ideal_lambdas(r, w), axis=0)
            cells.append("(" + ", ".join(f"{v:.1f}" for v in lam) + ")")
            cells.append(_pair(_regrets(r, KEPT, w)))
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "Tuned from the basic experiment (regret median / 90th pct):", ""]
    lines.append("| U | estimator | " + " | ".join(f"J = {_weights_label(w)}" for w in weightings) + " |")
    lines.append("|---|---|" + "---|" * len(weightings))
    for name in estimators:
        for r in results:
            regs = [_regrets(r, name, w) for w in range(len(weightings))]
            if regs[0] is not None:
                lines.append(
                    f"| {_label(r['u_max'])} | {name} | " + " | ".join(_pair(g) for g in regs) + " |"
                )
    return "\n".join(lines) + "\n"


def _pair(regret: np.ndarray) -> str:
    return f"{np.median(regret):.2f} % / {np.percentile(regret, 90):.2f} %"
