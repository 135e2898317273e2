"""Sweeps on a local Ray cluster (issue 16): the results equal a local sweep's, also when a worker dies
mid-sweep; an unreachable address and a missing extra are one-line errors (exit 2). Skipped where the
``[ray]`` extra is not installed."""

from __future__ import annotations

import numpy as np
import pytest
from typer.testing import CliRunner

pytest.importorskip("ray")

from landing_jax.cli import app  # noqa: E402
from landing_jax.montecarlo import driver  # noqa: E402
from landing_jax.montecarlo.study import load_study  # noqa: E402

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning", "ignore::ResourceWarning",
                                        "ignore::pytest.PytestUnraisableExceptionWarning")



def test_ray_sweep_with_a_killed_worker_equals_the_local_sweep(study_path, tmp_path, monkeypatch):
    study = load_study(study_path)
    local = driver.run_sweep(study, tmp_path / "local", progress=False, plots=False)
    flag = tmp_path / "died"
    monkeypatch.setenv("LANDING_JAX_RAY_DIE_ONCE", str(flag))  # inherited by the local cluster's workers
    remote = driver.run_sweep(study, tmp_path / "ray", progress=False, plots=False, ray=True)
    assert flag.exists()  # one worker did die after computing its chunk; Ray ran that chunk again
    assert remote["ray"]["address"] == "local" and remote["timing"]["chunks_run"] == 4
    for s in study.scenarios:
        a = driver._concat(list(driver.iter_scenario(tmp_path / "local", study, s.name)))
        b = driver._concat(list(driver.iter_scenario(tmp_path / "ray", study, s.name)))
        for k in a:
            assert np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == "f"), k
    assert (tmp_path / "ray" / "landings.csv").read_bytes() == (tmp_path / "local" / "landings.csv").read_bytes()
    assert remote["scenarios"] == local["scenarios"]


def test_unreachable_ray_address_is_a_one_line_error(study_path, tmp_path):
    result = CliRunner().invoke(app, ["sweep", str(study_path), "--ray", "127.0.0.1:1", "--out", str(tmp_path / "x"),
                                      "--no-plots", "--no-progress"])
    assert result.exit_code == 2, result.output
    assert result.output.startswith("error: --ray: cannot reach a Ray cluster at '127.0.0.1:1'")
    assert len(result.output.strip().splitlines()) == 1


def test_ray_envelope_equals_the_local_envelope(tmp_path):
    """``envelope --ray local`` runs the cells' chunks as Ray tasks and writes the same envelope.csv, byte for
    byte, as the local envelope (two 1-s hover cells of 16 samples, one chunk each)."""
    base = tmp_path / "base.toml"
    base.write_text("[simulation]\nduration_s = 1.0\n\n[sweep]\nsamples = 16\nchunk_size = 16\n")
    args = ["envelope", str(base), "--axis", "vessel.sea_state=2,6", "--no-plots", "--no-progress"]
    runner = CliRunner()
    local = runner.invoke(app, [*args, "--out", str(tmp_path / "local")])
    assert local.exit_code == 0, local.output
    remote = runner.invoke(app, [*args, "--out", str(tmp_path / "ray"), "--ray", "local"])
    assert remote.exit_code == 0, remote.output
    csv_local = (tmp_path / "local" / "envelope.csv").read_bytes()
    assert (tmp_path / "ray" / "envelope.csv").read_bytes() == csv_local
    assert len(csv_local.decode().strip().splitlines()) == 3  # header + 2 cells


def test_unreachable_ray_address_for_an_envelope_is_a_one_line_error(tmp_path):
    result = CliRunner().invoke(app, ["envelope", "--axis", "vessel.sea_state=2,6", "--samples", "8", "--level", "0.5",
                                      "--ray", "127.0.0.1:1", "--out", str(tmp_path / "x"), "--no-plots",
                                      "--no-progress"])
    assert result.exit_code == 2, result.output
    assert result.output.startswith("error: --ray: cannot reach a Ray cluster at '127.0.0.1:1'")
    assert len(result.output.strip().splitlines()) == 1
    assert not (tmp_path / "x").exists()  # nothing written before the cluster is reached
