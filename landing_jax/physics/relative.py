"""Relative motion quantities of eqs. (6)-(8), shared by the controllers.

Everything is evaluated once per vector-field call and passed to the control laws.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
from jax import Array

from landing_jax.physics.quadrotor import QuadState
from landing_jax.physics.rotations import (
    cross3,
    euler_rate_matrix,
    euler_rate_matrix_inv,
    euler_rate_matrix_inv_dot,
    matvec,
    rotation,
)
from landing_jax.physics.vessel import VesselState


class RelativeMotion(NamedTuple):
    """Measured relative quantities (inertial frame unless stated).

    quad_rotation: (3, 3) ``R_t1``.   vessel_rotation: (3, 3) ``R_t2``.
    quad_velocity: (3,) ``xi_1' = R_t1 V_1``, m/s.
    position: (3,) ``xi = xi_1 - xi_2``, m.   velocity: (3,) ``xi'``, m/s.
    euler: (3,) ``eta = eta_1 - eta_2``, rad.
    quad_euler_rate: (3,) ``eta_1' = R_r1 Omega_1``.   vessel_euler_rate: (3,) ``eta_2' = R_r2 Omega_2``.
    quad_rate_inv: (3, 3) ``R_r1^{-1}``.   quad_rate_inv_dot: (3, 3) its time derivative.
    vessel_accel: (3,) known vessel acceleration ``R_t2' V_2 + R_t2 V2_bar``, m/s^2 (eq. (8)).
    vessel_rate_accel: (3,) ``R_r12' Omega_2 + R_r12 Omega2_bar``, rad/s^2 (eq. (8), MODEL_NOTES 18).
    """

    quad_rotation: Array
    vessel_rotation: Array
    quad_velocity: Array
    position: Array
    velocity: Array
    euler: Array
    quad_euler_rate: Array
    vessel_euler_rate: Array
    quad_rate_inv: Array
    quad_rate_inv_dot: Array
    vessel_accel: Array
    vessel_rate_accel: Array


def relative_motion(
    quad: QuadState, vessel: VesselState, vessel_velocity_bar: Array, vessel_omega_bar: Array
) -> RelativeMotion:
    """Relative kinematics (6) and the known vessel terms of (8) from the two body states."""
    rot1, rot2 = rotation(quad.euler), rotation(vessel.euler)
    quad_velocity = matvec(rot1, quad.velocity)
    vessel_velocity = matvec(rot2, vessel.velocity)
    quad_euler_rate = matvec(euler_rate_matrix(quad.euler), quad.omega)
    vessel_euler_rate = matvec(euler_rate_matrix(vessel.euler), vessel.omega)
    rinv = euler_rate_matrix_inv(quad.euler)
    rinv_dot = euler_rate_matrix_inv_dot(quad.euler, quad_euler_rate)
    # R_t2' V_2 = R_t2 S(Omega_2) V_2
    vessel_accel = matvec(rot2, cross3(vessel.omega, vessel.velocity) + vessel_velocity_bar)
    # R_r12' Omega_2 = (R_r1^-1)' R_r2 Omega_2 + R_r1^-1 R_r2' Omega_2; R_r12 = R_r1^-1 R_r2
    _, rr2_dot_omega = jax.jvp(lambda e: matvec(euler_rate_matrix(e), vessel.omega), (vessel.euler,),
                               (vessel_euler_rate,))
    rr2_omega_bar = matvec(euler_rate_matrix(vessel.euler), vessel_omega_bar)
    vessel_rate_accel = matvec(rinv_dot, vessel_euler_rate) + matvec(rinv, rr2_dot_omega + rr2_omega_bar)
    return RelativeMotion(
        quad_rotation=rot1,
        vessel_rotation=rot2,
        quad_velocity=quad_velocity,
        position=quad.position - vessel.position,
        velocity=quad_velocity - vessel_velocity,
        euler=quad.euler - vessel.euler,
        quad_euler_rate=quad_euler_rate,
        vessel_euler_rate=vessel_euler_rate,
        quad_rate_inv=rinv,
        quad_rate_inv_dot=rinv_dot,
        vessel_accel=vessel_accel,
        vessel_rate_accel=vessel_rate_accel,
    )
