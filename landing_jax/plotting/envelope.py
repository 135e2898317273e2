"""Figures of ``landing-jax envelope``: p_safe heat maps per pair of axes, a SHOL-style polar plot.

``envelope_<a>__<b>.png``: for every pair of axes with at least two values each, ``p_safe`` over the
pair (one panel per combination of the other axes, up to ``MAX_PANELS``; beyond that one panel of
the minimum over them), each cell annotated with its ``p_safe``, and the contour where the Wilson
95 % lower bound ``p_safe_lo`` reaches ``level`` (the operating limit one can claim at that
confidence). ``envelope_<a>.png`` for a single axis: ``p_safe`` with its interval against the axis.
``shol_polar.png`` when an axis is a heading or direction (key containing ``heading`` or
``direction``, degrees): ``p_safe`` in polar form, angle = that axis, radius = another axis (a wind
axis when there is one), with the same contour: the shape of a ship-helicopter operating limit.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

MAX_PANELS = 12


def _value(row: dict[str, Any], key: str) -> float:
    v = row.get(key)
    return np.nan if v is None else float(v)


def _grid(rows: list[dict[str, Any]], a: str, b: str, fixed: dict[str, float], field: str,
          reduce_others: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(values of a (A,), values of b (B,), field (A, B)) at ``fixed`` (or the minimum over the rest)."""
    va = np.array(sorted({_value(r, a) for r in rows}))
    vb = np.array(sorted({_value(r, b) for r in rows}))
    grid = np.full((va.size, vb.size), np.nan)
    for r in rows:
        if not reduce_others and any(_value(r, k) != v for k, v in fixed.items()):
            continue
        i, j = np.searchsorted(va, _value(r, a)), np.searchsorted(vb, _value(r, b))
        value = _value(r, field)
        grid[i, j] = value if np.isnan(grid[i, j]) else min(grid[i, j], value)
    return va, vb, grid


def _panels(rows: list[dict[str, Any]], axes: Sequence[str], pair: tuple[str, str]):
    others = [k for k in axes if k not in pair]
    combos = list(itertools.product(*(sorted({_value(r, k) for r in rows}) for k in others)))
    if len(combos) <= MAX_PANELS:
        return [(dict(zip(others, c)), False) for c in combos]
    return [({}, True)]


def _label(fixed: dict[str, float], reduced: bool, others: Sequence[str]) -> str:
    if reduced:
        return f"minimum over {', '.join(others)}"
    return ", ".join(f"{k} = {v:g}" for k, v in fixed.items())


def _varying_axes(rows: list[dict[str, Any]], axes: Sequence[str]) -> list[str]:
    """The axes with two values or more among ``rows``."""
    return [k for k in axes if len({_value(r, k) for r in rows}) >= 2]


def _axis_ticks(ax, va, vb, a: str, b: str) -> None:
    ax.set_xticks(range(va.size), [f"{v:g}" for v in va], fontsize=8)
    ax.set_yticks(range(vb.size), [f"{v:g}" for v in vb], fontsize=8)
    ax.set_xlabel(a)
    ax.set_ylabel(b)


def _pair_figures(rows: list[dict[str, Any]], axes: Sequence[str], draw, colorbar_label: str, title: str,
                  prefix: Path, reduced_suffix: str = "") -> list[Path]:
    """``<prefix>_<a>__<b>.png`` for every pair of axes with two values or more: one panel per combination of
    the other axes (``_panels``), each drawn by ``draw(ax, pair, fixed, reduced)``, which returns the image
    the colour bar is taken from; returns the paths written."""
    paths = []
    multi = _varying_axes(rows, axes)
    for pair in itertools.combinations(multi, 2):
        panels = _panels(rows, axes, pair)
        n = len(panels)
        ncol = min(4, n)
        nrow = -(-n // ncol)
        fig, grid_axes = plt.subplots(nrow, ncol, figsize=(4.6 * ncol + 1.0, 3.9 * nrow + 0.8), squeeze=False,
                                      layout="constrained")
        others = [k for k in axes if k not in pair]
        image = None
        for ax, (fixed, reduced) in zip(grid_axes.ravel(), panels):
            image = draw(ax, pair, fixed, reduced)
            if others:
                ax.set_title(_label(fixed, reduced, others) + (reduced_suffix if reduced else ""), fontsize=9)
        for ax in grid_axes.ravel()[n:]:
            ax.set_axis_off()
        fig.colorbar(image, ax=grid_axes, shrink=0.8, label=colorbar_label)
        fig.suptitle(title, fontsize=11)
        path = prefix.parent / f"{prefix.name}_{pair[0]}__{pair[1]}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


def _heatmap(ax, va, vb, p, lo, level, a, b, annotate: bool):
    image = ax.imshow(p.T, origin="lower", aspect="auto", vmin=0.0, vmax=1.0, cmap="RdYlGn",
                      extent=(-0.5, va.size - 0.5, -0.5, vb.size - 0.5))
    _axis_ticks(ax, va, vb, a, b)
    if va.size >= 2 and vb.size >= 2 and np.isfinite(lo).any() and np.nanmin(lo) < level <= np.nanmax(lo):
        ax.contour(np.arange(va.size), np.arange(vb.size), np.nan_to_num(lo.T, nan=0.0), levels=[level],
                   colors="k", linewidths=2.0)
    if annotate:
        for i, j in itertools.product(range(va.size), range(vb.size)):
            if np.isfinite(p[i, j]):
                ax.text(i, j, f"{p[i, j]:.2f}", ha="center", va="center", fontsize=7,
                        fontweight="bold" if lo[i, j] >= level else "normal")
    return image


def plot_envelope(rows: list[dict[str, Any]], axes: Sequence[str], level: float, out_dir: str | Path) -> list[Path]:
    """Write the envelope figures for ``rows`` (``envelope.csv`` rows) into ``out_dir``; return their paths."""
    out = Path(out_dir)
    paths: list[Path] = []
    multi = _varying_axes(rows, axes)

    def draw(ax, pair, fixed, reduced):
        va, vb, p = _grid(rows, *pair, fixed, "p_safe", reduced)
        _, _, lo = _grid(rows, *pair, fixed, "p_safe_lo", reduced)
        return _heatmap(ax, va, vb, p, lo, level, *pair, annotate=va.size * vb.size <= 150)

    paths += _pair_figures(rows, axes, draw, "p_safe",
                           f"P(safe landing); black line: Wilson 95 % lower bound = {level:g}", out / "envelope")
    if len(multi) == 1:
        key = multi[0]
        order = np.argsort([_value(r, key) for r in rows])
        x = np.array([_value(rows[i], key) for i in order])
        p, lo, hi = (np.array([_value(rows[i], f) for i in order]) for f in ("p_safe", "p_safe_lo", "p_safe_hi"))
        fig, ax = plt.subplots(figsize=(6.5, 4.2), layout="constrained")
        ax.fill_between(x, lo, hi, alpha=0.3, label="Wilson 95 % interval")
        ax.plot(x, p, "o-", label="p_safe")
        ax.axhline(level, color="k", ls="--", lw=1, label=f"level {level:g}")
        ax.set_xlabel(key)
        ax.set_ylabel("P(safe landing)")
        ax.set_ylim(-0.02, 1.02)
        ax.legend(fontsize=8)
        path = out / f"envelope_{key}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    polar = plot_polar(rows, axes, level, out)
    if polar is not None:
        paths.append(polar)
    return paths


def _angle_axis(axes: Sequence[str]) -> str | None:
    return next((k for k in axes if "heading" in k or "direction" in k), None)


def _edges(v: np.ndarray, floor: float | None = None) -> np.ndarray:
    """Cell edges half-way between the values (beyond the ends by half a step), clipped at ``floor``."""
    if v.size == 1:
        e = np.array([v[0] - 0.5, v[0] + 0.5])
    else:
        mid = 0.5 * (v[1:] + v[:-1])
        e = np.concatenate([[v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]])
    return e if floor is None else np.maximum(e, floor)


def plot_polar(rows: list[dict[str, Any]], axes: Sequence[str], level: float, out_dir: str | Path) -> Path | None:
    """SHOL-style polar plot (angle = the heading/direction axis in degrees, clockwise from north; radius =
    a wind axis if any, else the first other axis), one panel per value of the remaining axes (up to
    ``MAX_PANELS``, else their minimum); None without such an axis or without a second axis."""
    angle = _angle_axis(axes)
    others = [k for k in axes if k != angle]
    if angle is None or not others:
        return None
    radial = next((k for k in others if "wind" in k), others[0])
    rest = [k for k in others if k != radial]
    panels = _panels(rows, axes, (angle, radial))
    n = len(panels)
    ncol = min(3, n)
    nrow = -(-n // ncol)
    fig = plt.figure(figsize=(4.8 * ncol + 1.2, 4.6 * nrow + 0.8), layout="constrained")
    mesh = None
    for k, (fixed, reduced) in enumerate(panels):
        ax = fig.add_subplot(nrow, ncol, k + 1, projection="polar")
        ax.set_theta_zero_location("N")
        ax.set_theta_direction(-1)  # clockwise, as compass headings
        theta, radius, p = _grid(rows, angle, radial, fixed, "p_safe", reduced)
        _, _, lo = _grid(rows, angle, radial, fixed, "p_safe_lo", reduced)
        floor = 0.0 if radius.min() >= 0 else None
        mesh = ax.pcolormesh(np.radians(_edges(theta)), _edges(radius, floor), p.T, vmin=0, vmax=1, cmap="RdYlGn",
                             shading="flat")
        if theta.size >= 2 and radius.size >= 2 and np.nanmin(lo) < level <= np.nanmax(lo):
            ax.contour(np.radians(theta), radius, np.nan_to_num(lo.T, nan=0.0), levels=[level], colors="k",
                       linewidths=2.0)
        ax.tick_params(labelsize=7)
        if rest:
            ax.set_title(_label(fixed, reduced, rest), fontsize=9)
    fig.colorbar(mesh, ax=fig.axes, shrink=0.7, label="p_safe")
    fig.suptitle(f"SHOL-style envelope\nangle = {angle} [deg], radius = {radial}\n"
                 f"black line: Wilson 95 % lower bound = {level:g}", fontsize=10)
    path = Path(out_dir) / "shol_polar.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_difference(rows: list[dict[str, Any]], axes: Sequence[str], out_dir: str | Path, label: str) -> list[Path]:
    """``difference_<a>__<b>.png`` for every pair of axes with two values or more: the paired difference
    ``diff`` of two envelopes' ``p_safe`` (rows of ``envelope.compare_envelopes``), diverging colours,
    each cell annotated; a cell whose 95 % interval excludes 0 in bold with a black frame. Panels over
    the other axes as in ``plot_envelope`` (beyond ``MAX_PANELS``: the largest |diff| over them)."""
    out = Path(out_dir)
    span = max([abs(_value(r, "diff")) for r in rows] + [0.05])

    def draw(ax, pair, fixed, reduced):
        if reduced:  # the largest |diff| over the other axes (_grid keeps the minimum: of -|diff|)
            va, vb, d = _grid([{**r, "neg": -abs(_value(r, "diff"))} for r in rows], *pair, fixed, "neg", True)
            d, significant = -d, np.zeros(d.shape, bool)
        else:
            va, vb, d = _grid(rows, *pair, fixed, "diff", False)
            _, _, lo = _grid(rows, *pair, fixed, "diff_lo", False)
            _, _, hi = _grid(rows, *pair, fixed, "diff_hi", False)
            significant = (lo > 0) | (hi < 0)
        image = ax.imshow(d.T, origin="lower", aspect="auto", vmin=-span, vmax=span, cmap="RdBu",
                          extent=(-0.5, va.size - 0.5, -0.5, vb.size - 0.5))
        _axis_ticks(ax, va, vb, *pair)
        for i, j in itertools.product(range(va.size), range(vb.size)):
            if not np.isfinite(d[i, j]):
                continue
            sig = bool(significant[i, j])
            if va.size * vb.size <= 150:
                ax.text(i, j, f"{d[i, j]:+.2f}", ha="center", va="center", fontsize=7,
                        fontweight="bold" if sig else "normal")
            if sig:
                ax.add_patch(plt.Rectangle((i - 0.5, j - 0.5), 1, 1, fill=False, lw=1.5, ec="k"))
        return image

    return _pair_figures(rows, axes, draw, f"p_safe: {label}",
                         f"Paired difference in P(safe landing), {label}; framed: 95 % interval excludes 0",
                         out / "difference", reduced_suffix=" (|diff|)")
