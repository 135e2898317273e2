"""Sensitivity study: normalised sensitivities of landing metrics to every gain and the main physical
parameters, for every scenario of a study, with a float64 finite-difference cross-check.

For each scenario and metric ``J`` (``mean_sq_radius``, m^2, the r50 proxy; ``mean_touchdown_speed``,
m/s; ``landing_cost``, dimensionless) and each parameter ``p`` the study reports ``(p / J) dJ/dp``: the
percentage change of ``J`` per percent change of ``p``. All scenarios use the same samples (common random
numbers) and the gradients are those of ``landing-jax sensitivity`` (the same rollouts and metrics, reverse
mode); scenarios whose static settings agree share one compiled Jacobian.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from landing_jax.analysis import sensitivity as sens
from landing_jax.analysis.sensitivity import scenario_groups as scenario_groups  # re-exported (benchmarks)
from landing_jax.config import ConfigError

STUDY_METRICS = ("mean_sq_radius", "mean_touchdown_speed", "landing_cost")
RPC_GAINS = ("k1", "k2", "k3", "k4", "kc1", "kc2", "kc3", "kc4", "k_sigma", "k_m", "k_d1", "k_eps", "k_I", "k_d2",
             "beta_sigma", "beta_eps", "beta_m", "beta_I", "beta_d1", "beta_d2", "kappa1", "kappa2", "omega_n",
             "damping_ratio")
PHYSICAL = ("quadrotor.mass_kg", "quadrotor.inertia_scale", "quadrotor.drag_scale", "quadrotor.rot_drag_scale",
            "wind.sigma", "wind.steady", "vessel.wave_scale")
STUDY_PARAMETERS = (*RPC_GAINS, *sens.RAC_GAINS, *PHYSICAL)
PHYSICAL_LABELS = {"quadrotor.mass_kg": "mass m1", "quadrotor.inertia_scale": "inertia I1 (scale)",
                   "quadrotor.drag_scale": "drag K_t (scale)", "quadrotor.rot_drag_scale": "rot. drag K_r (scale)",
                   "wind.sigma": "wind sigma", "wind.steady": "steady wind",
                   "vessel.wave_scale": "deck motion zeta (scale)", "vessel.sea_scale": "wave height Hs (scale)"}
BASELINES = ("pid", "geometric")


def study_parameters(study) -> list[str]:
    """The default parameters of a sensitivity study of ``study``.

    The paper's gains (``STUDY_PARAMETERS``: every RPC and RAC gain and the physical ones) when every
    scenario flies the paper's controllers; when the scenarios fly one baseline (``controller.approach`` /
    ``controller.descent`` = ``pid`` or ``geometric``, the same in every scenario), that baseline's scalar
    gains and the physical ones. Under the spectral sea (every scenario ``vessel.sea_model =
    "spectrum"``) the deck-motion scale is the wave height's (``vessel.sea_scale``), not Table 2's.
    """
    configs = [s.config for s in study.scenarios]
    used = {c["controller"][phase] for c in configs for phase in ("approach", "descent")}
    baselines = sorted(used & set(BASELINES))
    if baselines and (len(used) > 1):
        raise ConfigError(f"the scenarios fly different controllers ({', '.join(sorted(used))}): "
                          "list the parameters with --params")
    physical = list(PHYSICAL)
    if all(c["vessel"]["sea_model"] == "spectrum" for c in configs):
        physical[physical.index("vessel.wave_scale")] = "vessel.sea_scale"
    if baselines:
        gains = [k for k in sens.PARAMETER_PATHS if k.startswith(f"controller.{baselines[0]}.")]
        return [*gains, *physical]
    return [*RPC_GAINS, *sens.RAC_GAINS, *physical]


def run_sensitivity_study(study, samples: int, names: Sequence[str] = STUDY_PARAMETERS,
                          metrics: Sequence[str] = STUDY_METRICS, check_count: int = 4,
                          log: Callable[[str], None] = lambda message: None) -> dict[str, Any]:
    """Normalised sensitivities of ``metrics`` to ``names`` for every scenario of ``study``.

    Args:
        study: a ``Study``; its dtype should be float64 for the finite-difference check.
        samples: samples per scenario (global indices 0..samples-1, common random numbers).
        names: parameters (paper names, config keys, or the scale keys of ``sensitivity.SCALE_PATHS``).
        check_count: per scenario, central finite differences of every metric for the ``check_count``
            parameters with the largest normalised sensitivity (any metric), plus the largest physical one.

    Returns:
        The ``sensitivity_study.json`` content: per scenario the metric values, gradients, normalised
        sensitivities and the check (finite differences, relative errors on the normalised scale as in
        ``sensitivity.relative_errors``, their maximum), timings (compile and run apart) and metadata.
    """
    from landing_jax.provenance import run_metadata

    keys = [sens.resolve(n) for n in names]
    if len(set(keys)) != len(keys):
        raise ConfigError("a parameter is listed twice")
    sens.check_available(keys, [s.config for s in study.scenarios])
    labels = [sens.short_name(k) for k in keys]
    specs = [sens.MetricSpec(m) for m in metrics]
    dtype = study.scenarios[0].config["simulation"]["dtype"]
    indices = np.arange(samples)
    seed = study.seed
    result: dict[str, Any] = {"samples": samples, "seed": seed, "dtype": dtype, "metrics": list(metrics),
                              "parameters": dict(zip(labels, keys)), "labels": [_label(k) for k in keys],
                              "scenarios": {}, "groups": []}
    totals = {"compile_s": 0.0, "run_s": 0.0, "check_compile_s": 0.0, "check_run_s": 0.0}
    physical = [i for i, k in enumerate(keys) if not k.startswith("controller.")]
    for settings, members in scenario_groups(study.scenarios).items():
        values0 = sens.get_values(members[0][1], keys)
        jac_fn = sens.jacobian_fn(settings, keys, specs, seed, indices)
        t0 = time.perf_counter()
        jac_exec = jac_fn.lower(members[0][1], values0).compile()
        compile_s = time.perf_counter() - t0
        check_compile_s, fwd_exec = 0.0, None
        if check_count:
            forward = sens.metrics_fn(settings, keys, specs, seed, indices)
            t0 = time.perf_counter()
            fwd_exec = forward.lower(members[0][1], values0).compile()
            check_compile_s = time.perf_counter() - t0
        totals["compile_s"] += compile_s
        totals["check_compile_s"] += check_compile_s
        result["groups"].append({"mode": settings.mode, "steps": settings.n_steps,
                                 "scenarios": [s.name for s, _ in members], "jacobian_compile_s": compile_s,
                                 "forward_compile_s": check_compile_s})
        log(f"group {settings.mode} ({settings.n_steps} steps, {len(members)} scenario(s)): "
            f"jacobian compiled in {compile_s:.1f} s, forward in {check_compile_s:.1f} s")
        for scenario, params in members:
            values = sens.get_values(params, keys)
            vals = np.asarray(values, float)
            t0 = time.perf_counter()
            value, jac = jax.block_until_ready(jac_exec(params, values))
            run_s = time.perf_counter() - t0
            value, jac = np.asarray(value, float), np.asarray(jac, float)
            totals["run_s"] += run_s
            entry: dict[str, Any] = {"values": dict(zip(metrics, value.tolist())),
                                     "parameter_values": dict(zip(labels, vals.tolist())),
                                     "gradient": {}, "normalised": {}, "non_finite": {}}
            for m, metric in enumerate(metrics):
                norm = vals * jac[m] / value[m] if value[m] else np.full(len(keys), np.nan)
                entry["gradient"][metric] = dict(zip(labels, jac[m].tolist()))
                entry["normalised"][metric] = dict(zip(labels, norm.tolist()))
                entry["non_finite"][metric] = [lab for lab, g in zip(labels, jac[m]) if not np.isfinite(g)]
            entry["timing"] = {"jacobian_run_s": run_s}
            result["scenarios"][scenario.name] = entry
            if fwd_exec is None:
                continue
            # the check: the most influential parameters (any metric) and the most influential physical one
            with np.errstate(invalid="ignore", divide="ignore"):
                size = np.nanmax(np.abs(vals[None] * jac / value[:, None]), axis=0)
            size = np.where(np.isfinite(size), size, -1.0)
            chosen = [int(i) for i in np.argsort(-size)[:check_count]]
            if physical:
                best_phys = max(physical, key=lambda i: size[i])
                if best_phys not in chosen:
                    chosen.append(best_phys)
            t0 = time.perf_counter()
            ridders_spec = sens.RIDDERS[dtype]
            fd, fd_err, fd_step, fd_order = _ridders(functools.partial(_metrics_at, fwd_exec, params), vals,
                                                     chosen, ridders_spec)
            check_s = time.perf_counter() - t0
            totals["check_run_s"] += check_s
            names_checked = [labels[i] for i in chosen]
            check: dict[str, Any] = {"parameters": names_checked, "finite_difference": {}, "fd_error_estimate": {},
                                     "fd_step": {}, "fd_order": {}, "relative_error": {},
                                     "relative_error_estimate": {}, "tolerance": sens.CHECK_TOLERANCE[dtype],
                                     "fd_method": {"method": "ridders", **dataclasses.asdict(ridders_spec)},
                                     "evaluations": 2 * ridders_spec.rows * len(chosen), "run_s": check_s}
            worst = worst_estimate = 0.0
            for m, metric in enumerate(metrics):
                errors = sens.relative_errors(jac[m, chosen], fd[m], vals[chosen])
                # the error estimate on the same normalised scale: how far the FD itself may be off
                estimate = sens.relative_errors(fd[m] + fd_err[m], fd[m], vals[chosen])
                for key, arr in (("finite_difference", fd[m]), ("fd_error_estimate", fd_err[m]),
                                 ("fd_step", fd_step[m]), ("relative_error", errors),
                                 ("relative_error_estimate", estimate)):
                    check[key][metric] = dict(zip(names_checked, arr.tolist()))
                check["fd_order"][metric] = dict(zip(names_checked, fd_order[m].astype(int).tolist()))
                worst = max(worst, float(np.max(errors)) if np.all(np.isfinite(errors)) else np.inf)
                worst_estimate = max(worst_estimate, float(np.max(estimate))
                                     if np.all(np.isfinite(estimate)) else np.inf)
            check["max_relative_error"] = worst
            check["max_relative_error_estimate"] = worst_estimate
            entry["check"] = check
            entry["timing"]["check_run_s"] = check_s
            log(f"  {scenario.name}: {', '.join(f'{m} {v:.4g}' for m, v in zip(metrics, value))}; "
                f"jacobian {run_s:.1f} s; FD check of {len(chosen)} parameters: max relative error {worst:.1e}")
        if fwd_exec is None:
            for scenario, _ in members:
                e = result["scenarios"][scenario.name]
                log(f"  {scenario.name}: {', '.join(f'{m} {v:.4g}' for m, v in e['values'].items())}; "
                    f"jacobian {e['timing']['jacobian_run_s']:.1f} s")
    result["timing"] = totals
    checked = [e["check"]["max_relative_error"] for e in result["scenarios"].values() if "check" in e]
    result["max_relative_error"] = max(checked) if checked else None
    result.update(run_metadata(study.scenarios[0].config))
    return result


def _metrics_at(forward, params, values: np.ndarray) -> np.ndarray:
    return np.asarray(forward(params, jnp.asarray(values)), float)


def _ridders(forward: Callable[[np.ndarray], np.ndarray], values: np.ndarray, chosen: Sequence[int],
             spec: sens.RiddersSpec) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Ridders' derivatives (``sensitivity.ridders``) of the (M,) metrics in each chosen parameter, from one
    tableau of evaluations per parameter: (derivative, error estimate, step, order), each (M, len(chosen))."""
    out = []
    for i in chosen:

        def along(v, i=i):
            point = values.copy()
            point[i] = v
            return forward(point)

        h = spec.initial_rel_step * max(abs(float(values[i])), 1e-3)
        out.append(sens.ridders(along, float(values[i]), h, spec.shrink, spec.rows))
    return tuple(np.stack([o[k] for o in out], axis=1) for k in range(4))


def _check_sentence(check: dict[str, Any], dtype: str) -> str:
    method = check.get("fd_method")
    if not method:
        return (f"Central differences in {dtype} (relative step {check.get('fd_relative_step', float('nan')):g}) "
                "of every metric for the most influential parameters of each scenario and the most influential "
                "physical one; the error is on the normalised scale (`sensitivity.relative_errors`).")
    smallest = method["initial_rel_step"] / method["shrink"] ** (method["rows"] - 1)
    return (f"Ridders' extrapolation of central differences in {dtype} (Numerical Recipes 3rd ed. section 5.7; "
            f"{method['rows']} steps from {method['initial_rel_step']:g} max(|p|, 1e-3), each 1/{method['shrink']:g} "
            f"of the last, down to {smallest:.2g} relative; the entry with the smallest error estimate of the "
            "whole tableau) of every metric for the most influential parameters of each scenario and the most "
            "influential physical one. Errors are on the normalised scale (`sensitivity.relative_errors`): the "
            "gradient against the FD, and the FD's own error estimate (the check compares the first with the "
            "tolerance).")


def _label(name: str) -> str:
    key = sens.resolve(name)
    return PHYSICAL_LABELS.get(key, sens.short_name(key))


def sensitivity_markdown(result: dict[str, Any], command: str) -> str:
    """The study as markdown: one table per metric (parameters x scenarios) and the check table."""
    scen = list(result["scenarios"])
    lines = ["# Sensitivity study", "",
             f"Generated by `{command}` ({result['samples']} samples per scenario, seed {result['seed']}, "
             f"{result['dtype']}, common random numbers). Each cell is the normalised sensitivity "
             "`(p / J) dJ/dp`: the per cent change of the metric per per cent change of the parameter "
             "(a scale parameter multiplies every component of its vector). `0` means exactly zero "
             "(the parameter's controller does not run in that scenario).", ""]
    for metric in result["metrics"]:
        lines += [f"## {metric}", "", "| parameter | " + " | ".join(f"`{s}`" for s in scen) + " |",
                  "| --- |" + " --- |" * len(scen),
                  "| J | " + " | ".join(f"{result['scenarios'][s]['values'][metric]:.4g}" for s in scen) + " |"]
        for label in result["parameters"]:
            cells = [result["scenarios"][s]["normalised"][metric][label] for s in scen]
            lines.append(f"| {_label(label)} | " + " | ".join(_cell(c) for c in cells) + " |")
        lines.append("")
    checked = [s for s in scen if "check" in result["scenarios"][s]]
    if checked:
        lines += ["## Finite-difference check", "",
                  _check_sentence(result["scenarios"][checked[0]]["check"], result["dtype"]), "",
                  "| scenario | parameters checked | max relative error | max FD error estimate | tolerance |",
                  "| --- | --- | --- | --- | --- |"]
    for s in checked:
        c = result["scenarios"][s]["check"]
        lines.append(f"| `{s}` | {', '.join(_label(p) for p in c['parameters'])} | {c['max_relative_error']:.1e} "
                     f"| {c.get('max_relative_error_estimate', float('nan')):.1e} | {c['tolerance']:.0e} |")
    if checked:
        lines += ["", "Per check (normalised scale; FD = Ridders' estimate, err = its error estimate, h = the "
                  "smallest step of the tableau entry chosen, order = its extrapolation order):", "",
                  "| scenario | metric | parameter | gradient | FD | err | h | order | relative error |",
                  "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
        for s in checked:
            c = result["scenarios"][s]["check"]
            grads = result["scenarios"][s]["gradient"]
            for metric in result["metrics"]:
                for p in c["parameters"]:
                    lines.append(f"| `{s}` | {metric} | {_label(p)} | {grads[metric][p]:.7g} | "
                                 f"{c['finite_difference'][metric][p]:.7g} | "
                                 f"{c.get('fd_error_estimate', {}).get(metric, {}).get(p, float('nan')):.1e} | "
                                 f"{c.get('fd_step', {}).get(metric, {}).get(p, float('nan')):.2e} | "
                                 f"{c.get('fd_order', {}).get(metric, {}).get(p, '')} | "
                                 f"{c['relative_error'][metric][p]:.1e} |")
    t = result["timing"]
    lines += ["", f"Timing: Jacobian compile {t['compile_s']:.1f} s and run {t['run_s']:.1f} s; check forward "
              f"compile {t['check_compile_s']:.1f} s and run {t['check_run_s']:.1f} s "
              f"({len(result['groups'])} compiled group(s)).", ""]
    return "\n".join(lines)


def _cell(value) -> str:
    if value is None or not np.isfinite(value):
        return "nan"
    if value == 0:
        return "0"
    return f"{value:.3g}" if abs(value) >= 1e-3 else f"{value:.1e}"


# ---------------------------------------------------------------------------------------------------
# Tuning study: before/after comparison of two sweeps on the same samples (common random numbers)

COMPARED = ("r50", "r95", "within_0.2", "within_0.45", "speed_mean", "speed_median", "tilt_median", "tilt_p95",
            "yaw_abs_median")
COMPARED_UNITS = {"r50": "m", "r95": "m", "within_0.2": "", "within_0.45": "", "speed_mean": "m/s",
                  "speed_median": "m/s", "tilt_median": "deg", "tilt_p95": "deg", "yaw_abs_median": "deg"}
BOOTSTRAP_RESAMPLES = 2000


def _paired_columns(landings: dict[str, np.ndarray], scenario: str) -> tuple[np.ndarray, np.ndarray]:
    """(samples (m,), values (m, 4)) of one scenario: [radius m (inf if not landed), touchdown speed m/s,
    drone-deck tilt deg, |relative yaw| deg wrapped to [0, 180] (nan if not landed, or if the table has no
    such column)]."""
    rows = landings["scenario"] == scenario
    order = np.argsort(landings["sample"][rows])
    landed = (landings["status"][rows] == "landed")[order]
    m = int(rows.sum())

    def column(name):
        if name not in landings:
            return np.full(m, np.nan)
        return np.where(landed, landings[name][rows][order], np.nan)

    radius = np.where(landed, landings["radius"][rows][order], np.inf)
    yaw = column("rel_yaw")
    yaw = np.degrees(np.abs(np.arctan2(np.sin(yaw), np.cos(yaw))))
    return landings["sample"][rows][order], np.stack(
        [radius, column("touchdown_speed"), np.degrees(column("rel_tilt")), yaw], axis=-1)


def _compared_stats(v: np.ndarray) -> dict[str, np.ndarray]:
    """The compared statistics of (..., m, 4) per-sample [radius, speed, tilt, |yaw|] values, over the
    sample axis."""
    radius, speed, tilt, yaw = v[..., 0], v[..., 1], v[..., 2], v[..., 3]
    import warnings

    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN columns (no attitude) give NaN
        return {"r50": np.percentile(radius, 50, axis=-1), "r95": np.percentile(radius, 95, axis=-1),
                "within_0.2": np.mean(radius <= 0.2, axis=-1), "within_0.45": np.mean(radius <= 0.45, axis=-1),
                "speed_mean": np.nanmean(speed, axis=-1), "speed_median": np.nanmedian(speed, axis=-1),
                "tilt_median": np.nanmedian(tilt, axis=-1), "tilt_p95": np.nanpercentile(tilt, 95, axis=-1),
                "yaw_abs_median": np.nanmedian(yaw, axis=-1)}


def compare_sweeps(before: dict[str, np.ndarray], after: dict[str, np.ndarray], scenarios: Sequence[str],
                   seed: int = 0, resamples: int = BOOTSTRAP_RESAMPLES) -> dict[str, Any]:
    """Paired before/after statistics of each scenario, with 95 % intervals.

    ``before``, ``after``: ``landings.csv`` columns of two sweeps of the same study samples (common random
    numbers: sample i sees the same wind, waves and dispersion in both). For r50, r95, the fractions
    within 0.2 m and 0.45 m (a sample that did not land counts as outside) and the mean and median
    touchdown speed: the value before and after, each with a percentile bootstrap interval (Wilson for
    the fractions), and the difference after - before with a paired bootstrap interval (the same
    resampled samples on both sides), ``resamples`` resamples.
    """
    from landing_jax.analysis.statistics import wilson_interval

    rng = np.random.default_rng(np.random.PCG64(seed))
    out: dict[str, Any] = {}
    for name in scenarios:
        sb, vb = _paired_columns(before, name)
        sa, va = _paired_columns(after, name)
        if not np.array_equal(sb, sa):
            raise ConfigError(f"scenario '{name}': the two sweeps hold different samples")
        m = len(sb)
        idx = rng.integers(0, m, size=(resamples, m))
        point_b, point_a = _compared_stats(vb), _compared_stats(va)
        boot_b, boot_a = _compared_stats(vb[idx]), _compared_stats(va[idx])
        entry: dict[str, Any] = {"samples": m, "landed_before": int(np.isfinite(vb[:, 0]).sum()),
                                 "landed_after": int(np.isfinite(va[:, 0]).sum())}
        for stat in COMPARED:
            row: dict[str, Any] = {}
            for side, point, boot in (("before", point_b, boot_b), ("after", point_a, boot_a)):
                if stat.startswith("within"):
                    k = int(round(float(point[stat]) * m))
                    ci = wilson_interval(k, m)
                else:
                    b = boot[stat][np.isfinite(boot[stat])]
                    ci = (float(np.percentile(b, 2.5)), float(np.percentile(b, 97.5))) if b.size else (np.nan,) * 2
                row[side] = {"value": float(point[stat]), "ci95": [float(ci[0]), float(ci[1])]}
            diff = boot_a[stat] - boot_b[stat]
            diff = diff[np.isfinite(diff)]
            row["difference"] = {"value": float(point_a[stat] - point_b[stat]),
                                 "ci95": [float(np.percentile(diff, 2.5)), float(np.percentile(diff, 97.5))]
                                 if diff.size else [np.nan, np.nan]}
            entry[stat] = row
        entry["r_max_before"] = float(np.max(vb[:, 0]))
        entry["r_max_after"] = float(np.max(va[:, 0]))
        out[name] = entry
    return out


def requirement_checks(comparison: dict[str, Any], target_scenario: str = "mission_w1_ss2",
                       target_radius: str = "0.2", requirement: str = "0.45") -> list[dict[str, Any]]:
    """The tuning study's checks: ``target_scenario`` lands within ``target_radius`` m for >= 95 % of its
    samples (Wilson lower bound), and every scenario that met the ``requirement`` (Wilson lower bound of
    the fraction within it >= 0.95) with the original gains still meets it."""
    checks = []
    if target_scenario in comparison:
        low = comparison[target_scenario][f"within_{target_radius}"]["after"]["ci95"][0]
        checks.append({"check": f"{target_scenario} within {target_radius} m for >= 95 % (Wilson lower bound)",
                       "value": low, "passed": bool(low >= 0.95)})
    for name, entry in comparison.items():
        before = entry[f"within_{requirement}"]["before"]["ci95"][0]
        if before >= 0.95:
            after = entry[f"within_{requirement}"]["after"]["ci95"][0]
            checks.append({"check": f"{name} still within {requirement} m for >= 95 % (Wilson lower bound; "
                                    f"{before:.3f} before)", "value": after, "passed": bool(after >= 0.95)})
    return checks


def tuning_markdown(report: dict[str, Any], command: str) -> str:
    """The tuning study as markdown: the tuned gains, the before/after table and the checks."""
    t = report["tuning"]
    lines = ["# Tuning study", "", f"Generated by `{command}`.", "",
             f"Gains {', '.join(f'`{n}`' for n in t['parameters'])} tuned for `{t['metric']}` "
             f"(R = {t['metric_spec']['radius_m']} m, v_ref = {t['metric_spec']['speed_ref_mps']} m/s, speed weight "
             f"{t['metric_spec']['speed_weight']}{_attitude_note(t['metric_spec'])}) over the scenarios "
             f"{', '.join(f'`{s}`' for s in t['scenarios'])} "
             f"together (weights {', '.join(f'{s} {w:g}' for s, w in t['weights'].items())}), on {t['train_samples']} "
             f"training samples (global indices from {t['train_indices_from']:,}, disjoint from the evaluation's), "
             f"{len(t['history']) - 1} Adam steps in log-gain (learning rate {t['learning_rate']}) projected onto "
             f"the Theorem 1/2 conditions; {t['halvings']} step halving(s) on a non-finite objective, "
             f"{t['stayed']} step(s) with no finite point. Training objective "
             f"{t['history'][0]['objective']:.4g} -> {t['best']['objective']:.4g} (best at step {t['best']['step']}).",
             "", "| gain | paper | tuned |", "| --- | --- | --- |"]
    lines += [f"| `{n}` | {t['initial'][n]:.4g} | {t['tuned'][n]:.4g} |" for n in t["parameters"]]
    ev = report["evaluation"]
    lines += ["", f"Every scenario rerun on {ev['samples']} held-out samples (indices 0..{ev['samples'] - 1}, seed "
              f"{ev['seed']}, the sweep's own samples) with the paper's gains (`{ev['before_study']}`) and with the "
              f"tuned gains (`{ev['after_study']}`), the same samples on both sides. Intervals: 95 %, Wilson for "
              f"fractions, percentile bootstrap otherwise; the difference after - before with a paired bootstrap "
              f"({BOOTSTRAP_RESAMPLES} resamples of the common-random-number samples).", "",
              "| scenario | statistic | paper gains [95 % CI] | tuned gains [95 % CI] "
              "| after - before [paired 95 % CI] |",
              "| --- | --- | --- | --- | --- |"]
    for name, entry in report["comparison"].items():
        for stat in COMPARED:
            row = entry[stat]
            unit = COMPARED_UNITS[stat]
            label = stat.replace("_", " ") + (f" ({unit})" if unit else "")
            lines.append(f"| `{name}` | {label} | {_ci(row['before'])} | {_ci(row['after'])} | "
                         f"{_ci(row['difference'], signed=True)} |")
        lines.append(f"| `{name}` | landed | {entry['landed_before']}/{entry['samples']} | "
                     f"{entry['landed_after']}/{entry['samples']} | |")
    lines += ["", "## Checks", "", "| check | value | passed |", "| --- | --- | --- |"]
    lines += [f"| {c['check']} | {c['value']:.3f} | {'yes' if c['passed'] else '**no**'} |" for c in report["checks"]]
    tm = report["timing"]
    first = sum(t["timing"]["compile_and_first_run_s"].values())
    lines += ["", f"Timing: gradient compile (with one run) {first:.0f} s, "
              f"tuning {t['timing']['tune_s']:.0f} s for {t['timing']['evaluations']} objective evaluations; "
              f"evaluation sweeps {tm['evaluation_s']:.0f} s (compile {tm['evaluation_compile_s']:.0f} s).", ""]
    return "\n".join(lines)


def _attitude_note(spec: dict[str, Any]) -> str:
    if not spec.get("attitude_weight"):
        return ""
    return (f", attitude weight {spec['attitude_weight']} at a_ref = "
            f"{np.degrees(spec['attitude_ref_rad']):.3g} deg")


def _ci(cell: dict[str, Any], signed: bool = False) -> str:
    fmt = "+.3f" if signed else ".3f"
    lo, hi = cell["ci95"]
    return f"{cell['value']:{fmt}} [{lo:{fmt}}, {hi:{fmt}}]"


def run_tuning_study(study_path, names: Sequence[str], spec, train_samples: int, steps: int,
                     learning_rate: float, eval_samples: int, out: Path, tuned_path: Path,
                     weights: dict[str, float] | None = None, overrides: Sequence[str] = (),
                     log: Callable[[str], None] = lambda message: None) -> dict[str, Any]:
    """Tune ``names`` over every scenario of a study together, write the tuned study to ``tuned_path``,
    then sweep both studies on ``eval_samples`` samples and compare them pairwise.

    Writes ``out/tuning_study.json`` (tuning history, before/after comparison, checks) and the sweeps'
    summaries; returns the report. Figures and markdown are the caller's (CLI).
    """
    import tempfile

    from landing_jax.analysis.tuning import run_tuning, tuned_study_text
    from landing_jax.montecarlo.driver import read_landings_csv, run_sweep
    from landing_jax.montecarlo.study import load_study

    study = load_study(study_path, list(overrides))
    scenarios = list(study.scenarios)
    t0 = time.perf_counter()
    tuning = run_tuning(scenarios, names, spec, train_samples, 0, steps, learning_rate, weights=weights, log=log)
    tuning.pop("tuned_config")
    source = "the built-in paper study (configs/paper/fig8.toml)" if study_path is None else str(study_path)
    attitude = (f" (attitude weight {spec.attitude_weight:g}, a_ref {np.degrees(spec.attitude_ref):.3g} deg)"
                if spec.attitude_weight else "")
    header = (f"{source} with gains tuned by `landing-jax tuning-study` for {spec.name}{attitude} over all its "
              f"scenarios\n({train_samples} training samples from index {tuning['train_indices_from']}, {steps} Adam "
              f"steps); see {Path(out).as_posix()}/.\n"
              "Tuned: " + ", ".join(f"{n} {tuning['initial'][n]:.4g} -> {tuning['tuned'][n]:.4g}"
                                    for n in tuning['parameters']))
    tuned_path.parent.mkdir(parents=True, exist_ok=True)
    tuned_path.write_text(tuned_study_text(study_path, tuning["tuned_gains"], header))
    before_study = load_study(study_path, list(overrides), samples=eval_samples)
    after_study = load_study(tuned_path, list(overrides), samples=eval_samples)
    log(f"tuned in {time.perf_counter() - t0:.0f} s; evaluating both studies on {eval_samples} samples")
    t1 = time.perf_counter()
    summaries, tables = {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        for label, s in (("before", before_study), ("after", after_study)):
            summaries[label] = run_sweep(s, Path(tmp) / label, progress=False, plots=False)
            tables[label] = read_landings_csv(Path(tmp) / label / "landings.csv")
    eval_s = time.perf_counter() - t1
    comparison = compare_sweeps(tables["before"], tables["after"], [s.name for s in scenarios], seed=study.seed)
    report = {
        "tuning": tuning,
        "evaluation": {"samples": eval_samples, "seed": study.seed, "before_study": source,
                       "after_study": str(tuned_path)},
        "comparison": comparison,
        "checks": requirement_checks(comparison),
        "summaries": summaries,
        "timing": {"total_s": time.perf_counter() - t0, "evaluation_s": eval_s,
                   "evaluation_compile_s": sum(s["timing"]["compile_s"] for s in summaries.values())},
        "landings": tables,
    }
    return report
