"""A sample's randomness, derived from the master seed and the sample's global index only.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from landing_jax import rng
from landing_jax.closed_loop.state import RANDOM_DTYPE, Dispersion, Params, Settings
from landing_jax.physics import seas
from landing_jax.physics.quadrotor import QuadParams


def sample_keys(seed: int | Array, index: int | Array) -> tuple[Array, Array]:
    """Keys of one sample, derived from the master seed and the sample's global index only.

    Returns ``(wave_key, noise_key, dispersion_key)``; the noise of step i uses ``fold_in(noise_key, i)``.
    """
    key = jax.random.fold_in(jax.random.PRNGKey(seed), index)
    wave_key, noise_key, dispersion_key = jax.random.split(key, 3)
    return wave_key, noise_key, dispersion_key

def disperse(quad: QuadParams, dispersion: Dispersion, key: Array) -> QuadParams:
    """True plant parameters of one sample: ``p (1 + f u)``, ``u ~ U[-1, 1]`` per entry."""
    u = jax.random.uniform(key, (10,), RANDOM_DTYPE, -1.0, 1.0).astype(quad.mass.dtype)
    return quad._replace(
        mass=quad.mass * (1 + dispersion.mass * u[0]),
        inertia=quad.inertia * (1 + dispersion.inertia * u[1:4]),
        drag=quad.drag * (1 + dispersion.drag * u[4:7]),
        rot_drag=quad.rot_drag * (1 + dispersion.rot_drag * u[7:10]),
    )

def draw_wave_phase(wave_key: Array, dtype) -> Array:
    """Random initial wave phases ``rho_i ~ U[0, 2 pi)``, (3,) rad (MODEL_NOTES 2).

    Random numbers are always drawn in float32 and then cast, so float32 and float64 runs of the same
    seed see the same samples.
    """
    return jax.random.uniform(wave_key, (3,), dtype=RANDOM_DTYPE, minval=0.0, maxval=2.0 * np.pi).astype(dtype)

def step_noise(noise_key: Array | tuple[Array, Array], i: Array, substeps: int = 1) -> tuple[Array, ...]:
    """Unit-variance white-noise sample of step ``i``: six () float32 scalars, MODEL_NOTES 9.

    ``noise_key``: the sample's raw (2,) key or its two words (``rng.split_key``). The draw is
    ``jax.random.normal(fold_in(noise_key, i), (6,))`` (``rng.step_normals``, written for the batched
    layout). With ``substeps`` k > 1 it is ``sqrt(k)`` times the mean of the k draws of the sub-steps
    ``i k .. i k + k - 1``: a run at ``dt`` with k sub-steps and a run at ``dt / k`` then integrate the
    same Brownian path, so their difference is discretisation error only.
    """
    key = noise_key if isinstance(noise_key, tuple) else rng.split_key(noise_key)
    if substeps == 1:
        return rng.step_normals(key, i)
    draws = [rng.step_normals(key, i * substeps + j) for j in range(substeps)]
    root = jnp.sqrt(jnp.asarray(substeps, RANDOM_DTYPE))
    return tuple(root * jnp.mean(jnp.stack([d[c] for d in draws])) for c in range(6))

def lines_key(seed: int | Array) -> Array:
    """The key of the spectral lines of master seed ``seed`` (a split, never a sample's ``fold_in``)."""
    return jax.random.fold_in(jax.random.split(jax.random.PRNGKey(seed))[1], 0x5EA5)

def with_lines(params: Params, settings: Settings, seed: int | Array) -> Params:
    """``params`` with the spectral sea's lines of master seed ``seed`` (unchanged under Table 2 or when set).

    The lines (frequencies, directions, responses) are shared by every sample of the seed; each sample
    draws its phases from its own wave key. Call outside ``vmap`` so they are computed once per batch.
    """
    if settings.sea_model != "spectrum" or params.lines is not None:
        return params
    return params._replace(lines=seas.draw_lines(params.sea, lines_key(seed), settings.wave_components))

def sample_components(params: Params, settings: Settings, seed: Array, index: Array) -> seas.Components:
    """The wave components of sample ``index`` (the spectral sea's draw in ``sample_start``)."""
    wave_key, _, _ = sample_keys(seed, index)
    lines = with_lines(params, settings, seed).lines
    return seas.components_of(lines, seas.draw_phases(jax.random.fold_in(wave_key, 1), settings.wave_components,
                                                      params.quad.mass.dtype))
