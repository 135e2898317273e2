"""A real ``landing-jax sweep`` subprocess stopped mid-sweep (SIGKILL, SIGTERM, SIGINT) keeps every
finished chunk, leaves no file that could be read as a complete chunk, and ``--resume`` then produces
exactly the files of an uninterrupted run."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import ROOT, cli_subprocess_env, stop_at_first_chunk

from landing_jax.montecarlo import engine

pytestmark = pytest.mark.slow  # subprocess runs: CI's second step (-m slow), not the default run


# 2 scenarios x 6 chunks of 64 samples; a 1 ms step gives each chunk ~0.2 s of work on 2 cores, so a
# signal sent when the first chunk file appears lands in the middle of the sweep.
STUDY = """
[simulation]
duration_s = 1.0
dt_s = 0.001

[sweep]
samples = 384
chunk_size = 64

[[scenarios]]
name = "ss2"
overrides = { "vessel.sea_state" = 2 }

[[scenarios]]
name = "ss6_w2"
overrides = { "vessel.sea_state" = 6, "wind.condition" = 2 }
"""
N_CHUNKS = 12


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    """The study file, a subprocess environment and the files of an uninterrupted run."""
    root = tmp_path_factory.mktemp("kill")
    study = root / "study.toml"
    study.write_text(STUDY)
    env = cli_subprocess_env(root / "jax_cache")  # one compile: later subprocesses load it from the cache
    reference = root / "reference"
    done = _sweep(study, reference, env)
    assert done.returncode == 0, done.stderr
    return study, env, reference


def _command(study: Path, out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "landing_jax.cli", "sweep", str(study), "--out", str(out), "--no-progress",
            "--no-plots", *extra]


def _sweep(study: Path, out: Path, env: dict, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run(_command(study, out, *extra), cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=300)


def _check_no_partial_files(out: Path) -> int:
    """Every chunk file reads back whole; anything else under landings/ is a temporary; returns the count."""
    import pyarrow.parquet as pq

    chunks = sorted((out / "landings").glob("*/chunk_*.parquet"))
    for path in chunks:
        table = pq.read_table(path)
        assert set(table.column_names) | {"scenario"} == set(engine.COLUMNS)
        assert table.num_rows == 64
    others = [p for p in (out / "landings").rglob("*") if p.is_file() and p not in chunks]
    assert all(p.name.startswith(".") and ".tmp" in p.name for p in others), others
    assert not (out / "landings.csv").exists() and not (out / "summary.json").exists()
    return len(chunks)


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM, signal.SIGINT], ids=["kill", "term", "int"])
def test_stopped_sweep_resumes_to_the_uninterrupted_result(setup, tmp_path, sig):
    study, env, reference = setup
    out = tmp_path / "cut"
    code, stderr = stop_at_first_chunk(_command(study, out), out, env, sig)
    if sig == signal.SIGKILL:
        assert code == -signal.SIGKILL
    else:
        assert code == 130, stderr
        last = [line for line in stderr.splitlines() if line.strip()][-1]
        assert last.startswith("interrupted: ") and f"of {N_CHUNKS} chunks saved in {out}; rerun with --resume" in last
        assert "Traceback" not in stderr
    saved = _check_no_partial_files(out)
    assert 1 <= saved < N_CHUNKS

    again = _sweep(study, out, env)  # without --resume: refused, nothing touched
    assert again.returncode == 2 and "holds a sweep already" in again.stderr

    resumed = _sweep(study, out, env, "--resume")
    assert resumed.returncode == 0, resumed.stderr
    assert (out / "landings.csv").read_bytes() == (reference / "landings.csv").read_bytes()
    for path in sorted((reference / "landings").rglob("chunk_*.parquet")):
        assert (out / path.relative_to(reference)).read_bytes() == path.read_bytes()
    summary, ref_summary = (json.loads((d / "summary.json").read_text()) for d in (out, reference))
    assert summary["scenarios"] == ref_summary["scenarios"]
    assert summary["timing"]["chunks_resumed"] == saved and summary["timing"]["chunks_run"] == N_CHUNKS - saved
    assert not [p for p in out.rglob("*") if ".tmp" in p.name]
