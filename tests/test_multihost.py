"""Multi-host sweeps: two jax.distributed processes on this machine share the chunks of one study, and the
assembled results equal a single-process run byte for byte."""

import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # subprocess runs: CI's second step (-m slow), not the default run

ROOT = Path(__file__).resolve().parents[1]

STUDY = """
[simulation]
duration_s = 1.0
[sweep]
samples = 12
chunk_size = 4
[[scenarios]]
name = "w1_ss2"
overrides = { "wind.sigma" = 8.0 }
[[scenarios]]
name = "w1_ss6"
overrides = { "vessel.sea_state" = 6 }
"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _sweep(args, env=None):
    return subprocess.Popen([sys.executable, "-m", "landing_jax.cli", "sweep", *args, "--no-progress", "--no-plots"],
                            cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def test_two_processes_share_a_sweep(tmp_path):
    study = tmp_path / "study.toml"
    study.write_text(STUDY)
    shared, single = tmp_path / "shared", tmp_path / "single"
    base = {k: v for k, v in os.environ.items() if not k.startswith("JAX_")}
    base.update(JAX_COORDINATOR_ADDRESS=f"127.0.0.1:{_free_port()}", JAX_NUM_PROCESSES="2", JAX_PLATFORMS="cpu")
    procs = [_sweep([str(study), "--distributed", "--out", str(shared)], {**base, "JAX_PROCESS_ID": str(rank)})
             for rank in (0, 1)]
    outputs = [p.communicate(timeout=300)[0] for p in procs]
    assert all(p.returncode == 0 for p in procs), outputs
    chunks = sorted(p.relative_to(shared) for p in (shared / "landings").rglob("*.parquet"))
    assert len(chunks) == 6  # 2 scenarios x 3 chunks, split between the two processes
    env1 = {k: v for k, v in os.environ.items() if not k.startswith("JAX_")}
    assemble = _sweep([str(study), "--resume", "--out", str(shared)], env1)
    out = assemble.communicate(timeout=300)[0]
    assert assemble.returncode == 0 and "for 0 executable(s)" in out, out  # nothing left to run
    alone = _sweep([str(study), "--out", str(single)], env1)
    alone.communicate(timeout=300)
    assert (shared / "landings.csv").read_bytes() == (single / "landings.csv").read_bytes()
