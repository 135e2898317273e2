"""Quadrotor 6-DOF rigid-body model, eqs. (1)-(3), Table 1."""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
from jax import Array

from landing_jax.physics.rotations import cross3, euler_rate_matrix, matvec, rotation


class QuadState(NamedTuple):
    """Quadrotor state.

    position: (3,) ``xi_1``, inertial frame (z up), m.
    euler: (3,) ``eta_1 = [phi, theta, psi]``, rad.
    velocity: (3,) ``V_1``, body frame, m/s.
    omega: (3,) ``Omega_1``, body frame, rad/s.
    """

    position: Array
    euler: Array
    velocity: Array
    omega: Array


class QuadParams(NamedTuple):
    """True (plant) parameters, Table 1.

    mass: () ``m_1``, kg.   inertia: (3,) ``diag(I_1)``, kg m^2.
    drag: (3,) ``diag(K_t)``, N s/m.   rot_drag: (3,) ``diag(K_r)``, N m s/rad.
    gravity: () ``g_s``, m/s^2.
    """

    mass: Array
    inertia: Array
    drag: Array
    rot_drag: Array
    gravity: Array


def quad_derivative(
    state: QuadState, params: QuadParams, thrust: Array, torque: Array, force_dist: Array, torque_dist: Array
) -> QuadState:
    """Time derivative of the quadrotor state, eqs. (1) and (2).

    Args:
        thrust: () applied total thrust ``F_total`` along body z, N.
        torque: (3,) applied body torque ``tau``, N m.
        force_dist: (3,) body-frame disturbance force ``d_f``, N.
        torque_dist: (3,) body-frame disturbance torque ``d_m``, N m.
    """
    rot = rotation(state.euler)
    force = jnp.stack([jnp.zeros_like(thrust), jnp.zeros_like(thrust), thrust])
    # eq. (2): m V' + m S(W) V = F - K_t V - m R^T g + d_f
    velocity_dot = (
        -cross3(state.omega, state.velocity)
        + (force - params.drag * state.velocity + force_dist) / params.mass
        - params.gravity * rot[2]  # R^T [0, 0, g] = g (third row of R)
    )
    # eq. (2): I W' + S(W) I W = tau - K_r W + d_m
    omega_dot = (
        torque - params.rot_drag * state.omega + torque_dist - cross3(state.omega, params.inertia * state.omega)
    ) / params.inertia
    return QuadState(
        position=matvec(rot, state.velocity),  # eq. (1)
        euler=matvec(euler_rate_matrix(state.euler), state.omega),  # eq. (1)
        velocity=velocity_dot,
        omega=omega_dot,
    )


def hover_thrust(params: QuadParams) -> Array:
    """Thrust that holds a level hover, ``m_1 g_s``, N."""
    return params.mass * params.gravity
