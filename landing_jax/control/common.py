"""Pieces shared by RPC and RAC: saturation (9), boundary layers (14), (26), (39), (45), safe norms."""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
from jax import Array


class SaturationBounds(NamedTuple):
    """Actuator limits of eq. (9): thrust in [thrust_min, thrust_max] N, |tau_i| <= torque_max N m."""

    thrust_min: Array
    thrust_max: Array
    torque_max: Array


def saturate(thrust_cmd: Array, torque_cmd: Array, bounds: SaturationBounds) -> tuple[Array, Array]:
    """Eq. (9): ``F_total = sat(F_total0)``, ``tau = Sat(tau_0)``; () and (3,)."""
    thrust = jnp.clip(thrust_cmd, bounds.thrust_min, bounds.thrust_max)
    torque = jnp.clip(torque_cmd, -bounds.torque_max, bounds.torque_max)
    return thrust, torque


def safe_norm(x: Array) -> Array:
    """Euclidean norm over axis 0 (a (3,) vector, or batch-last (3, B)); its gradient at zero is zero."""
    sq = sum(x[i] * x[i] for i in range(x.shape[0]))
    positive = sq > 0
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, sq, 1.0)), 0.0)


def boundary_layer(bound: Array, surface: Array, kappa: Array, vector: bool = True) -> Array:
    """Robust term of eqs. (14), (26), (39), (45) with the squared inner branch (MODEL_NOTES 14).

    ``bound * s / |s|`` outside the layer ``bound |s| > kappa``, ``bound^2 s / kappa`` inside; the two
    branches agree on the boundary. ``surface`` is a vector along axis 0 (``vector=True``) or a
    scalar per sample (``vector=False``).
    """
    norm = safe_norm(surface) if vector else jnp.abs(surface)
    outside = bound * norm > kappa
    divisor = jnp.where(outside, norm, 1.0)
    return jnp.where(outside, bound * surface / divisor, bound**2 * surface / kappa)
