"""Figures of the sensitivity and tuning commands."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

DPI = 120


def plot_sensitivity(result: Mapping, path: str | Path) -> Path:
    """Bar chart of the normalised sensitivities ``(p / J) dJ/dp`` (dimensionless), largest first."""
    norm = {k: v for k, v in result["normalised"].items() if v is not None and np.isfinite(v)}
    names = sorted(norm, key=lambda k: -abs(norm[k]))
    fig = Figure(figsize=(max(6.0, 0.45 * len(names) + 2), 4.2))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    vals = [norm[n] for n in names]
    ax.bar(range(len(names)), vals, color=["tab:red" if v > 0 else "tab:blue" for v in vals])
    ax.set_xticks(range(len(names)), names, rotation=60, ha="right")
    ax.axhline(0.0, color="black", lw=0.8)
    ax.set_ylabel("(p / J) dJ/dp")
    ax.set_title(f"{result['scenario']}: sensitivity of {result['metric']} = {result['value']:.4g} "
                 f"({result['samples']} samples)", fontsize=10)
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=DPI)
    return path


def plot_tuning_history(history: Sequence[Mapping], path: str | Path, metric: str) -> Path:
    """The objective on the training seeds against the optimiser step, and the gains."""
    steps = [h["step"] for h in history]
    fig = Figure(figsize=(10, 4))
    FigureCanvasAgg(fig)
    ax, ax2 = fig.subplots(1, 2)
    ax.plot(steps, [h["objective"] for h in history], "o-")
    ax.set_xlabel("step")
    ax.set_ylabel(f"{metric} (training seeds)")
    ax.set_title("objective")
    ax.grid(alpha=0.3)
    for name in history[0]["gains"]:
        ax2.plot(steps, [h["gains"][name] for h in history], label=name)
    ax2.set_yscale("log")
    ax2.set_xlabel("step")
    ax2.set_ylabel("gain")
    ax2.set_title("gains (projected onto the stability conditions)")
    ax2.legend(fontsize=8, ncol=2)
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=DPI)
    return path
