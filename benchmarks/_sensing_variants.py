"""Earlier forms of the [sensing] code, swapped in at trace time for the A/B scripts (``sensing_pair.py``,
``sensing_cost.py``): ``patched(name)`` is a context under which a program traced uses variant ``name``'s
functions (``"current"``: none swapped). Bit for bit the same draws as the current code (tests/test_sensing.py
checks the current one against ``jax.random``), so only the cost differs."""

from __future__ import annotations

import contextlib

import jax
import jax.numpy as jnp
import numpy as np


def _block_uniform_of(key, n, start=0):
    """``rng.uniform_of`` before this stop: one hash over a (..., n) block of counters."""
    from landing_jax import rng

    k1, k2 = jnp.asarray(key[0])[..., None], jnp.asarray(key[1])[..., None]
    j = jnp.arange(start, start + n, dtype=jnp.uint32)
    b1, b2 = rng.threefry2x32(k1, k2, jnp.zeros_like(j), j)
    bits = jax.lax.shift_right_logical(b1 ^ b2, np.uint32(9)) | np.uint32(0x3F800000)
    return jnp.maximum(np.float32(0.0), jax.lax.bitcast_convert_type(bits, jnp.float32) - np.float32(1.0))


def _block_normals_of(key, n, start=0):
    """``rng.normals_of`` before this stop."""
    from landing_jax import rng

    u = jnp.maximum(rng._LO, _block_uniform_of(key, n, start) * (np.float32(1.0) - rng._LO) + rng._LO)
    return np.float32(np.sqrt(2.0)) * jax.lax.erf_inv(u)


def _variants():
    from landing_jax import rng
    from landing_jax.closed_loop import estimation

    block = [(rng, "uniform_of", _block_uniform_of), (rng, "normals_of", _block_normals_of)]
    per_step = [(estimation, "stream_keys", lambda noise_key: None)]  # the loop hashes the sensors' keys per step
    from landing_jax.montecarlo import engine

    unchunked = engine.device_chunk

    def chunked(settings):  # the float32 filter programs' shards in chunks too (the continuous loop's rule)
        if settings.dtype == "float32" and settings.sensing != "perfect" and not settings.contact:
            return engine.FLOAT32_DEVICE_CHUNK
        return unchunked(settings)

    return {"current": [], "block_draws": block, "per_step_keys": per_step, "main": block + per_step,
            "chunked": [(engine, "device_chunk", chunked)]}


# "main": block_draws and per_step_keys, the code before this stop (af27524); "chunked": the engine's
# shards of a float32 filter program (no contact) in chunks of FLOAT32_DEVICE_CHUNK (sensing_pair.py only)
NAMES = ("current", "block_draws", "per_step_keys", "main", "chunked")


@contextlib.contextmanager
def patched(name: str):
    swaps = _variants()[name]
    saved = [(mod, attr, getattr(mod, attr)) for mod, attr, _ in swaps]
    try:
        for mod, attr, fn in swaps:
            setattr(mod, attr, fn)
        yield
    finally:
        for mod, attr, fn in saved:
            setattr(mod, attr, fn)
