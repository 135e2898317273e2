"""Figures of the sensitivity and tuning commands; each writes ``path`` with the suffix of ``fmt``
(``output.save``: png, svg or pdf) and returns the path written."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from landing_jax.plotting import output

DPI = output.DEFAULT_DPI


def plot_sensitivity(result: Mapping, path: str | Path,
                     fmt: str = output.DEFAULT_FORMAT, dpi: float = output.DEFAULT_DPI) -> Path:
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
    ax.set_ylabel("normalised sensitivity (p / J) dJ/dp (-)")
    ax.set_title(f"{result['scenario']}: sensitivity of {result['metric']} = {result['value']:.4g} "
                 f"({result['samples']} samples)", fontsize=10)
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    return output.save(fig, path, fmt, dpi)


def plot_tuning_history(history: Sequence[Mapping], path: str | Path, metric: str,
                        fmt: str = output.DEFAULT_FORMAT, dpi: float = output.DEFAULT_DPI) -> Path:
    """The objective on the training seeds against the optimiser step, and the gains."""
    steps = [h["step"] for h in history]
    fig = Figure(figsize=(10, 4))
    FigureCanvasAgg(fig)
    ax, ax2 = fig.subplots(1, 2)
    ax.plot(steps, [h["objective"] for h in history], "o-")
    ax.set_xlabel("optimiser step")
    ax.set_ylabel(f"{metric} (training seeds)")
    ax.set_title("objective")
    ax.grid(alpha=0.3)
    for name in history[0]["gains"]:
        ax2.plot(steps, [h["gains"][name] for h in history], label=name)
    ax2.set_yscale("log")
    ax2.set_xlabel("optimiser step")
    ax2.set_ylabel("gain (its own unit, log scale)")
    ax2.set_title("gains (projected onto the stability conditions)")
    ax2.legend(fontsize=8, ncol=2)
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    return output.save(fig, path, fmt, dpi)


def plot_sensitivity_heatmap(result: Mapping, path: str | Path,
                             fmt: str = output.DEFAULT_FORMAT, dpi: float = output.DEFAULT_DPI) -> Path:
    """Heat map of the normalised sensitivities ``(p / J) dJ/dp`` (dimensionless): one panel per metric,
    parameters down, scenarios across, on a symmetric log colour scale (linear within +-1e-3)."""
    from matplotlib.colors import SymLogNorm

    scenarios = list(result["scenarios"])
    params = list(result["parameters"])
    metrics = list(result["metrics"])
    fig = Figure(figsize=(3.6 * len(metrics) + 2.5, 0.24 * len(params) + 2.4))
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(metrics), sharey=True, squeeze=False)[0]
    for ax, metric in zip(axes, metrics):
        grid = np.array([[result["scenarios"][s]["normalised"][metric][p] for s in scenarios] for p in params],
                        dtype=float)
        vmax = max(float(np.nanmax(np.abs(grid))) if np.isfinite(grid).any() else 1.0, 1e-2)
        image = ax.imshow(grid, aspect="auto", cmap="RdBu_r", interpolation="nearest",
                          norm=SymLogNorm(linthresh=1e-3, vmin=-vmax, vmax=vmax))
        for (i, j), v in np.ndenumerate(grid):
            if np.isfinite(v) and abs(v) >= 0.01:
                ax.text(j, i, f"{v:.2g}", ha="center", va="center", fontsize=8,
                        color="white" if abs(v) > 0.3 * vmax else "black")
        ax.set_xticks(range(len(scenarios)), scenarios, rotation=50, ha="right", fontsize=8)
        ax.set_yticks(range(len(params)), result.get("labels", params), fontsize=8)
        ax.set_title(f"{metric}", fontsize=9)
        fig.colorbar(image, ax=ax, shrink=0.6, pad=0.02).set_label("(p / J) dJ/dp (-)", fontsize=8)
    fig.suptitle(f"Normalised sensitivities ({result['samples']} samples per scenario, {result['dtype']})",
                 fontsize=10)
    fig.tight_layout()
    return output.save(fig, path, fmt, dpi)


def plot_before_after(tables: Mapping, scenarios: Sequence[str], path: str | Path,
                      radii: Sequence[float] = (0.2, 0.45),
                      fmt: str = output.DEFAULT_FORMAT, dpi: float = output.DEFAULT_DPI) -> Path:
    """Fig. 8-style scatter per scenario: landing points (x, y relative to the deck centre, m) with the
    original gains (grey) and the tuned gains (colour) on the same samples, and the R circles."""
    n = len(scenarios)
    cols = min(3, n)
    rows = -(-n // cols)
    fig = Figure(figsize=(4.2 * cols, 4.0 * rows))
    FigureCanvasAgg(fig)
    axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False)).ravel()
    theta = np.linspace(0, 2 * np.pi, 200)
    for ax, name in zip(axes, scenarios):
        lim = 0.5
        for label, table, style in (("paper gains", tables["before"], dict(color="0.6", s=4)),
                                    ("tuned gains", tables["after"], dict(color="tab:red", s=4))):
            rows_ = (table["scenario"] == name) & (table["status"] == "landed")
            x, y = table["x"][rows_], table["y"][rows_]
            ax.scatter(x, y, label=f"{label} ({rows_.sum()} landed)", alpha=0.6, lw=0, **style)
            if x.size:
                lim = max(lim, 1.1 * float(np.max(np.abs(np.concatenate([x, y])))))
        for r in radii:
            ax.plot(r * np.cos(theta), r * np.sin(theta), "k--" if r == radii[0] else "k-", lw=0.8)
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_aspect("equal")
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.legend(fontsize=8, loc="lower left")
        ax.grid(alpha=0.3)
    for ax in axes[n:]:
        ax.set_visible(False)
    fig.suptitle("Landing points before and after tuning (same samples; circles R = 0.2 m, 0.45 m)", fontsize=10)
    fig.tight_layout()
    return output.save(fig, path, fmt, dpi)
