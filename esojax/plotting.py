"""Figures shared by the commands and experiments (matplotlib, Agg backend)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from esojax.simulation import DT  # noqa: E402


def transient(record, title: str = "") -> plt.Figure:
    """x1, u, and the total disturbance d with its estimate d̂ of one loop's record."""
    t = np.arange(record.x1.shape[-1]) * DT
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    axes[0].plot(t, record.x1, lw=1)
    axes[0].set_ylabel("x1")
    axes[1].plot(t, record.u, lw=0.6)
    axes[1].set_ylabel("u")
    axes[2].plot(t, record.d, lw=1, label="d (total disturbance)")
    axes[2].plot(t, record.d_hat, lw=0.8, label="d̂ = ẑ3", alpha=0.8)
    axes[2].set_ylabel("d")
    axes[2].set_xlabel("t [s]")
    axes[2].legend(loc="upper right")
    for ax in axes:
        ax.grid(alpha=0.3)
    if title:
        axes[0].set_title(title)
    fig.tight_layout()
    return fig


def predicted_vs_true(pred, true, names, title: str = "") -> plt.Figure:
    """Predicted against true criteria (paper Figs. 8-9), one panel per criterion."""
    fig, axes = plt.subplots(1, len(names), figsize=(4 * len(names), 4))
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
