"""Monte-Carlo engine and sweep driver: invariance, resume, touchdown interpolation, statistics, CLI."""

import json
import math
import signal
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from typer.testing import CliRunner

from landing_jax import config as cfg
from landing_jax.analysis.statistics import landing_statistics, wilson_interval
from landing_jax.cli import app
from landing_jax.closed_loop import build, crossing, rollout_outcome
from landing_jax.montecarlo import engine
from landing_jax.montecarlo.driver import SweepError, read_landings_csv, run_sweep
from landing_jax.montecarlo.study import load_study

SMALL_STUDY = """
[simulation]
duration_s = 1.0

[sweep]
samples = 10
chunk_size = 4

[[scenarios]]
name = "w1_ss2"
overrides = { "wind.sigma" = 8.0, "vessel.sea_state" = 2 }

[[scenarios]]
name = "w1_ss6_wdae"
overrides = { "wind.sigma" = 8.0, "vessel.sea_state" = 6, "options.disturbance_adaptation" = false }
"""


@pytest.fixture(scope="module")
def small_study(tmp_path_factory):
    path = tmp_path_factory.mktemp("study") / "small.toml"
    path.write_text(SMALL_STUDY)
    return path


@pytest.fixture(scope="module")
def hover_model():
    study = load_study(None, ["simulation.duration_s=1.0"])
    return engine.scenario_model(study.scenarios[2], mode="rac")  # w1_ss6, the hover-only engine path


def _columns(params, settings, indices, size=None):
    out = engine.run_batch(params, settings, 7, np.asarray(indices), size=size)
    return engine.outcome_columns(out, "s", np.asarray(indices), np.zeros(3))


def test_batch_and_chunk_size_invariance_bitwise(hover_model):
    params, settings = hover_model
    whole = _columns(params, settings, np.arange(30))  # padded to one batch of 32
    pieces = [_columns(params, settings, np.arange(lo, min(30, lo + 7))) for lo in range(0, 30, 7)]
    single = _columns(params, settings, np.array([23]))
    bigger = _columns(params, settings, np.arange(30), size=64)  # another batch shape, another executable
    for name in engine.COLUMNS:
        joined = np.concatenate([p[name] for p in pieces])
        assert np.array_equal(whole[name], joined, equal_nan=True) if whole[name].dtype != object \
            else list(whole[name]) == list(joined)
        if whole[name].dtype != object:
            assert np.array_equal(whole[name][23:24], single[name], equal_nan=True), name
            assert np.array_equal(whole[name], bigger[name], equal_nan=True), name
    assert len(set(np.round(whole["x"], 9))) == 30  # samples really differ


def test_fast_rollout_matches_differentiable_rollout(hover_model):
    from landing_jax.closed_loop import rollout

    params, settings = build(cfg.load_config(None, ["simulation.duration_s=1.0"]))
    fast = rollout_outcome(params, settings, jnp.uint32(3), jnp.int32(5))
    full, _ = rollout(params, settings, jnp.uint32(3), jnp.int32(5))
    np.testing.assert_allclose(np.asarray(fast.touchdown.rel_position), np.asarray(full.touchdown.rel_position),
                               rtol=0, atol=1e-6)
    assert int(fast.status) == int(full.status) == 1


def test_sample_zero_equals_simulate_run():
    from landing_jax.simulate import run_trajectory

    scenario = load_study(None, ["simulation.duration_s=1.0"]).scenarios[0]
    params, settings = engine.scenario_model(scenario, mode="rac")
    cols = _columns(params, settings, np.array([0]))
    p1, s1 = build(scenario.config)
    single, _ = run_trajectory(p1, s1, seed=7, index=0)
    np.testing.assert_allclose([cols["x"][0], cols["y"][0]], np.asarray(single.touchdown.rel_position[:2]),
                               atol=1e-6)


def test_crossing_interpolation_linear():
    crossed, frac = crossing(jnp.array(0.30), jnp.array(0.10), jnp.array(0.25))
    assert bool(crossed) and abs(float(frac) - 0.25) < 1e-6
    crossed, _ = crossing(jnp.array(0.30), jnp.array(0.26), jnp.array(0.25))
    assert not bool(crossed)
    crossed, _ = crossing(jnp.array(0.20), jnp.array(0.10), jnp.array(0.25))  # already below: no new crossing
    assert not bool(crossed)


def test_touchdown_time_converges_against_fine_step_reference():
    # The crossing found by interpolation inside 5 ms steps agrees with a 0.5 ms reference run to
    # well under one step (linear interpolation error ~ z'' dt^2 / 8 / |z'|).
    base = ['simulation.dtype="float64"', "simulation.duration_s=1.0", "wind.sigma=0.0"]
    times = {}
    for dt in (0.005, 0.0005):
        params, settings = build(cfg.load_config(None, [*base, f"simulation.dt_s={dt}"]))
        out = rollout_outcome(params, settings, jnp.uint32(0), jnp.int32(0))
        times[dt] = float(out.touchdown.time)
    assert abs(times[0.005] - times[0.0005]) < 2e-4, times
    assert 0.2 < times[0.0005] < 1.0


def test_statistics_against_numpy():
    rng = np.random.default_rng(0)
    n = 500
    x, y = rng.normal(0.05, 0.1, n), rng.normal(-0.02, 0.08, n)
    status = np.array(["landed"] * n, dtype=object)
    status[:10] = "no_touchdown"
    status[10:13] = "diverged"
    x[:13] = y[:13] = np.nan
    s = landing_statistics(status, x, y, rng.uniform(0.4, 0.6, n), rng.uniform(0.2, 0.4, n))
    ok = ~np.isnan(x)
    r = np.hypot(x[ok], y[ok])
    assert (s["samples"], s["landed"], s["no_touchdown"], s["diverged"]) == (500, 487, 10, 3)
    np.testing.assert_allclose(s["mean_xy"], [x[ok].mean(), y[ok].mean()])
    np.testing.assert_allclose(s["std_xy"], [x[ok].std(ddof=1), y[ok].std(ddof=1)])
    np.testing.assert_allclose(s["cov_xy"], np.cov(x[ok], y[ok]))
    np.testing.assert_allclose([s["r50"], s["r95"], s["r_max"]], [np.median(r), np.percentile(r, 95), r.max()])
    assert s["within"]["0.2"]["fraction"] == (r <= 0.2).sum() / 500  # non-landed count as outside
    lo, hi = s["within"]["0.2"]["ci95"]
    assert lo < s["within"]["0.2"]["fraction"] < hi


def test_wilson_interval_reference_values():
    # Reference values (Newcombe 1998, method 3): 81/263 -> 0.2553, 0.3662; 0/10 -> 0, 0.2775.
    np.testing.assert_allclose(wilson_interval(81, 263), (0.2553, 0.3662), atol=1e-4)
    np.testing.assert_allclose(wilson_interval(0, 10), (0.0, 0.2775), atol=1e-4)
    np.testing.assert_allclose(wilson_interval(10, 10), (0.7225, 1.0), atol=1e-4)
    assert all(math.isnan(v) for v in wilson_interval(0, 0))


def test_default_study_compiles_once():
    study = load_study(None)
    assert [s.name for s in study.scenarios] == ["w1_ss2", "w2_ss2", "w1_ss6", "w1_ss2_wdae", "mission_w1_ss2",
                                                  "mission_w1_ss2_wdae"]
    assert study.samples == 1000
    models = engine.group_models(study.scenarios)
    assert len({settings for _, settings in models.values()}) == 1  # one compiled function for all six
    assert next(iter(models.values()))[1].mode == "mission"  # hover and mission starts mixed
    shipped = Path(__file__).resolve().parents[1] / "configs/paper/fig8.toml"
    from landing_jax.montecarlo.study import default_study_text

    assert shipped.read_text() == default_study_text()


def test_sweep_resume_after_interruption_equals_uninterrupted(small_study, tmp_path, monkeypatch):
    study = load_study(small_study)
    full = run_sweep(study, tmp_path / "full", progress=False, plots=False)
    assert full["timing"]["executables"] == 1 and full["timing"]["chunks_run"] == 6

    real = engine.run_batch
    calls = {"n": 0}

    def flaky(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 4:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(engine, "run_batch", flaky)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(study, tmp_path / "cut", progress=False, plots=False)
    saved = sorted((tmp_path / "cut" / "landings").rglob("*.parquet"))
    assert len(saved) == 3 and not list((tmp_path / "cut").rglob("*.tmp*"))
    assert not (tmp_path / "cut" / "landings.csv").exists()
    monkeypatch.setattr(engine, "run_batch", real)
    with pytest.raises(SweepError, match="holds a sweep already"):
        run_sweep(study, tmp_path / "cut", progress=False, plots=False)
    resumed = run_sweep(study, tmp_path / "cut", resume=True, progress=False, plots=False)
    assert resumed["timing"]["chunks_resumed"] == 3 and resumed["timing"]["chunks_run"] == 3
    assert (tmp_path / "cut" / "landings.csv").read_bytes() == (tmp_path / "full" / "landings.csv").read_bytes()
    assert resumed["scenarios"] == full["scenarios"]
    other = load_study(small_study, ["wind.sigma=3"])
    with pytest.raises(SweepError, match="cannot resume: the config differs"):
        run_sweep(other, tmp_path / "cut", resume=True, progress=False, plots=False)


def test_stop_signal_whose_interrupt_is_swallowed_still_stops_the_sweep(small_study, tmp_path, monkeypatch):
    """A SIGTERM that arrives inside a ``__del__`` or gc callback (JAX has one) raises KeyboardInterrupt
    there, and Python prints "Exception ignored" and goes on; the sweep must still stop at the next
    chunk boundary with every finished chunk saved (CI once saw such a sweep run to the end, exit 0)."""
    study = load_study(small_study)
    real = engine.run_batch
    calls = {"n": 0}

    class SignalOnCollect:
        def __del__(self):
            signal.raise_signal(signal.SIGTERM)  # the handler runs here, and its exception is swallowed

    def run_then_signal(*args, **kwargs):
        calls["n"] += 1
        out = real(*args, **kwargs)
        if calls["n"] == 2:
            obj = SignalOnCollect()
            del obj
        return out

    swallowed = []
    monkeypatch.setattr(sys, "unraisablehook", lambda unraisable: swallowed.append(unraisable.exc_type))
    monkeypatch.setattr(engine, "run_batch", run_then_signal)
    previous = signal.getsignal(signal.SIGTERM)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(study, tmp_path / "cut", progress=False, plots=False)
    assert swallowed == [KeyboardInterrupt] and calls["n"] == 2
    assert len(sorted((tmp_path / "cut" / "landings").rglob("*.parquet"))) == 2
    assert not (tmp_path / "cut" / "landings.csv").exists()
    assert signal.getsignal(signal.SIGTERM) is previous  # the sweep's handler is removed again


def test_cli_sweep_end_to_end(small_study, tmp_path):
    out = tmp_path / "sweep"
    runner = CliRunner()
    result = runner.invoke(app, ["sweep", str(small_study), "--samples", "3", "--chunk-size", "2", "--out",
                                 str(out), "--no-progress", "--seed", "5"])
    assert result.exit_code == 0, result.output
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["scenarios"]) == {"w1_ss2", "w1_ss6_wdae"} and summary["seed"] == 5
    for s in summary["scenarios"].values():  # the console shows each scenario's P(safe) and interval
        lo, hi = s["p_safe"]["ci95"]
        assert f"P(safe) {s['p_safe']['fraction']:.3f} [{lo:.3f}, {hi:.3f}] ({s['safe']}/3 safe" in result.output
    s = summary["scenarios"]["w1_ss2"]
    for key in ("samples", "landed", "no_touchdown", "diverged", "mean_xy", "std_xy", "r50", "r95", "r_max",
                "touchdown_time_median", "touchdown_speed_median"):
        assert key in s
    assert s["samples"] == 3 and s["landed"] + s["no_touchdown"] + s["diverged"] == 3
    assert set(s["within"]) == {"0.2", "0.45"} and len(s["within"]["0.2"]["ci95"]) == 2
    assert summary["scenarios"]["w1_ss6_wdae"]["wdae"] is True
    for key in ("dtype", "dt_s", "options", "jax_version", "numpy_version", "landing_jax_version", "config_hash"):
        assert key in summary
    table = read_landings_csv(out / "landings.csv")
    assert len(table["sample"]) == 6 and list(table["sample"][:3]) == [0, 1, 2]
    assert set(summary["figures"]) >= {"scatter_w1_ss2.png", "radius_histogram_ss2.png", "radius_histogram_ss6.png",
                                       "xy_histograms.png"}
    for name in summary["figures"]:
        (out / name).unlink()
    result = runner.invoke(app, ["plot", str(out)])
    assert result.exit_code == 0, result.output
    assert (out / "scatter_w1_ss2.png").stat().st_size > 10_000
    bad = runner.invoke(app, ["sweep", str(small_study), "--samples", "0", "--out", str(tmp_path / "x")])
    assert bad.exit_code == 2 and bad.output.strip().startswith("error: --samples must be at least 1")
    again = runner.invoke(app, ["sweep", str(small_study), "--samples", "3", "--chunk-size", "2", "--out", str(out),
                                "--no-progress", "--seed", "5"])
    assert again.exit_code == 2 and "holds a sweep already" in again.output
    notdir = runner.invoke(app, ["plot", str(tmp_path / "nothing")])
    assert notdir.exit_code == 2 and "is not a sweep directory" in notdir.output


MIXED_PHASES = ['simulation.mode="mission"', "simulation.duration_s=1.0", 'mission.descent_trigger="dwell"',
                "mission.dwell_tolerance_m=0.3", "mission.dwell_time_s=0.1", "mission.dwell_timeout_s=1.0",
                "controller.rpc.position_setpoint_m=[0.3, 0.0, 0.6]", "wind.sigma=8.0", "vessel.sea_state=6"]


def test_batch_level_controller_choice_is_invisible_bitwise():
    # The engine evaluates RPC alone, RAC alone or both (over the whole batch, selected per sample)
    # as the batch's phases require. Here the samples start their descent at different steps and land
    # at different times, so a batch passes through every branch; each sample must still get exactly
    # what it gets alone (a batch of copies of itself: never mixed), and the per-sample ``rollout``
    # (both laws every step, selected per sample; another program, so equal to float32 rounding).
    from landing_jax.closed_loop import rollout

    params, settings = engine.scenario_model(load_study(None, MIXED_PHASES).scenarios[0], mode="mission")
    batch = engine.run_batch(params, settings, 7, np.arange(32))
    assert len(set(np.round(batch.descent_time, 6))) >= 2  # phases really mixed for some steps
    assert np.all(batch.status == 1) and np.ptp(batch.end_time) > 3 * settings.dt  # landings spread out
    early, late = int(np.argmin(batch.descent_time)), int(np.argmax(batch.descent_time))
    for i in (early, late):
        alone = engine.run_batch(params, settings, 7, np.array([i]))
        for a, b in zip(jax.tree_util.tree_leaves(alone), jax.tree_util.tree_leaves(batch)):
            assert np.array_equal(a[0], b[i], equal_nan=True)
    reference = jax.device_get(jax.jit(jax.vmap(lambda i: rollout(params, settings, jnp.uint32(7), i)[0]))(
        jnp.arange(32)))
    assert np.array_equal(reference.status, batch.status) and np.array_equal(reference.phase, batch.phase)
    assert np.array_equal(reference.descent_time, batch.descent_time)
    np.testing.assert_allclose(reference.touchdown.rel_position, batch.touchdown.rel_position, rtol=0, atol=1e-6)
    np.testing.assert_allclose(reference.touchdown.time, batch.touchdown.time, rtol=0, atol=1e-6)


def test_deck_frame_is_the_transpose_of_the_engine_rotation():
    """``engine.deck_frame`` (NumPy, float64) equals ``R_t(eta)^T xi`` built from the JAX rotation of eq. (1)
    to float64 round-off, on random attitudes up to +-0.5 rad and positions up to 2 m; a rotation keeps length."""
    from landing_jax.physics.rotations import as_arrays, rotation

    rng = np.random.default_rng(7)
    euler = rng.uniform(-0.5, 0.5, (200, 3))
    xi = rng.uniform(-2.0, 2.0, (200, 3))
    rot = np.asarray(as_arrays(jax.vmap(rotation)(jnp.asarray(euler, jnp.float64))))  # (n, 3, 3)
    expected = np.einsum("nji,nj->ni", rot, xi)
    got = engine.deck_frame(xi, euler)
    assert np.max(np.abs(got - expected)) < 1e-14
    assert np.allclose(np.linalg.norm(got, axis=-1), np.linalg.norm(xi, axis=-1), rtol=0, atol=1e-14)
    assert not np.allclose(got, xi, atol=1e-3)  # the rotation does something at these angles
