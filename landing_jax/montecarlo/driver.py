"""The sweep driver: chunked, resumable, crash-safe Monte-Carlo runs of a study.

Layout of an output directory::

    sweep.json            the study's fingerprint (refuses a mismatched --resume)
    chunks/<scenario>/chunk_<k>.npz   per-sample outcomes, one file per finished chunk (atomic)
    landings.csv          one row per sample of every scenario
    summary.json          per-scenario statistics and provenance
    *.png                 scatter plots, histograms, WDAE comparison

A chunk is written only when complete (temporary file, fsync, rename), so stopping a sweep loses at
most the chunk in flight; ``resume=True`` skips the chunks already on disk.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import resource
import signal
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from landing_jax import __version__
from landing_jax import config as cfg
from landing_jax.analysis.statistics import scenario_statistics
from landing_jax.montecarlo import engine
from landing_jax.montecarlo.study import Study
from landing_jax.provenance import atomic_write, atomic_write_json, atomic_write_text, run_metadata

MANIFEST = "sweep.json"
STRING_COLUMNS = ("scenario", "status")


class SweepError(RuntimeError):
    """A sweep that cannot start or continue (one-line message)."""


def _chunk_path(out: Path, scenario: str, k: int) -> Path:
    return out / "chunks" / scenario / f"chunk_{k:06d}.npz"


def _save_chunk(path: Path, columns: dict[str, np.ndarray]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays = {k: (v.astype(str) if v.dtype == object else v) for k, v in columns.items()}
    atomic_write(path, lambda handle: np.savez(handle, **arrays))


def _load_chunk(path: Path) -> dict[str, np.ndarray]:
    with np.load(path) as npz:
        return {k: npz[k] for k in npz.files}


def _check_manifest(out: Path, study: Study, resume: bool) -> dict[str, Any]:
    fingerprint = study.fingerprint()
    manifest = {"landing_jax_version": __version__, "study_hash": cfg.config_hash(fingerprint),
                "study": fingerprint}
    path = out / MANIFEST
    if path.exists():
        if not resume:
            raise SweepError(f"output directory '{out}' holds a sweep already; pass --resume to continue it "
                             "or choose another --out")
        try:
            old = json.loads(path.read_text())
        except (OSError, ValueError) as err:
            raise SweepError(f"cannot resume: '{path}' is unreadable ({err})") from None
        if old.get("landing_jax_version") != __version__:
            raise SweepError(f"cannot resume: the sweep in '{out}' was made by landing-jax "
                             f"{old.get('landing_jax_version')}, this is {__version__}")
        if old.get("study_hash") != manifest["study_hash"]:
            diff = _first_difference(old.get("study", {}), fingerprint)
            raise SweepError(f"cannot resume: the config differs from the sweep in '{out}' ({diff})")
    else:
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_json(path, manifest)
    return manifest


def _first_difference(old: Any, new: Any, prefix: str = "") -> str:
    if isinstance(old, dict) and isinstance(new, dict):
        for key in sorted(set(old) | set(new)):
            if key not in old or key not in new:
                return f"'{prefix}{key}' only in one of them"
            if old[key] != new[key]:
                return _first_difference(old[key], new[key], f"{prefix}{key}.")
        return "no difference found"
    return f"'{prefix.rstrip('.')}': {old!r} there, {new!r} now"


@contextlib.contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """Turn SIGTERM into KeyboardInterrupt so a terminated sweep stops between chunks cleanly."""

    def handler(signum, frame):
        raise KeyboardInterrupt

    try:
        previous = signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not in the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _progress(total: int, initial: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="sample", desc="sweep", file=sys.stderr,
                disable=not enabled, dynamic_ncols=True, smoothing=0.1)


def plan(study: Study) -> list[dict[str, Any]]:
    """The chunks of a study: scenario, chunk number, first and last sample index."""
    chunks = []
    for scenario in study.scenarios:
        for k in range(math.ceil(study.samples / study.chunk_size)):
            lo = k * study.chunk_size
            chunks.append({"scenario": scenario.name, "chunk": k, "first": lo,
                           "stop": min(study.samples, lo + study.chunk_size)})
    return chunks


def run_sweep(study: Study, out_dir: str | Path, resume: bool = False, progress: bool = True,
              plots: bool = True) -> dict[str, Any]:
    """Run (or continue) every chunk of ``study`` into ``out_dir`` and write the results.

    Returns the summary written to ``summary.json``. Raises ``SweepError`` for a directory that holds
    another sweep or a mismatched resume, and ``KeyboardInterrupt`` (after saving every finished
    chunk) when stopped.
    """
    out = Path(out_dir)
    _check_manifest(out, study, resume)
    t_start = time.perf_counter()
    models = engine.group_models(study.scenarios)
    chunks = plan(study)
    todo = [c for c in chunks if not _chunk_path(out, c["scenario"], c["chunk"]).exists()]
    done_samples = sum(c["stop"] - c["first"] for c in chunks if c not in todo)
    batch = engine.padded_size(min(study.chunk_size, study.samples))  # one shape for every chunk
    compile_s = 0.0
    compiled: dict[Any, Any] = {}
    run_s = 0.0
    total = sum(c["stop"] - c["first"] for c in chunks)
    with _sigterm_as_interrupt(), _progress(total, done_samples, progress) as bar:
        for chunk in todo:
            params, settings = models[chunk["scenario"]]
            indices = np.arange(chunk["first"], chunk["stop"], dtype=np.int32)
            if settings not in compiled:
                compiled[settings], seconds = engine.executable(params, settings, batch)
                compile_s += seconds
            t0 = time.perf_counter()
            outcome = engine.run_batch(params, settings, study.seed, indices, size=batch)
            run_s += time.perf_counter() - t0
            scenario = next(s for s in study.scenarios if s.name == chunk["scenario"])
            columns = engine.outcome_columns(outcome, chunk["scenario"], indices,
                                             scenario.config["controller"]["rpc"]["position_setpoint_m"])
            _save_chunk(_chunk_path(out, chunk["scenario"], chunk["chunk"]), columns)
            bar.update(len(indices))
    table = {s.name: _concat([_load_chunk(_chunk_path(out, c["scenario"], c["chunk"]))
                              for c in chunks if c["scenario"] == s.name]) for s in study.scenarios}
    summary = _summary(study, table)
    summary["timing"] = {"compile_s": compile_s, "run_s": run_s, "wall_s": time.perf_counter() - t_start,
                         "executables": len(compiled), "chunks_run": len(todo),
                         "chunks_resumed": len(chunks) - len(todo)}
    summary["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    write_landings_csv(out / "landings.csv", table)
    atomic_write_json(out / "summary.json", summary)
    if plots:
        from landing_jax.plotting.montecarlo import plot_sweep

        summary["figures"] = [p.name for p in plot_sweep(read_landings_csv(out / "landings.csv"), summary, out)]
        atomic_write_json(out / "summary.json", summary)
    return summary


def _concat(parts: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def _summary(study: Study, table: dict[str, dict[str, np.ndarray]]) -> dict[str, Any]:
    summary: dict[str, Any] = run_metadata(study.base)
    summary["samples_per_scenario"] = study.samples
    summary["chunk_size"] = study.chunk_size
    summary["study_hash"] = cfg.config_hash(study.fingerprint())
    summary["common_random_numbers"] = True
    summary["scenarios"] = {}
    for scenario in study.scenarios:
        entry = scenario.describe()
        entry.update(scenario_statistics(table[scenario.name]))
        entry["config_hash"] = cfg.config_hash(scenario.config)
        summary["scenarios"][scenario.name] = entry
    summary["configs"] = {s.name: s.config for s in study.scenarios}
    return summary


def _format(value: Any) -> str:
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    return str(value)


def write_landings_csv(path: Path, table: dict[str, dict[str, np.ndarray]]) -> None:
    """Write ``landings.csv`` (columns ``engine.COLUMNS``; floats round-trip exactly) atomically."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(engine.COLUMNS)
    for columns in table.values():
        n = len(columns["sample"])
        for i in range(n):
            writer.writerow([_format(columns[c][i]) for c in engine.COLUMNS])
    atomic_write_text(path, buffer.getvalue())


def read_landings_csv(path: str | Path) -> dict[str, np.ndarray]:
    """Read ``landings.csv`` back into typed columns."""
    with open(path, newline="") as handle:
        rows = list(csv.DictReader(handle))
    if not rows:
        raise SweepError(f"'{path}' holds no samples")
    missing = [c for c in ("scenario", "sample", "status", "x", "y", "radius") if c not in rows[0]]
    if missing:
        raise SweepError(f"'{path}' is not a landings table (missing column '{missing[0]}')")
    out: dict[str, np.ndarray] = {}
    for col in rows[0]:
        values = [r[col] for r in rows]
        if col in STRING_COLUMNS:
            out[col] = np.array(values, dtype=object)
        elif col == "sample":
            out[col] = np.array(values, dtype=np.int64)
        elif col == "descent_by_timeout":
            out[col] = np.array([v == "true" for v in values])
        else:
            out[col] = np.array(values, dtype=float)
    return out
