"""Every figure kind rendered as svg from synthetic inputs (``plotting.examples``, no JAX compile): no text
leaves the canvas, no font is below 8 pt; the SHOL polar's ring sectors; titles that say only what is drawn;
``axis_label``; ``--format`` / ``--dpi`` and ``plot DIR`` on an envelope."""

from __future__ import annotations

import json

import numpy as np
import pytest
from matplotlib.collections import LineCollection, PatchCollection
from matplotlib.text import Text

from landing_jax.plotting import envelope as penv
from landing_jax.plotting import examples, output
from landing_jax.plotting.labels import axis_label, sigma_text, value_text


@pytest.fixture
def drawn_texts(monkeypatch):
    """Every Text artist drawn while the figures are written: (text, font size pt, window extent, figure
    bbox), both boxes in the pixels of the renderer that drew it (svg: 72 per inch)."""
    seen: list[tuple[str, float, object, object]] = []
    draw = Text.draw

    def record(self, renderer):
        if self.get_visible() and self.get_text().strip() and renderer is not None:
            seen.append((self.get_text(), self.get_fontsize(), self.get_window_extent(renderer),
                         self.get_figure(root=True).bbox.frozen()))
        return draw(self, renderer)

    monkeypatch.setattr(Text, "draw", record)
    return seen


@pytest.mark.parametrize("kind", list(examples.FIGURE_KINDS))
def test_figure_text_on_canvas_and_at_least_8_pt(kind, tmp_path, drawn_texts):
    paths = examples.FIGURE_KINDS[kind](tmp_path, "svg", output.DEFAULT_DPI)
    assert paths and all(p.suffix == ".svg" and p.read_text().lstrip().startswith("<?xml") for p in paths)
    assert drawn_texts
    small = [(t, size) for t, size, _, _ in drawn_texts if size < output.MIN_FONT_PT]
    assert not small, f"{kind}: text below {output.MIN_FONT_PT} pt: {small[:5]}"
    outside = [(t, tuple(np.round(box.extents, 1)), tuple(np.round(canvas.extents, 1)))
               for t, _, box, canvas in drawn_texts
               if box.x0 < canvas.x0 - 1 or box.y0 < canvas.y0 - 1 or box.x1 > canvas.x1 + 1 or box.y1 > canvas.y1 + 1]
    assert not outside, f"{kind}: text leaves the canvas: {outside[:5]}"


def _sectors(rows, axes):
    fig = penv.polar_figure(rows, axes, 0.95)
    ax = fig.axes[0]
    (patches,) = [c for c in ax.collections if isinstance(c, PatchCollection)]
    return fig, ax, patches


@pytest.mark.parametrize("headings", [(0.0, 90.0), tuple(float(h) for h in range(0, 181, 30))],
                         ids=["0,90", "0:180:30"])
def test_shol_polar_draws_ring_sectors_at_the_right_radii_and_angles(headings):
    sea_states = (3, 5)
    rows = examples.envelope_rows(headings=headings, sea_states=sea_states)
    fig, ax, patches = _sectors(rows, ["vessel.sea_state", "vessel.wave_heading_deg"])
    step = headings[1] - headings[0]
    radii = {(3, 5)[j]: (2.0 + 2 * j, 4.0 + 2 * j) for j in range(2)}  # bands half-way between 3 and 5
    paths = patches.get_paths()
    assert len(paths) == len(headings) * len(sea_states)
    for path, (heading, ss) in zip(paths, [(h, s) for h in headings for s in sea_states]):
        vertices = path.vertices[:-1] if np.allclose(path.vertices[0], path.vertices[-1]) else path.vertices
        theta, r = np.degrees(vertices[:, 0]), vertices[:, 1]
        # an annular wedge: every vertex on the inner or the outer circle of its sea-state band ...
        r0, r1 = radii[ss]
        assert set(np.round(r, 9)) == {r0, r1}
        # ... spanning half a step either side of its heading, the arcs sampled finely (curved, not chords)
        np.testing.assert_allclose([theta.min(), theta.max()], [heading - step / 2, heading + step / 2], atol=1e-9)
        outer = theta[np.isclose(r, r1)]
        assert outer.size >= 3 and np.max(np.abs(np.diff(outer))) <= penv.ARC_STEP_DEG + 1e-9
    # on the canvas the outer arc of a band is a circle about the pole: the same distance at every vertex
    fig.draw_without_rendering()
    pole = ax.transData.transform((0.0, ax.get_rorigin()))
    path = paths[0]
    outer = path.vertices[np.isclose(path.vertices[:, 1], 4.0)]
    distance = np.hypot(*(ax.transData.transform(outer) - pole).T)
    assert np.ptp(distance) < 0.5 and distance.min() > 10
    # radius labels at the band centres, angle labels at the headings
    assert [t.get_text() for t in ax.yaxis.get_ticklabels()] == ["3", "5"]
    np.testing.assert_allclose(np.degrees(ax.get_xticks()), headings)


def test_titles_name_the_outline_only_when_drawn():
    rows = examples.envelope_rows(headings=(0.0, 90.0), sea_states=(3, 5), samples=32)
    axes = ["vessel.sea_state", "vessel.wave_heading_deg"]
    for stem, fig in penv.envelope_figures(rows, axes, 0.95):
        title = " ".join(fig.get_suptitle().split())
        assert "black" not in title and "no cell has its Wilson 95 % lower bound ≥ 0.95" in title, stem
        assert "32/32 gives 0.893" in title and "32 samples per cell" in title
        assert not any(c.get_gid() == penv.OUTLINE_GID for ax in fig.axes for c in ax.collections), stem
    rows = examples.envelope_rows(headings=(0.0, 90.0), sea_states=(1, 5), samples=200)
    assert any(r["p_safe_lo"] >= 0.9 for r in rows)
    for stem, fig in penv.envelope_figures(rows, axes, 0.9):
        assert "black outline: cells with Wilson 95 % lower bound ≥ 0.9" in " ".join(fig.get_suptitle().split()), stem
        assert any(isinstance(c, LineCollection) and c.get_gid() == penv.OUTLINE_GID
                   for ax in fig.axes for c in ax.collections), stem
        assert "200 samples per cell" in fig.get_suptitle()
    heat = dict(penv.envelope_figures(rows, axes, 0.9))["envelope_vessel.sea_state__vessel.wave_heading_deg"]
    assert heat.axes[0].get_xlabel() == "sea state (WMO code)"
    assert heat.axes[0].get_ylabel() == "wave heading (deg)"


def test_region_edges_outline_the_cells_inside():
    inside = np.array([[True, False], [True, True]])
    edges = penv.region_edges(inside)
    # the L-shaped region of three cells has a boundary of 8 unit edges
    assert len(edges) == 8 and ("a", 0, 0) in edges and ("b", 0, 1) in edges and ("a", 1, 1) in edges
    assert penv.region_edges(np.zeros((2, 3), bool)) == []


def test_axis_label_words_and_units():
    assert axis_label("vessel.wave_heading_deg") == "wave heading (deg)"
    assert axis_label("vessel.sea_state") == "sea state (WMO code)"
    assert axis_label("wind.steady") == "steady wind (N, N m)"
    assert axis_label("wind.sigma") == "turbulence intensity σ (m/s, rad/s)"
    assert axis_label("wind.sigma", {"turbulence_coupling": "force"}) == "turbulence intensity σ (N, N m)"
    # the fallback reads the unit from the key's suffix
    assert axis_label("initial.hover_height_m") == "hover height (m)"
    assert axis_label("mission.some_time_s") == "some time (s)"
    assert axis_label("saturation.torque_max_N_m") == "torque max (N m)"
    assert axis_label("saturation.thrust_max_N") == "thrust max (N)"
    assert axis_label("controller.rpc.omega_n") == "omega n (rad/s)"  # the configuration reference's unit
    assert axis_label("wind.gust_frequency_radps") == "gust frequency (rad/s)"
    assert value_text("vessel.wave_heading_deg", 90) == "wave heading = 90 deg"
    assert value_text("vessel.sea_state", 5) == "sea state = 5"
    assert sigma_text(8.0) == "turbulence σ = 8 m/s, rad/s"
    assert sigma_text(8.0, {"turbulence_coupling": "force"}) == "turbulence σ = 8 N, N m"


def test_format_suffix_and_dpi(tmp_path):
    assert output.with_format(tmp_path / "scatter.png", "pdf").name == "scatter.pdf"
    assert output.with_format(tmp_path / "envelope_wind.steady", "svg").name == "envelope_wind.steady.svg"
    with pytest.raises(ValueError, match="unknown figure format 'gif'"):
        output.check_format("gif", 120)
    with pytest.raises(ValueError, match="positive"):
        output.check_format("png", 0)
    from PIL import Image

    (low,) = examples.FIGURE_KINDS["envelope-compare"](tmp_path / "low", "png", 60)
    (high,) = examples.FIGURE_KINDS["envelope-compare"](tmp_path / "high", "png", 180)
    with Image.open(low) as small, Image.open(high) as large:
        assert large.size[0] == pytest.approx(3 * small.size[0], abs=3)
    (pdf,) = examples.FIGURE_KINDS["envelope-compare"](tmp_path / "pdf", "pdf", 120)
    assert pdf.read_bytes().startswith(b"%PDF")


def test_plot_redraws_an_envelope_and_refuses_a_bad_format(tmp_path):
    from typer.testing import CliRunner

    from landing_jax.cli import app

    rows = examples.envelope_rows(headings=(0.0, 90.0), sea_states=(3, 5))
    (tmp_path / "envelope.json").write_text(json.dumps({
        "axes": [{"key": "vessel.sea_state", "values": [3, 5]}, {"key": "vessel.wave_heading_deg", "values": [0, 90]}],
        "level": 0.95, "base_config": {"options": {"turbulence_coupling": "drag"}}, "rows": rows}))
    result = CliRunner().invoke(app, ["plot", str(tmp_path), "--format", "svg", "--dpi", "150"])
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in tmp_path.glob("*.svg")) == [
        "envelope_vessel.sea_state__vessel.wave_heading_deg.svg", "shol_polar.svg"]
    for command in (["plot", str(tmp_path)], ["simulate", "--out", str(tmp_path / "s")], ["sweep"], ["envelope"],
                    ["envelope-compare", str(tmp_path), str(tmp_path)], ["sensitivity"], ["tune"],
                    ["reproduce", "--out", str(tmp_path / "r")], ["bench", "--out", str(tmp_path / "b")]):
        bad = CliRunner().invoke(app, [*command, "--format", "gif"])
        assert bad.exit_code == 2 and "unknown figure format 'gif'" in bad.output, (command, bad.output)
        assert len(bad.output.strip().splitlines()) == 1
