"""Step-size study: landing statistics and wind-filter RMS against ``dt``, each against a ``dt/4`` run.

For every candidate step the paper scenarios are run with the same samples and the same Brownian
path: the turbulence white noise is generated on the finest grid (``BASE_DT``) and each coarser step uses
the mean of its sub-steps' draws (``Settings.noise_substeps``), so the difference between two steps is
discretisation error, not a different noise realisation. The stationary RMS of the six turbulence
filters is measured the same way over many seeds. A step is acceptable when ``r50`` and ``r95`` move
less than 2 mm and every wind RMS less than 2 % against the run at ``dt/4``.

``--preset iris`` studies the realistic airframe instead (PX4's Iris: rotors with first-order motor lag, the
mixer, a discrete controller at a fixed 400 Hz with zero-order hold): the plant step is refined at fixed
control rate, dt = 2.5, 1.25, 0.625 ms, each against the finest, 0.3125 ms (which is also the noise grid);
the hover-start descents only (mode "rac"), with ``bench.IRIS_OVERRIDES`` (gains that fly the Iris). A step is
acceptable when ``r50`` and ``r95`` move less than 2 mm against the finest. The wind filters do not depend on
the vehicle (the paper study covers them), so no wind RMS is measured. Usage::

    python benchmarks/step_size_study.py [--samples 256] [--out benchmarks/results]
    python benchmarks/step_size_study.py --preset iris [--samples 512]   # writes step_size_iris.json
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from landing_jax.analysis.statistics import landing_statistics
from landing_jax.bench import IRIS_OVERRIDES
from landing_jax.closed_loop import DIVERGED, step_noise
from landing_jax.integrate import rk4_step
from landing_jax.montecarlo import engine
from landing_jax.montecarlo.study import load_study
from landing_jax.physics import wind

CANDIDATES = (0.02, 0.01, 0.005)
BASE_DT = 0.00125  # finest step: the reference of 0.005 s, and the noise grid of every run
SCENARIOS = ("w1_ss2", "w2_ss2", "w1_ss6", "mission_w1_ss2")
R_TOL_M = 0.002
RMS_TOL = 0.02

# The realistic preset: plant steps refined at a fixed 400 Hz control rate, each against the finest.
IRIS_CANDIDATES = (0.0025, 0.00125, 0.000625)
IRIS_BASE_DT = 0.0003125  # the reference step and the noise grid of every Iris run
IRIS_SCENARIOS = ("w1_ss2", "w2_ss2", "w1_ss6")  # hover-start descents (mode "rac")
IRIS_CONTROL_HZ = 400.0


def iris_overrides(dt: float) -> list[str]:
    """The Iris configuration at plant step ``dt`` with the control rate pinned at 400 Hz."""
    keep = [o for o in IRIS_OVERRIDES if not o.startswith(("simulation.dt_s=", "control.rate_hz="))]
    return [*keep, f"simulation.dt_s={dt}", f"control.rate_hz={IRIS_CONTROL_HZ}"]


def landing_stats(dt: float, samples: int, overrides: list[str] | None = None,
                  scenarios: tuple[str, ...] = SCENARIOS, base_dt: float = BASE_DT) -> dict[str, dict]:
    study = load_study(None, [f"simulation.dt_s={dt}"] if overrides is None else overrides)
    out = {}
    for scenario in study.scenarios:
        if scenario.name not in scenarios:
            continue
        mode = scenario.config["simulation"]["mode"]
        params, settings = engine.scenario_model(scenario, mode=mode)
        settings = dataclasses.replace(settings, noise_substeps=int(round(dt / base_dt)))
        idx = np.arange(samples)
        res = engine.run_batch(params, settings, 0, idx)
        cols = engine.outcome_columns(res, scenario.name, idx, np.zeros(3))
        s = landing_statistics(cols["status"], cols["x"], cols["y"], cols["touchdown_time"], cols["touchdown_speed"])
        out[scenario.name] = {k: s[k] for k in ("landed", "r50", "r95", "mean_xy", "touchdown_speed_median")}
        out[scenario.name]["diverged"] = int(np.sum(np.asarray(res.status) == DIVERGED))
        out[scenario.name]["touchdown_time_median"] = float(np.nanmedian(cols["touchdown_time"]))
    return out


def wind_rms(dt: float, seeds: int = 256, t_burn: float = 30.0, t_end: float = 90.0) -> np.ndarray:
    config = load_study(None).base
    from landing_jax.closed_loop import build

    params, _ = build(config)
    wp = params.wind._replace(sigma=jnp.ones(6, jnp.float32))
    n_steps, n_burn = int(round(t_end / dt)), int(round(t_burn / dt))
    dt_arr = jnp.float32(dt)
    scale = jnp.sqrt(wp.noise_intensity / dt_arr)
    f = lambda t, y, w: (wind.wind_derivative(y, wp, w), None)  # noqa: E731
    substeps = int(round(dt / BASE_DT))

    def one(key):
        def step(carry, i):
            y, acc = carry
            w = scale * jnp.stack(step_noise(key, i, substeps))
            y, _ = rk4_step(f, i.astype(jnp.float32) * dt_arr, y, dt_arr, w, aux=False)
            acc = acc + jnp.where(i >= n_burn, wind.turbulence(y, wp) ** 2, 0.0)
            return (y, acc), None

        (_, acc), _ = jax.lax.scan(step, (wind.zero_state(jnp.float32), jnp.zeros(6, jnp.float32)),
                                   jnp.arange(n_steps, dtype=jnp.int32))
        return acc / (n_steps - n_burn)

    keys = jax.random.split(jax.random.PRNGKey(7), seeds)
    return np.sqrt(np.asarray(jax.jit(jax.vmap(one))(keys)).mean(0))


def compare(stats: dict, reference: dict, keep: tuple[str, ...]) -> tuple[dict, float]:
    """Per scenario: r50 and r95 (m) at a step and at its reference step, their differences, and the entries
    ``keep`` of the step's statistics; and the largest difference over the scenarios (m)."""
    rows, worst = {}, 0.0
    for name, s in stats.items():
        r = reference[name]
        d50, d95 = abs(s["r50"] - r["r50"]), abs(s["r95"] - r["r95"])
        worst = max(worst, d50, d95)
        rows[name] = {"r50": s["r50"], "r50_ref": r["r50"], "d_r50_m": d50, "r95": s["r95"], "r95_ref": r["r95"],
                      "d_r95_m": d95, **{k: s[k] for k in keep}}
    return rows, worst


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--samples", type=int, default=256)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results"))
    parser.add_argument("--preset", choices=("paper", "iris"), default="paper")
    args = parser.parse_args()
    if args.preset == "iris":
        return main_iris(args)
    steps = sorted({*CANDIDATES, *(dt / 4 for dt in CANDIDATES)}, reverse=True)
    stats, rms = {}, {}
    for dt in steps:
        t0 = time.perf_counter()
        stats[dt] = landing_stats(dt, args.samples)
        rms[dt] = wind_rms(dt)
        print(f"dt = {dt:.6f} s done in {time.perf_counter() - t0:.1f} s", flush=True)
    rows = []
    for dt in CANDIDATES:
        ref = dt / 4
        row = {"dt_s": dt, "reference_dt_s": ref, "scenarios": {}}
        row["scenarios"], worst_r = compare(stats[dt], stats[ref], ("landed",))
        rel = np.abs(rms[dt] / rms[ref] - 1)
        row.update({"max_d_r_m": worst_r, "wind_rms_per_sigma": rms[dt].tolist(),
                    "wind_rms_ref_per_sigma": rms[ref].tolist(), "max_wind_rms_rel_change": float(rel.max()),
                    "acceptable": bool(worst_r < R_TOL_M and rel.max() < RMS_TOL)})
        rows.append(row)
        print(f"dt {dt:.4f}: max |d r50|, |d r95| = {1000 * worst_r:.2f} mm; max wind RMS change "
              f"{100 * rel.max():.2f} %; acceptable: {row['acceptable']}")
    best = max((r["dt_s"] for r in rows if r["acceptable"]), default=None)
    result = {"criteria": {"r_tol_m": R_TOL_M, "rms_tol": RMS_TOL}, "samples": args.samples, "rows": rows,
              "largest_acceptable_dt_s": best, "device": jax.devices()[0].device_kind}
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "step_size.json").write_text(json.dumps(result, indent=2))
    print(f"largest acceptable step: {best} s")


def main_iris(args) -> None:
    """The Iris study: dt = 2.5, 1.25, 0.625 ms at 400 Hz control, each against 0.3125 ms (same Brownian path)."""
    steps = (*IRIS_CANDIDATES, IRIS_BASE_DT)
    stats, walls = {}, {}
    for dt in steps:
        t0 = time.perf_counter()
        stats[dt] = landing_stats(dt, args.samples, iris_overrides(dt), IRIS_SCENARIOS, IRIS_BASE_DT)
        walls[dt] = time.perf_counter() - t0
        print(f"dt = {1e3 * dt:.4f} ms done in {walls[dt]:.1f} s: "
              + ", ".join(f"{n} r50 {1e3 * v['r50']:.2f} mm r95 {1e3 * v['r95']:.2f} mm landed {v['landed']}"
                          f" diverged {v['diverged']}" for n, v in stats[dt].items()), flush=True)
    ref = IRIS_BASE_DT
    rows = []
    for dt in IRIS_CANDIDATES:
        row = {"dt_s": dt, "reference_dt_s": ref, "control_period_steps": int(round(1 / IRIS_CONTROL_HZ / dt)),
               "wall_s": walls[dt], "scenarios": {}}
        row["scenarios"], worst_r = compare(stats[dt], stats[ref],
                                            ("landed", "diverged", "mean_xy", "touchdown_time_median"))
        row.update({"max_d_r_m": worst_r, "acceptable": bool(worst_r < R_TOL_M)})
        rows.append(row)
        print(f"dt {1e3 * dt:.4f} ms: max |d r50|, |d r95| = {1000 * worst_r:.3f} mm against {1e3 * ref:g} ms; "
              f"acceptable: {row['acceptable']}")
    best = max((r["dt_s"] for r in rows if r["acceptable"]), default=None)
    result = {"preset": "iris", "control_rate_hz": IRIS_CONTROL_HZ, "overrides": iris_overrides(ref),
              "criteria": {"r_tol_m": R_TOL_M}, "samples": args.samples, "scenarios": list(IRIS_SCENARIOS),
              "reference": {"dt_s": ref, "wall_s": walls[ref], "scenarios": stats[ref]}, "rows": rows,
              "largest_acceptable_dt_s": best, "device": jax.devices()[0].device_kind}
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "step_size_iris.json").write_text(json.dumps(result, indent=2))
    print(f"largest acceptable step: {best} s")


if __name__ == "__main__":
    main()
