"""Synthetic inputs for every figure kind, drawn without running the engine (no JAX compile).

``FIGURE_KINDS`` maps a figure kind to a function ``draw(out_dir, fmt, dpi) -> list[Path]`` that writes
that kind's figures from small synthetic data shaped like the engine's outputs: a sinusoidal trajectory,
Gaussian landing points, an envelope grid whose p_safe falls with sea state and beam seas, a JONSWAP sea's
components. tests/test_figures.py renders each one (text on the canvas, fonts >= 8 pt) and
docs/figures/make_figures.py draws the svg figures of docs/guide/figures.md with them.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from landing_jax.analysis.statistics import wilson_interval

Draw = Callable[[Path, str, float], list[Path]]


def trajectory(n: int = 150, t_end: float = 20.0) -> dict[str, np.ndarray]:
    """A recorded run's arrays (``simulate.trajectory_arrays`` keys), SI units: an approach that decays
    onto the deck, the RPC -> RAC switch at 60 % of the run and a touchdown at 95 %."""
    t = np.linspace(0.0, t_end, n)

    def vec(amp: float, freq: float, shift: float = 0.0) -> np.ndarray:
        return amp * np.stack([np.sin(freq * (t - shift) + k) for k in range(3)], axis=1)

    phase = (t >= 0.6 * t_end).astype(int)
    vessel = np.stack([1.5 * t, 0.5 * np.sin(0.3 * t), 0.2 * np.sin(0.8 * t)], axis=1)
    rel = np.stack([2.0 * np.exp(-0.3 * t), -1.0 * np.exp(-0.3 * t), 0.5 + 2.0 * np.exp(-0.4 * t)], axis=1)
    rel[phase == 1, 2] *= np.linspace(1.0, 0.0, int(phase.sum()))
    euler = vec(0.1, 1.0)
    thrust = 15.0 + 8.0 * np.sin(0.7 * t)
    torque = vec(0.4, 1.3)
    return {
        "t": t, "quad_position_m": vessel + rel, "quad_euler_rad": euler, "quad_omega_body_radps": vec(0.2, 2.0),
        "vessel_position_m": vessel, "vessel_omega_body_radps": vec(0.03, 0.6), "relative_position_m": rel,
        "relative_velocity_mps": np.gradient(rel, t, axis=0), "relative_euler_rad": euler - vec(0.05, 0.6),
        "desired_euler_rad": vec(0.1, 1.0, 0.2), "thrust_command_N": thrust, "thrust_N": np.clip(thrust, 2, 20),
        "torque_command_Nm": torque, "torque_Nm": np.clip(torque, -0.3, 0.3), "wind_force_N": 0.5 + vec(0.2, 3.0),
        "wind_torque_Nm": vec(0.02, 3.0), "mass_estimate_kg": 1.5 + 0.3 * (1 - np.exp(-0.5 * t)),
        "drag_estimate_N_s_per_m": 0.01 * (1 - np.exp(-vec(1.0, 0.1) ** 2)),
        "rot_drag_estimate_N_m_s_per_rad": 0.001 + vec(1e-4, 0.4), "inertia_estimate_kg_m2": 0.02 + vec(2e-3, 0.2),
        "force_bound_estimate": 0.1 * np.log1p(t), "torque_bound_estimate": 0.01 * np.log1p(t), "phase": phase,
        "thrust_min_N": np.asarray(2.0), "thrust_max_N": np.asarray(20.0), "torque_max_Nm": np.asarray(0.3),
        "touchdown_time_s": np.asarray(0.95 * t_end), "relative_position_setpoint_m": np.array([0.0, 0.0, 0.5]),
    }


# name -> (landing std per axis m, mean offset (2,) m, sea state, wind sigma, wdae)
SWEEP_SCENARIOS = {
    "w1_ss2": (0.06, (-0.02, 0.01), 2, 8.0, False),
    "w1_ss2_wdae": (0.16, (0.05, -0.04), 2, 8.0, True),
    "w1_ss4": (0.09, (0.02, 0.02), 4, 8.0, False),
    "w1_ss6": (0.14, (0.03, 0.02), 6, 8.0, False),
}


def sweep(n: int = 120, scenarios: dict = SWEEP_SCENARIOS) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """(landings table, summary.json) of a sweep: Gaussian landing points, a few samples not landed, the
    safe verdict of the 0.45 m pad (``plotting.montecarlo.plot_sweep``'s inputs)."""
    rng = np.random.default_rng(0)
    cols: dict[str, list[np.ndarray]] = {k: [] for k in ("scenario", "sample", "status", "x", "y", "radius", "safe")}
    summary: dict[str, Any] = {"scenarios": {}, "options": {"turbulence_coupling": "drag"}}
    for name, (std, mean, sea_state, sigma, wdae) in scenarios.items():
        status = np.full(n, "landed", dtype=object)
        status[rng.choice(n, size=3, replace=False)] = "no_touchdown"
        status = status.astype(str)
        xy = rng.normal(mean, std, size=(n, 2))
        xy[status != "landed"] = np.nan
        r = np.hypot(xy[:, 0], xy[:, 1])
        landed = status == "landed"
        safe = landed & (r <= 0.45)
        for key, value in (("scenario", np.full(n, name)), ("sample", np.arange(n)), ("status", status),
                           ("x", xy[:, 0]), ("y", xy[:, 1]), ("radius", r), ("safe", safe)):
            cols[key].append(value)
        rl = r[landed]
        hits = {R: int(np.sum(rl <= R)) for R in (0.2, 0.45)}
        within = {f"{R:g}": {"fraction": k / n, "ci95": list(wilson_interval(k, n))} for R, k in hits.items()}
        summary["scenarios"][name] = {
            "samples": n, "landed": int(landed.sum()), "no_touchdown": int(n - landed.sum()), "diverged": 0,
            "sea_state": sea_state, "wind_sigma": sigma, "wdae": wdae, "start": "hover",
            "mean_xy": np.nanmean(xy, axis=0).tolist(), "cov_xy": np.cov(xy[landed].T).tolist(),
            "r50": float(np.percentile(rl, 50)), "r95": float(np.percentile(rl, 95)), "r_max": float(rl.max()),
            "within": within, "safe": int(safe.sum()),
            "p_safe": {"fraction": float(safe.mean()), "ci95": list(wilson_interval(int(safe.sum()), n))},
            "fail_reasons": {"none": int(safe.sum()), "off_pad": int(np.sum(landed & ~safe)),
                             "no_touchdown": int(n - landed.sum())},
        }
    return {k: np.concatenate(v) for k, v in cols.items()}, summary


def envelope_rows(headings: tuple[float, ...] = (0.0, 30.0, 60.0, 90.0, 120.0, 150.0, 180.0),
                  sea_states: tuple[int, ...] = (2, 4, 6), winds: tuple[float, ...] | None = None,
                  samples: int = 64) -> list[dict[str, Any]]:
    """``envelope.csv`` rows over sea state x wave heading (x steady wind): p_safe falls with the sea state
    and towards beam seas; the counts are the rounded ``samples * p`` with their Wilson interval."""
    rows = []
    for ss, heading, wind in itertools.product(sea_states, headings, winds or (None,)):
        p = 1.0 - 0.04 * ss * (1 + 1.5 * math.sin(math.radians(heading))) - (0.1 * wind if wind else 0.0)
        safe = int(round(samples * min(1.0, max(0.0, p))))
        lo, hi = wilson_interval(safe, samples)
        row = {"vessel.sea_state": ss, "vessel.wave_heading_deg": heading}
        if winds:
            row["wind.steady"] = wind
        row.update(samples=samples, safe=safe, p_safe=safe / samples, p_safe_lo=lo, p_safe_hi=hi)
        rows.append(row)
    return rows


def difference_rows(samples: int = 64) -> list[dict[str, Any]]:
    """Rows of ``envelope.compare_envelopes``: a paired difference that grows with the sea state."""
    from landing_jax.analysis.statistics import paired_difference_interval

    rows = []
    for ss, wind in itertools.product((2, 4, 6), (0.0, 0.5, 1.0)):
        only_other, only_base = ss + int(4 * wind), 1
        both = samples - 10 - only_other - only_base
        d, lo, hi = paired_difference_interval(both, only_other, only_base, samples - both - only_other - only_base)
        rows.append({"vessel.sea_state": ss, "wind.steady": wind, "samples": samples, "diff": d, "diff_lo": lo,
                     "diff_hi": hi})
    return rows


def sea_components(k: int = 24, seed: int = 0):
    """One sample's wave components (``seas.Components``) of a sea-state-5 JONSWAP sea: k lines between
    0.4 and 1.4 rad/s, random phases, response coefficients of a unit heave, roll and pitch per m."""
    from landing_jax.physics.seas import Components

    rng = np.random.default_rng(seed)
    w = np.sort(rng.uniform(0.4, 1.4, k))
    amplitude = np.full(k, 0.25)
    coef = np.stack([amplitude, 0.02 * amplitude, 0.01 * amplitude])
    return Components(frequency=w, encounter=w, phase=rng.uniform(0, 2 * np.pi, k), direction=np.full(k, 0.5),
                      amplitude=amplitude, coef_re=coef * np.cos(w), coef_im=coef * np.sin(w))


def sensitivity_result() -> dict[str, Any]:
    """A ``sensitivity.json``-like result: normalised sensitivities of eight RAC gains."""
    names = ["k5", "k6", "k7", "k8", "kc5", "kc6", "kc7", "kc8"]
    values = [0.42, -0.18, 0.07, -0.31, 0.02, -0.05, 0.11, -0.01]
    return {"scenario": "w1_ss2", "metric": "mean_sq_radius", "value": 0.0123, "samples": 64,
            "normalised": dict(zip(names, values))}


def sensitivity_study_result() -> dict[str, Any]:
    """A ``sensitivity_study.json``-like result: three metrics x four scenarios x eight parameters."""
    rng = np.random.default_rng(1)
    params = ["k5", "k6", "k7", "k8", "mass_kg", "drag_N_s_per_m", "wind.sigma", "wind.steady"]
    scenarios = ["w1_ss2", "w1_ss6", "w2_ss2", "w2_ss6"]
    metrics = ["mean_sq_radius", "mean_touchdown_speed", "landing_cost"]
    return {"samples": 32, "dtype": "float64", "parameters": params, "metrics": metrics,
            "scenarios": {s: {"normalised": {m: {p: float(rng.normal(0, 0.3)) for p in params} for m in metrics}}
                          for s in scenarios}}


def tuning_history(steps: int = 12) -> list[dict[str, Any]]:
    """A ``tuning.json`` history: the objective falls, four gains move."""
    return [{"step": s, "objective": 1.0 / (1 + 0.3 * s),
             "gains": {"k5": 5.0 * (1 + 0.05 * s), "k6": 25.0 / (1 + 0.02 * s), "k7": 5.0, "k8": 35.0 + s}}
            for s in range(steps)]


def before_after_tables(n: int = 80) -> dict[str, dict[str, np.ndarray]]:
    """Landing tables of ``tuning-study`` before and after tuning (same samples), two scenarios."""
    rng = np.random.default_rng(2)
    tables = {}
    for label, spread in (("before", 0.15), ("after", 0.08)):
        names = np.repeat(["w1_ss2", "w1_ss6"], n)
        xy = rng.normal(0.0, spread, (2 * n, 2))
        tables[label] = {"scenario": names, "status": np.full(2 * n, "landed"), "x": xy[:, 0], "y": xy[:, 1]}
    return tables


def _trajectory(out: Path, fmt: str, dpi: float) -> list[Path]:
    from landing_jax.plotting.trajectory import plot_trajectory

    return plot_trajectory(trajectory(), out, "RAC, sea state 2, turbulence σ = 8 m/s, rad/s, seed 0", fmt, dpi)


def _sweep(out: Path, fmt: str, dpi: float) -> list[Path]:
    from landing_jax.plotting.montecarlo import plot_sweep

    landings, summary = sweep()
    return plot_sweep(landings, summary, out, fmt, dpi)


def _envelope(out: Path, fmt: str, dpi: float) -> list[Path]:
    from landing_jax.plotting.envelope import plot_envelope

    grid = plot_envelope(envelope_rows(), ["vessel.sea_state", "vessel.wave_heading_deg"], 0.95, out, fmt, dpi)
    one = envelope_rows(headings=(90.0,), sea_states=(1, 2, 3, 4, 5, 6))  # a single axis: P(safe) against it
    return grid + plot_envelope(one, ["vessel.sea_state"], 0.95, out, fmt, dpi)


def _envelope_compare(out: Path, fmt: str, dpi: float) -> list[Path]:
    from landing_jax.plotting.envelope import plot_difference

    return plot_difference(difference_rows(), ["vessel.sea_state", "wind.steady"], out, "quiescence - dwell", fmt,
                           dpi)


def _sea_state(out: Path, fmt: str, dpi: float) -> list[Path]:
    from landing_jax import config as cfg
    from landing_jax.physics.rao import default_rao
    from landing_jax.plotting import output
    from landing_jax.plotting.seas import sea_state_figure

    config = cfg.load_config(None, ['vessel.sea_model="spectrum"', "vessel.sea_state=5",
                                    "vessel.deck_offset_m=[-6.0, 0.0, 1.5]"])
    return [output.save(sea_state_figure(config, sea_components(), default_rao()), out / "sea_state", fmt, dpi)]


def _analysis(out: Path, fmt: str, dpi: float) -> list[Path]:
    from landing_jax.plotting.analysis import (
        plot_before_after,
        plot_sensitivity,
        plot_sensitivity_heatmap,
        plot_tuning_history,
    )

    return [plot_sensitivity(sensitivity_result(), out / "sensitivity.png", fmt, dpi),
            plot_sensitivity_heatmap(sensitivity_study_result(), out / "sensitivity_heatmap.png", fmt, dpi),
            plot_tuning_history(tuning_history(), out / "tuning_history.png", "landing_cost", fmt, dpi),
            plot_before_after(before_after_tables(), ["w1_ss2", "w1_ss6"], out / "scatter_before_after.png",
                              fmt=fmt, dpi=dpi)]


FIGURE_KINDS: dict[str, Draw] = {
    "simulate": _trajectory,
    "sea_state": _sea_state,
    "sweep": _sweep,
    "envelope": _envelope,
    "envelope-compare": _envelope_compare,
    "analysis": _analysis,
}
"""Figure kind (the command that draws it) -> ``draw(out_dir, fmt, dpi)``, returning the paths written."""
