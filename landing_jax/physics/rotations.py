"""Rotation matrices of Section 3 (roll-pitch-yaw Euler angles ``[phi, theta, psi]`` in rad).

``rotation(eta)`` is ``R_t`` (body to inertial, eq. (1)); ``euler_rate_matrix(eta)`` is ``R_r``
(body rates to Euler rates, eq. (1)); ``euler_rate_matrix_inv(eta)`` is ``R_r^{-1}`` and
``euler_rate_matrix_inv_dot(eta, eta_dot)`` its time derivative along ``eta_dot`` (MODEL_NOTES 16).
All functions act on one sample: ``eta`` is (3,), matrices are (3, 3).
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array


def sincos(x: Array) -> tuple[Array, Array]:
    """``(sin x, cos x)``: the one place the models take sines and cosines.

    (A vectorisable float32 polynomial was tried here and measured no faster inside the fused step
    than XLA's own ``sin``/``cos``; see the README's performance notes.)
    """
    return jnp.sin(x), jnp.cos(x)


def sin(x: Array) -> Array:
    """``sin x`` through :func:`sincos`."""
    return sincos(x)[0]


def cos(x: Array) -> Array:
    """``cos x`` through :func:`sincos`."""
    return sincos(x)[1]


def matvec(m: Array, v: Array) -> Array:
    """``m @ v`` for a (3, 3) matrix, written elementwise.

    A fixed summation order makes results independent of the batch size (XLA may lower a batched
    ``dot`` differently for different batch shapes), and is faster than a dot for 3 x 3 on CPU.
    """
    return m[:, 0] * v[0] + m[:, 1] * v[1] + m[:, 2] * v[2]


def rmatvec(m: Array, v: Array) -> Array:
    """``m.T @ v`` for a (3, 3) matrix, written elementwise."""
    return m[0] * v[0] + m[1] * v[1] + m[2] * v[2]


def dot3(a: Array, b: Array) -> Array:
    """``a . b`` for (3,) vectors in a fixed order."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross3(a: Array, b: Array) -> Array:
    """``a x b`` along axis 0, component-wise (works for (3,) and batch-last (3, B) arrays)."""
    return jnp.stack([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def skew(w: Array) -> Array:
    """Skew-symmetric matrix ``S(w)`` with ``S(w) a = w x a``; ``w`` (3,) -> (3, 3)."""
    zero = jnp.zeros_like(w[0])
    return jnp.stack([
        jnp.stack([zero, -w[2], w[1]]),
        jnp.stack([w[2], zero, -w[0]]),
        jnp.stack([-w[1], w[0], zero]),
    ])


def rotation(eta: Array) -> Array:
    """Body-to-inertial rotation ``R_t(eta)`` of eq. (1); (3,) rad -> (3, 3)."""
    sphi, cphi = sincos(eta[0])
    sth, cth = sincos(eta[1])
    spsi, cpsi = sincos(eta[2])
    return jnp.stack([
        jnp.stack([cth * cpsi, sth * cpsi * sphi - spsi * cphi, sth * cpsi * cphi + spsi * sphi]),
        jnp.stack([cth * spsi, sth * spsi * sphi + cpsi * cphi, sth * spsi * cphi - cpsi * sphi]),
        jnp.stack([-sth, cth * sphi, cth * cphi]),
    ])


def euler_rate_matrix(eta: Array) -> Array:
    """``R_r(eta)`` of eq. (1): Euler rates = ``R_r`` @ body rates; (3,) rad -> (3, 3)."""
    sphi, cphi = sincos(eta[0])
    sth, cth = sincos(eta[1])
    secth = 1.0 / cth
    tth = sth * secth
    one, zero = jnp.ones_like(sphi), jnp.zeros_like(sphi)
    return jnp.stack([
        jnp.stack([one, sphi * tth, cphi * tth]),
        jnp.stack([zero, cphi, -sphi]),
        jnp.stack([zero, sphi * secth, cphi * secth]),
    ])


def euler_rate_matrix_inv(eta: Array) -> Array:
    """``R_r(eta)^{-1}``: body rates = ``R_r^{-1}`` @ Euler rates; (3,) rad -> (3, 3)."""
    sphi, cphi = sincos(eta[0])
    sth, cth = sincos(eta[1])
    one, zero = jnp.ones_like(sphi), jnp.zeros_like(sphi)
    return jnp.stack([
        jnp.stack([one, zero, -sth]),
        jnp.stack([zero, cphi, sphi * cth]),
        jnp.stack([zero, -sphi, cphi * cth]),
    ])


def euler_rate_matrix_inv_dot(eta: Array, eta_dot: Array) -> Array:
    """Time derivative of ``R_r(eta)^{-1}`` along ``eta_dot`` (MODEL_NOTES 16); (3,), (3,) -> (3, 3)."""
    sphi, cphi = sincos(eta[0])
    sth, cth = sincos(eta[1])
    dphi, dth = eta_dot[0], eta_dot[1]
    zero = jnp.zeros_like(sphi)
    return jnp.stack([
        jnp.stack([zero, zero, -cth * dth]),
        jnp.stack([zero, -sphi * dphi, cphi * cth * dphi - sphi * sth * dth]),
        jnp.stack([zero, -cphi * dphi, -sphi * cth * dphi - cphi * sth * dth]),
    ])
