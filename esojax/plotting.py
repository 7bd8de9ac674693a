"""Figures shared by the commands and experiments.

Built on ``matplotlib.figure.Figure``, not pyplot: no global figure registry to close, no GUI
backend chosen, and a faster import (``esojax tune`` start-up).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from esojax.io import atomic_write, require_writable_file

__all__ = [
    "budget_curve",
    "compare_transients",
    "cost_ratios",
    "coverage_curve",
    "landscape",
    "predicted_vs_true",
    "regret_cdf",
    "transient",
]

#: Figure formats a ``plot=`` file may name by its suffix: what matplotlib's Agg, PDF, PS and
#: SVG backends write.
FORMATS = ("png", "pdf", "svg", "eps", "ps", "jpg", "jpeg", "tif", "tiff", "webp")


def figure_path(path, option: str = "plot") -> Path:
    """``path`` of a figure to write, checked before any work: its suffix names a format in
    :data:`FORMATS` and its folder can be written.

    Raises:
      ValueError: naming ``option`` for a suffix that names no format (or none);
      OSError: naming ``option`` for a path that cannot be written.
    """
    path = Path(path)
    suffix = path.suffix.lower().lstrip(".")
    if suffix not in FORMATS:
        raise ValueError(
            f"{option}={path}: the suffix names the figure's format; use one of "
            f"{', '.join('.' + f for f in FORMATS)}"
        )
    return require_writable_file(path, option)


def save(fig: Figure, path, *, dpi: int = 110) -> None:
    """Write ``fig`` atomically in the format ``path``'s suffix names (``.pdf``: a PDF)."""
    fmt = Path(path).suffix.lower().lstrip(".")
    atomic_write(path, lambda f: fig.savefig(f, format=fmt, dpi=dpi))


def subplots(nrows: int = 1, ncols: int = 1, *, figsize=None, **kwargs) -> tuple[Figure, object]:
    """``pyplot.subplots`` without pyplot: a ``Figure`` and its axes."""
    fig = Figure(figsize=figsize)
    return fig, fig.subplots(nrows, ncols, **kwargs)


def transient(record, title: str = "", *, dt: float) -> Figure:
    """x1, u, and the total disturbance d with its estimate d̂ of one loop's record (steps of ``dt``)."""
    t = np.arange(record.x1.shape[-1]) * dt
    fig, axes = subplots(3, 1, figsize=(8, 7), sharex=True)
    axes[0].plot(t, record.x1, lw=1)
    axes[0].set_ylabel("x1")
    axes[1].plot(t, record.u, lw=0.6)
    axes[1].set_ylabel("u")
    axes[2].plot(t, record.d, lw=1, label="d (total disturbance)")
    axes[2].plot(t, record.d_hat, lw=0.8, label="d̂ (the extended state, ẑ_{n+1})", alpha=0.8)
    axes[2].set_ylabel("d")
    axes[2].set_xlabel("t [s]")
    axes[2].legend(loc="upper right")
    return _finish(fig, axes, title)


def _finish(fig, axes, title: str) -> Figure:
    """Grid on every panel, the title on the top one, tight layout."""
    for ax in axes:
        ax.grid(alpha=0.3)
    if title:
        axes[0].set_title(title)
    fig.tight_layout()
    return fig


def predicted_vs_true(pred, true, names, title: str = "") -> Figure:
    """Predicted against true criteria (paper Figs. 7-8), one panel per criterion."""
    fig, axes = subplots(1, len(names), figsize=(4 * len(names), 4))
    for i, (ax, name) in enumerate(zip(axes, names, strict=True)):
        lo, hi = np.percentile(true[:, i], [0, 99.5])
        ax.scatter(true[:, i], pred[:, i], s=2, alpha=0.3)
        ax.plot([lo, hi], [lo, hi], "k--", lw=1)
        ax.set_xlim(lo, hi)
        ax.set_ylim(lo, hi)
        ax.set_xlabel(f"true {name}")
        ax.set_ylabel(f"predicted {name}")
        ax.grid(alpha=0.3)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def landscape(result, title: str = "", truth=None, choices=None) -> Figure:
    """J over λ1 (x) and λ2 = λ3 (y), the paper's Fig. 13 slice, with the chosen Λ marked; for a
    first-order family (Λ of two) the whole landscape over λ1 × λ2.

    ``truth``: a second TuneResult on the same grid (e.g. the ideal one) drawn beside it.
    ``choices``: ``{label: Λ}`` marked on every panel instead of each panel's own arg-min (e.g. the
    NN's, the ideal and the best bandwidth choice on the true landscape).
    """
    results = [result] if truth is None else [truth, result]
    names = [title] if truth is None else ["true J", title or "predicted J"]
    fig, axes = subplots(1, len(results), figsize=(5.5 * len(results), 4.5), squeeze=False)
    for ax, res, name in zip(axes[0], results, names, strict=True):
        axis, grid = _slice(res)
        mesh = ax.pcolormesh(axis, axis, np.log10(grid), shading="nearest", cmap="viridis")
        fig.colorbar(mesh, ax=ax, label="log10 J")
        marks = choices or {"chosen": res.lambdas}
        for z, ((label, lam), style) in enumerate(zip(marks.items(), ("r*", "wo", "c^", "mD"), strict=False)):
            lam = np.sort(np.asarray(lam))
            # the first choice on top: where two coincide, the star stays visible over the circle
            ax.plot(
                *_marker(lam),
                style,
                ms=13 if style == "r*" else 9,
                mec="k",
                zorder=10 - z,
                label=f"{label} {np.round(lam, 1).tolist()}",
            )
        ax.set_xlabel("λ1")
        ax.set_ylabel("λ2 = λ3" if res.candidates.shape[-1] == 3 else "λ2")
        ax.set_title(name)
        ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    return fig


def _slice(res):
    axis = np.unique(res.candidates)
    lookup = {tuple(c): j for c, j in zip(res.candidates.tolist(), res.landscape.tolist(), strict=True)}
    rest = res.candidates.shape[-1] - 1  # λ2 (= λ3)
    grid = np.array([[lookup[tuple(sorted((a,) + (b,) * rest))] for a in axis] for b in axis])
    return axis, grid


def _marker(lam):
    if len(lam) == 2:
        return lam[0], lam[1]
    # Show the choice on the slice: the odd-one-out eigenvalue against the pair.
    if np.isclose(lam[0], lam[1]):
        return lam[2], lam[0]
    return lam[0], lam[2]


def compare_transients(records: dict, title: str = "", *, dt: float) -> Figure:
    """x1 and u of several loops (``{label: StepRecord}``, steps of ``dt``), one colour each."""
    fig, axes = subplots(2, 1, figsize=(9, 6), sharex=True)
    for name, record in records.items():
        t = np.arange(record.x1.shape[-1]) * dt
        axes[0].plot(t, record.x1, lw=1, label=name)
        axes[1].plot(t, record.u, lw=0.5, alpha=0.8, label=name)
    axes[0].set_ylabel("x1")
    axes[1].set_ylabel("u")
    axes[1].set_xlabel("t [s]")
    axes[0].legend(loc="upper right", fontsize=8)
    return _finish(fig, axes, title)


def regret_cdf(regret: np.ndarray, labels, title: str = "") -> Figure:
    """Empirical CDF of the tuning regret ``(systems, weightings)``, one line per weighting."""
    fig, ax = subplots(figsize=(8, 4.5))
    floor = 1e-4  # %: a regret of exactly 0 (the ideal choice) is drawn at the left edge
    for w, label in enumerate(labels):
        r = np.sort(np.maximum(100 * regret[:, w], floor))
        ax.step(r, np.arange(1, len(r) + 1) / len(r), where="post", label=label, lw=1)
    ax.set_xscale("log")
    ax.set_xlabel("regret J_NN / J_ideal − 1 [%]")
    ax.set_ylabel("share of systems")
    ax.axvline(1.0, color="k", lw=0.6, ls="--")
    ax.axvline(5.0, color="k", lw=0.6, ls=":")
    ax.legend(fontsize=7, loc="lower right")
    return _finish(fig, [ax], title)


def budget_curve(points, title: str = "") -> Figure:
    """Validation mean MAPE against wall time since the start of the run, ``[(seconds, %), ...]``."""
    fig, ax = subplots(figsize=(7, 4))
    if points:
        t, mape = np.asarray(points, np.float64).T
        ax.plot(t / 60.0, mape, "o-", ms=3)
        ax.set_yscale("log")
    ax.set_xlabel("wall time [min]")
    ax.set_ylabel("validation mean MAPE [%]")
    return _finish(fig, [ax], title)


def cost_ratios(labels, ratios: dict, reference: dict | None = None, title: str = "") -> Figure:
    """Grouped bars of J / J_ideal per weighting: ``ratios {method: (W,)}`` beside ``labels (W,)``;
    ``reference {name: (W,)}`` (a paper's ratios, say) as markers over the bars."""
    fig, ax = subplots(figsize=(8, 4))
    x = np.arange(len(labels))
    width = 0.8 / max(len(ratios), 1)
    for i, (name, values) in enumerate(ratios.items()):
        offset = (i - (len(ratios) - 1) / 2) * width
        ax.bar(x + offset, np.asarray(values) - 1.0, width, bottom=1.0, label=name)
    for name, values in (reference or {}).items():
        ax.plot(x, values, "k_", ms=18, mew=2, label=name)
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_xticks(x, labels, fontsize=8)
    ax.set_ylabel("J / J_ideal")
    ax.legend(fontsize=8)
    return _finish(fig, [ax], title)


def coverage_curve(levels, coverage, labels, title: str = "") -> Figure:
    """Observed against nominal coverage of the J interval: ``levels (L,)``, ``coverage (L, W)``
    one line per weighting of ``labels (W,)``, beside the diagonal a calibrated estimator follows."""
    fig, ax = subplots(figsize=(5.5, 5))
    levels = np.asarray(levels)
    ax.plot([0, 1], [0, 1], "k--", lw=1, label="calibrated")
    for w, label in enumerate(labels):
        ax.plot(levels, np.asarray(coverage)[:, w], "o-", ms=3, label=label)
    ax.set_xlabel("nominal coverage")
    ax.set_ylabel("observed coverage of J")
    ax.set_xlim(0.4, 1.0)
    ax.set_ylim(0.4, 1.0)
    ax.legend(fontsize=7)
    return _finish(fig, [ax], title)
