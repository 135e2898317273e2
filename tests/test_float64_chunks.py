"""Float64 and float32 shards run as consecutive chunks (``engine.FLOAT64_DEVICE_CHUNK``, issue 16;
``engine.FLOAT32_DEVICE_CHUNK``, issue 29; the realistic record's discrete/contact loop too): same landings."""

import jax
import numpy as np

from landing_jax.closed_loop import LANDED
from landing_jax.montecarlo import engine
from landing_jax.montecarlo.study import load_study


def _run(params, settings, chunk, monkeypatch, name="FLOAT64_DEVICE_CHUNK"):
    monkeypatch.setattr(engine, name, chunk)
    engine._EXECUTABLES.clear()  # the chunk size is read when the program is traced
    engine.compiled_batch.cache_clear()
    return engine.run_batch(params, settings, 3, np.arange(96 * len(jax.local_devices())))


def test_float64_chunked_shard_equals_the_whole_shard_bit_for_bit(monkeypatch):
    """Three chunks of 32 samples per device against one batch of 96: every outcome leaf bit for bit (a
    sample's result does not depend on its batch-mates, so chunking changes the speed only). Two float64
    compiles (~40 s): marked slow (conftest.SLOW_TESTS), run by CI's second step (-m slow)."""
    study = load_study(None, ['simulation.dtype="float64"', "simulation.duration_s=2.5"])
    params, settings = engine.group_models(study.scenarios)["w1_ss2"]
    assert settings.dtype == "float64"
    whole = _run(params, settings, 0, monkeypatch)
    chunked = _run(params, settings, 32, monkeypatch)
    engine._EXECUTABLES.clear()
    engine.compiled_batch.cache_clear()
    assert (whole.status == LANDED).sum() >= 90  # touchdowns (interpolation, freezing) inside every chunk
    for a, b in zip(jax.tree_util.tree_leaves(whole), jax.tree_util.tree_leaves(chunked)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_float32_chunked_shard_equals_the_whole_shard_bit_for_bit(monkeypatch):
    """The float32 mission program (both laws, the phase switch, touchdowns): three chunks of 32 samples per device
    against one batch of 96, every outcome leaf bit for bit. Two float32 compiles (~30-60 s loaded): slow set."""
    study = load_study(None, ["simulation.duration_s=2.5"])
    models = engine.group_models(study.scenarios)
    params, settings = models["w1_ss2"]
    assert settings.dtype == "float32"
    whole = _run(params, settings, 0, monkeypatch, "FLOAT32_DEVICE_CHUNK")
    chunked = _run(params, settings, 32, monkeypatch, "FLOAT32_DEVICE_CHUNK")
    engine._EXECUTABLES.clear()
    engine.compiled_batch.cache_clear()
    assert (whole.status == LANDED).sum() >= 90
    for a, b in zip(jax.tree_util.tree_leaves(whole), jax.tree_util.tree_leaves(chunked)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_realistic_chunked_shard_equals_the_whole_shard_bit_for_bit(monkeypatch):
    """The realistic record's loop (the Iris, the discrete loop at 400 Hz with its 5 ms latency, the gear's contact;
    float32; samples descending at different times and landing): three chunks of 32 samples per device against one
    batch of 96, every outcome leaf bit for bit. Holds since the rotor wrench is summed elementwise
    (``airframe.mixer.wrench_rows``): with a batched matmul a sample's result depended on its shard's size and the
    chunks moved landings by up to 1.8 mm (issue 29). Two realistic compiles (~1-3 min loaded): slow set."""
    from landing_jax import bench
    from landing_jax import config as cfg
    from landing_jax.closed_loop import build

    params, settings = build(cfg.load_config(None, overrides=[
        *bench.REALISTIC_OVERRIDES, 'simulation.dtype="float32"', 'simulation.mode="mission"',
        "simulation.duration_s=2.5", 'mission.descent_trigger="dwell"', "mission.dwell_tolerance_m=0.3",
        "mission.dwell_time_s=0.1", "mission.dwell_timeout_s=1.2", "controller.rpc.position_setpoint_m=[0.3, 0.0, 1.6]",
        "initial.hover_height_m=1.6", "wind.sigma=8.0", "vessel.sea_state=6", "touchdown.hold_s=0.5"]))
    assert settings.discrete and settings.contact and settings.dtype == "float32"
    whole = _run(params, settings, 0, monkeypatch, "FLOAT32_DEVICE_CHUNK")
    chunked = _run(params, settings, 32, monkeypatch, "FLOAT32_DEVICE_CHUNK")
    engine._EXECUTABLES.clear()
    engine.compiled_batch.cache_clear()
    landed = whole.status == LANDED
    assert landed.sum() >= 90 and np.ptp(whole.contact.first_time[landed]) > 0.2  # landings at different times
    for a, b in zip(jax.tree_util.tree_leaves(whole), jax.tree_util.tree_leaves(chunked)):
        assert np.array_equal(np.atleast_1d(np.asarray(a)).view(np.uint8), np.atleast_1d(np.asarray(b)).view(np.uint8))
