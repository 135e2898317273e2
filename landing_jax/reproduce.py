"""Paper reproduction report (``landing-jax reproduce``): Section 5 run end to end, claims beside measurements.

:func:`reproduce` runs, into one directory:

- ``rpc/``: the Section 5.1 RPC approach (sea state 2, ``sigma = 2``), one recorded run and its figures
  (Figs. 3-5), plus ``trajectory_samples`` recorded runs (samples ``0 .. n-1`` of the master seed; sample 0 is
  the figure run) for the settling-time statistics of the single-run claims;
- ``rac/`` and ``rac_wind2/``: the Section 5.2 RAC descent from a hover (wind conditions 1 and 2; Figs. 6-7,
  Fig. 8 top left) and the same ``trajectory_samples`` recorded descents;
- ``fig8/``: the built-in Fig. 8 study (6 scenarios x ``samples``) with its scatter plots and the
  proposed-method-versus-WDAE comparison;
- ``options/``: one study of extra scenarios, the ``w1_ss2`` hover and ``mission_w1_ss2`` scenarios with each
  paper-literal model option of MODEL_NOTES switched (``turbulence_coupling = "force"``,
  ``wave_amplitude = "acceleration"``, ``zero_mean_rates = false``) against the default;

and writes ``report.md`` (claims table with verdicts, option effects, figures, provenance), ``report.json``
(the same numbers), ``report.html`` when ``markdown-it-py`` is importable, and ``configs/`` (every config and
study, as TOML files that the other commands accept).

Each verdict is computed from the measured numbers by the rule in :data:`RULES` (also printed in the
report); the reason sentence is assembled from the same numbers.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import os
import shutil
import subprocess
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from landing_jax import config as cfg
from landing_jax.analysis.statistics import wilson_interval
from landing_jax.plotting.output import save, with_format
from landing_jax.provenance import atomic_write_json, atomic_write_text, run_metadata

try:
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib  # type: ignore[no-redef]

VERDICTS = ("reproduced", "partly", "not reproduced")


@dataclasses.dataclass(frozen=True)
class Claim:
    """One claim of the paper's Section 5 (MODEL_NOTES, last section)."""

    id: str
    section: str
    text: str


CLAIMS: tuple[Claim, ...] = (
    Claim("rpc_position", "5.1, Fig. 4",
          "RPC (sea state 2, sigma = 2): relative x, y converge to 0 and z to 0.5 m within 15 s"),
    Claim("rpc_attitude", "5.1, Fig. 4", "RPC: attitude tracking (actual attitude synchronised with the "
                                         "desired attitude) within 3 s"),
    Claim("rac_convergence", "5.2, Fig. 7", "RAC: relative altitude and relative attitude converge to zero within 1 s"),
    Claim("rac_landing_error", "5.2, Fig. 7", "RAC: one run's landing error x = -0.12 m, y = -0.09 m"),
    Claim("fig8_w1_ss2", "5.2, Fig. 8", "Wind condition 1 / sea state 2 lands within R = 0.2 m"),
    Claim("fig8_harder", "5.2, Fig. 8", "Wind condition 2 / sea state 2 and wind condition 1 / sea state 6 stay "
                                        "within the requirement R = 0.45 m, with a larger scatter"),
    Claim("fig8_wdae", "5.2, Fig. 8", "Without disturbance adaptive estimation (WDAE) the landing points are much "
                                      "further off than with the proposed method"),
)

# Tolerances and thresholds of the rules (all explicit, all in the report).
RPC_CLAIM_S = 15.0
RPC_POSITION_TOL_M = 0.1
RPC_ATTITUDE_CLAIM_S = 3.0
RPC_ATTITUDE_TOL_DEG = 1.0
RAC_CLAIM_S = 1.0
RAC_ATTITUDE_TOL_DEG = 1.0
TIME_READING_ALLOWANCE = 1.1  # a time read off a figure: 10 % allowance
PARTLY_TIME_FACTOR = 2.0  # "partly": the loose tolerance (2x) reached by 2x the claimed time (median run)
LOOSE_FACTOR = 2.0
WILSON_REQUIRED = 0.95  # a "lands within R" claim needs the Wilson 95 % lower bound of the fraction >= this
MAJORITY = 0.5
CHI2_2_95 = 5.991464547107979  # 95 % quantile of chi-square with 2 degrees of freedom
WDAE_MUCH_FURTHER = 1.5  # "much further off": r50(WDAE) / r50(proposed) >= 1.5
MEANINGFUL_RATIO = 1.1  # "larger" / "further off": a ratio of at least 1.1 (10 %)
PAPER_LANDING_ERROR_M = (-0.12, -0.09)
RADII_M = (0.2, 0.45)
BOOTSTRAP_RESAMPLES = 2000

TRAJECTORY_SAMPLES = 64  # recorded runs behind each single-run claim (capped by --samples)

RPC_OVERRIDES = ("simulation.mode=\"rpc\"", "simulation.duration_s=20.0", "wind.sigma=2.0",
                 "initial.start=\"explicit\"")  # = configs/paper/rpc_sea_state_2.toml (a test checks it)
WIND2_OVERRIDES = ("wind.steady=1.0", "wind.sigma=15.0")  # wind condition 2 (the Fig. 8 study's w2_ss2)

# The paper-literal options of MODEL_NOTES: (option, literal value, note), and the scenarios they are run on.
PAPER_OPTIONS: tuple[tuple[str, Any, str], ...] = (
    ("turbulence_coupling", "force", "MODEL_NOTES 12: the filter output is a force (N) and torque (N m)"),
    ("wave_amplitude", "acceleration", "MODEL_NOTES 3: Table 2 amplitudes on the accelerations (zeta = A)"),
    ("zero_mean_rates", False, "MODEL_NOTES 4: the paper's zero initial heave, roll and pitch rates"),
)
OPTION_SUFFIX = {"turbulence_coupling": "force", "wave_amplitude": "wave_acceleration",
                 "zero_mean_rates": "zero_rates"}
OPTION_BASES = ("w1_ss2", "mission_w1_ss2")

RULES: dict[str, str] = {
    "time": (f"Settling time T(tol) of a run: the earliest time after which the error stays inside the tolerance "
             f"to the end of the run (never: T = inf). Over the n recorded runs: **reproduced** if the 97.5th "
             f"percentile of T(tol) is at most {TIME_READING_ALLOWANCE:g} x the claimed time (a "
             f"{TIME_READING_ALLOWANCE - 1:.0%} allowance for reading a time off a figure); otherwise **partly** if "
             f"the median of T({LOOSE_FACTOR:g} tol) is at most {PARTLY_TIME_FACTOR:g} x the claimed time; otherwise "
             "**not reproduced**."),
    "starts": ("Where a claim can be measured from both starts of the descent (from a hover 0.5 m above the deck, "
               "and at the end of the RPC approach of the whole mission; MODEL_NOTES 21), it is judged for each "
               "start and the verdicts combine: **reproduced** if reproduced from every start, **not reproduced** "
               "if not reproduced from any, **partly** otherwise."),
    "rpc_position": (f"Time rule with tol = {RPC_POSITION_TOL_M:g} m on each of abs(x), abs(y), abs(z - 0.5) "
                     f"(loose: {LOOSE_FACTOR * RPC_POSITION_TOL_M:g} m), claimed time {RPC_CLAIM_S:g} s; end of run "
                     "20 s (the Section 5.1 config)."),
    "rpc_attitude": (f"Time rule with tol = {RPC_ATTITUDE_TOL_DEG:g} deg on each of the roll, pitch and yaw "
                     f"errors eta_1 - eta_1d (loose: {LOOSE_FACTOR * RPC_ATTITUDE_TOL_DEG:g} deg), claimed time "
                     f"{RPC_ATTITUDE_CLAIM_S:g} s."),
    "rac_convergence": ("Time rule on T = max(T_altitude, T_attitude) of each hover-start descent: altitude within "
                        "tol = z_touchdown (the touchdown, z <= 0.05 m; loose 0.1 m), relative roll, pitch and yaw "
                        f"within {RAC_ATTITUDE_TOL_DEG:g} deg (loose {LOOSE_FACTOR * RAC_ATTITUDE_TOL_DEG:g} deg) "
                        f"to the touchdown; claimed time {RAC_CLAIM_S:g} s."),
    "rac_landing_error": ("Per start (Fig. 8 study: w1_ss2 from hover, mission_w1_ss2): **reproduced** if the "
                          "paper's point (-0.12, -0.09) m lies inside the 95 % region of the measured landing "
                          f"points (Mahalanobis distance squared <= {CHI2_2_95:.3f}, the chi-square(2) 95 % "
                          "quantile); **partly** if not, but the median landing radius r50 lies in the same band of "
                          "Fig. 8's circles as the paper's radius 0.150 m (<= 0.2 m, 0.2-0.45 m, > 0.45 m); "
                          "**not reproduced** otherwise. Starts combine as above."),
    "fig8_w1_ss2": (f"Per start (w1_ss2 from hover, mission_w1_ss2): **reproduced** if the Wilson 95 % lower bound "
                    f"of the fraction of all samples landing within 0.2 m is >= {WILSON_REQUIRED:g}; **partly** if "
                    f"the fraction is >= {MAJORITY:g}; **not reproduced** otherwise. Starts combine as above."),
    "fig8_harder": (f"Per scenario (w2_ss2, w1_ss6; hover start): condition A, the Wilson 95 % lower bound of the "
                    f"fraction within 0.45 m is >= {WILSON_REQUIRED:g}; condition B, the scatter (RMS distance of the "
                    "landing points from their mean, sqrt(trace cov)) is larger than w1_ss2's: the lower end of the "
                    f"paired bootstrap 95 % interval ({BOOTSTRAP_RESAMPLES} resamples of the common-random-number "
                    f"samples) of the ratio is >= {MEANINGFUL_RATIO:g}. **reproduced** if A and B, **partly** if one "
                    "of them, **not reproduced** if neither; the two scenarios combine like starts."),
    "fig8_wdae": ("Per start (w1_ss2 / w1_ss2_wdae from hover, mission_w1_ss2 / mission_w1_ss2_wdae): the ratio "
                  "r50(WDAE) / r50(proposed) with its paired bootstrap 95 % interval: **reproduced** if the lower "
                  f"end is >= {WDAE_MUCH_FURTHER:g} (much further off), **partly** if it is >= {MEANINGFUL_RATIO:g} "
                  "(further off, not much), **not reproduced** otherwise. Starts combine as above."),
}
RULE_OF_CLAIM = {"rpc_position": ("time", "rpc_position"), "rpc_attitude": ("time", "rpc_attitude"),
                 "rac_convergence": ("time", "rac_convergence"), "rac_landing_error": ("rac_landing_error", "starts"),
                 "fig8_w1_ss2": ("fig8_w1_ss2", "starts"), "fig8_harder": ("fig8_harder", "starts"),
                 "fig8_wdae": ("fig8_wdae", "starts")}


class ReproduceError(RuntimeError):
    """A reproduction that cannot run (one-line message)."""


# --------------------------------------------------------------------------------------------------------------
# small numeric helpers
# --------------------------------------------------------------------------------------------------------------
def settling_time(t: np.ndarray, inside: np.ndarray) -> float:
    """The earliest time after which ``inside`` holds to the end of the series (``inf`` if it fails at the end)."""
    inside = np.asarray(inside, bool)
    if inside.size == 0 or not inside[-1]:
        return math.inf
    bad = np.nonzero(~inside)[0]
    return float(t[0] if bad.size == 0 else t[bad[-1] + 1])


def quantile(values: Sequence[float], q: float) -> float:
    """Linear-interpolation quantile that keeps ``inf`` values (a run that never settles) as ``inf``."""
    x = np.sort(np.asarray(values, float))
    if x.size == 0:
        return math.nan
    pos = q * (x.size - 1)
    lo, hi = int(math.floor(pos)), int(math.ceil(pos))
    if math.isinf(x[hi]):
        return math.inf if pos > lo or math.isinf(x[lo]) else float(x[lo])
    return float(x[lo] + (pos - lo) * (x[hi] - x[lo]))


def summary_of_times(times: Sequence[float], claim_s: float) -> dict[str, Any]:
    """Median, 95 % interval (2.5th-97.5th percentiles) and the fraction settled by the claimed time."""
    times = np.asarray(times, float)
    within = int(np.sum(times <= claim_s))
    return {"n": int(times.size), "median_s": quantile(times, 0.5), "p025_s": quantile(times, 0.025),
            "p975_s": quantile(times, 0.975), "never": int(np.sum(~np.isfinite(times))),
            "within_claim": within, "within_claim_fraction": within / times.size if times.size else math.nan,
            "within_claim_ci95": list(wilson_interval(within, int(times.size)))}


def time_rule(tight: Mapping[str, Any], loose: Mapping[str, Any], claim_s: float) -> str:
    """The verdict of the time rule (``RULES["time"]``) from the tight and loose settling-time summaries."""
    if tight["p975_s"] <= TIME_READING_ALLOWANCE * claim_s:
        return "reproduced"
    if loose["median_s"] <= PARTLY_TIME_FACTOR * claim_s:
        return "partly"
    return "not reproduced"


def combine(verdicts: Iterable[str]) -> str:
    """Verdicts of several starts or scenarios: all reproduced, none reproduced, or partly."""
    verdicts = list(verdicts)
    if all(v == "reproduced" for v in verdicts):
        return "reproduced"
    if all(v == "not reproduced" for v in verdicts):
        return "not reproduced"
    return "partly"


def paired_bootstrap(stat: Callable[[np.ndarray, np.ndarray], np.ndarray], a: np.ndarray, b: np.ndarray,
                     seed: int, resamples: int = BOOTSTRAP_RESAMPLES) -> tuple[float, float, float]:
    """``stat(a, b)`` and its percentile 95 % interval over paired resamples of the rows of ``a`` and ``b``.

    ``a``, ``b``: (m, k) per-sample values of two scenarios for the same samples (common random numbers);
    ``stat`` maps (B, m, k) resamples to (B,) values.

    Not ``scipy.stats.bootstrap(..., paired=True)``: scipy is not a runtime dependency, and this vectorised
    form evaluates ``stat`` once on all resamples; ``tests/test_guard_rails.py`` checks the interval against
    scipy's percentile bootstrap.
    """
    m = len(a)
    if m < 2:
        return math.nan, math.nan, math.nan
    value = float(stat(a[None], b[None])[0])
    rng = np.random.default_rng(np.random.PCG64(seed))
    idx = rng.integers(0, m, size=(resamples, m))
    boot = stat(a[idx], b[idx])
    boot = boot[np.isfinite(boot)]
    if boot.size == 0:
        return value, math.nan, math.nan
    return value, float(np.percentile(boot, 2.5)), float(np.percentile(boot, 97.5))


def _scatter_ratio(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """sqrt(trace cov) of ``a`` over that of ``b``; (B, m, 2) -> (B,)."""
    sa = np.sqrt(np.var(a, axis=1, ddof=1).sum(-1))
    sb = np.sqrt(np.var(b, axis=1, ddof=1).sum(-1))
    with np.errstate(divide="ignore", invalid="ignore"):
        return sa / sb


def _r50_ratio(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Median radius of ``a`` over that of ``b``; (B, m, 1) -> (B,)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.median(a[..., 0], axis=1) / np.median(b[..., 0], axis=1)


def _band(r: float | None) -> str:
    if r is None or not math.isfinite(r):
        return "none"
    return "<= 0.2 m" if r <= RADII_M[0] else ("0.2-0.45 m" if r <= RADII_M[1] else "> 0.45 m")


def _clean(value: Any) -> Any:
    """JSON-safe copy: NumPy scalars to Python, non-finite floats to None."""
    if isinstance(value, Mapping):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, np.ndarray):
        return _clean(value.tolist())
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer, int)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        return float(value) if math.isfinite(value) else None
    return value


def _s(x: float | None, digits: int = 2) -> str:
    """A time in s (``never`` for inf, ``n/a`` for None/NaN)."""
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "n/a"
    return "never" if math.isinf(x) else f"{x:.{digits}f} s"


def _m(x: float | None, digits: int = 3) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{x:.{digits}f} m"


def _f(x: float | None, digits: int = 3) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{x:.{digits}f}"


def _ci(ci: Sequence[float | None], digits: int = 3) -> str:
    return f"[{_f(ci[0], digits)}, {_f(ci[1], digits)}]"


def _times_text(s: Mapping[str, Any]) -> str:
    return f"median {_s(s['median_s'])} [95 %: {_s(s['p025_s'])}, {_s(s['p975_s'])}]"


# --------------------------------------------------------------------------------------------------------------
# recorded runs behind the single-run claims
# --------------------------------------------------------------------------------------------------------------
def rpc_samples(config: cfg.Config, n: int) -> dict[str, Any]:
    """Settling times and errors of ``n`` recorded RPC runs (samples 0..n-1 of the config's seed)."""
    from landing_jax.closed_loop import STATUS_NAMES, build
    from landing_jax.simulate import run_trajectory, trajectory_arrays

    params, settings = build(config)
    seed = config["simulation"]["seed"]
    tol, att_tol = RPC_POSITION_TOL_M, math.radians(RPC_ATTITUDE_TOL_DEG)
    runs: dict[str, list] = {k: [] for k in ("pos", "pos_loose", "att", "att_loose", "err15", "final_abs",
                                             "drift2", "status")}
    t_ref = np.arange(settings.n_steps) * settings.dt * settings.record_every
    pos_series, att_series, end_s = [], [], math.nan
    for i in range(n):
        outcome, history = run_trajectory(params, settings, seed, i)
        a = trajectory_arrays(outcome, history, params, settings)
        t = a["t"]
        err = np.abs(a["relative_position_m"] - a["relative_position_setpoint_m"])
        d = a["quad_euler_rad"] - a["desired_euler_rad"]
        att = np.abs((d + np.pi) % (2 * np.pi) - np.pi)
        runs["pos"].append(settling_time(t, (err < tol).all(1)))
        runs["pos_loose"].append(settling_time(t, (err < LOOSE_FACTOR * tol).all(1)))
        runs["att"].append(settling_time(t, (att < att_tol).all(1)))
        runs["att_loose"].append(settling_time(t, (att < LOOSE_FACTOR * att_tol).all(1)))
        norm = np.linalg.norm(err, axis=1)
        k15 = int(np.searchsorted(t, RPC_CLAIM_S - 1e-9))
        runs["err15"].append(float(norm[k15]) if k15 < len(t) else math.nan)
        runs["final_abs"].append(err[-1].tolist())
        runs["drift2"].append(float(abs(norm[-1] - norm[int(np.searchsorted(t, t[-1] - 2.0 - 1e-9))])))
        runs["status"].append(STATUS_NAMES[int(outcome.status)])
        end_s = float(t[-1]) if i == 0 else end_s
        pos_series.append(_pad(err.max(1), len(t_ref)))
        att_series.append(_pad(np.degrees(att.max(1)), len(t_ref)))
    final = np.asarray(runs["final_abs"])
    return {
        "n": n, "end_s": end_s,
        "position": summary_of_times(runs["pos"], RPC_CLAIM_S),
        "position_loose": summary_of_times(runs["pos_loose"], RPC_CLAIM_S),
        "attitude": summary_of_times(runs["att"], RPC_ATTITUDE_CLAIM_S),
        "attitude_loose": summary_of_times(runs["att_loose"], RPC_ATTITUDE_CLAIM_S),
        "error_norm_at_15s": {"median_m": quantile(runs["err15"], 0.5), "p025_m": quantile(runs["err15"], 0.025),
                              "p975_m": quantile(runs["err15"], 0.975)},
        "final_abs_error_median_m": np.median(final, axis=0).tolist(),
        "drift_last_2s_median_m": quantile(runs["drift2"], 0.5),
        "diverged": int(sum(s == "diverged" for s in runs["status"])),
        "_series": {"t": t_ref, "position": np.asarray(pos_series), "attitude": np.asarray(att_series)},
    }


def rac_samples(config: cfg.Config, n: int) -> dict[str, Any]:
    """Touchdown and settling times of ``n`` recorded hover-start RAC descents."""
    from landing_jax.closed_loop import build
    from landing_jax.simulate import run_trajectory, trajectory_arrays

    params, settings = build(config)
    seed = config["simulation"]["seed"]
    z_td = float(config["touchdown"]["z_touchdown_m"])
    att_tol = math.radians(RAC_ATTITUDE_TOL_DEG)
    times: dict[str, list] = {k: [] for k in ("alt", "alt_loose", "att", "att_loose", "both", "both_loose",
                                              "touchdown", "peak_att_deg")}
    t_len = settings.n_steps
    z_series, att_series, t_ref = [], [], np.arange(t_len) * settings.dt
    for i in range(n):
        outcome, history = run_trajectory(params, settings, seed, i)
        a = trajectory_arrays(outcome, history, params, settings)
        t, z, att = a["t"], a["relative_position_m"][:, 2], np.abs(a["relative_euler_rad"])
        landed = np.isfinite(float(outcome.touchdown.time))
        if landed:  # the history stops before the touchdown instant: add the interpolated touchdown state
            t = np.append(t, float(outcome.touchdown.time))
            z = np.append(z, float(outcome.touchdown.rel_position[2]))
            att = np.vstack([att, np.abs(np.asarray(outcome.touchdown.rel_euler))])
        eps = 1e-6
        alt = settling_time(t, z <= z_td + eps) if landed else math.inf
        alt_l = settling_time(t, z <= LOOSE_FACTOR * z_td + eps) if landed else math.inf
        at = settling_time(t, (att < att_tol).all(1)) if landed else math.inf
        at_l = settling_time(t, (att < LOOSE_FACTOR * att_tol).all(1)) if landed else math.inf
        for key, value in (("alt", alt), ("alt_loose", alt_l), ("att", at), ("att_loose", at_l),
                           ("both", max(alt, at)), ("both_loose", max(alt_l, at_l))):
            times[key].append(value)
        times["touchdown"].append(float(outcome.touchdown.time) if landed else math.inf)
        times["peak_att_deg"].append(float(np.degrees(att.max())))
        z_series.append(_pad(a["relative_position_m"][:, 2], t_len))
        att_series.append(_pad(np.degrees(np.abs(a["relative_euler_rad"]).max(1)), t_len))
    return {
        "n": n, "z_touchdown_m": z_td,
        "altitude": summary_of_times(times["alt"], RAC_CLAIM_S),
        "attitude": summary_of_times(times["att"], RAC_CLAIM_S),
        "both": summary_of_times(times["both"], RAC_CLAIM_S),
        "both_loose": summary_of_times(times["both_loose"], RAC_CLAIM_S),
        "touchdown": summary_of_times(times["touchdown"], RAC_CLAIM_S),
        "peak_relative_attitude_deg": {"median": quantile(times["peak_att_deg"], 0.5),
                                       "p975": quantile(times["peak_att_deg"], 0.975)},
        "_series": {"t": t_ref, "z": np.asarray(z_series), "attitude": np.asarray(att_series)},
    }


def _pad(x: np.ndarray, n: int) -> np.ndarray:
    out = np.full(n, np.nan)
    out[: min(n, len(x))] = x[:n]
    return out


# --------------------------------------------------------------------------------------------------------------
# studies
# --------------------------------------------------------------------------------------------------------------
def _toml_value(v: Any) -> str:
    """A value as TOML writes it inline, for the report's sentences and tick labels (files: ``config.to_toml``)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def option_study_text(samples: int, chunk_size: int, seed: int) -> str:
    """The option study: the ``OPTION_BASES`` scenarios of the built-in Fig. 8 study, each also with every
    paper-literal option of ``PAPER_OPTIONS`` switched (one at a time); the Fig. 8 study's base tables."""
    from landing_jax.montecarlo.study import default_study_text

    raw = tomllib.loads(default_study_text())
    entries = {e["name"]: e for e in raw.pop("scenarios")}
    raw.pop("sweep", None)
    base = copy.deepcopy(raw)
    base.setdefault("simulation", {})["seed"] = seed
    base["sweep"] = {"samples": samples, "chunk_size": chunk_size}
    base["scenarios"] = []
    for name in OPTION_BASES:
        over = dict(entries[name]["overrides"])
        variants = [(name, over)] + [(f"{name}_{OPTION_SUFFIX[key]}", {**over, f"options.{key}": value})
                                     for key, value, _ in PAPER_OPTIONS]
        base["scenarios"] += [{"name": scenario, "overrides": table} for scenario, table in variants]
    return cfg.to_toml(base, header="landing-jax: effect of the paper-literal model options (MODEL_NOTES 3, 4, 12),\n"
                                    "written by `landing-jax reproduce`; rerun with `landing-jax sweep <this file>`.")


def _run_study(study, dest: Path, progress: bool, fmt: str = "png",
               dpi: float = 120) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Run ``study`` in a scratch directory beside ``dest`` and keep only its tables and figures in ``dest``
    (no chunk files), replacing what a previous run left there."""
    from landing_jax.montecarlo.driver import read_landings_csv, run_sweep

    work = dest.with_name(f".{dest.name}.work")
    if work.exists():
        shutil.rmtree(work)
    summary = run_sweep(study, work, progress=progress, plots=True, figure_format=fmt, figure_dpi=dpi)
    dest.mkdir(parents=True, exist_ok=True)
    for path in sorted(work.iterdir()):
        if path.is_file() and (path.name in ("landings.csv", "summary.json") or path.suffix == f".{fmt}"):
            os.replace(path, dest / path.name)
    shutil.rmtree(work)
    return summary, read_landings_csv(dest / "landings.csv")


def _prune_figures(directory: Path, keep: Sequence[str], note: str, drop_table: bool = False,
                   fmt: str = "png") -> None:
    """Delete the figures (``fmt`` files) of ``directory`` not in ``keep`` (and with ``drop_table`` its
    ``landings.csv``), so the report stays small, and say so in its summary."""
    for path in directory.glob(f"*.{fmt}"):
        if path.name not in keep:
            path.unlink()
    if drop_table:
        (directory / "landings.csv").unlink(missing_ok=True)
    summary_path = directory / "summary.json"
    summary = json.loads(summary_path.read_text())
    summary["figures"] = [name for name in summary.get("figures", []) if name in keep]
    summary["figures_note"] = note
    atomic_write_json(summary_path, summary)


def _scenario_rows(table: Mapping[str, np.ndarray], name: str) -> dict[str, np.ndarray]:
    keep = np.asarray(table["scenario"]) == name
    rows = {k: np.asarray(v)[keep] for k, v in table.items()}
    order = np.argsort(rows["sample"])
    return {k: v[order] for k, v in rows.items()}


def _paired(table: Mapping[str, np.ndarray], a: str, b: str, columns: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    """Rows of the samples that landed in both scenarios ``a`` and ``b`` (same sample indices), as (m, k)."""
    ra, rb = _scenario_rows(table, a), _scenario_rows(table, b)
    common, ia, ib = np.intersect1d(ra["sample"], rb["sample"], return_indices=True)
    ok = (ra["status"][ia] == "landed") & (rb["status"][ib] == "landed")
    pick = lambda r, i: np.stack([np.asarray(r[c], float)[i][ok] for c in columns], axis=1)  # noqa: E731
    return pick(ra, ia), pick(rb, ib)


# --------------------------------------------------------------------------------------------------------------
# claims
# --------------------------------------------------------------------------------------------------------------
def evaluate_claims(rpc: Mapping[str, Any], rac: Mapping[str, Any], rac_run: Mapping[str, Any],
                    fig8: Mapping[str, Any], table: Mapping[str, np.ndarray], seed: int) -> list[dict[str, Any]]:
    """One row per claim of :data:`CLAIMS`: measured text, numbers, verdict by its rule, reason."""
    scen = fig8["scenarios"]
    rows: dict[str, dict[str, Any]] = {}

    # --- RPC position -------------------------------------------------------------------------------------
    tight, loose = rpc["position"], rpc["position_loose"]
    verdict = time_rule(tight, loose, RPC_CLAIM_S)
    e15 = rpc["error_norm_at_15s"]
    fx, fy, fz = rpc["final_abs_error_median_m"]
    measured = (f"T({RPC_POSITION_TOL_M:g} m): {_times_text(tight)}, within 15 s in {tight['within_claim']}/"
                f"{tight['n']} runs {_ci(tight['within_claim_ci95'], 2)}; T({LOOSE_FACTOR * RPC_POSITION_TOL_M:g} m): "
                f"{_times_text(loose)}; error norm at 15 s {_m(e15['median_m'])} [95 %: {_f(e15['p025_m'])}, "
                f"{_f(e15['p975_m'])}]; at {rpc['end_s']:.0f} s abs(x, y, z - 0.5) = ({fx:.3f}, {fy:.3f}, {fz:.3f}) m "
                f"(medians, n = {rpc['n']})")
    if verdict == "reproduced":
        reason = (f"97.5 % of the runs hold every axis within {RPC_POSITION_TOL_M:g} m after {_s(tight['p975_s'])}, "
                  f"within {TIME_READING_ALLOWANCE:g} x 15 s.")
    else:
        reason = (f"No run holds every axis within {RPC_POSITION_TOL_M:g} m by the end of the {rpc['end_s']:.0f} s run"
                  if tight["never"] == tight["n"] else
                  f"The 97.5th percentile of T({RPC_POSITION_TOL_M:g} m) is {_s(tight['p975_s'])} "
                  f"(> {TIME_READING_ALLOWANCE * RPC_CLAIM_S:g} s)")
        reason += (f"; within the loose {LOOSE_FACTOR * RPC_POSITION_TOL_M:g} m the median run settles after "
                   f"{_s(loose['median_s'])}" + (" (<= 30 s)." if verdict == "partly" else " (> 30 s)."))
        if max(fx, fy) >= RPC_POSITION_TOL_M:
            reason += (f" At {rpc['end_s']:.0f} s abs(x), abs(y) are still {fx:.3f}, {fy:.3f} m (the error norm "
                       f"changes by {rpc['drift_last_2s_median_m']:.3f} m over the last 2 s): the steady 0.5 N wind "
                       "against the soft position surface s1 = xi' + k1 (xi - xi_d), k1 = 0.3, leaves an offset of "
                       "about d / ((k2 + gamma) k1), 0.17 m, in x and y (docs/studies/reproduction.md).")
    rows["rpc_position"] = {"measured": measured, "verdict": verdict, "reason": reason,
                            "numbers": {k: rpc[k] for k in ("position", "position_loose", "error_norm_at_15s",
                                                            "final_abs_error_median_m", "drift_last_2s_median_m",
                                                            "n", "diverged")}}

    # --- RPC attitude -------------------------------------------------------------------------------------
    tight, loose = rpc["attitude"], rpc["attitude_loose"]
    verdict = time_rule(tight, loose, RPC_ATTITUDE_CLAIM_S)
    measured = (f"T({RPC_ATTITUDE_TOL_DEG:g} deg): {_times_text(tight)}, within 3 s in {tight['within_claim']}/"
                f"{tight['n']} runs {_ci(tight['within_claim_ci95'], 2)}; T({LOOSE_FACTOR * RPC_ATTITUDE_TOL_DEG:g} "
                f"deg): {_times_text(loose)}")
    if verdict == "reproduced":
        reason = (f"97.5 % of the runs track the commanded attitude within {RPC_ATTITUDE_TOL_DEG:g} deg after "
                  f"{_s(tight['p975_s'])}, within {TIME_READING_ALLOWANCE:g} x 3 s"
                  + (f" (the median run, {_s(tight['median_s'])}, is just past 3 s: a reading allowance matters)."
                     if tight["median_s"] > RPC_ATTITUDE_CLAIM_S else "."))
    else:
        reason = (f"The 97.5th percentile of T({RPC_ATTITUDE_TOL_DEG:g} deg) is {_s(tight['p975_s'])} "
                  f"(> {TIME_READING_ALLOWANCE * RPC_ATTITUDE_CLAIM_S:g} s); the median run reaches "
                  f"{LOOSE_FACTOR * RPC_ATTITUDE_TOL_DEG:g} deg after {_s(loose['median_s'])}.")
    rows["rpc_attitude"] = {"measured": measured, "verdict": verdict, "reason": reason,
                            "numbers": {"attitude": tight, "attitude_loose": loose, "n": rpc["n"]}}

    # --- RAC convergence ----------------------------------------------------------------------------------
    both, loose = rac["both"], rac["both_loose"]
    verdict = time_rule(both, loose, RAC_CLAIM_S)
    sw = scen.get("w1_ss2", {})
    measured = (f"touchdown (z <= {rac['z_touchdown_m']:g} m) {_times_text(rac['touchdown'])}; relative attitude "
                f"within {RAC_ATTITUDE_TOL_DEG:g} deg: {_times_text(rac['attitude'])} (peak "
                f"{_f(rac['peak_relative_attitude_deg']['median'], 2)} deg, median); T = max: {_times_text(both)}, "
                f"within 1 s in {both['within_claim']}/{both['n']} {_ci(both['within_claim_ci95'], 2)}; Fig. 8 "
                f"w1_ss2 ({sw.get('samples', 0)} samples): median touchdown {_s(sw.get('touchdown_time_median'), 3)}")
    if verdict == "reproduced":
        reason = (f"97.5 % of the descents touch down with the relative attitude within {RAC_ATTITUDE_TOL_DEG:g} deg "
                  f"after {_s(both['p975_s'])}, within {TIME_READING_ALLOWANCE:g} x 1 s (from a hover start the deck's "
                  "attitude at sea state 2 is small, so the relative attitude stays near zero throughout).")
    else:
        reason = (f"The 97.5th percentile of the settling time is {_s(both['p975_s'])} "
                  f"(> {TIME_READING_ALLOWANCE * RAC_CLAIM_S:g} s); with the loose tolerances the median descent "
                  f"settles after {_s(loose['median_s'])}.")
    rows["rac_convergence"] = {"measured": measured, "verdict": verdict, "reason": reason,
                               "numbers": {k: rac[k] for k in ("altitude", "attitude", "both", "both_loose",
                                                               "touchdown", "peak_relative_attitude_deg", "n")}}

    # --- RAC landing error --------------------------------------------------------------------------------
    paper = np.asarray(PAPER_LANDING_ERROR_M)
    paper_r = float(np.hypot(*paper))
    per_start, parts, numbers = [], [], {}
    for start, name in (("hover", "w1_ss2"), ("mission", "mission_w1_ss2")):
        rows_ = _scenario_rows(table, name)
        ok = rows_["status"] == "landed"
        pts = np.stack([rows_["x"][ok].astype(float), rows_["y"][ok].astype(float)], axis=1)
        d2, r50 = math.inf, scen.get(name, {}).get("r50")
        if len(pts) >= 3:
            diff = paper - pts.mean(0)
            d2 = float(diff @ np.linalg.pinv(np.cov(pts.T, ddof=1)) @ diff)
        v = "reproduced" if d2 <= CHI2_2_95 else ("partly" if _band(r50) == _band(paper_r) else "not reproduced")
        per_start.append(v)
        if len(pts):
            qx, qy = np.percentile(pts[:, 0], [2.5, 97.5]), np.percentile(pts[:, 1], [2.5, 97.5])
            mx, my = pts.mean(0)
            parts.append(f"{start}: x {mx:.3f} [{qx[0]:.3f}, {qx[1]:.3f}], y {my:.3f} [{qy[0]:.3f}, {qy[1]:.3f}] m, "
                         f"r50 {_m(r50)}, Mahalanobis d^2 of the paper's point {_f(d2, 0)} ({v})")
        else:
            parts.append(f"{start}: nothing landed ({v})")
        numbers[start] = {"scenario": name, "landed": int(ok.sum()), "mahalanobis_d2": d2, "r50": r50,
                          "mean_xy": pts.mean(0).tolist() if len(pts) else None, "verdict": v}
    td = rac_run.get("touchdown")
    single = (f"; the seed's single run (rac/): x = {td['x_m']:.3f} m, y = {td['y_m']:.3f} m" if td else
              "; the seed's single run did not land")
    verdict = combine(per_start)
    measured = "; ".join(parts) + single + " (means, 2.5-97.5 % ranges)"
    reason = (f"The paper's point (radius {paper_r:.3f} m, band {_band(paper_r)}) lies outside the 95 % region of "
              f"the landing points from both starts" if "reproduced" not in per_start else
              "The paper's point lies inside the 95 % region from "
              + " and ".join(s for s, v in zip(("hover", "mission"), per_start) if v == "reproduced"))
    reason += ("; the median landing radius is in the paper's band from "
               + (" and ".join(s for s, v in zip(("hover", "mission"), per_start) if v == "partly") or "neither start")
               + ". The landing point is the hover error when the descent begins plus the drift during it "
                 "(MODEL_NOTES 22); the paper's run starts at the end of an unreported approach (MODEL_NOTES 21), "
                 "so only the order of magnitude is comparable, and its sign (-x, -y) is opposite to the drift "
                 "of the steady wind (+x, +y) in this model.")
    numbers["paper_xy_m"] = paper.tolist()
    numbers["single_run"] = td
    rows["rac_landing_error"] = {"measured": measured, "verdict": verdict, "reason": reason, "numbers": numbers}

    # --- Fig. 8: w1_ss2 within 0.2 m ---------------------------------------------------------------------
    per_start, parts, numbers = [], [], {}
    for start, name in (("hover", "w1_ss2"), ("mission", "mission_w1_ss2")):
        s = scen.get(name, {})
        w = s.get("within", {}).get("0.2", {"fraction": None, "ci95": [None, None]})
        frac, lo = w["fraction"], w["ci95"][0]
        v = ("reproduced" if lo is not None and lo >= WILSON_REQUIRED else
             "partly" if frac is not None and frac >= MAJORITY else "not reproduced")
        per_start.append(v)
        parts.append(f"{start} ({name}): {_f(frac)} {_ci(w['ci95'])} of {s.get('samples', 0)} within 0.2 m, "
                     f"r50 {_m(s.get('r50'))}, r95 {_m(s.get('r95'))} ({v})")
        numbers[start] = {"scenario": name, "within_0.2": w, "r50": s.get("r50"), "r95": s.get("r95"), "verdict": v}
    verdict = combine(per_start)
    hv, mv = per_start
    reason = {"reproduced": "From both starts the Wilson lower bound of the within-0.2 m fraction is >= 0.95.",
              "partly": (f"Hover start: {hv}, whole mission: {mv}. "
                         + ("Over the mission the RPC's steady hover offset (steady wind against k1 = 0.3) carries "
                            "into the landing point." if hv == "reproduced" else
                            "With few samples the Wilson lower bound stays below 0.95 even when all land inside."
                            if numbers["hover"]["within_0.2"]["fraction"] == 1.0 else "")),
              "not reproduced": "From neither start do most samples land within 0.2 m."}[verdict]
    rows["fig8_w1_ss2"] = {"measured": "; ".join(parts), "verdict": verdict, "reason": reason.strip(),
                           "numbers": numbers}

    # --- Fig. 8: harder conditions within 0.45 m with larger scatter --------------------------------------
    per_scen, parts, numbers = [], [], {}
    ref = scen.get("w1_ss2", {})
    for k, name in enumerate(("w2_ss2", "w1_ss6")):
        s = scen.get(name, {})
        w = s.get("within", {}).get("0.45", {"fraction": None, "ci95": [None, None]})
        cond_a = w["ci95"][0] is not None and w["ci95"][0] >= WILSON_REQUIRED
        a, b = _paired(table, name, "w1_ss2", ("x", "y"))
        ratio, lo, hi = paired_bootstrap(_scatter_ratio, a, b, seed + 101 + k)
        cond_b = math.isfinite(lo) and lo >= MEANINGFUL_RATIO
        v = "reproduced" if cond_a and cond_b else ("partly" if cond_a or cond_b else "not reproduced")
        per_scen.append(v)
        parts.append(f"{name}: {_f(w['fraction'])} {_ci(w['ci95'])} within 0.45 m, r95 {_m(s.get('r95'))} "
                     f"(w1_ss2 {_m(ref.get('r95'))}), scatter x{_f(ratio, 2)} [{_f(lo, 2)}, {_f(hi, 2)}] of w1_ss2's "
                     f"({v})")
        numbers[name] = {"within_0.45": w, "r95": s.get("r95"), "scatter_ratio": [ratio, lo, hi],
                         "within_condition": cond_a, "scatter_condition": cond_b, "verdict": v}
    verdict = combine(per_scen)
    failed = [f"{n} ({'within 0.45 m' if not numbers[n]['within_condition'] else ''}"
              f"{' and ' if not numbers[n]['within_condition'] and not numbers[n]['scatter_condition'] else ''}"
              f"{'larger scatter' if not numbers[n]['scatter_condition'] else ''} not shown)"
              for n in ("w2_ss2", "w1_ss6") if numbers[n]["verdict"] != "reproduced"]
    reason = ("Both scenarios land within 0.45 m (Wilson lower bound >= 0.95) with a scatter significantly larger "
              "than w1_ss2's." if verdict == "reproduced" else "Not shown: " + "; ".join(failed) + ".")
    if verdict == "reproduced" and all(scen[n]["within"]["0.2"]["fraction"] == 1.0 for n in ("w2_ss2", "w1_ss6")):
        reason += (" Every sample even lands within 0.2 m: under the default drag turbulence coupling the landing "
                   "error is dominated by the steady wind, not by the turbulence, so the scatter is narrower than in "
                   "Fig. 8.")
    rows["fig8_harder"] = {"measured": "; ".join(parts), "verdict": verdict, "reason": reason, "numbers": numbers}

    # --- Fig. 8: WDAE ------------------------------------------------------------------------------------
    per_start, parts, numbers = [], [], {}
    for k, (start, name) in enumerate((("hover", "w1_ss2"), ("mission", "mission_w1_ss2"))):
        a, b = _paired(table, f"{name}_wdae", name, ("radius",))
        ratio, lo, hi = paired_bootstrap(_r50_ratio, a, b, seed + 201 + k)
        v = ("reproduced" if math.isfinite(lo) and lo >= WDAE_MUCH_FURTHER else
             "partly" if math.isfinite(lo) and lo >= MEANINGFUL_RATIO else "not reproduced")
        per_start.append(v)
        sp, sw_ = scen.get(name, {}), scen.get(f"{name}_wdae", {})
        w45 = sw_.get("within", {}).get("0.45", {"fraction": None, "ci95": [None, None]})
        parts.append(f"{start}: r50 {_m(sw_.get('r50'))} (WDAE) vs {_m(sp.get('r50'))}, ratio x{_f(ratio, 2)} "
                     f"[{_f(lo, 2)}, {_f(hi, 2)}]; WDAE within 0.45 m {_f(w45['fraction'])} {_ci(w45['ci95'])} ({v})")
        numbers[start] = {"r50_wdae": sw_.get("r50"), "r50_proposed": sp.get("r50"), "ratio": [ratio, lo, hi],
                          "wdae_within_0.45": w45, "descent_timeouts_wdae": sw_.get("descent_timeouts"),
                          "verdict": v}
    verdict = combine(per_start)
    hv, mv = per_start
    reason = f"Hover start: {hv}; whole mission: {mv}."
    if hv == "not reproduced" and mv != "not reproduced":
        reason += (" From a hover the descent (about 0.5 s) is too short for the disturbance-bound estimates, which "
                   "start at zero, to matter (MODEL_NOTES 22): the WDAE gap comes only through the approach "
                   "phase's hover error.")
    timeouts = numbers["mission"]["descent_timeouts_wdae"]
    if timeouts:
        reason += (f" {timeouts} of {scen.get('mission_w1_ss2_wdae', {}).get('samples', 0)} WDAE missions never met "
                   "the 0.3 m dwell tolerance and descended at the 25 s timeout.")
    rows["fig8_wdae"] = {"measured": "; ".join(parts), "verdict": verdict, "reason": reason, "numbers": numbers}

    out = []
    for claim in CLAIMS:
        row = rows[claim.id]
        rules = RULE_OF_CLAIM[claim.id]
        out.append({"id": claim.id, "section": claim.section, "claim": claim.text, "measured": row["measured"],
                    "verdict": row["verdict"], "reason": row["reason"],
                    "rule": " ".join(RULES[r] for r in rules), "numbers": row["numbers"]})
    return out


# --------------------------------------------------------------------------------------------------------------
# option effects
# --------------------------------------------------------------------------------------------------------------
def option_effects(summary: Mapping[str, Any]) -> tuple[list[dict[str, Any]], dict[str, str]]:
    """Rows (option x start) of landing statistics against the default, and one measured sentence per option."""
    scen = summary["scenarios"]
    rows, sentences = [], {}
    variants = [("default", None, "")] + [(key, value, f"_{OPTION_SUFFIX[key]}") for key, value, _ in PAPER_OPTIONS]
    for option, value, suffix in variants:
        for base in OPTION_BASES:
            s = scen[base + suffix]
            d = scen[base]
            delta = (s["r50"] - d["r50"]) if s["r50"] is not None and d["r50"] is not None else None
            rows.append({"option": option, "value": value, "start": "hover" if base == "w1_ss2" else "mission",
                         "scenario": base + suffix, "samples": s["samples"], "landed": s["landed"],
                         "no_touchdown": s["no_touchdown"], "diverged": s["diverged"], "r50": s["r50"],
                         "r95": s["r95"], "r_max": s["r_max"], "within_0.2": s["within"]["0.2"],
                         "within_0.45": s["within"]["0.45"], "delta_r50": delta,
                         "touchdown_time_median": s["touchdown_time_median"],
                         "hover_error_median": s.get("hover_error_median"),
                         "descent_timeouts": s.get("descent_timeouts")})
    for key, value, _ in PAPER_OPTIONS:
        bits = []
        for row in (r for r in rows if r["option"] == key):
            ref = next(r for r in rows if r["option"] == "default" and r["start"] == row["start"])
            w = row["within_0.45"]
            change = ("" if row["r50"] is None or ref["r50"] is None else
                      f" ({row['r50'] / ref['r50']:.2f} x the default's {ref['r50']:.3f} m)" if ref["r50"] > 0 else "")
            bits.append(f"{row['start']}: {row['landed']}/{row['samples']} landed, {row['diverged']} diverged, "
                        f"{row['no_touchdown']} no touchdown; r50 {_m(row['r50'])}{change}, r95 {_m(row['r95'])}; "
                        f"within 0.45 m {_f(w['fraction'])} {_ci(w['ci95'])}")
        sentences[key] = f"`{key} = {_toml_value(value)}`: " + "; ".join(bits) + "."
    return rows, sentences


# --------------------------------------------------------------------------------------------------------------
# figures of the report itself
# --------------------------------------------------------------------------------------------------------------
def _figure(figsize):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig


def _band_plot(ax, t, series, color, label):
    finite = np.isfinite(series)
    keep = finite.any(0)
    if not keep.any():
        return
    t, s = t[keep], series[:, keep]
    filled = np.where(np.isfinite(s), s, np.inf)  # a run that has ended (touchdown) no longer counts
    counts = np.isfinite(s).sum(0)
    srt = np.sort(filled, axis=0)
    pick = lambda q: srt[np.clip(np.round(q * (counts - 1)).astype(int), 0, None), np.arange(s.shape[1])]  # noqa
    ax.fill_between(t, pick(0.025), pick(0.975), color=color, alpha=0.25, lw=0, label=f"{label}: 95 % of runs")
    ax.plot(t, pick(0.5), color=color, lw=1.6, label=f"{label}: median run")


def plot_claims(rpc: Mapping[str, Any], rac: Mapping[str, Any], path: Path, fmt: str = "png",
                dpi: float = 120) -> Path:
    """Errors behind the single-run claims, median and 95 % band over the recorded runs, with tolerances."""
    fig = _figure((13.0, 4.2))
    axes = fig.subplots(1, 3)
    sr, sa = rpc["_series"], rac["_series"]
    ax = axes[0]
    _band_plot(ax, sr["t"], sr["position"], "tab:blue", "max axis error")
    ax.axhline(RPC_POSITION_TOL_M, color="tab:green", ls="--", lw=1.2, label=f"tol {RPC_POSITION_TOL_M:g} m")
    ax.axhline(LOOSE_FACTOR * RPC_POSITION_TOL_M, color="tab:olive", ls=":", lw=1.2,
               label=f"loose {LOOSE_FACTOR * RPC_POSITION_TOL_M:g} m")
    ax.axvline(RPC_CLAIM_S, color="tab:red", ls="--", lw=1.2, label="claim 15 s")
    ax.set_yscale("log")
    ax.legend(fontsize=7, loc="lower left")
    ax.set_title(f"RPC position: max(|x|, |y|, |z - 0.5|), {rpc['n']} runs", fontsize=10)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("m")
    ax = axes[1]
    _band_plot(ax, sr["t"], sr["attitude"], "tab:purple", "max axis error")
    ax.axhline(RPC_ATTITUDE_TOL_DEG, color="tab:green", ls="--", lw=1.2, label=f"tol {RPC_ATTITUDE_TOL_DEG:g} deg")
    ax.axvline(RPC_ATTITUDE_CLAIM_S, color="tab:red", ls="--", lw=1.2, label="claim 3 s")
    ax.set_yscale("log")
    ax.legend(fontsize=7, loc="upper right")
    ax.set_xlim(0, 6)
    ax.set_title("RPC attitude: max |eta_1 - eta_1d|", fontsize=10)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("deg")
    ax = axes[2]
    _band_plot(ax, sa["t"], sa["z"], "tab:blue", "z")
    ax.axhline(rac["z_touchdown_m"], color="tab:green", ls="--", lw=1.2,
               label=f"touchdown z = {rac['z_touchdown_m']:g} m")
    ax.axvline(RAC_CLAIM_S, color="tab:red", ls="--", lw=1.2, label="claim 1 s")
    twin = ax.twinx()
    _band_plot(twin, sa["t"], sa["attitude"], "tab:orange", "rel. attitude (deg)")
    twin.set_ylabel("deg")
    ax.set_xlim(0, 1.2)
    ax.set_title(f"RAC from hover: z and max relative attitude, {rac['n']} runs", fontsize=10)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("m")
    ax.legend(fontsize=7, loc="upper right")
    twin.legend(fontsize=7, loc="center right")
    for a in axes:
        a.grid(True, alpha=0.3)
    fig.tight_layout()
    return save(fig, path, fmt, dpi)


def plot_option_effects(rows: Sequence[Mapping[str, Any]], path: Path, fmt: str = "png", dpi: float = 120) -> Path:
    """r50 and r95 per option and start (log scale), with the R = 0.2 m and 0.45 m lines."""
    fig = _figure((11.0, 4.2))
    axes = fig.subplots(1, 2, sharey=True)
    options = list(dict.fromkeys(r["option"] for r in rows))
    for ax, start in zip(axes, ("hover", "mission")):
        sel = [next(r for r in rows if r["option"] == o and r["start"] == start) for o in options]
        x = np.arange(len(sel))
        for off, key, color in ((-0.2, "r50", "tab:blue"), (0.2, "r95", "tab:orange")):
            vals = [r[key] if r[key] is not None else np.nan for r in sel]
            ax.bar(x + off, vals, width=0.38, color=color, label=key)
        for k, r in enumerate(sel):
            if r["diverged"] or r["no_touchdown"]:
                ax.annotate(f"{r['diverged']} diverged\n{r['no_touchdown']} no touchdown", (k, 0.02), ha="center",
                            fontsize=7, xycoords=("data", "axes fraction"))
        for radius, color in zip(RADII_M, ("tab:green", "tab:red")):
            ax.axhline(radius, color=color, ls="--", lw=1.2, label=f"R = {radius:g} m")
        ax.set_xticks(x)
        ax.set_xticklabels([r["option"] if r["option"] == "default" else f"{r['option']}\n= {_toml_value(r['value'])}"
                            for r in sel], fontsize=8)
        ax.set_yscale("log")
        ax.set_title(f"{'w1_ss2 from hover' if start == 'hover' else 'mission_w1_ss2'} "
                     f"({sel[0]['samples']} samples each)", fontsize=10)
        ax.grid(True, alpha=0.3, axis="y")
        ax.legend(fontsize=8)
    axes[0].set_ylabel("landing radius [m]")
    fig.tight_layout()
    return save(fig, path, fmt, dpi)


# --------------------------------------------------------------------------------------------------------------
# the report
# --------------------------------------------------------------------------------------------------------------
FIGURES: tuple[tuple[str, str, tuple[str, ...]], ...] = (
    ("Fig. 3", "Trajectories of quadrotor and vessel in RPC", ("rpc/trajectory.png",)),
    ("Fig. 4", "RPC: relative position and velocity, attitude against its command, control inputs",
     ("rpc/relative_position.png", "rpc/attitude.png", "rpc/controls.png")),
    ("Fig. 5", "RPC: wind disturbances, parameter and disturbance-bound estimates",
     ("rpc/wind.png", "rpc/estimates.png")),
    ("Fig. 6", "RAC: wind conditions 1 and 2, inertial parameter estimates",
     ("rac/wind.png", "rac_wind2/wind.png", "rac/estimates.png")),
    ("Fig. 7", "RAC: trajectories, relative position, relative attitude, control inputs",
     ("rac/trajectory.png", "rac/relative_position.png", "rac/attitude.png", "rac/controls.png")),
    ("Fig. 8", "RAC disturbance-bound estimates (top left: in rac/estimates.png above); landing points at wind 1 / "
               "sea state 2 with WDAE, wind 2 / sea state 2, wind 1 / sea state 6; the whole mission",
     ("fig8/scatter_w1_ss2.png", "fig8/wdae_comparison.png", "fig8/scatter_w2_ss2.png", "fig8/scatter_w1_ss6.png",
      "fig8/scatter_mission_w1_ss2.png", "fig8/scatter_overview.png")),
    ("Claims", "Errors behind the single-run claims over the recorded runs", ("claims.png",)),
    ("Options", "Paper-literal options against the default (the other variants' scatters are in options/)",
     ("option_effects.png", "options/scatter_w1_ss2_force.png", "options/scatter_mission_w1_ss2_force.png",
      "options/scatter_overview.png")),
)


def _cell(text: Any) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _git_state() -> dict[str, Any]:
    root = Path(__file__).resolve().parents[1]
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, timeout=10)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                               capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "modified_files": None}
    if head.returncode != 0:
        return {"commit": None, "modified_files": None}
    return {"commit": head.stdout.strip(), "modified_files": len([ln for ln in dirty.stdout.splitlines() if ln])}


def render_markdown(report: Mapping[str, Any]) -> str:
    """``report.md`` from the report data."""
    p = report["provenance"]
    counts = {v: sum(1 for c in report["claims"] if c["verdict"] == v) for v in VERDICTS}
    lines = [
        "# Reproduction of Section 5 of \"Saturated adaptive sliding mode control for autonomous vessel landing "
        "of a quadrotor\" (IET CTA 2018)",
        "",
        f"Generated by `landing-jax reproduce` (landing-jax {p['landing_jax_version']}): the RPC run of 5.1, the RAC "
        f"run of 5.2, the Fig. 8 scatter studies ({report['samples']} samples per scenario), the WDAE comparison and "
        f"the paper-literal model options, each claim of the paper beside the measured figure. Verdicts: "
        f"{counts['reproduced']} reproduced, {counts['partly']} partly, {counts['not reproduced']} not reproduced, "
        f"of {len(report['claims'])} claims. Wall clock {report['timing']['total_s']:.0f} s.",
        "",
        "## How to rerun",
        "",
        "```bash",
        report["command"],
        "```",
        "",
        "Every number below is recomputed from the runs; the same seed, dtype and versions give the same files "
        "(the timings and the git state aside). The pieces run separately too: "
        f"`landing-jax simulate {report['out_name']}/configs/rpc.toml`, `landing-jax simulate "
        f"{report['out_name']}/configs/rac.toml`, `landing-jax sweep --samples {report['samples']} --seed "
        f"{report['seed']}` (the Fig. 8 study) and `landing-jax sweep {report['out_name']}/configs/options.toml`.",
        "",
        "## Claims",
        "",
        "| # | claim (section) | measured [95 % interval] | verdict | reason |",
        "| --- | --- | --- | --- | --- |",
    ]
    for k, c in enumerate(report["claims"], 1):
        lines.append(f"| {k} | {_cell(c['claim'])} ({c['section']}) | {_cell(c['measured'])} | **{c['verdict']}** | "
                     f"{_cell(c['reason'])} |")
    lines += [
        "",
        "### Definitions and verdict rules",
        "",
        f"- Single-run claims (1-3) are measured over {report['trajectory_samples']} recorded runs: samples "
        f"0..{report['trajectory_samples'] - 1} of master seed {report['seed']} (sample 0 is the run of the figures). "
        "A 95 % interval of a time is its 2.5th-97.5th percentile over the runs; fractions carry Wilson 95 % "
        "intervals; ratios carry paired bootstrap 95 % intervals over the common-random-number samples.",
    ]
    lines += [f"- {RULES[key]}" for key in ("time", "starts")]
    for c in report["claims"]:
        own = [r for r in RULE_OF_CLAIM[c["id"]] if r not in ("time", "starts")]
        if own:
            lines.append(f"- Claim `{c['id']}`: {RULES[own[0]]}")
    lines += [
        "",
        "## Paper-literal model options against the default",
        "",
        f"The `w1_ss2` hover scenario and the `mission_w1_ss2` scenario of the Fig. 8 study, each run with one "
        f"paper-literal option of MODEL_NOTES switched ({report['option_samples']} samples per scenario, the same "
        f"samples for every option: common random numbers). Study file: [configs/options.toml](configs/options.toml); "
        f"statistics (`summary.json`) and figures in [options/](options/); `landing-jax sweep configs/options.toml` "
        f"reruns it with its per-sample table.",
        "",
        "| option | start | landed | no touchdown | diverged | r50 m | r95 m | r_max m | within 0.2 m [95 % CI] | "
        "within 0.45 m [95 % CI] | r50 - default's r50 m | median touchdown time s |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in report["option_effects"]:
        name = "default" if r["option"] == "default" else f"`{r['option']} = {_toml_value(r['value'])}`"
        w2, w45 = r["within_0.2"], r["within_0.45"]
        lines.append(f"| {name} | {r['start']} | {r['landed']}/{r['samples']} | {r['no_touchdown']} | "
                     f"{r['diverged']} | {_f(r['r50'])} | {_f(r['r95'])} | {_f(r['r_max'])} | "
                     f"{_f(w2['fraction'])} {_ci(w2['ci95'])} | "
                     f"{_f(w45['fraction'])} {_ci(w45['ci95'])} | {_f(r['delta_r50'])} | "
                     f"{_f(r['touchdown_time_median'], 2)} |")
    lines.append("")
    notes = {key: note for key, _, note in PAPER_OPTIONS}
    for key, sentence in report["option_summary"].items():
        lines.append(f"- {sentence} ({notes[key]}.)")
    lines += ["", "## Figures", ""]
    fmt = report.get("figure_format", "png")
    for label, caption, paths in FIGURES:
        present = [q for q in (str(with_format(p, fmt)) for p in paths) if q in report["figures"]]
        if not present:
            continue
        lines.append(f"### {label}: {caption}")
        lines.append("")
        lines += [f"![{label}: {q}]({q})" for q in present]
        lines.append("")
    lines += [
        "## Provenance",
        "",
        "| item | value |",
        "| --- | --- |",
        f"| master seed | {report['seed']} |",
        f"| dtype / step | {p['dtype']} / {p['dt_s']} s (RK4) |",
        f"| landing-jax / JAX / jaxlib / NumPy / Python | {p['landing_jax_version']} / {p['jax_version']} / "
        f"{p['jaxlib_version']} / {p['numpy_version']} / {p['python_version']} |",
        f"| backend, devices | {p['backend']}, {p['device_count']} |",
        f"| random numbers | {p['jax_default_prng_impl']}, partitionable = {p['jax_threefry_partitionable']}, drawn in "
        f"{p['random_dtype']} |",
        f"| git | {p['git']['commit'] or 'n/a'} ({p['git']['modified_files']} tracked files modified) |",
        f"| samples: Fig. 8 / options / recorded runs | {report['samples']} / {report['option_samples']} / "
        f"{report['trajectory_samples']} |",
    ]
    for name, h in p["config_hashes"].items():
        lines.append(f"| config hash `{name}` | `{h}` |")
    for name, h in p["study_hashes"].items():
        lines.append(f"| study hash `{name}` | `{h}` |")
    t = report["timing"]
    lines.append("| timing | " + ", ".join(f"{k.removesuffix('_s').replace('_', ' ')} {v:.0f} s" for k, v in t.items())
                 + " |")
    lines += [
        "",
        "## Appendix: configurations",
        "",
        "Each run's full configuration, as TOML that `landing-jax simulate` / `sweep` accept:",
        "",
    ]
    lines += [f"- [{q}]({q})" for q in report["config_files"]]
    lines += ["", "Each scenario's full configuration is also recorded in `fig8/summary.json` and "
                  "`options/summary.json` (`configs`).", ""]
    return "\n".join(lines)


def render_html(markdown_text: str) -> str | None:
    """HTML of the report through ``markdown-it-py`` when it is importable (no new dependency), else None."""
    try:
        from markdown_it import MarkdownIt
    except ImportError:  # pragma: no cover
        return None
    body = MarkdownIt("commonmark", {"html": False}).enable("table").render(markdown_text)
    style = ("body{font-family:sans-serif;max-width:1200px;margin:2em auto;padding:0 1em;line-height:1.4}"
             "table{border-collapse:collapse;font-size:0.85em}td,th{border:1px solid #bbb;padding:4px;"
             "vertical-align:top}img{max-width:100%}code{background:#f3f3f3}")
    return (f"<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>landing-jax reproduction report</title>"
            f"<style>{style}</style></head><body>\n{body}</body></html>\n")


def reproduce(out_dir: str | Path, samples: int = 1000, seed: int = 0, progress: bool = True,
              overrides: Iterable[str] = (), trajectory_samples: int | None = None,
              option_samples: int | None = None, log: Callable[[str], None] | None = None,
              figure_format: str = "png", figure_dpi: float = 120) -> dict[str, Any]:
    """Run Section 5 and write ``out_dir/report.md``, ``report.json`` (and ``report.html``) with the figures.

    Args:
        out_dir: report directory; its subdirectories ``rpc``, ``rac``, ``rac_wind2``, ``fig8``, ``options`` and
            ``configs`` and its ``report.*`` files are replaced.
        samples: samples per scenario of the Fig. 8 study (1000: the paper's study).
        seed: master seed of every run.
        progress: progress bars and stage lines on stderr.
        overrides: ``section.key=value`` applied to every run (after the run's own settings).
        trajectory_samples: recorded runs behind each single-run claim (default ``min(64, samples)``).
        option_samples: samples per scenario of the option study (default ``samples``).
        figure_format, figure_dpi: the figures' file format (png, svg or pdf; the report links them) and the
            resolution of png figures.

    Returns:
        The report data (as written to ``report.json``).
    """
    from landing_jax.montecarlo.study import default_study_text, load_study
    from landing_jax.simulate import simulate

    if samples < 1:
        raise ReproduceError(f"--samples must be at least 1; got {samples}")
    n_traj = min(TRAJECTORY_SAMPLES, samples) if trajectory_samples is None else trajectory_samples
    n_opt = samples if option_samples is None else option_samples
    if n_traj < 1 or n_opt < 1:
        raise ReproduceError("trajectory_samples and option_samples must be at least 1")
    say = log if (log is not None and progress) else (lambda _msg: None)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ReproduceError(f"output directory '{out}' is a file")
    out.mkdir(parents=True, exist_ok=True)
    timing: dict[str, float] = {}
    t_all = time.perf_counter()
    extra = [*overrides, f"simulation.seed={seed}"]
    configs = {
        "rpc": cfg.load_config(None, [*RPC_OVERRIDES, *extra]),
        "rac": cfg.load_config(None, extra),
        "rac_wind2": cfg.load_config(None, [*WIND2_OVERRIDES, *extra]),
    }
    fig8_study = load_study(None, extra, samples=samples)
    for name, config in list(configs.items()) + [(s.name, s.config) for s in fig8_study.scenarios]:
        problems = cfg.stability_violations(config)
        if problems:
            raise ReproduceError(f"run '{name}': {problems[0]}")
    conf_dir = out / "configs"
    conf_dir.mkdir(exist_ok=True)
    config_files = []
    for name, config in configs.items():
        header = f"landing-jax reproduce: the '{name}' run (full configuration, seed {seed})"
        atomic_write_text(conf_dir / f"{name}.toml", cfg.to_toml(config, header=header))
        config_files.append(f"configs/{name}.toml")
    option_text = option_study_text(n_opt, fig8_study.chunk_size, seed)
    atomic_write_text(conf_dir / "fig8.toml", default_study_text())
    atomic_write_text(conf_dir / "options.toml", option_text)
    config_files += ["configs/fig8.toml", "configs/options.toml"]
    option_study = load_study(conf_dir / "options.toml", list(overrides))

    say(f"reproduce: [1/4] single runs (RPC 5.1, RAC 5.2 wind 1 and 2) into {out}")
    t0 = time.perf_counter()
    fmt, dpi = figure_format, figure_dpi
    single = {name: simulate(config, out / name, plots=True, figure_format=fmt, figure_dpi=dpi)
              for name, config in configs.items()}
    _prune_figures(out / "rac_wind2", (f"wind.{fmt}",),
                   "only the wind figure is kept for the report (Fig. 6 top right); "
                   "`landing-jax simulate configs/rac_wind2.toml` redraws all", fmt=fmt)
    timing["single_runs_s"] = time.perf_counter() - t0

    say(f"reproduce: [2/4] {n_traj} recorded RPC and RAC runs for the single-run claims")
    t0 = time.perf_counter()
    rpc = rpc_samples(configs["rpc"], n_traj)
    rac = rac_samples(configs["rac"], n_traj)
    timing["recorded_runs_s"] = time.perf_counter() - t0

    say(f"reproduce: [3/4] Fig. 8 study, {len(fig8_study.scenarios)} scenarios x {samples} samples")
    t0 = time.perf_counter()
    fig8_summary, fig8_table = _run_study(fig8_study, out / "fig8", progress, fmt, dpi)
    timing["fig8_study_s"] = time.perf_counter() - t0

    say(f"reproduce: [4/4] option study, {len(option_study.scenarios)} scenarios x {n_opt} samples")
    t0 = time.perf_counter()
    option_summary, _ = _run_study(option_study, out / "options", progress, fmt, dpi)
    variants = [f"scatter_{base}_{OPTION_SUFFIX[key]}.{fmt}" for base in OPTION_BASES for key, _, _ in PAPER_OPTIONS]
    _prune_figures(out / "options", (f"scatter_overview.{fmt}", *variants),
                   "the report keeps the statistics and the option variants' scatters; `landing-jax sweep "
                   "configs/options.toml` rewrites the per-sample table and every figure", drop_table=True, fmt=fmt)
    timing["option_study_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    claims = evaluate_claims(rpc, rac, single["rac"], fig8_summary, fig8_table, seed)
    effects, sentences = option_effects(option_summary)
    plot_claims(rpc, rac, out / f"claims.{fmt}", fmt, dpi)
    plot_option_effects(effects, out / f"option_effects.{fmt}", fmt, dpi)
    figures = sorted(str(q.relative_to(out)) for q in out.rglob(f"*.{fmt}") if not q.name.startswith("."))
    meta = run_metadata(configs["rac"])
    provenance = {k: meta[k] for k in ("landing_jax_version", "jax_version", "jaxlib_version", "numpy_version",
                                       "python_version", "backend", "device_count", "dtype", "dt_s",
                                       "jax_default_prng_impl", "jax_threefry_partitionable", "random_dtype",
                                       "jax_enable_x64")}
    provenance["git"] = _git_state()
    provenance["config_hashes"] = {name: cfg.config_hash(c) for name, c in configs.items()}
    provenance["config_hashes"].update({f"fig8/{s.name}": cfg.config_hash(s.config) for s in fig8_study.scenarios})
    provenance["study_hashes"] = {"fig8": fig8_summary["study_hash"], "options": option_summary["study_hash"]}
    out_name = str(out_dir)
    command = f"landing-jax reproduce --samples {samples} --seed {seed} --out {out_name}"
    if list(overrides):
        command += "  # with overrides: " + " ".join(overrides)
    timing["report_s"] = time.perf_counter() - t0
    timing["total_s"] = time.perf_counter() - t_all
    report = {
        "title": "landing-jax reproduction of Section 5",
        "command": command, "out_name": out_name, "samples": samples, "seed": seed,
        "trajectory_samples": n_traj, "option_samples": n_opt, "overrides": list(overrides),
        "provenance": provenance, "rules": RULES,
        "claims": claims, "option_effects": effects, "option_summary": sentences,
        "figures": figures, "figure_format": fmt, "config_files": config_files, "timing": timing,
        "fig8": {name: {k: s[k] for k in ("samples", "landed", "no_touchdown", "diverged", "mean_xy", "std_xy",
                                          "r50", "r95", "r_max", "within", "touchdown_time_median",
                                          "touchdown_speed_median", "hover_error_median", "descent_timeouts")}
                 for name, s in fig8_summary["scenarios"].items()},
        "fig8_timing": fig8_summary["timing"], "options_timing": option_summary["timing"],
    }
    report = _clean(report)
    text = render_markdown(report)
    atomic_write_text(out / "report.md", text)
    html = render_html(text)
    if html is not None:
        atomic_write_text(out / "report.html", html)
    report["html"] = html is not None
    atomic_write_json(out / "report.json", report)
    return report
