"""Shared fixtures. float64 is enabled for the whole session (float32 runs use explicit dtypes), and
dtype promotion is strict so that an accidental float64 constant cannot leak into a float32 run."""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import jax
import pytest

# In-process commands must not turn on the user's persistent compilation cache (tests/test_guard_rails.py
# checks the cache in subprocesses of their own).
os.environ.setdefault("LANDING_JAX_CACHE_DIR", "off")

# One JAX persistent compilation cache for this test run, shared by the pytest-xdist workers: a program that
# several tests, modules or both workers build (the same HLO: parameters passed as arguments) is compiled once
# and loaded from disk after that (bit-identical: tests/test_guard_rails.py). A fresh directory per run, made
# by the first process (the xdist controller, before it starts the workers, which inherit the variable) and
# removed by it at the end, so a run never reuses another run's executables nor touches the user's cache. The
# size limit makes JAX lock the directory (filelock), so a worker never reads an entry the other is writing.
_XLA_CACHE_ENV = "LANDING_JAX_TESTS_XLA_CACHE"
_OWN_XLA_CACHE = _XLA_CACHE_ENV not in os.environ
if _OWN_XLA_CACHE:
    os.environ[_XLA_CACHE_ENV] = tempfile.mkdtemp(prefix="landing-jax-tests-xla-")
jax.config.update("jax_compilation_cache_dir", os.environ[_XLA_CACHE_ENV])
jax.config.update("jax_compilation_cache_max_size", 16 * 2**30)


def pytest_unconfigure(config):
    if _OWN_XLA_CACHE:
        shutil.rmtree(os.environ.pop(_XLA_CACHE_ENV), ignore_errors=True)


jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_dtype_promotion", "strict")

from landing_jax import config as cfg  # noqa: E402
from landing_jax.closed_loop import build, rollout  # noqa: E402
from landing_jax.simulate import run_trajectory  # noqa: E402


def load(*overrides: str, path: str | None = None) -> cfg.Config:
    """A validated config from optional file and overrides."""
    return cfg.load_config(path, overrides)


@pytest.fixture(scope="session")
def rpc_run():
    """Section 5.1: RPC approach from the paper's initial conditions, float32, 20 s, recorded."""
    params, settings = build(load(path="configs/paper/rpc_sea_state_2.toml"))
    outcome, history = run_trajectory(params, settings, seed=0)
    return params, settings, outcome, history


@pytest.fixture(scope="session")
def rac_configs():
    """Section 5.2 descent from hover in float32 and float64."""
    return {dt: load(f'simulation.dtype="{dt}"') for dt in ("float32", "float64")}


@pytest.fixture(scope="session")
def rac_runs(rac_configs):
    """Recorded RAC descents (seed 0) in both dtypes."""
    out = {}
    for name, config in rac_configs.items():
        params, settings = build(config)
        out[name] = (params, settings, *run_trajectory(params, settings, seed=0))
    return out


@pytest.fixture(scope="session")
def rac_outcome_fn(rac_configs):
    """A jitted, unrecorded float32 RAC rollout ``f(params, seed, index) -> Outcome``."""
    params, settings = build(rac_configs["float32"])
    return params, jax.jit(lambda p, seed, index: rollout(p, settings, seed, index)[0])


# The small study of the sweep-machinery tests (tests/test_dataset.py, test_reliability.py, test_ray_sweep.py):
# two 1-s hover scenarios in float32, 32 samples in chunks of 16 (one compiled batch shape, 32 samples, shared
# with tests/test_montecarlo.py).
TWO_HOVER_STUDY = """
[simulation]
duration_s = 1.0

[sweep]
samples = 32
chunk_size = 16

[[scenarios]]
name = "w1_ss2"
overrides = { "wind.condition" = 1, "vessel.sea_state" = 2 }

[[scenarios]]
name = "w2_ss6"
overrides = { "wind.condition" = 2, "vessel.sea_state" = 6 }
"""


@pytest.fixture(scope="session")
def study_path(tmp_path_factory):
    """Path of ``TWO_HOVER_STUDY`` written once for the session (read-only for the tests)."""
    path = tmp_path_factory.mktemp("two_hover") / "study.toml"
    path.write_text(TWO_HOVER_STUDY)
    return path


ROOT = Path(__file__).resolve().parents[1]


def cli_subprocess_env(cache_dir: Path) -> dict[str, str]:
    """The environment of a ``landing_jax.cli`` subprocess: this one without JAX/XLA settings, on the CPU,
    with the command's cache (JAX's and the executable store) in ``cache_dir`` so that only the first
    subprocess compiles and the others load the engine's executables without tracing."""
    env = {k: v for k, v in os.environ.items() if not k.startswith(("JAX_", "XLA_"))}
    env.update(JAX_PLATFORMS="cpu", LANDING_JAX_CACHE_DIR=str(cache_dir),
               JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="0")
    return env


def stop_at_first_chunk(command: list[str], out: Path, env: dict[str, str], sig: int,
                        timeout: float = 120) -> tuple[int, str]:
    """Start ``command`` (a sweep or an envelope into ``out``), send ``sig`` as soon as its first chunk file is
    on disk and wait up to ``timeout`` s for it to end; return (exit status, stderr)."""
    proc = subprocess.Popen(command, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 240
    try:
        while not list((out / "landings").glob("*/chunk_*.parquet")):
            assert proc.poll() is None, f"the command ended before it could be stopped: {proc.stderr.read()}"
            assert time.monotonic() < deadline, "no chunk was written in time"
            time.sleep(0.005)
        proc.send_signal(sig)
        _, stderr = proc.communicate(timeout=timeout)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return proc.returncode, stderr


# Two markers. ``slow``: the tests that start other processes or a cluster and check what a single process
# cannot (Ray clusters, jax.distributed processes, forced host devices, subprocess sweeps stopped by a signal,
# the command's compilation cache across runs), the float64 device-chunking check and four convergence and
# equivalence studies; the default run leaves
# them out (``-m "not slow"`` in pyproject's addopts) and CI runs them as a second step (``-m slow``). The
# modules test_kill_resume, test_multihost and test_sharding and the cache check in test_guard_rails carry
# the marker themselves. ``heavy``: the modules and tests whose fixtures compile whole studies or
# reverse-mode gradients (each 10-60 s on 2 cores); they are in the default run, and the quick loop
# (``pytest -q -n 2 -m "not slow and not heavy"``, README "Development") leaves them out.
SLOW_TESTS = {
    "test_ray_sweep_with_a_killed_worker_equals_the_local_sweep", "test_ray_envelope_equals_the_local_envelope",
    "test_float64_chunked_shard_equals_the_whole_shard_bit_for_bit",
    "test_float32_chunked_shard_equals_the_whole_shard_bit_for_bit",  # two float32 mission programs (issue 29)
    # convergence and equivalence studies (each compiles 2-3 programs of its own; CI's second step runs them)
    "test_touchdown_time_converges_against_fine_step_reference",
    "test_study_sensitivities_equal_the_sensitivity_command",
    "test_a_fast_sampled_controller_converges_to_the_continuous_one", "test_gradients_flow_through_the_realistic_loop",
    # the look-ahead trigger in the loop (tests/test_prediction.py: one compiled mission, two seas)
    "test_predicted_trigger_never_reads_the_future", "test_predicted_descent_starts_only_on_a_quiet_forecast",
    "test_oracle_future_is_the_motion_the_loop_meets",
    # touchdown contact through the loop (tests/test_contact.py: a float64 landing with its history, ~45 s loaded)
    "test_loop_rests_at_the_static_deflection_and_is_secured", "test_loop_verdict_and_columns",
    # substeps against the uniform fine step, and the Iris on its gear (two float64 programs, issue 26)
    "test_loop_with_substeps_lands_as_the_uniform_fine_step", "test_iris_loop_rests_on_its_gear_and_is_secured",
    "test_filter_nees_stays_inside_its_chi_square_band_on_the_iris",  # the Iris loop with the filter, 16 seeds
    "test_simulate_records_the_estimate_and_draws_its_error",  # two Iris simulate programs
    # the MRU read by the quiescence trigger in the loop (tests/test_mru.py: one compiled RTK mission, three runs)
    "test_the_mru_history_is_the_true_history_delayed_and_the_trigger_reads_it",
    "test_the_trigger_on_the_mru_never_reads_the_future",
    "test_dry_run_writes_a_cpu_record",  # benchmarks/gpu.py --dry: a bench subprocess compiling the paper record
    # the attitude estimator (tests/test_attitude.py: one 65-sample 2 s scan shared by three tests, one gradient
    # program; ~35 s loaded) and the Iris loop on the estimated attitude (tests/test_attitude_loop.py)
    "test_noise_free_estimate_equals_the_truth", "test_attitude_nees_over_seeds_stays_in_its_chi_square_band",
    "test_gyro_bias_estimate_converges_toward_the_turn_on_bias",
    "test_gradients_through_the_estimator_are_finite_and_match_finite_differences",
    "test_the_loop_flies_on_the_estimated_attitude",
    # the gear's lever against the programs without it (tests/test_contact_lever.py: 7 loop programs, bitwise)
    "test_the_gear_skipped_where_clear_changes_nothing_bitwise",
    "test_a_samples_result_does_not_depend_on_its_batch_mates", "test_rollout_with_the_lever_equals_rollout_without",
    "test_the_clear_step_and_outcomes_are_the_full_ones_where_the_gear_is_clear",
}
HEAVY_MODULES = {
    "test_studies", "test_reproduce", "test_ray_sweep", "test_sensitivity", "test_controllers", "test_envelope",
    "test_quiescence", "test_dataset", "test_reliability",
}
HEAVY_TESTS = {
    "test_fast_rollout_matches_differentiable_rollout",
    "test_batch_level_controller_choice_is_invisible_bitwise", "test_wdae_holds_disturbance_bounds_at_zero",
    "test_scan_equals_step_by_step_loop", "test_mission_switches_to_rac_then_lands",
    "test_a_step_outside_the_stability_region_is_refused_or_marked", "test_the_wheel_installs_the_package_only",
}


def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.originalname in SLOW_TESTS:
            item.add_marker(pytest.mark.slow)
        if item.module.__name__.rsplit(".", 1)[-1] in HEAVY_MODULES or item.originalname in HEAVY_TESTS:
            item.add_marker(pytest.mark.heavy)
