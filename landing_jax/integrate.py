"""Fixed-step classical Runge-Kutta (RK4) for vector fields ``f(t, y, args) -> (dy, aux)``.

``y`` and ``dy`` are pytrees of the same structure; ``aux`` is whatever the vector field reports
at the first stage (used for recording diagnostics without a fifth evaluation).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import jax
from jax import Array

VectorField = Callable[[Array, Any, Any], tuple[Any, Any]]


def _axpy(a: Array, x: Any, y: Any) -> Any:
    return jax.tree_util.tree_map(lambda xi, yi: yi + a * xi, x, y)


def rk4_step(f: VectorField, t: Array, y: Any, dt: Array, args: Any) -> tuple[Any, Any]:
    """One RK4 step from ``(t, y)`` over ``dt``; returns ``(y_next, aux at (t, y))``."""
    k1, aux = f(t, y, args)
    k2, _ = f(t + 0.5 * dt, _axpy(0.5 * dt, k1, y), args)
    k3, _ = f(t + 0.5 * dt, _axpy(0.5 * dt, k2, y), args)
    k4, _ = f(t + dt, _axpy(dt, k3, y), args)
    y_next = jax.tree_util.tree_map(
        lambda yi, a, b, c, d: yi + dt / 6.0 * (a + 2.0 * b + 2.0 * c + d), y, k1, k2, k3, k4
    )
    return y_next, aux


def integrate(f: VectorField, t0: Array, y0: Any, dt: Array, n_steps: int, args: Any) -> Any:
    """Integrate ``n_steps`` fixed RK4 steps under ``lax.scan``; returns the final state."""

    def body(y, i):
        y_next, _ = rk4_step(f, t0 + i.astype(dt.dtype) * dt, y, dt, args)
        return y_next, None

    y_final, _ = jax.lax.scan(body, y0, jax.numpy.arange(n_steps))
    return y_final
