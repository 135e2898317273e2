"""Writing figures: the file formats and resolution every drawing command offers (``--format``, ``--dpi``).

Every figure of ``landing_jax.plotting`` goes through ``save``: the file gets the suffix of the format,
raster formats the resolution ``dpi``, vector formats (svg, pdf) carry no date, so the same figure gives
the same file. Fonts are at least ``MIN_FONT_PT`` at the figures' own size (tests/test_figures.py checks
it, and that no text leaves the canvas).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib
from matplotlib.figure import Figure

FORMATS = ("png", "svg", "pdf")
"""File formats of the figures: png (raster, ``dpi``), svg and pdf (vector, for a paper)."""

DEFAULT_FORMAT = "png"
DEFAULT_DPI = 120
"""Resolution of png figures, dots per inch (images inside svg/pdf too); 300 for print."""

MIN_FONT_PT = 8.0
"""No text of a figure is smaller than this, points."""

_METADATA = {"svg": {"Date": None}, "pdf": {"CreationDate": None}, "png": {}}


def check_format(fmt: str, dpi: float) -> None:
    """``ValueError`` (one line) for an unknown format or a resolution that is not positive."""
    if fmt not in FORMATS:
        raise ValueError(f"unknown figure format '{fmt}'; use one of {', '.join(FORMATS)}")
    if not dpi > 0:
        raise ValueError(f"the figure resolution must be positive; got {dpi} dpi")


def with_format(path: str | Path, fmt: str) -> Path:
    """``path`` with the suffix of ``fmt``: ``scatter.png`` -> ``scatter.svg``; a name without a figure
    suffix gets one (``envelope_wind.steady`` -> ``envelope_wind.steady.svg``: its dots are kept)."""
    path = Path(path)
    if path.suffix.lower() in tuple(f".{f}" for f in FORMATS):
        path = path.with_suffix("")
    return path.with_name(f"{path.name}.{fmt}")


def release(fig: Figure) -> None:
    """Free a written figure (pyplot's registry as well when it came from pyplot)."""
    import matplotlib.pyplot as plt

    if plt.fignum_exists(getattr(fig, "number", -1)) and plt.figure(fig.number) is fig:
        plt.close(fig)
    fig.clear()


def save(fig: Figure, path: str | Path, fmt: str = DEFAULT_FORMAT, dpi: float = DEFAULT_DPI) -> Path:
    """Write ``fig`` to ``path`` with the suffix of ``fmt`` (``with_format``; its directory is created),
    then ``release`` it; returns the path written. svg files get a fixed id salt (the same figure, the same
    file)."""
    check_format(fmt, dpi)
    path = with_format(path, fmt)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        with matplotlib.rc_context({"svg.hashsalt": "landing-jax"}):
            fig.savefig(path, dpi=dpi, format=fmt, metadata=_METADATA[fmt])
    finally:
        release(fig)
    return path
