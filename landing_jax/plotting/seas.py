"""``sea_state.<fmt>``: the spectrum and its components, the response operators, and a 60 s deck-motion record."""

from __future__ import annotations

import textwrap
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from landing_jax.physics import seas
from landing_jax.physics.rao import interpolate_rao
from landing_jax.plotting import output


def plot_sea_state(config: dict, comp: Any, out_dir: str | Path, duration_s: float = 60.0,
                   fmt: str = output.DEFAULT_FORMAT, dpi: float = output.DEFAULT_DPI) -> Path:
    """Write ``sea_state.<fmt>`` (``sea_state_figure``) into ``out_dir``; returns its path."""
    from landing_jax.closed_loop import rao_table

    output.check_format(fmt, dpi)
    fig = sea_state_figure(config, comp, rao_table(config), duration_s)
    return output.save(fig, Path(out_dir) / "sea_state", fmt, dpi)


def sea_state_figure(config: dict, comp: Any, table: Any, duration_s: float = 60.0) -> Figure:
    """The sea-state figure of a config's spectral sea, one sample's components ``comp``
    (``seas.Components``) and the response operators ``table`` (``rao.RAOTable``): the JONSWAP spectrum
    with the components, the operators at the wave heading, and the deck record, the first-order
    ``z_d = z + y_d phi - x_d theta`` of the prescribed motion (eq. (D4)) with roll and pitch of the vessel."""
    ves = config["vessel"]
    hs, tp = seas.sea_state_parameters(ves["sea_state"], ves["significant_wave_height_m"], ves["peak_period_s"])
    gamma = ves["jonswap_gamma"]
    comp = seas.numpy_components(comp)
    fig = Figure(figsize=(8, 10.5), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(3, 1)
    wp = 2 * np.pi / tp
    w = np.linspace(0.2 * wp, 4 * wp, 800)
    ax = axes[0]
    ax.plot(w, seas.jonswap(w, hs, tp, gamma), "k", label=f"JONSWAP Hs {hs:g} m, Tp {tp:g} s, gamma {gamma:g}")
    edges = seas.bin_edges(len(comp.frequency), gamma) * wp
    ax.vlines(comp.frequency, 0, seas.jonswap(comp.frequency, hs, tp, gamma), color="C0", lw=0.6,
              label=f"{len(comp.frequency)} components (equal-energy bins)")
    ax.plot(edges, np.zeros_like(edges), "|", color="C1", ms=8, label="bin edges")
    ax.set_xlabel("wave frequency w (rad/s)")
    ax.set_ylabel("S(w) (m² s/rad)")
    ax.set_title("wave spectrum and the sample's components", fontsize=10)
    ax.legend(fontsize=8)
    amp, _ = interpolate_rao(table, w, ves["wave_heading_deg"])
    ax = axes[1]
    ax.plot(w, amp[:, 0], label="heave (m/m)")
    ax.plot(w, np.degrees(amp[:, 1]), label="roll (deg/m)")
    ax.plot(w, np.degrees(amp[:, 2]), label="pitch (deg/m)")
    ax.set_xlabel("wave frequency w (rad/s)")
    ax.set_ylabel("response amplitude per m of wave\n(m/m, deg/m)")
    # the table's name is its provenance, long: its first clause (the hull), wrapped to the panel's width
    hull = textwrap.fill(textwrap.shorten(table.name.split(";")[0], 170, placeholder=" ..."), 95)
    ax.set_title(f"response operators at wave heading {ves['wave_heading_deg']:g} deg\n{hull}", fontsize=9)
    ax.legend(fontsize=8)
    t = np.arange(0.0, duration_s, 0.05)
    motion = seas.response(comp, t)
    xd, yd, _ = ves["deck_offset_m"]
    deck = motion[:, 0] + yd * motion[:, 1] - xd * motion[:, 2]
    ax = axes[2]
    ax.plot(t, seas.elevation(comp, t), color="0.6", lw=0.8, label="wave elevation at the reference point (m)")
    ax.plot(t, motion[:, 0], label="heave (m)")
    ax.plot(t, deck, label=f"deck heave at r_d = {ves['deck_offset_m']} m (m)")
    ax.plot(t, np.degrees(motion[:, 1]), "--", label="roll (deg)")
    ax.plot(t, np.degrees(motion[:, 2]), "--", label="pitch (deg)")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("displacement (m) and angle (deg)")
    ax.set_title(f"one sample's motion over {duration_s:g} s", fontsize=10)
    ax.legend(fontsize=8, ncol=2)
    return fig
