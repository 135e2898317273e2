"""Fixed-step classical Runge-Kutta (RK4) for vector fields ``f(t, y, args) -> (dy, aux)``.

``y`` and ``dy`` are pytrees of the same structure; ``aux`` is whatever the vector field reports
at the first stage (used for recording diagnostics without a fifth evaluation).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
from jax import Array

VectorField = Callable[[Array, Any, Any], tuple[Any, Any]]

# ``lax.scan`` unroll factor of ``rk4_step``'s four stages (read at trace time; 1: the stages as a loop).
# benchmarks/engine_ab.py's "unroll" variants set it; docs/performance.md gives what each costs.
RK4_UNROLL = 1


def _axpy(a: Array, x: Any, y: Any) -> Any:
    return jax.tree_util.tree_map(lambda xi, yi: yi + a * xi, x, y)


def rk4_step(f: VectorField, t: Array, y: Any, dt: Array, args: Any, aux: bool = True) -> tuple[Any, Any]:
    """One RK4 step from ``(t, y)`` over ``dt``; returns ``(y_next, aux at (t, y))``.

    With ``aux=False`` the vector field's auxiliary output is dropped inside the stages (``None`` is
    returned), which spares writing it out four times per step.

    The four stages run as a ``lax.scan`` over the Butcher coefficients (``c = [0, 1/2, 1/2, 1]``,
    ``b = [1, 2, 2, 1] / 6``, each stage from the previous slope), so the vector field is traced and
    compiled once instead of four times: about 3x faster compilation, and no slower to run.
    """
    dtype = jnp.result_type(dt)
    nodes = jnp.asarray([0.0, 0.5, 0.5, 1.0], dtype)
    weights = jnp.asarray([1.0, 2.0, 2.0, 1.0], dtype) / 6.0
    zeros = jax.tree_util.tree_map(jnp.zeros_like, y)

    def stage(carry, coeffs):
        k_prev, acc = carry
        c, b = coeffs
        k, out = f(t + c * dt, _axpy(c * dt, k_prev, y), args)
        return (k, _axpy(b, k, acc)), (out if aux else None)

    (_, slope), outs = jax.lax.scan(stage, (zeros, zeros), (nodes, weights), unroll=RK4_UNROLL)
    y_next = _axpy(dt, slope, y)
    return y_next, (jax.tree_util.tree_map(lambda a: a[0], outs) if aux else None)


def integrate(f: VectorField, t0: Array, y0: Any, dt: Array, n_steps: int, args: Any) -> Any:
    """Integrate ``n_steps`` fixed RK4 steps under ``lax.scan``; returns the final state."""

    def body(y, i):
        y_next, _ = rk4_step(f, t0 + i.astype(dt.dtype) * dt, y, dt, args)
        return y_next, None

    y_final, _ = jax.lax.scan(body, y0, jax.numpy.arange(n_steps))
    return y_final
