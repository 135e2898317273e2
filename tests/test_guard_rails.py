"""Packaging and guard rails: the installed layout, the benchmark's extras, inputs outside the model's
validity, and the persistent compilation cache."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import load
from typer.testing import CliRunner

from landing_jax import bench, validity
from landing_jax.cli import app

ROOT = Path(__file__).resolve().parents[1]
RPC = str(ROOT / "configs" / "paper" / "rpc_sea_state_2.toml")


# ---------------------------------------------------------------------------------------------------------
# RK4 stability of the loop's modes


def test_rk4_amplification_matches_the_known_stability_limits():
    """|R(z)| = 1 at z = -2.7853 on the real axis and at z = 2 sqrt(2) i on the imaginary axis (Butcher)."""
    assert abs(validity.rk4_amplification(-validity.RK4_REAL_LIMIT)) == pytest.approx(1.0, abs=1e-12)
    assert validity.largest_stable_step(-1.0) == pytest.approx(validity.RK4_REAL_LIMIT, rel=1e-12)
    assert validity.largest_stable_step(1j) == pytest.approx(2 * np.sqrt(2), rel=1e-12)
    # The amplification is what RK4 does to dx/dt = lambda x: integrate one step by hand.
    lam, dt, x = -30.0 + 5.0j, 0.07, 1.0
    k1 = lam * x
    k2 = lam * (x + dt / 2 * k1)
    k3 = lam * (x + dt / 2 * k2)
    k4 = lam * (x + dt * k3)
    assert x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4) == pytest.approx(validity.rk4_amplification(lam * dt))


def test_loop_modes_come_from_the_gains_inertia_and_filters():
    config = load(path=RPC)
    modes = [(m.name, m.eigenvalue) for m in validity.loop_modes(config)]
    attitude = next(v for k, v in modes if "k4" in k)
    assert attitude == pytest.approx(-95.0 / 1.2416)  # k4 / I_x, Table 1
    # Command filter (23): s^2 + 2 zeta wn s + wn^2 with wn = 25, zeta = 1.5.
    filt = sorted(abs(v) for k, v in modes if "command filter" in k)
    assert filt == pytest.approx([25 * (1.5 - np.sqrt(1.25)), 25 * (1.5 + np.sqrt(1.25))])
    # The lateral von Karman filter of L = 3 m: the roots of s^3 + 12.836 q s^2 + 19.466 q^2 s + 6.498 q^3.
    q = 10.0 / 3.0
    ref = np.roots([1, 12.836 * q, 19.466 * q**2, 6.498 * q**3])
    got = sorted((v for k, v in modes if "channel 1" in k), key=lambda z: (z.real, z.imag))
    np.testing.assert_allclose(got, sorted(ref, key=lambda z: (z.real, z.imag)), rtol=1e-12)
    assert validity.fastest_mode(config).eigenvalue == pytest.approx(-95.0 / 1.2416)
    assert validity.stability_problems(config) == []


def _jacobian_eigenvalues(rpc_run) -> np.ndarray:
    """Eigenvalues (1/s) of the Jacobian of the real closed-loop vector field (float64) at the state the
    paper's RPC approach has settled into after 20 s: the independent reference for ``validity``'s modes."""
    import jax
    import jax.numpy as jnp
    from jax.flatten_util import ravel_pytree

    from landing_jax.closed_loop import build, loop_arrays, vector_field

    _, _, outcome, _ = rpc_run
    params, settings = build(load('simulation.dtype="float64"', path=RPC))
    y = jax.tree_util.tree_map(lambda x: jnp.asarray(x, jnp.float64), jax.device_get(outcome.final))
    flat, unravel = ravel_pytree(y)
    noise = tuple(jnp.zeros((), jnp.float64) for _ in range(6))
    args = (params, noise, jnp.asarray(outcome.wave_phase, jnp.float64), jnp.asarray(0))
    f = vector_field(settings, law="rpc")
    jac = jax.jacfwd(lambda v: ravel_pytree(loop_arrays(f(jnp.asarray(20.0), unravel(v), args)[0]))[0])(flat)
    return np.linalg.eigvals(np.asarray(jac))


def test_the_fastest_mode_and_the_step_limit_agree_with_the_linearised_loop(rpc_run):
    """``validity``'s fastest RPC mode (k4 / I_x = 76.5 1/s) against the Jacobian's fastest eigenvalue at the
    settled hover (|lambda| = 72: the adapted inertia estimate and the coupling shift it by ~6 %), and the
    verdict on the step: RK4's propagator of the linearised loop is stable at 20 ms and not at 40 ms."""
    eig = _jacobian_eigenvalues(rpc_run)
    fastest = eig[np.argmax(np.abs(eig))]
    predicted = validity.fastest_mode(load(path=RPC)).eigenvalue
    assert abs(fastest) == pytest.approx(abs(predicted), rel=0.10)
    fast = eig[np.abs(eig) > 10.0]  # the step-limiting modes (the slow ones are the physics: drift, adaptation)
    assert np.max(np.abs(validity.rk4_amplification(fast * 0.02))) < 1
    assert np.max(np.abs(validity.rk4_amplification(fast * 0.04))) > 1
    assert validity.stability_problems(load("simulation.dt_s=0.02", path=RPC)) == []
    assert validity.stability_problems(load("simulation.dt_s=0.04", path=RPC)) != []


@pytest.mark.heavy
def test_a_step_outside_the_stability_region_is_refused_or_marked(tmp_path):
    """40 ms is refused (exit 2, one line naming the key and the largest stable step); with --allow-unstable
    it runs with a warning and the summary records the problem (never written as a valid landing)."""
    runner = CliRunner()
    args = ["simulate", RPC, "--set", "simulation.dt_s=0.04", "--set", "simulation.duration_s=0.2", "--no-plots",
            "--out", str(tmp_path)]
    refused = runner.invoke(app, args)
    assert refused.exit_code == 2
    lines = refused.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "simulation.dt_s" in lines[0]
    assert "0.0364 s" in lines[0] and "--allow-unstable" in lines[0]
    assert not (tmp_path / "summary.json").exists()
    ran = runner.invoke(app, args + ["--allow-unstable"])
    assert ran.exit_code == 0, ran.output
    assert "warning: " in ran.output
    recorded = json.loads((tmp_path / "summary.json").read_text())["stability_violations"]
    assert any("simulation.dt_s" in line and "RK4" in line for line in recorded)


@pytest.mark.parametrize("args, words", [
    (["simulate", "--set", "simulation.dt_s=1e-12", "--set", "simulation.duration_s=100"],
     ["simulation.dt_s", "step counter"]),
    (["sweep", "--set", "simulation.dt_s=1e-12", "--set", "simulation.duration_s=100", "--dry-run"],
     ["simulation.dt_s", "step counter"]),
    (["simulate", "--set", "simulation.dt_s=1e-7", "--set", "simulation.duration_s=100"],
     ["simulation.record_every", "GiB"]),
])
def test_a_horizon_the_machine_cannot_hold_is_one_line_exit_2(tmp_path, args, words):
    result = CliRunner().invoke(app, [*args, "--out", str(tmp_path / "out")])
    assert result.exit_code == 2
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.output
    assert all(w in lines[0] for w in words)
    assert not (tmp_path / "out").exists()


# ---------------------------------------------------------------------------------------------------------
# The benchmark's extras


def test_bench_names_the_extra_before_measuring_anything(tmp_path, monkeypatch):
    monkeypatch.setitem(bench.REQUIREMENTS, "diffrax", ("no_such_module_for_landing_jax",))
    result = CliRunner().invoke(app, ["bench", "--quick", "--out", str(tmp_path)])
    assert result.exit_code == 2
    assert result.output.strip().splitlines() == [
        "error: diffrax needs no_such_module_for_landing_jax: install the benchmark extra, "
        "pip install 'landing-jax[bench]'"]
    assert not (tmp_path / "bench.json").exists()


def test_a_failing_measurement_is_recorded_and_the_others_are_written(tmp_path, monkeypatch):
    real = bench.measure

    def measure(spec, timeout=0):
        if spec["impl"] == "scipy":
            raise bench.BenchError("scipy float64 batch 1 x 20 steps failed (exit 1): boom")
        return real(spec, timeout)

    monkeypatch.setattr(bench, "measure", measure)
    specs = [dict(impl="scipy", dtype="float64", batch=1, samples=1, steps=20, series="baseline", repeats=1),
             dict(impl="numpy", dtype="float32", batch=32, steps=20, series="baseline", repeats=1)]
    lines = []
    records = bench.run_bench(True, tmp_path, echo=lines.append, specs=specs)
    assert [r["impl"] for r in records] == ["numpy"]
    summary = json.loads((tmp_path / "bench_summary.json").read_text())
    assert summary["meta"]["failed"][0]["impl"] == "scipy" and "boom" in summary["meta"]["failed"][0]["error"]
    assert json.loads((tmp_path / "bench.json").read_text()) == records
    assert any("FAILED" in line for line in lines)


# ---------------------------------------------------------------------------------------------------------
# Packaging


@pytest.mark.heavy
def test_the_wheel_installs_the_package_only(tmp_path):
    """``pip install .`` must not put a top-level ``cli`` package into site-packages."""
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp_path), str(ROOT)],
                   check=True, capture_output=True, cwd=tmp_path)
    wheel = next(tmp_path.glob("landing_jax-*.whl"))
    names = zipfile.ZipFile(wheel).namelist()
    tops = {n.split("/")[0] for n in names if not n.split("/")[0].endswith((".dist-info", ".data"))}
    assert tops == {"landing_jax"}
    assert "landing_jax/cli.py" in names and "landing_jax/defaults/default.toml" in names
    assert {"landing_jax/baselines/numpy_loop.py", "landing_jax/baselines/diffrax_loop.py"} <= set(names)
    entry = next(n for n in names if n.endswith("entry_points.txt"))
    assert "landing-jax = landing_jax.cli:main" in zipfile.ZipFile(wheel).read(entry).decode()


# ---------------------------------------------------------------------------------------------------------
# Compilation cache

CACHE_STUDY = """
[simulation]
duration_s = 1.0
[sweep]
samples = 8
chunk_size = 8
"""


def _sweep(study: Path, out: Path, *flags: str) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("JAX_", "XLA_", "LANDING_JAX_"))}
    env["JAX_PLATFORMS"] = "cpu"
    return subprocess.run([sys.executable, "-m", "landing_jax.cli", *flags, "sweep", str(study), "--out", str(out),
                           "--no-progress", "--no-plots"], cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=600)


def _entries(path: Path) -> int:
    return sum(1 for p in path.rglob("*") if p.is_file()) if path.exists() else 0


@pytest.mark.slow  # four command subprocesses: CI's second step (-m slow)
def test_a_cached_run_is_bit_identical_to_a_fresh_compile(tmp_path):
    study = tmp_path / "study.toml"
    study.write_text(CACHE_STUDY)
    cache = tmp_path / "cache"
    fresh = _sweep(study, tmp_path / "fresh", "--no-cache")
    assert fresh.returncode == 0, fresh.stderr
    assert _entries(cache) == 0
    first = _sweep(study, tmp_path / "first", "--cache-dir", str(cache))
    assert first.returncode == 0, first.stderr
    stored = _entries(cache)
    assert stored > 0  # the sweep's executable was written to the cache
    again = _sweep(study, tmp_path / "again", "--cache-dir", str(cache))
    assert again.returncode == 0, again.stderr
    assert _entries(cache) == stored  # ... and read back, not compiled and written again
    loaded = [json.loads((tmp_path / run / "summary.json").read_text())["timing"]["executables_loaded"]
              for run in ("first", "again")]
    assert loaded == [0, 1]  # the repeat run loaded the engine's executable whole from the store (no tracing)
    # a damaged stored executable is removed and compiled again, with the same landings
    (entry,) = (cache / "executables").glob("*.bin")
    truncated = entry.read_bytes()[: entry.stat().st_size // 2]
    entry.write_bytes(truncated)
    damaged = _sweep(study, tmp_path / "damaged", "--cache-dir", str(cache))
    assert damaged.returncode == 0, damaged.stderr
    assert json.loads((tmp_path / "damaged" / "summary.json").read_text())["timing"]["executables_loaded"] == 0
    assert len(entry.read_bytes()) > len(truncated) and _entries(cache) == stored  # written again whole
    reference = (tmp_path / "fresh" / "landings.csv").read_bytes()
    for run in ("first", "again", "damaged"):
        assert (tmp_path / run / "landings.csv").read_bytes() == reference
    info = CliRunner().invoke(app, ["--cache-dir", str(cache), "cache", "info"])
    assert info.exit_code == 0 and f"entries: {stored}" in info.output and "executables: 1 " in info.output
    cleared = CliRunner().invoke(app, ["--cache-dir", str(cache), "cache", "clear"])
    assert cleared.exit_code == 0 and _entries(cache) == 0


def test_the_executable_store_round_trips_and_survives_bad_entries_and_directories(tmp_path, monkeypatch):
    import jax
    import jax.numpy as jnp

    from landing_jax import cache

    compiled = jax.jit(lambda x: jnp.sin(x) * 2.0).lower(jnp.zeros(5)).compile()
    x = jnp.linspace(0.0, 1.0, 5)
    store = tmp_path / "executables"
    monkeypatch.setattr(cache, "_EXECUTABLES_DIR", store)
    cache.save_executable("k", compiled)
    loaded = cache.load_executable("k", jax.local_devices()[:1])
    np.testing.assert_array_equal(np.asarray(loaded(x)), np.asarray(compiled(x)))  # the same program, untraced
    assert cache.load_executable("other", jax.local_devices()[:1]) is None
    (store / "k.bin").write_bytes(b"not an executable")
    assert cache.load_executable("k", jax.local_devices()[:1]) is None and not (store / "k.bin").exists()
    blocked = tmp_path / "a_file"
    blocked.write_text("")
    monkeypatch.setattr(cache, "_EXECUTABLES_DIR", blocked / "executables")  # cannot be created
    cache.save_executable("k", compiled)  # no error: the run goes on unstored
    assert cache.load_executable("k", jax.local_devices()[:1]) is None


def test_the_executable_store_key_follows_the_source_and_refuses_foreign_controllers(monkeypatch):
    import dataclasses

    from landing_jax import cache
    from landing_jax.closed_loop import Settings
    from landing_jax.control import registry
    from landing_jax.montecarlo import engine

    parts = ("settings", 256)
    monkeypatch.delenv("XLA_FLAGS", raising=False)
    key = cache.executable_key(parts)
    assert cache.executable_key(parts) == key and cache.executable_key(("settings", 512)) != key
    monkeypatch.setenv("XLA_FLAGS", "--xla_cpu_enable_fast_math=true")
    assert cache.executable_key(parts) != key  # other XLA flags: another program
    monkeypatch.delenv("XLA_FLAGS")
    monkeypatch.setattr(cache, "source_digest", lambda: "an edited source tree")
    assert cache.executable_key(parts) != key  # an edited package never loads an old executable
    settings = Settings(mode="rac", dt=0.01, n_steps=10, turbulence_coupling="body", zero_mean_rates=True,
                        centre_wave_displacement=True, record_every=1, dtype="float32")
    assert engine._own_code(settings)  # the built-in controllers: stored
    pid = registry.get("pid")
    registry.register(pid._replace(name="foreign_pid", law=lambda *args: pid.law(*args)))  # a law defined here
    try:
        assert not engine._own_code(dataclasses.replace(settings, descent="foreign_pid"))
    finally:
        registry.unregister("foreign_pid")


# ---------------------------------------------------------------------------------------------------------
# Hand-written statistics against the library (scipy is a [test] dependency only)


@pytest.mark.parametrize("k, n", [(0, 10), (3, 10), (81, 263), (950, 1000), (1000, 1000)])
def test_wilson_interval_equals_scipy(k, n):
    from scipy.stats import binomtest

    from landing_jax.analysis.statistics import wilson_interval

    ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    np.testing.assert_allclose(wilson_interval(k, n), (ci.low, ci.high), rtol=0, atol=1e-12)


def test_paired_bootstrap_agrees_with_scipy():
    """The percentile interval of a paired ratio of means against scipy.stats.bootstrap (other random
    streams, 4000 resamples each: the endpoints agree to the Monte-Carlo error, ~1 %)."""
    from scipy.stats import bootstrap

    from landing_jax import reproduce as rp

    rng = np.random.default_rng(3)
    b = rng.gamma(4.0, 0.05, size=(400, 1))
    a = b * rng.lognormal(0.2, 0.3, size=(400, 1))

    def ratio(x, y):
        return x.mean(axis=(-2, -1)) / y.mean(axis=(-2, -1))

    value, lo, hi = rp.paired_bootstrap(ratio, a, b, seed=1, resamples=4000)
    ref = bootstrap((a[:, 0], b[:, 0]), lambda x, y, axis=-1: x.mean(axis) / y.mean(axis), paired=True,
                    vectorized=True, n_resamples=4000, method="percentile", random_state=2).confidence_interval
    assert value == pytest.approx(a.mean() / b.mean())
    assert lo == pytest.approx(ref.low, rel=0.01) and hi == pytest.approx(ref.high, rel=0.01)


@pytest.mark.parametrize("name", ["pid", "geometric"])
def test_registered_controllers_report_their_fastest_mode_to_the_step_check(name):
    """A baseline's mode comes from its ``Controller.fastest_mode`` (control/registry.py) and limits the step."""
    from landing_jax.control import registry

    config = load(f"controller.approach={name}", path=RPC)
    controller = registry.get(name)
    gains = registry.gains_from_table(controller, config["controller"][name], lambda x: np.asarray(x, float))
    rate = float(controller.fastest_mode(gains, np.asarray(config["quadrotor"]["inertia_kg_m2"]),
                                         config["quadrotor"]["mass_kg"]))
    modes = [m for m in validity.loop_modes(config) if m.name.startswith(name)]
    assert len(modes) == 1 and modes[0].eigenvalue == pytest.approx(-rate)
    assert not any(m.name.startswith("RPC") for m in validity.loop_modes(config))  # RPC does not fly
    too_long = 1.01 * validity.RK4_REAL_LIMIT / rate
    problems = validity.stability_problems(load(f"controller.approach={name}", f"simulation.dt_s={too_long}",
                                                path=RPC))
    assert any(name in p for p in problems)
