"""The sweep driver: chunked, resumable, crash-safe Monte-Carlo runs of a study.

Layout of an output directory::

    sweep.json            the study's fingerprint (refuses a mismatched --resume)
    landings/scenario=<name>/chunk_<k>.parquet   per-sample outcomes, one Parquet file per finished chunk
                          (atomic), a Hive-partitioned dataset: ``pandas.read_parquet(DIR/"landings")``,
                          ``polars.read_parquet(DIR/"landings/*/*.parquet", hive_partitioning=True)``,
                          DuckDB ``read_parquet('DIR/landings/*/*.parquet', hive_partitioning = true)``
    landings.csv          one row per sample of every scenario, for sweeps of at most ``CSV_MAX_ROWS``
                          rows (or with ``csv=True``)
    summary.json          per-scenario statistics and provenance
    *.png                 scatter plots, histograms, WDAE comparison

A chunk is written only when complete (temporary file, fsync, rename), so stopping a sweep loses at
most the chunk in flight; ``resume=True`` skips the chunks already on disk (after checking that each one
reads back whole; a damaged one is run again) and removes temporary files a hard kill left behind.
A lock on ``.lock`` keeps two sweeps from writing to one directory at the same time.

Memory does not grow with the number of samples: a finished chunk is written and dropped; the summary
reads the dataset back one scenario and a few columns at a time (``scenario_summary``); the plan is
computed, not listed (``ChunkPlan``).
"""

from __future__ import annotations

import contextlib
import csv
import fcntl
import io
import json
import math
import os
import resource
import signal
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from landing_jax import __version__, validity
from landing_jax import config as cfg
from landing_jax.analysis.criteria import LandingCriteria
from landing_jax.analysis.statistics import scenario_statistics
from landing_jax.montecarlo import engine
from landing_jax.montecarlo.errors import SweepError as SweepError  # re-exported: the callers read it here
from landing_jax.montecarlo.study import Study
from landing_jax.provenance import atomic_write, atomic_write_json, atomic_write_text, run_metadata

MANIFEST = "sweep.json"
STRING_COLUMNS = ("scenario", "status", "fail_reason")


class SweepIncomplete(SweepError):
    """This process finished its share of a multi-process sweep; others' chunks are still missing."""


def _process_share() -> tuple[int, int]:
    """(number of processes, this process's index): (1, 0) unless ``jax.distributed`` is initialised."""
    import jax

    return jax.process_count(), jax.process_index()


# ------------------------------------------------------------------------------------------------------
# The landings dataset: one Parquet file per chunk (the scenario is the partition, not a column of the file).

DATASET = "landings"
CSV_MAX_ROWS = 100_000  # landings.csv is written for sweeps up to this many rows (all scenarios) or on csv=True
EXACT_STATS_MAX = 250_000  # up to this many samples per scenario the summary reads its columns whole


def _scenario_dir(out: Path, scenario: str) -> Path:
    return out / DATASET / f"scenario={scenario}"


def _chunk_path(out: Path, scenario: str, k: int) -> Path:
    return _scenario_dir(out, scenario) / f"chunk_{k:06d}.parquet"


def _save_chunk(path: Path, columns: dict[str, np.ndarray]) -> None:
    """Write one chunk's columns (all but ``scenario``, which is the partition) as a Parquet file, atomically."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    path.parent.mkdir(parents=True, exist_ok=True)
    table = pa.table({k: (v.astype(str) if v.dtype == object else v) for k, v in columns.items() if k != "scenario"})
    # dictionary encoding only where it pays (the status strings): 2.3x faster to write than pyarrow's default
    # of a dictionary per column, and smaller (measured on a 250-row chunk: 4.8 vs 11 ms, 17 vs 23 kB)
    atomic_write(path, lambda handle: pq.write_table(table, handle, compression="zstd", use_dictionary=["status"]))


class _ChunkWriter:
    """Writes chunk files on one background thread while the next chunk computes (the engine and pyarrow
    release the GIL; the fsync of each atomic write waits on the disk, not the CPU). At most ``depth`` chunks
    wait, so memory stays a few chunks. Leaving the block (normally, on a stop or an error) first finishes
    every write already handed over, so a finished chunk is never lost; a failed write is raised there."""

    def __init__(self, depth: int = 2):
        from concurrent.futures import ThreadPoolExecutor

        self.pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="chunk-writer")
        self.pending: list = []
        self.depth = depth
        self.wait_s = 0.0

    def submit(self, path: Path, columns: dict[str, np.ndarray]) -> None:
        t0 = time.perf_counter()
        while len(self.pending) >= self.depth:
            self.pending.pop(0).result()
        self.wait_s += time.perf_counter() - t0
        self.pending.append(self.pool.submit(_save_chunk, path, columns))

    def __enter__(self) -> _ChunkWriter:
        return self

    def __exit__(self, *exc) -> None:
        t0 = time.perf_counter()
        try:
            for future in self.pending:
                future.result()
        finally:
            self.pending.clear()
            self.pool.shutdown(wait=True)
            self.wait_s += time.perf_counter() - t0


def _load_chunk(path: Path, columns: list[str] | None = None) -> dict[str, np.ndarray]:
    """A chunk file's columns (all, or ``columns``), with ``scenario`` from its partition directory."""
    import pyarrow.parquet as pq

    # ParquetFile.read on one thread: a chunk file is small, and both pyarrow's thread pool and read_table's
    # dataset layer cost more than the read itself (one pass of three columns over the 245 files of a
    # 1e6-sample scenario: 0.73 s read_table threaded, 0.35 s on one thread, 0.12 s ParquetFile.read). The
    # string columns come back dictionary-encoded and are decoded through their few distinct values (0.66 ->
    # 0.22 s for a pass that decodes two of them, against converting every row to a Python object).
    handle = pq.ParquetFile(path, read_dictionary=[c for c in STRING_COLUMNS if c != "scenario"])
    table = handle.read(columns=None if columns is None else [c for c in columns if c != "scenario"],
                        use_threads=False)
    out = {}
    for name in ([*engine.COLUMNS] if columns is None else columns):
        if name == "scenario":
            out[name] = np.full(table.num_rows, path.parent.name.split("=", 1)[1])
        elif name in table.column_names:
            col = table.column(name)
            out[name] = _strings(col) if name in STRING_COLUMNS else col.to_numpy(zero_copy_only=False)
    for name in table.column_names:  # columns this version does not list (kept, not dropped)
        out.setdefault(name, table.column(name).to_numpy(zero_copy_only=False))
    return out


def _strings(column) -> np.ndarray:
    """A string column (pyarrow, plain or dictionary-encoded) as a NumPy unicode array."""
    import pyarrow as pa

    column = column.combine_chunks() if isinstance(column, pa.ChunkedArray) else column
    if pa.types.is_dictionary(column.type) and column.null_count == 0:
        return np.asarray(column.dictionary.to_pylist(), dtype=str)[column.indices.to_numpy()]
    return column.to_numpy(zero_copy_only=False).astype(str)


def _saved_chunk(path: Path, chunk: dict[str, Any]) -> dict[str, np.ndarray] | None:
    """The columns of a finished chunk file, or None when it is missing or does not read back whole."""
    if not path.exists():
        return None
    try:
        columns = _load_chunk(path)
    except Exception:  # any damage (truncated file, bad footer, bad page) means: run the chunk again
        return None
    expected = np.arange(chunk["first"], chunk["stop"])
    if not set(engine.COLUMNS) <= set(columns) or not np.array_equal(columns["sample"], expected):
        return None
    return columns


def _remove_stale_temporaries(out: Path) -> None:
    """Delete the temporary files (``.NAME.tmpPID``) of a writer that was killed before its rename."""
    for stale in list(out.glob(".*.tmp*")) + list((out / DATASET).glob("*/.*.tmp*")):
        with contextlib.suppress(OSError):
            stale.unlink()


def scenario_chunks(out: Path, study: Study, scenario: str) -> list[Path]:
    """The chunk files of one scenario, in sample order."""
    return [_chunk_path(out, scenario, k) for k in range(ChunkPlan(study).per_scenario)]


def iter_scenario(out: Path, study: Study, scenario: str, columns: list[str] | None = None):
    """The chunks of a scenario one at a time, as column dicts (only ``columns``, when given)."""
    for path in scenario_chunks(out, study, scenario):
        yield _load_chunk(path, columns)


STATS_COLUMNS = ["status", "x", "y", "touchdown_time", "touchdown_speed", "descent_time", "hover_error",
                 "descent_by_timeout", "safe", "fail_reason"]


def scenario_summary(out: Path, study: Study, scenario: str) -> dict[str, Any]:
    """``scenario_statistics`` of one scenario, read from the dataset.

    Up to ``EXACT_STATS_MAX`` samples the columns it needs are read whole and the statistics are those of
    the in-memory table, to the bit. Above it, the chunks are read one at a time: counts and the landed
    points' sums (mean and covariance from a two-pass, centred sum) accumulate per chunk, and each
    percentile or median holds one column of the landed samples at a time (the radius, then the touchdown
    time, ...), so peak memory is one scenario's radius column (8 bytes per landed sample) plus a chunk.
    """
    if study.samples <= EXACT_STATS_MAX:
        return scenario_statistics(_concat(list(iter_scenario(out, study, scenario, STATS_COLUMNS))))
    return _streamed_statistics(lambda cols: iter_scenario(out, study, scenario, cols), capacity=study.samples)


def _streamed_statistics(chunks, capacity: int | None = None) -> dict[str, Any]:
    """The statistics of ``scenario_statistics`` from ``chunks(columns)``, an iterable of column dicts.

    One pass for the counts, the landed points' mean and covariance (each chunk's centred sums merged with
    Chan et al.'s pairwise update) and the landed radii (filled into one array of ``capacity`` rows, the
    scenario's sample count, for the percentiles); then one pass per median, one column at a time.
    """
    from landing_jax.analysis.criteria import FAIL_REASONS, OPTIONAL_REASONS
    from landing_jax.analysis.statistics import RADII_M, _num, safety_statistics_of_counts, wilson_interval

    n = k = no_td = div = timeouts = descents = n_safe = 0
    reasons = dict.fromkeys((*FAIL_REASONS, *OPTIONAL_REASONS), 0)
    mx = my = cxx = cxy = cyy = 0.0
    radius: np.ndarray | None = None
    for c in chunks(["status", "x", "y", "radius", "descent_by_timeout", "descent_time", "safe", "fail_reason"]):
        st = c["status"]
        n_safe += int(np.asarray(c["safe"], bool).sum())
        fail = c["fail_reason"]  # unicode (read back) or object (in memory): == works on both
        for r in reasons:
            reasons[r] += int((fail == r).sum())
        landed = st == "landed"
        if radius is None:
            radius = np.empty(capacity if capacity is not None else 1024, c["radius"].dtype)
        descents += int(np.isfinite(np.asarray(c["descent_time"], float)).sum())
        no_td, div = no_td + int((st == "no_touchdown").sum()), div + int((st == "diverged").sum())
        timeouts += int(np.asarray(c["descent_by_timeout"], bool).sum())
        n += len(st)
        m = int(landed.sum())
        if m:
            x, y = np.asarray(c["x"][landed], float), np.asarray(c["y"][landed], float)
            bx, by = float(x.mean()), float(y.mean())
            dx, dy = x - bx, y - by
            total = k + m
            ex, ey = bx - mx, by - my
            cxx += float(dx @ dx) + ex * ex * k * m / total
            cxy += float(dx @ dy) + ex * ey * k * m / total
            cyy += float(dy @ dy) + ey * ey * k * m / total
            mx, my = mx + ex * m / total, my + ey * m / total
            if k + m > len(radius):  # no capacity given: grow
                radius = np.concatenate([radius, np.empty(max(len(radius), m), radius.dtype)])
            radius[k:k + m] = c["radius"][landed]
            k = total
    stats: dict[str, Any] = {"samples": n, "landed": k, "no_touchdown": no_td, "diverged": div}

    def gathered(name, count, select, by):
        """One column's rows selected by ``select`` of column ``by``, filled chunk by chunk into one
        preallocated array (each pass reads only those two columns)."""
        out, at = None, 0
        for c in chunks([by, name]):
            part = c[name][select(c)]
            if out is None:
                out = np.empty(count, part.dtype)
            out[at:at + len(part)] = part
            at += len(part)
        return out if out is not None else np.zeros(0)

    def landed_column(name):
        return gathered(name, k, lambda c: c["status"] == "landed", "status")

    radius = radius[:k] if radius is not None else np.zeros(0)
    if k:
        stats["mean_xy"] = [mx, my]
        if k > 1:
            cov = [[cxx / (k - 1), cxy / (k - 1)], [cxy / (k - 1), cyy / (k - 1)]]
            stats["std_xy"], stats["cov_xy"] = [math.sqrt(cov[0][0]), math.sqrt(cov[1][1])], cov
        else:
            stats["std_xy"], stats["cov_xy"] = [None, None], None
        stats["r_max"] = float(radius.max())
        within = {r: int((radius <= r).sum()) for r in RADII_M}
        r50, r95 = np.percentile(radius, [50, 95], overwrite_input=True)  # partitions in place, no copy
        stats["r50"], stats["r95"] = float(r50), float(r95)
        del radius
        stats["touchdown_time_median"] = _num(np.median(landed_column("touchdown_time"), overwrite_input=True))
        stats["touchdown_speed_median"] = _num(np.median(landed_column("touchdown_speed"), overwrite_input=True))
    else:
        within = {r: 0 for r in RADII_M}
        for key in ("mean_xy", "std_xy", "cov_xy", "r50", "r95", "r_max", "touchdown_time_median",
                    "touchdown_speed_median"):
            stats[key] = None
    stats["within"] = {}
    for r in RADII_M:
        lo, hi = wilson_interval(within[r], n)
        stats["within"][f"{r:g}"] = {"fraction": within[r] / n if n else None, "ci95": [lo, hi]}
    hover = gathered("hover_error", descents, lambda c: np.isfinite(np.asarray(c["descent_time"], float)),
                     "descent_time")
    stats["hover_error_median"] = _num(np.median(hover, overwrite_input=True)) if hover.size else None
    stats["descent_timeouts"] = timeouts
    stats.update(safety_statistics_of_counts(n, n_safe, reasons))
    return stats


@contextlib.contextmanager
def _exclusive(out: Path) -> Iterator[None]:
    """Hold an exclusive lock on ``out/.lock`` (released by the OS even on a hard kill)."""
    import jax

    name = ".lock" if jax.process_count() == 1 else f".lock.{jax.process_index()}"  # multi-host: one per process
    with open(out / name, "a") as handle:
        try:
            fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise SweepError(f"another sweep is writing to '{out}' right now") from None
        try:
            yield
        finally:
            fcntl.flock(handle.fileno(), fcntl.LOCK_UN)


def _check_manifest(out: Path, study: Study, resume: bool, write: bool = True) -> dict[str, Any]:
    """Refuse a directory that holds another sweep (or, with ``resume``, a different one); with ``write``
    create the directory and its manifest when there is none."""
    fingerprint = study.fingerprint()
    manifest = {"landing_jax_version": __version__, "study_hash": cfg.config_hash(fingerprint),
                "study": fingerprint}
    path = out / MANIFEST
    if out.exists() and not out.is_dir():
        raise SweepError(f"output directory '{out}' is a file")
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
    elif write:
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_json(path, manifest)
    return manifest


MANIFEST_WAIT_S = 300.0


def _await_manifest(out: Path, study: Study, rank: int) -> None:
    """Process ``rank`` > 0 of a multi-host sweep: wait for process 0's manifest, then require it to match.

    (Every process checking and writing on its own raced: whichever came second saw the first one's
    manifest and refused the directory as "holds a sweep already".)
    """
    deadline = time.monotonic() + MANIFEST_WAIT_S
    while not (out / MANIFEST).exists():
        if time.monotonic() > deadline:
            raise SweepError(f"process {rank}: process 0 wrote no manifest in '{out}' within "
                             f"{MANIFEST_WAIT_S:.0f} s")
        time.sleep(0.2)
    _check_manifest(out, study, resume=True, write=False)


def _first_difference(old: Any, new: Any, prefix: str = "") -> str:
    if isinstance(old, dict) and isinstance(new, dict):
        for key in sorted(set(old) | set(new)):
            if key not in old or key not in new:
                return f"'{prefix}{key}' only in one of them"
            if old[key] != new[key]:
                return _first_difference(old[key], new[key], f"{prefix}{key}.")
        return "no difference found"
    return f"'{prefix.rstrip('.')}': {old!r} there, {new!r} now"


class _StopRequest:
    """SIGINT and SIGTERM as a stop request: a flag that the sweep checks between chunks, and a
    ``KeyboardInterrupt`` raised at once.

    The exception alone is not enough: a signal that arrives while Python runs a garbage-collection
    callback (JAX registers one) or a ``__del__`` raises inside it, and Python prints "Exception
    ignored" and goes on, so the sweep would run to the end and exit 0. The flag survives that, and
    ``check`` raises ``KeyboardInterrupt`` at the next chunk boundary.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.signum: int | None = None
        self._previous: dict[int, Any] = {}

    def _handler(self, signum, frame):
        self.signum = signum
        raise KeyboardInterrupt

    def check(self) -> None:
        """Raise ``KeyboardInterrupt`` if a stop was requested (and its exception swallowed)."""
        if self.signum is not None:
            raise KeyboardInterrupt

    def __enter__(self) -> _StopRequest:
        try:
            for sig in self.SIGNALS:
                self._previous[sig] = signal.signal(sig, self._handler)
        except ValueError:  # not in the main thread: leave the signals alone
            self._restore()
        return self

    def __exit__(self, *exc) -> None:
        self._restore()

    def _restore(self) -> None:
        for sig, previous in self._previous.items():
            if previous is not None:  # None: a handler installed outside Python, which cannot be put back
                signal.signal(sig, previous)
        self._previous.clear()


def _progress(total: int, initial: int, enabled: bool | str):
    """The progress bar over every sample of the study; ``enabled``: False (none), True (labelled
    "sweep") or the label (``envelope`` passes its own)."""
    from tqdm import tqdm

    label = enabled if isinstance(enabled, str) else "sweep"
    return tqdm(total=total, initial=initial, unit="sample", desc=label, file=sys.stderr,
                disable=not enabled, dynamic_ncols=True, smoothing=0.1)


class ChunkPlan:
    """The chunks of a study, computed on demand (never listed): chunk ``j`` is chunk ``j % per_scenario``
    of scenario ``j // per_scenario``. A sequence of ``{"scenario", "chunk", "first", "stop"}`` dicts."""

    def __init__(self, study: Study):
        self.names = [s.name for s in study.scenarios]
        self.samples, self.size = study.samples, study.chunk_size
        self.per_scenario = math.ceil(study.samples / study.chunk_size)

    def __len__(self) -> int:
        return self.per_scenario * len(self.names)

    def chunk(self, scenario: str, k: int) -> dict[str, Any]:
        lo = k * self.size
        return {"scenario": scenario, "chunk": k, "first": lo, "stop": min(self.samples, lo + self.size)}

    def __getitem__(self, j: int) -> dict[str, Any]:
        if not 0 <= j < len(self):
            raise IndexError(j)
        return self.chunk(self.names[j // self.per_scenario], j % self.per_scenario)

    def __iter__(self):
        for name in self.names:
            for k in range(self.per_scenario):
                yield self.chunk(name, k)


def plan(study: Study) -> ChunkPlan:
    """The chunks of a study: scenario, chunk number, first and last sample index (``ChunkPlan``)."""
    return ChunkPlan(study)


def _saved_names(out: Path, scenario: str) -> set[str]:
    """Names of the chunk files present for a scenario (one directory listing; contents not read)."""
    try:
        with os.scandir(_scenario_dir(out, scenario)) as entries:
            return {e.name for e in entries if e.name.startswith("chunk_") and e.name.endswith(".parquet")}
    except OSError:
        return set()


# Cost model of ``dry_run``, measured on the reference 2-core x86 CPU (JAX 0.10, float32, batches of 256):
# seconds per sample and RK4 step of each engine path (the mission path calibrated on the default Fig. 8
# sweep: ~10 million sample-steps in 125 s), seconds to compile one executable, the largest peak resident
# memory seen for a process that compiled and ran it, and the float64/float32 cost ratio (1.2 measured).
# The machine's load changes these by a factor of 2 either way. A sample stops at touchdown, so the run
# time is an upper bound (every sample runs to its scenario's time limit).
COST_PER_SAMPLE_STEP_S = {"rac": 6e-6, "rpc": 4e-6, "mission": 12e-6}
COMPILE_S = {"rac": 12.0, "rpc": 12.0, "mission": 26.0}
PEAK_RSS_MB = {"rac": 830.0, "rpc": 830.0, "mission": 1250.0}
FLOAT64_COST = 1.25
SAMPLE_BYTES = validity.SAMPLE_BYTES  # device memory per sample of a batch (the step check's figure)
ROW_BYTES = 8 * 64  # one sample's row of a chunk (columns in memory, Parquet encoding) or of the CSV text
STATS_BYTES_PER_SAMPLE = 1  # + the dtype's size: the summary's largest hold, one radius column and a mask
STEP_BLOCK = 100  # steps per block of the engine's early-stopping loop (``rollout_batch``)


def dry_run(study: Study, out_dir: str | Path, resume: bool = False) -> dict[str, Any]:
    """The plan of ``run_sweep(study, out_dir, resume)`` without running, writing or compiling anything.

    Raises ``SweepError`` where the sweep itself would refuse to start. Returns scenarios (start, sea
    state, wind, WDAE, time limit, chunks), the sample and chunk counts, the padded batch size, the
    executables to compile and estimates of compile time, run time (an upper bound) and peak memory.
    """
    out = Path(out_dir)
    _check_manifest(out, study, resume, write=False)
    settings = engine.group_settings(study.scenarios)
    chunks = plan(study)
    resuming = (out / MANIFEST).exists()
    batch = engine.padded_size(min(study.chunk_size, study.samples))
    scenarios, run_s, to_compile, n_todo_all = [], 0.0, set(), 0
    for s in study.scenarios:
        own = engine.static_settings(s.config)
        steps = -(-own.n_steps // STEP_BLOCK) * STEP_BLOCK
        # saved chunks are counted from one directory listing (the sweep itself reads each back before use)
        names = _saved_names(out, s.name) if resuming else set()
        n_saved = sum(1 for k in range(chunks.per_scenario) if f"chunk_{k:06d}.parquet" in names) if names else 0
        n_todo = chunks.per_scenario - n_saved
        n_todo_all += n_todo
        if n_todo:
            to_compile.add(settings[s.name])
        mode = settings[s.name].mode
        run_s += n_todo * batch * steps * COST_PER_SAMPLE_STEP_S[mode] * (FLOAT64_COST if own.dtype == "float64" else 1)
        entry = {"name": s.name, **s.describe(), "engine": mode, "steps": own.n_steps,
                 "chunks": chunks.per_scenario, "chunks_to_run": n_todo}
        scenarios.append(entry)
    modes = [g.mode for g in to_compile] or [settings[s.name].mode for s in study.scenarios]
    rows = study.samples * len(study.scenarios)
    # streaming: one batch on the device, one chunk's columns, and the summary's one radius column
    peak = max(PEAK_RSS_MB[m] for m in modes) + batch * SAMPLE_BYTES / 2**20 \
        + min(study.chunk_size, study.samples) * ROW_BYTES / 2**20 \
        + study.samples * (STATS_BYTES_PER_SAMPLE + max(np.dtype(d).itemsize for d in
                                                        {g.dtype for g in settings.values()})) / 2**20
    return {
        "out": str(out), "resume": resuming, "scenarios": scenarios, "samples_per_scenario": study.samples,
        "samples": rows, "chunk_size": study.chunk_size, "batch": batch,
        "chunks": len(chunks), "chunks_to_run": n_todo_all, "chunks_saved": len(chunks) - n_todo_all,
        "landings_csv": rows <= CSV_MAX_ROWS,
        "executables": len(to_compile), "seed": study.seed,
        "dtypes": sorted({g.dtype for g in settings.values()}), "dt_s": sorted({g.dt for g in settings.values()}),
        "estimate": {"compile_s": sum(COMPILE_S[g.mode] for g in to_compile), "run_s_max": run_s,
                     "peak_memory_mb": peak},
    }


def run_sweep(study: Study, out_dir: str | Path, resume: bool = False, progress: bool | str = True,
              plots: bool = True, csv: bool | None = None, ray: bool = False,
              ray_address: str | None = None, figure_format: str = "png", figure_dpi: float = 120) -> dict[str, Any]:
    """Run (or continue) every chunk of ``study`` into ``out_dir`` and write the results.

    ``progress``: show a progress bar (a string: the bar's label, default "sweep").
    ``csv``: write ``landings.csv`` (default: when the sweep has at most ``CSV_MAX_ROWS`` rows).
    ``ray``: run the chunks as tasks on a Ray cluster at ``ray_address`` (None: a local one), written here.
    ``figure_format``, ``figure_dpi``: the figures' file format (png, svg, pdf) and png resolution.
    Returns the summary written to ``summary.json``. Raises ``SweepError`` for a directory that holds
    another sweep or a mismatched resume, and ``KeyboardInterrupt`` (after saving every finished
    chunk) when stopped.
    """
    out = Path(out_dir)
    processes, rank = _process_share()
    if ray:  # before anything is written: a cluster that cannot be reached leaves no directory behind
        _check_manifest(out, study, resume, write=False)
        from landing_jax.montecarlo.ray_sweep import RayChunks

        executor = RayChunks(study, ray_address)
    try:
        if processes > 1 and rank > 0 and not resume:
            _await_manifest(out, study, rank)  # process 0 checks the directory and writes the manifest
        else:
            _check_manifest(out, study, resume)
        if not ray:
            with _exclusive(out):
                return _run_locked(study, out, progress, plots, csv, figures=(figure_format, figure_dpi))
        with _exclusive(out):
            summary = _run_locked(study, out, progress, plots, csv, executor, figures=(figure_format, figure_dpi))
    finally:
        if ray:
            executor.close()
    summary["ray"] = {"address": ray_address or "local", "in_flight": executor.in_flight}
    atomic_write_json(out / "summary.json", summary)
    return summary


def _chunks_on_disk(out: Path, chunks: ChunkPlan) -> tuple[set[tuple[str, int]], list[str]]:
    """The chunks already saved whole (each read back once and dropped) and the names of damaged files."""
    saved, damaged = set(), []
    for name in chunks.names:
        present = _saved_names(out, name)
        if not present:
            continue
        for k in range(chunks.per_scenario):
            path = _chunk_path(out, name, k)
            if path.name not in present:
                continue
            if _saved_chunk(path, chunks.chunk(name, k)) is not None:
                saved.add((name, k))
            else:
                damaged.append(str(path.relative_to(out)))
    return saved, damaged


def _run_chunks(study: Study, out: Path, todo: list[dict[str, Any]], done_samples: int, progress: bool | str,
                executor=None) -> dict[str, Any]:
    """Run the chunks ``todo`` and write each as it finishes; returns the compile, run and write seconds.

    ``executor(todo)``, an iterator of ``(chunk, columns)`` in any order (``ray_sweep.RayChunks``), replaces
    the local engine calls; its results are written here exactly as local ones."""
    if executor is not None:
        return _run_remote(study, out, todo, done_samples, progress, executor)
    t_models = time.perf_counter()
    models = engine.group_models(study.scenarios, study.samples)
    batch = engine.padded_size(min(study.chunk_size, study.samples))  # one shape for every chunk
    compiled: dict[Any, Any] = {}
    timing = {"compile_s": 0.0, "run_s": 0.0, "columns_s": 0.0, "write_s": 0.0,
              "models_s": time.perf_counter() - t_models}
    total = study.samples * len(study.scenarios)
    writer = _ChunkWriter()
    loaded_before = engine.EXECUTABLE_COUNTS["loaded"]
    t_loop = time.perf_counter()
    with _StopRequest() as stop, _progress(total, done_samples, progress) as bar, writer:
        for chunk in todo:
            stop.check()
            indices = np.arange(chunk["first"], chunk["stop"], dtype=np.int32)
            params, settings = models[chunk["scenario"]]
            if settings not in compiled:
                compiled[settings], seconds = engine.executable(params, settings, batch)
                timing["compile_s"] += seconds
            t0 = time.perf_counter()
            outcome = engine.run_batch(params, settings, study.seed, indices, size=batch)
            t1 = time.perf_counter()
            timing["run_s"] += t1 - t0
            scenario = next(s for s in study.scenarios if s.name == chunk["scenario"])
            columns = engine.outcome_columns(outcome, chunk["scenario"], indices,
                                             scenario.config["controller"]["rpc"]["position_setpoint_m"],
                                             LandingCriteria.from_config(scenario.config))
            timing["columns_s"] += time.perf_counter() - t1
            writer.submit(_chunk_path(out, chunk["scenario"], chunk["chunk"]), columns)
            del columns
            bar.update(len(indices))
        stop.check()
    timing["write_s"] = writer.wait_s  # the part of the writing that did not overlap the computation
    timing["loop_s"] = time.perf_counter() - t_loop  # compile + run + columns + write + the rest (dispatch, bar)
    timing["executables"] = len(compiled)
    timing["executables_loaded"] = engine.EXECUTABLE_COUNTS["loaded"] - loaded_before  # from the store, untraced
    return timing


def _run_remote(study: Study, out: Path, todo, done_samples: int, progress: bool | str, executor) -> dict[str, Any]:
    timing = {"compile_s": 0.0, "run_s": 0.0, "write_s": 0.0, "executables": 0}
    total = study.samples * len(study.scenarios)
    t_all = time.perf_counter()
    with _StopRequest() as stop, _progress(total, done_samples, progress) as bar:
        for chunk, columns in executor(todo):
            t0 = time.perf_counter()
            _save_chunk(_chunk_path(out, chunk["scenario"], chunk["chunk"]), columns)
            timing["write_s"] += time.perf_counter() - t0
            del columns
            bar.update(chunk["stop"] - chunk["first"])
            stop.check()
    timing["run_s"] = time.perf_counter() - t_all - timing["write_s"]  # remote compile + run + transfer
    return timing


def _run_locked(study: Study, out: Path, progress: bool | str, plots: bool, csv: bool | None = None,
                executor=None, figures: tuple[str, float] = ("png", 120)) -> dict[str, Any]:
    t_start = time.perf_counter()
    _remove_stale_temporaries(out)
    chunks = plan(study)
    t0 = time.perf_counter()
    saved, damaged = _chunks_on_disk(out, chunks)
    scan_s = time.perf_counter() - t0
    for name in damaged:
        print(f"damaged chunk {name}: running it again", file=sys.stderr)
    todo = [c for c in chunks if (c["scenario"], c["chunk"]) not in saved]
    processes, rank = _process_share()
    if processes > 1:  # multi-host (jax.distributed): each process runs every processes-th chunk of the plan
        per = chunks.per_scenario
        todo = [c for c in todo if (chunks.names.index(c["scenario"]) * per + c["chunk"]) % processes == rank]
    done_samples = sum(c["stop"] - c["first"] for c in chunks if (c["scenario"], c["chunk"]) in saved)
    timing = _run_chunks(study, out, todo, done_samples, progress, executor)
    missing = len(chunks) - len(_chunks_present(out, chunks))
    if missing:  # multi-host: the other processes' chunks are not all on disk yet
        raise SweepIncomplete(f"process {rank} of {processes} saved its chunks in '{out}'; {missing} "
                              "chunks of other processes are missing: rerun with --resume when all are done")
    t0 = time.perf_counter()
    summary = _summary(study, out)
    summary["timing"] = {**timing, "wall_s": 0.0, "chunks_run": len(todo),
                         "chunks_resumed": len(chunks) - len(todo), "chunks_damaged": damaged, "scan_s": scan_s}
    rows = study.samples * len(study.scenarios)
    write_csv = rows <= CSV_MAX_ROWS if csv is None else csv
    if write_csv:
        write_landings_csv_stream(out / "landings.csv",
                                  (c for s in study.scenarios for c in iter_scenario(out, study, s.name)))
    summary["landings"] = {"dataset": f"{DATASET}/", "csv": "landings.csv" if write_csv else None}
    summary["timing"]["summary_s"] = time.perf_counter() - t0
    summary["timing"]["wall_s"] = time.perf_counter() - t_start
    summary["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    atomic_write_json(out / "summary.json", summary)
    if plots:
        from landing_jax.plotting.montecarlo import plot_sweep

        summary["figures"] = [p.name for p in plot_sweep(plot_table(out, study), summary, out, *figures)]
        atomic_write_json(out / "summary.json", summary)
    return summary


def _chunks_present(out: Path, chunks: ChunkPlan) -> set[tuple[str, int]]:
    present = set()
    for name in chunks.names:
        names = _saved_names(out, name)
        present |= {(name, k) for k in range(chunks.per_scenario) if f"chunk_{k:06d}.parquet" in names}
    return present


PLOT_SAMPLES = 100_000  # the figures of a larger sweep show the first this many samples of each scenario


def plot_table(out: Path, study: Study) -> dict[str, np.ndarray]:
    """The table the figures are drawn from: every sample, or the first ``PLOT_SAMPLES`` per scenario."""
    parts = []
    for s in study.scenarios:
        n = 0
        for c in iter_scenario(out, study, s.name):
            parts.append(c)
            n += len(c["sample"])
            if n >= PLOT_SAMPLES:
                break
    return _concat(parts)


def _concat(parts: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """The parts' columns concatenated; a column some parts lack (touchdown contact's, in a study that mixes the
    crossing and contact) is NaN there (false for a flag column)."""
    keys = list(dict.fromkeys(k for p in parts for k in p))
    if all(len(p) == len(keys) for p in parts):
        return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    out = {}
    for k in keys:
        like = next(p[k] for p in parts if k in p)
        fill = (lambda n: np.zeros(n, bool)) if like.dtype == bool else (lambda n: np.full(n, np.nan))  # noqa: E731
        out[k] = np.concatenate([p[k] if k in p else fill(len(p["sample"])) for p in parts])
    return out


def _summary(study: Study, out: Path) -> dict[str, Any]:
    summary: dict[str, Any] = run_metadata(study.base)
    summary["samples_per_scenario"] = study.samples
    summary["chunk_size"] = study.chunk_size
    summary["study_hash"] = cfg.config_hash(study.fingerprint())
    summary["common_random_numbers"] = True
    summary["scenarios"] = {}
    for scenario in study.scenarios:
        entry = scenario.describe()
        entry.update(scenario_summary(out, study, scenario.name))
        entry["config_hash"] = cfg.config_hash(scenario.config)
        entry["stability_violations"] = (cfg.stability_violations(scenario.config)
                                         + validity.stability_problems(scenario.config))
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
    names = engine.table_columns(next(iter(table.values()), {}))
    writer.writerow(names)
    for columns in table.values():
        n = len(columns["sample"])
        for i in range(n):
            writer.writerow([_format(columns[c][i]) for c in names])
    atomic_write_text(path, buffer.getvalue())


def write_landings_csv_stream(path: Path, chunks) -> None:
    """``write_landings_csv`` from an iterable of chunk column dicts, one chunk in memory at a time (the
    same bytes as ``write_landings_csv`` of their concatenation), atomically."""
    def write(handle):
        text = io.TextIOWrapper(handle, encoding="utf-8", newline="")
        writer = csv.writer(text, lineterminator="\n")
        names = None
        for columns in chunks:
            if names is None:  # the header: the base columns, and the contact ones where the chunks have them
                names = engine.table_columns(columns)
                writer.writerow(names)
            cols = [columns[c] for c in names]
            for i in range(len(columns["sample"])):
                writer.writerow([_format(col[i]) for col in cols])
        if names is None:
            writer.writerow(engine.COLUMNS)
        text.flush()
        text.detach()

    atomic_write(path, write)


def read_landings(directory: str | Path) -> dict[str, np.ndarray]:
    """A sweep's landings table: from its Parquet dataset (``landings/``), else from ``landings.csv``."""
    directory = Path(directory)
    dataset = directory / DATASET
    if dataset.is_dir():
        files = sorted(dataset.glob("scenario=*/chunk_*.parquet"))
        if files:
            return _concat([_load_chunk(p) for p in files])
    return read_landings_csv(directory / "landings.csv")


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
        elif col in ("descent_by_timeout", "safe", "lift_off", "foot_off_pad", "tip_over", "secured"):
            out[col] = np.array([v == "true" for v in values])
        else:
            out[col] = np.array(values, dtype=float)
    return out
