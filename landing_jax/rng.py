"""The turbulence white noise of one step, drawn in the closed loop's structure-of-arrays form.

``step_normals(key, i)`` returns exactly ``jax.random.normal(jax.random.fold_in(key, i), (6,))``
(threefry2x32, ``jax_threefry_partitionable``), as six () scalars instead of one (6,) array; tests
check it bit for bit against ``jax.random``. Why not call ``jax.random``: on a CPU, under ``vmap``, the
batched key is a (B, 2) array and the draw a (B, 6) one, so the hash runs on rows of 2 and 6 lanes
with a rolled 5-trip loop (one kernel launch per trip) for each of its 7 hashes; that was ~20 % of a
closed-loop step. Written out here, every word is a (B,) vector and the 20 rounds are straight-line
code (docs/performance.md).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

_ROTATIONS = ((13, 15, 26, 6), (17, 29, 16, 24))
_PARITY = np.uint32(0x1BD11BDA)
_LO = np.nextafter(np.float32(-1.0), np.float32(0.0))  # jax.random.normal's lower bound of the uniform draw


def _rotl(x: Array, d: int) -> Array:
    return jax.lax.shift_left(x, np.uint32(d)) | jax.lax.shift_right_logical(x, np.uint32(32 - d))


def threefry2x32(k1: Array, k2: Array, x1: Array, x2: Array) -> tuple[Array, Array]:
    """The Threefry-2x32 block cipher (20 rounds; Salmon et al. 2011), as in ``jax.random``.

    Args: key words ``k1``, ``k2`` and counter words ``x1``, ``x2``, uint32 of one (broadcast) shape.
    Returns the two output words.
    """
    ks = (k1, k2, k1 ^ k2 ^ _PARITY)
    x1, x2 = x1 + ks[0], x2 + ks[1]
    for r in range(5):
        for d in _ROTATIONS[r % 2]:
            x1 = x1 + x2
            x2 = _rotl(x2, d) ^ x1
        x1 = x1 + ks[(r + 1) % 3]
        x2 = x2 + ks[(r + 2) % 3] + np.uint32(r + 1)
    return x1, x2


def split_key(key: Array) -> tuple[Array, Array]:
    """A raw (2,) uint32 key as its two () words (keep them apart so that ``vmap`` makes two (B,) vectors)."""
    return key[0], key[1]


def step_normals(key: tuple[Array, Array], i: Array) -> tuple[Array, ...]:
    """Six standard normals (float32) of step ``i``: ``jax.random.normal(fold_in(key, i), (6,))``.

    Args:
        key: the two () uint32 words of the sample's noise key (``split_key``).
        i: () integer step index.
    """
    k1, k2 = threefry2x32(key[0], key[1], jnp.zeros((), jnp.uint32), jnp.asarray(i).astype(jnp.uint32))  # fold_in
    zero = jnp.zeros_like(k1)
    out = []
    for j in range(6):
        b1, b2 = threefry2x32(k1, k2, zero, zero + np.uint32(j))  # random_bits, partitionable counters
        bits = jax.lax.shift_right_logical(b1 ^ b2, np.uint32(9)) | np.uint32(0x3F800000)
        u = jax.lax.bitcast_convert_type(bits, jnp.float32) - np.float32(1.0)  # [0, 1)
        u = jnp.maximum(_LO, u * (np.float32(1.0) - _LO) + _LO)  # uniform on [lo, 1), as jax.random.uniform
        out.append(np.float32(np.sqrt(2.0)) * jax.lax.erf_inv(u))
    return tuple(out)



def _uniform_bits(k1: Array, k2: Array, j: int) -> Array:
    """The float32 uniform on [0, 1) of counter ``(0, j)`` under key words ``k1``, ``k2`` (any one shape)."""
    b1, b2 = threefry2x32(k1, k2, jnp.zeros_like(k1), jnp.zeros_like(k1) + np.uint32(j))
    bits = jax.lax.shift_right_logical(b1 ^ b2, np.uint32(9)) | np.uint32(0x3F800000)
    return jax.lax.bitcast_convert_type(bits, jnp.float32) - np.float32(1.0)


def uniform_of(key: tuple[Array, Array], n: int, start: int = 0) -> Array:
    """``jax.random.uniform(key, (start + n,))[start:]`` (float32, [0, 1)) of the key's two words ``key``
    (partitionable counters ``(0, j)``), shape ``key[0].shape + (n,)``.

    Each counter's hash is computed on the key words' own shape (a (B,) vector under ``vmap``: straight-line rounds
    over the batch, the lanes the samples), then the ``n`` are stacked. The same bits as one hash over a (B, n)
    block of counters, ~3x cheaper on XLA:CPU (AVX2): the (B, n) block's minor dimension is ``n`` (12 or 6 lanes),
    which vectorised poorly (docs/model/sensing.md, "Cost")."""
    k1, k2 = jnp.asarray(key[0]), jnp.asarray(key[1])
    u = [jnp.maximum(np.float32(0.0), _uniform_bits(k1, k2, j)) for j in range(start, start + n)]
    return jnp.stack(u, axis=-1)


def normals_of(key: tuple[Array, Array], n: int, start: int = 0) -> Array:
    """``jax.random.normal(key, (start + n,))[start:]`` (float32) of the key's two words ``key``, as
    ``uniform_of`` (each counter on the key words' shape, then stacked)."""
    k1, k2 = jnp.asarray(key[0]), jnp.asarray(key[1])
    out = []
    for j in range(start, start + n):
        u = jnp.maximum(_LO, _uniform_bits(k1, k2, j) * (np.float32(1.0) - _LO) + _LO)  # on [lo, 1), as jax.random
        out.append(np.float32(np.sqrt(2.0)) * jax.lax.erf_inv(u))
    return jnp.stack(out, axis=-1)
