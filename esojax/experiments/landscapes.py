"""Paper Fig. 13: true and predicted cost landscapes over λ1 and λ2 = λ3, and the paper's valley.

The paper (Sec. 6.3): "the valley of the near-optimal performance lies on the line
λ_{1,2} + λ_3 = c" where "only two eigenvalues λi are equal". :func:`valley` checks that on the
true landscape's slice of two equal eigenvalues, under both readings of the notation, beside the
sum of all three eigenvalues over the whole grid (experiments/landscapes/README.md).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

from esojax.config import option
from esojax.estimator import load_estimator
from esojax.experiments.common import compare, setup_plants
from esojax.io import atomic_write
from esojax.plotting import landscape
from esojax.systems import System

__all__ = ["run"]

#: The lines ``w · (λ1, λ2,3) = c`` checked on the slice λ2 = λ3: the paper's as written (the
#: pair's value counted once) and the sum of all three eigenvalues restricted to the slice.
READINGS = {"paper": (1.0, 1.0), "all_three": (1.0, 2.0)}
#: Near-optimal: true J within 2 % of its minimum (the whole-grid check).
NEAR = 1.02


def pair_slice(candidates: np.ndarray, j: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The axis and ``J[p, q]`` on the slice of two equal eigenvalues: ``q`` = λ1 (the odd one,
    columns), ``p`` = λ2 = λ3 (the pair, rows); a non-finite J counts as ``inf``."""
    axis = np.unique(candidates)
    lookup = dict(zip(map(tuple, candidates.tolist()), np.asarray(j).tolist(), strict=True))
    grid = np.array([[lookup[tuple(sorted((q, p, p)))] for q in axis] for p in axis])
    return axis, np.where(np.isfinite(grid), grid, np.inf)


def valley(candidates: np.ndarray, j: np.ndarray) -> dict:
    """Does the valley of ``j`` (J of each sorted candidate) lie on a line, and which?

    On the slice λ2 = λ3: the valley floor is, for each pair value p, the λ1 = q*(p) of least J,
    kept where q* is inside the axis (at an end the grid clips the valley). Returns those
    ``floor`` points ``(N, 2)`` of (q*, p); ``slope``, dλ2,3/dλ1 of the total-least-squares line
    through them, ``rms``, their RMS distance from it, and ``along``, their RMS spread along it;
    for each of :data:`READINGS`, ``c`` (the mean of w · (q*, p)) and ``rms``, the RMS distance
    of the points from the line w · (λ1, λ2,3) = c. A reading that holds has ``rms`` near the free
    line's and ``slope`` −w1/w2 (−1 for the paper's, −1/2 for all three summed).
    ``near``/``sum_range``: the count of the whole grid's candidates within :data:`NEAR` of the
    least J, and the range of their λ1 + λ2 + λ3.
    """
    axis, grid = pair_slice(candidates, j)
    best = np.argmin(grid, axis=1)
    inner = (best > 0) & (best < len(axis) - 1)
    points = np.stack([axis[best[inner]], axis[inner]], axis=1)
    centred = points - points.mean(axis=0)
    _, s, vt = np.linalg.svd(centred, full_matrices=False)
    out = {
        "floor": points,
        "slope": float(vt[0, 1] / vt[0, 0]),
        "rms": float(s[-1] / np.sqrt(len(points))),
        "along": float(s[0] / np.sqrt(len(points))),
    }
    for name, w in READINGS.items():
        c = points @ np.asarray(w)
        out[name] = {"c": float(c.mean()), "rms": float(c.std() / np.linalg.norm(w))}
    j = np.where(np.isfinite(j), j, np.inf)
    sums = candidates[j <= NEAR * j.min()].sum(axis=1)
    out["near"], out["sum_range"] = len(sums), (float(sums.min()), float(sums.max()))
    return out


def valley_row(label: str, v: dict) -> str:
    lo, hi = v["sum_range"]
    paper, three = v["paper"], v["all_three"]
    return (
        f"| {label} | {len(v['floor'])} | "
        f"{v['slope']:.2f} (RMS {v['rms']:.1f} across, {v['along']:.1f} along) | "
        f"{paper['c']:.1f} (RMS {paper['rms']:.1f}) | {three['c']:.1f} (RMS {three['rms']:.1f}) | "
        f"{v['near']} candidates within {100 * (NEAR - 1):.0f} %: Σλ in [{lo:.0f}, {hi:.0f}] |"
    )


VALLEY_HEADER = [
    "| setup (true J) | valley-floor points on λ2 = λ3 | free line: slope dλ2,3/dλ1 | "
    "λ1 + λ2,3 = c (paper, as written; slope −1) | λ1 + 2 λ2,3 = c (all three summed; slope −1/2) | "
    "whole grid: λ1 + λ2 + λ3 of the near-optimal |",
    "|---" * 6 + "|",
]


def _draw_valley(ax, v: dict) -> None:
    """The valley floor and both readings' lines on the true-J panel."""
    limits = ax.get_xlim(), ax.get_ylim()
    ax.plot(*v["floor"].T, "w.", ms=6, label="valley floor")
    q = np.linspace(*limits[0], 2)
    for (name, (w1, w2)), style in zip(READINGS.items(), ("w--", "m:"), strict=True):
        c = v[name]["c"]
        ax.plot(q, (c - w1 * q) / w2, style, lw=1.5, label=f"{w1:g}·λ1 + {w2:g}·λ2,3 = {c:.0f}")
    ax.set_xlim(*limits[0])
    ax.set_ylim(*limits[1])
    ax.legend(loc="upper left", fontsize=7, framealpha=0.6)


def run(cfg, out: Path) -> str:
    weights = OmegaConf.to_container(cfg.weights)
    rows = [
        "| setup | NN Λ | NN true J | ideal Λ | ideal J | best bandwidth J | regret | "
        "rank corr. (pred vs true J) |",
        "|---" * 8 + "|",
    ]
    valleys = list(VALLEY_HEADER)
    plants = setup_plants(cfg.setups)
    for index, s in enumerate(cfg.setups):
        estimator = load_estimator(plants[s.estimator_plant], cfg.checkpoints.get(s.estimator_plant))
        system = System(np.asarray(s.params), float(s.sigma_n), np.asarray(s.x_test0), np.asarray(s.x0))
        r = compare(plants[s.plant], estimator, system, weights, option(cfg, "seed", int))
        pred, true = r["nn"].landscape, r["ideal"].landscape
        v = valley(r["ideal"].candidates, true)
        fig = landscape(r["nn"], title="predicted J", truth=r["ideal"])
        _draw_valley(fig.axes[0], v)
        fig.suptitle(s.label)
        fig.tight_layout()
        atomic_write(
            out / f"landscape_{'abc'[index]}.png", lambda f, fig=fig: fig.savefig(f, format="png", dpi=100)
        )
        finite = np.isfinite(true)
        ranks = lambda a: np.argsort(np.argsort(a))  # noqa: E731
        corr = np.corrcoef(ranks(pred[finite]), ranks(true[finite]))[0, 1]
        j = r["J"]
        rows.append(
            f"| {s.label} | {np.round(r['lambdas']['nn'], 1).tolist()} | {j['nn']:.4g} | "
            f"{np.round(r['lambdas']['ideal'], 1).tolist()} | {j['ideal']:.4g} | {j['bandwidth']:.4g} | "
            f"{100 * (j['nn'] / j['ideal'] - 1):.2f} % | {corr:.3f} |"
        )
        valleys.append(valley_row(s.label, v))
    table = "\n".join(rows) + "\n\n" + "\n".join(valleys) + "\n"
    atomic_write(out / "table.md", lambda f: f.write(table.encode()))
    return table
