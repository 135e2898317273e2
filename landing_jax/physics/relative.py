"""Relative motion quantities of eqs. (6)-(8), shared by the controllers.

Everything is evaluated once per vector-field call and passed to the control laws.
"""

from __future__ import annotations

from typing import NamedTuple

import jax

from landing_jax.physics.quadrotor import QuadState
from landing_jax.physics.rotations import (
    EulerTrig,
    Mat3,
    Vec3,
    cross3,
    euler_rate_matrix,
    euler_rate_matrix_inv,
    euler_rate_matrix_inv_dot,
    euler_trig,
    matvec,
    rotation,
    vectors,
)
from landing_jax.physics.vessel import VesselState


class RelativeMotion(NamedTuple):
    """Measured relative quantities (inertial frame unless stated; ``Vec3`` vectors, ``Mat3`` matrices).

    quad_rotation: ``R_t1``.   vessel_rotation: ``R_t2``.
    quad_velocity: ``xi_1' = R_t1 V_1``, m/s.
    position: ``xi = xi_1 - xi_2``, m (or of the deck point ``xi_2 + R_t2 r_d``).   velocity: ``xi'``, m/s.
    euler: ``eta = eta_1 - eta_2``, rad.
    quad_euler_rate: ``eta_1' = R_r1 Omega_1``.   vessel_euler_rate: ``eta_2' = R_r2 Omega_2``.
    quad_rate_inv: ``R_r1^{-1}``.   quad_rate_inv_dot: its time derivative.
    vessel_accel: known vessel acceleration ``R_t2' V_2 + R_t2 V2_bar``, m/s^2 (eq. (8)); of the deck point (D3).
    vessel_rate_accel: ``R_r12' Omega_2 + R_r12 Omega2_bar``, rad/s^2 (eq. (8), MODEL_NOTES 18).
    quad_trig, vessel_trig: sines and cosines of ``eta_1`` and ``eta_2``.
    """

    quad_rotation: Mat3
    vessel_rotation: Mat3
    quad_velocity: Vec3
    position: Vec3
    velocity: Vec3
    euler: Vec3
    quad_euler_rate: Vec3
    vessel_euler_rate: Vec3
    quad_rate_inv: Mat3
    quad_rate_inv_dot: Mat3
    vessel_accel: Vec3
    vessel_rate_accel: Vec3
    quad_trig: EulerTrig
    vessel_trig: EulerTrig


def deck_point(vessel: VesselState, deck_offset: tuple[float, float, float], trig: EulerTrig | None = None
               ) -> tuple[Vec3, Vec3]:
    """Inertial position ``p_d = xi_2 + R_t2 r_d`` (m) and velocity ``R_t2 (V_2 + Omega_2 x r_d)`` (m/s) of
    the deck point ``r_d = deck_offset`` (vessel body frame, m) of a vessel state."""
    vessel = vectors(vessel)
    rot2 = rotation(euler_trig(vessel.euler) if trig is None else trig)
    r = Vec3(*deck_offset)
    return vessel.position + matvec(rot2, r), matvec(rot2, vessel.velocity + cross3(vessel.omega, r))


def relative_motion(
    quad: QuadState, vessel: VesselState, vessel_velocity_bar: Vec3, vessel_omega_bar: Vec3,
    trig: tuple[EulerTrig, EulerTrig] | None = None, deck_offset: tuple[float, float, float] | None = None,
) -> RelativeMotion:
    """Relative kinematics (6) and the known vessel terms of (8) from the two body states.

    ``trig``: ``(euler_trig(quad.euler), euler_trig(vessel.euler))`` when the caller has them already.
    ``deck_offset``: the deck point ``r_d`` (vessel body frame, m; docs/model/deck.md). With it, position,
    velocity and the known acceleration are the deck point's (docs/model/deck.md, eqs. (D1)-(D3)):
    ``xi = xi_1 - (xi_2 + R_t2 r_d)``, ``xi' = xi_1' - R_t2 (V_2 + Omega_2 x r_d)`` and
    ``R_t2 [Omega_2 x V_2 + V2_bar + Omega2_bar x r_d + Omega_2 x (Omega_2 x r_d)]`` (eq. (D3)).
    None (the reference point) is exactly the original code.
    """
    quad, vessel = vectors((quad, vessel))
    trig1, trig2 = (euler_trig(quad.euler), euler_trig(vessel.euler)) if trig is None else trig
    rot1, rot2 = rotation(trig1), rotation(trig2)
    quad_velocity = matvec(rot1, quad.velocity)
    vessel_velocity = matvec(rot2, vessel.velocity)
    quad_euler_rate = matvec(euler_rate_matrix(trig1), quad.omega)
    vessel_euler_rate = matvec(euler_rate_matrix(trig2), vessel.omega)
    rinv = euler_rate_matrix_inv(trig1)
    rinv_dot = euler_rate_matrix_inv_dot(trig1, quad_euler_rate)
    # R_t2' V_2 = R_t2 S(Omega_2) V_2
    vessel_accel = matvec(rot2, cross3(vessel.omega, vessel.velocity) + vessel_velocity_bar)
    vessel_position = vessel.position
    if deck_offset is not None:  # the deck point p_d = xi_2 + R_t2 r_d (eqs. (D1)-(D3))
        r = Vec3(*deck_offset)
        omega_x_r = cross3(vessel.omega, r)
        vessel_position = vessel.position + matvec(rot2, r)
        vessel_velocity = vessel_velocity + matvec(rot2, omega_x_r)
        vessel_accel = matvec(rot2, cross3(vessel.omega, vessel.velocity) + vessel_velocity_bar
                              + cross3(vessel_omega_bar, r) + cross3(vessel.omega, omega_x_r))
    # R_r12' Omega_2 = (R_r1^-1)' R_r2 Omega_2 + R_r1^-1 R_r2' Omega_2; R_r12 = R_r1^-1 R_r2
    _, rr2_dot_omega = jax.jvp(lambda e: matvec(euler_rate_matrix(e), vessel.omega), (vessel.euler,),
                               (vessel_euler_rate,))
    rr2_omega_bar = matvec(euler_rate_matrix(trig2), vessel_omega_bar)
    vessel_rate_accel = matvec(rinv_dot, vessel_euler_rate) + matvec(rinv, rr2_dot_omega + rr2_omega_bar)
    return RelativeMotion(
        quad_rotation=rot1,
        vessel_rotation=rot2,
        quad_velocity=quad_velocity,
        position=quad.position - vessel_position,
        velocity=quad_velocity - vessel_velocity,
        euler=quad.euler - vessel.euler,
        quad_euler_rate=quad_euler_rate,
        vessel_euler_rate=vessel_euler_rate,
        quad_rate_inv=rinv,
        quad_rate_inv_dot=rinv_dot,
        vessel_accel=vessel_accel,
        vessel_rate_accel=vessel_rate_accel,
        quad_trig=trig1,
        vessel_trig=trig2,
    )
