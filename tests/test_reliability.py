"""Reliability: contained divergence, reproducibility (same seed, dtypes, pinned PRNG settings), dry runs."""

from __future__ import annotations

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from typer.testing import CliRunner

import landing_jax
from landing_jax import config as cfg
from landing_jax.cli import app
from landing_jax.closed_loop import DIVERGED, DIVERGENCE_TILT_RAD, LANDED, build, rollout_outcome
from landing_jax.montecarlo.driver import run_sweep
from landing_jax.montecarlo.study import load_study

# float32 against float64 landing statistics of the study (conftest.TWO_HOVER_STUDY; r50, r95, r_max, mean x
# and y): the largest measured difference is 2.4e-7 m (r50; means <= 1.3e-7 m) against r95 of 0.05 and 0.17 m.
# The bound, 40 times that, leaves room for other CPUs and compilers.
DTYPE_TOLERANCE_M = 1e-5



@pytest.fixture(scope="module")
def float32_runs(study_path, tmp_path_factory):
    """The study run twice with the same seed (float32), into two directories."""
    root = tmp_path_factory.mktemp("runs")
    study = load_study(study_path)
    return [(root / name, run_sweep(study, root / name, progress=False, plots=False)) for name in ("a", "b")]


def test_divergent_sample_is_frozen_and_leaves_the_others_bit_identical():
    # One sample of a batch gets a destabilising attitude gain (k8 < 0: the attitude error grows); params
    # are batched per sample so only that one differs. It must stop as "diverged" with a finite, frozen
    # state below the divergence tilt, and every other sample must equal, bit for bit, the batch
    # without it.
    params, settings = build(cfg.load_config(None, ["simulation.duration_s=1.0"]))
    n, bad = 8, 3
    batched = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (n, *x.shape)), params)
    k8 = batched.rac.k8.at[bad].set(-200.0)
    mixed = batched._replace(rac=batched.rac._replace(k8=k8))
    fn = jax.jit(jax.vmap(lambda p, i: rollout_outcome(p, settings, jnp.uint32(7), i)))
    indices = jnp.arange(n, dtype=jnp.int32)
    ref = jax.device_get(fn(batched, indices))
    out = jax.device_get(fn(mixed, indices))
    assert list(ref.status) == [LANDED] * n
    assert int(out.status[bad]) == DIVERGED
    assert 0.0 < float(out.end_time[bad]) < 1.0  # stopped when it diverged, not at the time limit
    for leaf in jax.tree_util.tree_leaves(out.final):
        assert np.all(np.isfinite(np.asarray(leaf)[bad]))
    assert np.max(np.abs(out.final.quad.euler[bad, :2])) <= DIVERGENCE_TILT_RAD  # the last state before it
    assert np.all(np.isnan(out.touchdown.rel_position[bad]))
    others = np.arange(n) != bad
    for a, b in zip(jax.tree_util.tree_leaves(ref), jax.tree_util.tree_leaves(out)):
        a, b = np.asarray(a)[others], np.asarray(b)[others]
        assert a.tobytes() == b.tobytes()


def test_same_seed_gives_identical_files(float32_runs):
    (a, summary_a), (b, summary_b) = float32_runs
    assert (a / "landings.csv").read_bytes() == (b / "landings.csv").read_bytes()
    for name in ("w1_ss2", "w2_ss6"):
        files_a = sorted((a / "landings" / f"scenario={name}").glob("*.parquet"))
        assert len(files_a) == 2
        for f in files_a:
            assert f.read_bytes() == (b / "landings" / f"scenario={name}" / f.name).read_bytes()
    assert summary_a["scenarios"] == summary_b["scenarios"]


def test_results_record_config_seed_dtype_step_options_versions_and_prng(float32_runs):
    (a, _), _ = float32_runs
    summary = json.loads((a / "summary.json").read_text())
    assert summary["seed"] == 0 and summary["dtype"] == "float32" and summary["dt_s"] == 0.02
    assert summary["options"]["turbulence_coupling"] == "drag"
    for key in ("landing_jax_version", "jax_version", "jaxlib_version", "numpy_version", "python_version"):
        assert summary[key]
    assert summary["jax_default_prng_impl"] == "threefry2x32" and summary["jax_threefry_partitionable"] is True
    assert summary["random_dtype"] == "float32"
    assert summary["configs"]["w2_ss6"]["wind"] == {**cfg.default_config()["wind"], "condition": 2, "steady": 1.0,
                                                    "sigma": 15.0}
    assert summary["scenarios"]["w2_ss6"]["wind_condition"] == 2
    assert summary["scenarios"]["w1_ss2"]["stability_violations"] == []
    # The settings are pinned at import, whatever JAX's defaults.
    for name, value in landing_jax.PRNG_SETTINGS.items():
        assert getattr(jax.config, name) == value


def test_float32_and_float64_landing_statistics_agree(study_path, float32_runs, tmp_path):
    (_, f32), _ = float32_runs
    f64 = run_sweep(load_study(study_path, ['simulation.dtype="float64"']), tmp_path / "f64", progress=False,
                    plots=False)
    assert f64["dtype"] == "float64"
    for name in ("w1_ss2", "w2_ss6"):
        a, b = f32["scenarios"][name], f64["scenarios"][name]
        assert a["landed"] == b["landed"] == 32
        diffs = [abs(a[k] - b[k]) for k in ("r50", "r95", "r_max")]
        diffs += [abs(x - y) for x, y in zip(a["mean_xy"], b["mean_xy"])]
        assert max(diffs) < DTYPE_TOLERANCE_M, (name, diffs)
        assert a["r95"] > 100 * DTYPE_TOLERANCE_M


def test_dry_run_prints_the_plan_and_writes_nothing(study_path, float32_runs, tmp_path):
    events = []

    def listener(name, *args, **kwargs):
        if "backend_compile" in name or "to_mlir" in name:
            events.append(name)

    jax.monitoring.register_event_duration_secs_listener(listener)
    try:
        fresh = CliRunner().invoke(app, ["sweep", str(study_path), "--dry-run", "--out", str(tmp_path / "new")])
        (done, _), _ = float32_runs
        before = sorted(p.name for p in done.rglob("*"))
        again = CliRunner().invoke(app, ["sweep", str(study_path), "--dry-run", "--resume", "--out", str(done)])
    finally:
        jax.monitoring.unregister_event_duration_listener(listener)
    assert fresh.exit_code == 0, fresh.output
    text = fresh.output
    assert "plan: 2 scenario(s) x 32 samples = 64 samples, seed 0, float32, dt 0.02 s" in text
    assert "w1_ss2" in text and "w2_ss6" in text and "sea state 6" in text
    assert "steady wind 1 N, turbulence σ = 15 m/s, rad/s (condition 2)" in text
    assert "chunks: 4 of 16 samples (batches padded to 32); 0 already saved, 4 to run; 1 executable(s) to compile" \
        in text
    assert "estimate (from a fixed cost per sample and step, not a measurement)" in text and "peak memory" in text
    assert not (tmp_path / "new").exists()
    assert again.exit_code == 0, again.output
    assert "4 already saved, 0 to run; 0 executable(s) to compile" in again.output
    assert sorted(p.name for p in done.rglob("*")) == before
    assert not events


def test_resume_reruns_damaged_chunks_and_ignores_stale_temporaries(study_path, float32_runs, tmp_path):
    # What a hard kill or a bad disk can leave: a killed writer's temporary (half a chunk) and a truncated
    # chunk file. Neither is read as a result; --resume removes the first and reruns the second.
    import shutil

    from landing_jax.montecarlo.driver import SweepError, _exclusive

    (done, _), _ = float32_runs
    out = tmp_path / "damaged"
    shutil.copytree(done, out)
    for name in ("landings.csv", "summary.json"):
        (out / name).unlink()
    chunk = out / "landings" / "scenario=w2_ss6" / "chunk_000001.parquet"
    stale = chunk.with_name(".chunk_000001.parquet.tmp99999")
    stale.write_bytes(chunk.read_bytes()[:300])
    truncated = chunk.read_bytes()[: len(chunk.read_bytes()) // 2]
    chunk.write_bytes(truncated)
    study = load_study(study_path)
    with _exclusive(out), pytest.raises(SweepError, match="another sweep is writing to"):
        run_sweep(study, out, resume=True, progress=False, plots=False)
    summary = run_sweep(study, out, resume=True, progress=False, plots=False)
    assert summary["timing"]["chunks_run"] == 1 and summary["timing"]["chunks_resumed"] == 3
    assert not stale.exists() and chunk.read_bytes() != truncated
    assert (out / "landings.csv").read_bytes() == (done / "landings.csv").read_bytes()
