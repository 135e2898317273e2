"""``landing-jax envelope``: the probability of a safe landing over a grid of conditions.

Each grid cell is one scenario of a study (``study.Study``) whose overrides are the cell's axis values,
so the envelope runs on the sweep's machinery (``driver.run_sweep``): chunked, resumable, killable,
common random numbers across cells (sample i of every cell uses the same random numbers), and one
compiled executable for the whole grid, because an axis must be an array parameter. That is decided
from the data, not from a list: a key is accepted only if every one of its values gives the engine the
same static ``Settings`` and the same parameter shapes as the base configuration (``_static_signature``).
Outputs (besides the sweep's ``landings.csv``, ``summary.json`` and ``chunks/``): ``envelope.csv`` (one
row per cell), ``envelope.json`` (provenance, axes, rows) and the figures of ``plotting.envelope``.
"""

from __future__ import annotations

import copy
import csv
import dataclasses
import io
import itertools
import math
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from landing_jax import config as cfg
from landing_jax.analysis.criteria import FAIL_REASONS
from landing_jax.montecarlo.study import Study, load_study
from landing_jax.provenance import atomic_write_json, atomic_write_text

DEFAULT_MAX_SAMPLES = 2_000_000
STUDY_LEVEL = ("simulation.seed",)  # keys a scenario may not change (and sweep.*)
_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"


@dataclasses.dataclass(frozen=True)
class Axis:
    """One axis of the grid: a dotted config key and its values (ints for an integer key)."""

    key: str
    values: tuple


def _number(key: str, text: str) -> float:
    text = text.strip()
    if not re.fullmatch(_NUMBER, text):
        raise cfg.ConfigError(f"axis '{key}': value '{text}' is not a number")
    value = float(text)
    if not math.isfinite(value):
        raise cfg.ConfigError(f"axis '{key}': value '{text}' is not finite")
    return value


def parse_values(key: str, text: str) -> list[float]:
    """``a..b`` (integers a to b), ``start:stop:step`` (inclusive of stop when on the grid) or ``a,b,c``."""
    text = text.strip()
    if not text:
        raise cfg.ConfigError(f"axis '{key}' has no values")
    if ".." in text:
        lo_text, _, hi_text = text.partition("..")
        lo, hi = _number(key, lo_text), _number(key, hi_text)
        if lo != int(lo) or hi != int(hi):
            raise cfg.ConfigError(f"axis '{key}': range '{text}' must have integer ends (a..b)")
        if hi < lo:
            raise cfg.ConfigError(f"axis '{key}': range '{text}' is empty")
        return [float(v) for v in range(int(lo), int(hi) + 1)]
    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise cfg.ConfigError(f"axis '{key}': '{text}' must be start:stop:step")
        start, stop, step = (_number(key, p) for p in parts)
        if step <= 0:
            raise cfg.ConfigError(f"axis '{key}': step of '{text}' must be positive")
        if stop < start:
            raise cfg.ConfigError(f"axis '{key}': range '{text}' is empty")
        n = int(math.floor((stop - start) / step + 1e-9)) + 1
        return [float(round(start + k * step, 12)) for k in range(n)]
    values = [_number(key, v) for v in text.split(",")]
    if len(set(values)) != len(values):
        raise cfg.ConfigError(f"axis '{key}': '{text}' repeats a value")
    return values


def parse_axis(text: str) -> Axis:
    """``KEY=VALUES`` -> ``Axis``; a key that is not a numeric scalar of the schema is refused."""
    if "=" not in text:
        raise cfg.ConfigError(f"axis '{text}' must look like section.key=VALUES")
    key, _, raw = (part.strip() for part in text.partition("="))
    if key not in cfg.DEFAULT_KEYS:
        raise cfg.ConfigError(f"unknown axis key '{key}'{cfg._suggest(key)}")
    if key.startswith("sweep.") or key in STUDY_LEVEL:
        raise cfg.ConfigError(f"axis '{key}' applies to the whole study; it cannot vary across cells")
    reference = cfg._flatten(cfg.default_config())[key]
    if isinstance(reference, bool) or not isinstance(reference, (int, float)):
        kind = "a boolean" if isinstance(reference, bool) else f"a {cfg._type_name(reference)}"
        raise cfg.ConfigError(f"axis '{key}' is {kind}, not a numeric key")
    values = parse_values(key, raw)
    if isinstance(reference, int):
        if any(v != int(v) for v in values):
            raise cfg.ConfigError(f"axis '{key}' takes integers; got '{raw}'")
        return Axis(key, tuple(int(v) for v in values))
    return Axis(key, tuple(float(v) for v in values))


def _static_signature(config: cfg.Config) -> tuple:
    """What decides the compiled program: the engine's static settings (mode and horizon aside, as the
    engine groups them) and the shapes and dtypes of every parameter leaf. Traced only, nothing compiles."""
    import jax

    from landing_jax.closed_loop import build
    from landing_jax.montecarlo import engine

    box: dict[str, Any] = {}

    def trace():
        params, box["settings"] = build(config)
        return params

    shapes = jax.eval_shape(trace)
    leaves, treedef = jax.tree_util.tree_flatten(shapes)
    settings = dataclasses.replace(engine.group_key(box["settings"]), record_every=1)
    return settings, treedef, tuple((x.shape, str(x.dtype)) for x in leaves)


def check_array_parameters(base: cfg.Config, axes: Sequence[Axis]) -> None:
    """Refuse an axis whose values change the compiled program (``ConfigError`` naming the key and field).

    Each value is applied to ``base`` alone and validated; its static signature must equal the base's.
    """
    reference = _static_signature(base)
    for axis in axes:
        for value in axis.values:
            try:
                config = cfg.merge(base, cfg.nest(axis.key.split("."), value))
                cfg.apply_wind_condition(config, {axis.key})
                cfg.validate(config)
            except cfg.ConfigError as err:
                raise cfg.ConfigError(f"axis '{axis.key}' = {value}: {err}") from None
            signature = _static_signature(config)
            if signature != reference:
                if signature[0] != reference[0]:
                    diff = [f.name for f in dataclasses.fields(signature[0])
                            if getattr(signature[0], f.name) != getattr(reference[0], f.name)]
                    what = f"static setting '{diff[0]}'" if diff else "static settings"
                else:
                    what = "parameter shapes"
                raise cfg.ConfigError(f"axis '{axis.key}' is not an array parameter: {axis.key} = {value} changes "
                                      f"the {what} and would need another compiled program")


def _format_value(value: Any) -> str:
    return str(value) if isinstance(value, int) else repr(float(value))


def cell_name(axes: Sequence[Axis], values: Sequence[Any]) -> str:
    """A scenario name of letters, digits and ``_ . -`` naming the cell's axis values."""
    return "__".join(f"{a.key}_{_format_value(v)}" for a, v in zip(axes, values)).replace("+", "")


def cells(axes: Sequence[Axis]) -> list[tuple]:
    """Every combination of axis values, the last axis varying fastest."""
    return list(itertools.product(*(a.values for a in axes)))


def build_study(path: str | Path | None, overrides: Sequence[str], axes: Sequence[Axis], samples: int | None,
                chunk_size: int | None, max_samples: int = DEFAULT_MAX_SAMPLES) -> Study:
    """The envelope's study: the config (default: the built-in one) as base, one scenario per cell.

    Raises ``ConfigError`` for a bad config, an axis that is not an array parameter, a study file with
    its own scenarios, two axes on one key or more cells x samples than ``max_samples``.
    """
    if not axes:
        raise cfg.ConfigError("envelope needs at least one --axis KEY=VALUES")
    keys = [a.key for a in axes]
    dup = next((k for k in keys if keys.count(k) > 1), None)
    if dup:
        raise cfg.ConfigError(f"axis '{dup}' is given twice")
    raw = {} if path is None else cfg.read_toml(path)
    if "scenarios" in raw:
        raise cfg.ConfigError(f"envelope takes a config, not a study: '{path}' has [[scenarios]]")
    extra = list(overrides)
    if samples is not None:
        extra.append(f"sweep.samples={samples}")
    if chunk_size is not None:
        extra.append(f"sweep.chunk_size={chunk_size}")
    base = cfg.load_config(path, extra)
    n_samples = base["sweep"]["samples"]
    grid = cells(axes)
    if len(grid) * n_samples > max_samples:
        raise cfg.ConfigError(f"envelope of {len(grid)} cells x {n_samples} samples = {len(grid) * n_samples} "
                              f"samples is above --max-samples {max_samples}")
    check_array_parameters(base, axes)
    given = copy.deepcopy(raw)
    given["scenarios"] = [{"name": cell_name(axes, values),
                           "overrides": {a.key: v for a, v in zip(axes, values)}} for values in grid]
    return load_study(path, extra, raw=given)


def envelope_rows(axes: Sequence[Axis], summary: dict[str, Any]) -> list[dict[str, Any]]:
    """One row per cell (``ENVELOPE_COLUMNS``) from a sweep summary of the envelope's study."""
    rows = []
    for values in cells(axes):
        s = summary["scenarios"][cell_name(axes, values)]
        lo, hi = s["p_safe"]["ci95"]
        row = {a.key: v for a, v in zip(axes, values)}
        row.update(samples=s["samples"], landed=s["landed"], safe=s["safe"], p_safe=s["p_safe"]["fraction"],
                   p_safe_lo=lo, p_safe_hi=hi, r50=s["r50"], r95=s["r95"], descent_timeouts=s["descent_timeouts"])
        row.update({f"n_{r}": s["fail_reasons"][r] for r in FAIL_REASONS if r != "none"})
        rows.append(row)
    return rows


def envelope_columns(axes: Sequence[Axis]) -> list[str]:
    return [a.key for a in axes] + ["samples", "landed", "safe", "p_safe", "p_safe_lo", "p_safe_hi", "r50", "r95",
                                    "descent_timeouts"] + [f"n_{r}" for r in FAIL_REASONS if r != "none"]


def write_envelope_csv(path: Path, axes: Sequence[Axis], rows: list[dict[str, Any]]) -> None:
    """``envelope.csv`` (floats written with repr: they round-trip exactly; undefined values empty)."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    columns = envelope_columns(axes)
    writer.writerow(columns)
    for row in rows:
        writer.writerow(["" if row[c] is None else (repr(row[c]) if isinstance(row[c], float) else row[c])
                         for c in columns])
    atomic_write_text(path, buffer.getvalue())


def read_envelope_csv(path: str | Path) -> tuple[list[str], list[dict[str, float]]]:
    """``(columns, rows)`` of an ``envelope.csv``, every value a float (NaN where empty)."""
    with open(path, newline="") as handle:
        reader = csv.DictReader(handle)
        rows = [{k: (float(v) if v != "" else math.nan) for k, v in r.items()} for r in reader]
        return list(reader.fieldnames or []), rows


def run_envelope(study: Study, axes: Sequence[Axis], out_dir: str | Path, level: float = 0.95,
                 resume: bool = False, progress: bool = True, plots: bool = True, ray: bool = False,
                 ray_address: str | None = None) -> dict[str, Any]:
    """Run the envelope's study with ``driver.run_sweep`` and write ``envelope.csv``, ``envelope.json``
    and the figures; returns the ``envelope.json`` content.

    ``ray``: run the cells' chunks as Ray tasks on the cluster at ``ray_address`` (None: a local one),
    written here exactly as a local envelope's (``driver.run_sweep``)."""
    from landing_jax.montecarlo.driver import run_sweep

    out = Path(out_dir)
    label = f"envelope, {len(study.scenarios)} cells" if progress else False
    summary = run_sweep(study, out, resume=resume, progress=label, plots=False, ray=ray, ray_address=ray_address)
    rows = envelope_rows(axes, summary)
    write_envelope_csv(out / "envelope.csv", axes, rows)
    meta = {k: v for k, v in summary.items() if k not in ("scenarios", "configs")}
    result = {**meta, "axes": [{"key": a.key, "values": list(a.values)} for a in axes], "level": level,
              "cells": len(rows), "samples_per_cell": study.samples, "base_config": study.base,
              "landing_criteria": study.base["landing_criteria"], "rows": rows}
    if plots:
        from landing_jax.plotting.envelope import plot_envelope

        result["figures"] = [p.name for p in plot_envelope(rows, [a.key for a in axes], level, out)]
    atomic_write_json(out / "envelope.json", result)
    return result


def describe_plan(study: Study, axes: Sequence[Axis], out_dir: str | Path, resume: bool) -> dict[str, Any]:
    """The dry-run plan: axes, cells and the sweep's own plan and estimates (nothing runs or compiles)."""
    from landing_jax.montecarlo.driver import dry_run

    plan = dry_run(study, out_dir, resume=resume)
    return {"axes": [{"key": a.key, "values": list(a.values)} for a in axes], "cells": len(study.scenarios),
            "sweep": plan}


def values_array(rows: list[dict[str, Any]], key: str) -> np.ndarray:
    return np.array([np.nan if r[key] is None else r[key] for r in rows], dtype=float)
