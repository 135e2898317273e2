"""Draw the svg figures of docs/guide/figures.md into docs/figures/: one of each kind, from the synthetic
inputs of ``landing_jax.plotting.examples`` (no simulation runs; seconds on a laptop).

    python docs/figures/make_figures.py
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from landing_jax.plotting import examples

HERE = Path(__file__).resolve().parent

# one figure of each kind: the file the guide shows (the first scenario's scatter and histogram only)
KEEP = ("trajectory", "relative_position", "attitude", "controls", "wind", "estimates", "sea_state",
        "scatter_w1_ss2", "radius_histogram_ss2", "xy_histograms", "sea_state_trend", "wdae_comparison",
        "scatter_overview", "envelope_vessel.sea_state__vessel.wave_heading_deg", "envelope_vessel.sea_state",
        "shol_polar", "difference_vessel.sea_state__wind.steady", "sensitivity", "sensitivity_heatmap",
        "tuning_history", "scatter_before_after")


def main(out: Path = HERE) -> list[Path]:
    written = []
    with tempfile.TemporaryDirectory() as tmp:
        for kind, draw in examples.FIGURE_KINDS.items():
            for path in draw(Path(tmp) / kind, "svg", 100):
                if path.stem in KEEP:
                    target = out / path.name
                    target.write_bytes(path.read_bytes())
                    written.append(target)
    missing = set(KEEP) - {p.stem for p in written}
    if missing:
        sys.exit(f"not drawn: {', '.join(sorted(missing))}")
    return written


if __name__ == "__main__":
    for p in main():
        print(f"{p.relative_to(HERE.parent.parent)}  {p.stat().st_size / 1024:.0f} kB")
