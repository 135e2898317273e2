"""Tests for :mod:`landing_jax.plotting.montecarlo` on synthetic Monte-Carlo sweeps."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from landing_jax.plotting.montecarlo import plot_sweep

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"

# name -> (landing std per axis m, mean offset (2,) m, sea state, wind sigma, wdae)
SCENARIOS = {
    "w1_ss2": (0.06, (-0.02, 0.01), 2, 1.0, False),
    "w1_ss2_wdae": (0.18, (0.05, -0.04), 2, 1.0, True),
    "w1_ss6": (0.10, (0.03, 0.02), 6, 1.0, False),
}


def _wilson(k: int, n: int, z: float = 1.96) -> list[float]:
    """Wilson 95 % interval of a binomial fraction k / n."""
    p = k / n
    centre = (p + z**2 / (2 * n)) / (1 + z**2 / n)
    half = z * np.sqrt(p * (1 - p) / n + z**2 / (4 * n**2)) / (1 + z**2 / n)
    return [float(centre - half), float(centre + half)]


def _scenario_summary(x: np.ndarray, y: np.ndarray, status: np.ndarray, info: dict) -> dict:
    """summary.json entry of one scenario computed with NumPy (None where nothing landed)."""
    landed = status == "landed"
    n, k = int(status.size), int(landed.sum())
    entry = {
        "samples": n,
        "landed": k,
        "no_touchdown": int(np.sum(status == "no_touchdown")),
        "diverged": int(np.sum(status == "diverged")),
        **info,
    }
    if k == 0:
        entry.update(mean_xy=None, cov_xy=None, r50=None, r95=None, r_max=None)
        entry["within"] = {key: {"fraction": None, "ci95": None} for key in ("0.2", "0.45")}
        return entry
    pts = np.stack([x[landed], y[landed]])
    r = np.hypot(*pts)
    entry.update(
        mean_xy=pts.mean(axis=1).tolist(),
        cov_xy=np.cov(pts).tolist(),
        r50=float(np.percentile(r, 50)),
        r95=float(np.percentile(r, 95)),
        r_max=float(r.max()),
    )
    entry["within"] = {}
    for key in ("0.2", "0.45"):
        hits = int(np.sum(r <= float(key)))
        entry["within"][key] = {"fraction": hits / n, "ci95": _wilson(hits, n)}
    return entry


def synthetic_sweep(
    scenarios: dict = SCENARIOS, n: int = 300, empty: tuple[str, ...] = ()
) -> tuple[dict[str, np.ndarray], dict]:
    """Gaussian landing points per scenario with a few non-landed rows, and the matching summary.

    Scenarios named in ``empty`` have no landed sample at all.
    """
    rng = np.random.default_rng(0)
    cols: dict[str, list[np.ndarray]] = {
        k: [] for k in ("scenario", "sample", "status", "x", "y", "radius", "touchdown_time", "touchdown_speed")
    }
    summary: dict = {"scenarios": {}}
    for name, (std, mean, sea_state, sigma, wdae) in scenarios.items():
        status = np.full(n, "landed", dtype=object)
        if name in empty:
            status[:] = "no_touchdown"
            status[::7] = "diverged"
        else:
            status[rng.choice(n, size=7, replace=False)] = "no_touchdown"
            status[np.flatnonzero(status == "landed")[:3]] = "diverged"
        status = status.astype(str)
        xy = rng.normal(mean, std, size=(n, 2))
        xy[status != "landed"] = np.nan
        x, y = xy[:, 0], xy[:, 1]
        cols["scenario"].append(np.full(n, name))
        cols["sample"].append(np.arange(n))
        cols["status"].append(status)
        cols["x"].append(x)
        cols["y"].append(y)
        cols["radius"].append(np.hypot(x, y))
        cols["touchdown_time"].append(np.where(status == "landed", rng.uniform(3.0, 6.0, n), np.nan))
        cols["touchdown_speed"].append(np.where(status == "landed", rng.uniform(0.1, 0.5, n), np.nan))
        info = {"sea_state": sea_state, "wind_sigma": sigma, "wdae": wdae, "start": "hover"}
        summary["scenarios"][name] = _scenario_summary(x, y, status, info)
    landings = {k: np.concatenate(v) for k, v in cols.items()}
    return landings, summary


def _check_pngs(paths: list[Path], out: Path, expected: set[str]) -> None:
    assert {p.name for p in paths} == expected
    assert len(paths) == len(expected)
    assert {p.name for p in out.iterdir()} == expected
    for p in paths:
        assert p.parent == out
        data = p.read_bytes()
        assert data[:8] == PNG_SIGNATURE, p.name
        assert len(data) > 10_000, (p.name, len(data))


def test_plot_sweep_writes_all_figures(tmp_path):
    landings, summary = synthetic_sweep()
    out = tmp_path / "figs" / "sweep"  # created with parents
    paths = plot_sweep(landings, summary, out)
    expected = {
        "scatter_w1_ss2.png",
        "scatter_w1_ss2_wdae.png",
        "scatter_w1_ss6.png",
        "radius_histogram_ss2.png",
        "radius_histogram_ss6.png",
        "xy_histograms.png",
        "wdae_comparison.png",
        "scatter_overview.png",
    }
    _check_pngs(paths, out, expected)
    assert [p.name for p in paths[:3]] == ["scatter_w1_ss2.png", "scatter_w1_ss2_wdae.png", "scatter_w1_ss6.png"]
    assert paths[-1].name == "scatter_overview.png"


def test_plot_sweep_empty_scenario_and_no_wdae_pair(tmp_path):
    scenarios = {k: v for k, v in SCENARIOS.items() if k != "w1_ss2_wdae"}
    landings, summary = synthetic_sweep(scenarios, empty=("w1_ss6",))
    assert summary["scenarios"]["w1_ss6"]["landed"] == 0
    paths = plot_sweep(landings, summary, str(tmp_path))
    expected = {
        "scatter_w1_ss2.png",
        "scatter_w1_ss6.png",
        "radius_histogram_ss2.png",
        "radius_histogram_ss6.png",
        "xy_histograms.png",
        "scatter_overview.png",
    }
    _check_pngs(paths, tmp_path, expected)
    assert not (tmp_path / "wdae_comparison.png").exists()
