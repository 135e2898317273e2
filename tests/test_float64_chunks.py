"""Float64 and float32 shards run as consecutive chunks (``engine.FLOAT64_DEVICE_CHUNK``, issue 16;
``engine.FLOAT32_DEVICE_CHUNK``, issue 29): same landings."""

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
