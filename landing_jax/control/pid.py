"""Cascaded PID as multicopter flight stacks fly it (PX4's ``mc_pos_control`` / ``mc_att_control`` /
``mc_rate_control`` structure): position P -> velocity PID with anti-windup -> attitude P -> rate PID.

All on the deck-relative motion (docs/model/deck.md): position and velocity relative to the deck point, the deck
point's known acceleration as feed-forward. Per step of the cascade (inertial frame, z up):

1. position P: ``v_sp = v_ref + w k_p,pos (p_ref - p)``, the horizontal norm clipped to ``max_velocity_xy``
   and z to ``max_velocity_z`` (descent: ``v_ref = (0, 0, -descent_speed)``, no z position feedback);
2. velocity PID: ``a_sp = k_p,vel e_v + I - k_d,vel a_hat`` with ``e_v = v_sp - v``, D on the measured
   acceleration ``a_hat`` (a first-order "dirty" derivative of ``v`` at ``derivative_cutoff_radps``),
   the thrust vector ``F = m (a_sp + a_deck + g e3)``; its vertical part clipped to
   ``[0.1 m g, thrust_max]``, its horizontal part to the tilt ``max_tilt_rad`` and the thrust left
   (PX4's priority to the vertical); tracking anti-windup (PX4's ARW):
   ``I' = k_i,vel (e_v + (a_lim - a_sp) / k_p,vel)`` with ``a_lim`` the acceleration of the limited ``F``;
3. attitude: ``eta_d`` from ``F`` and the yaw by eq. (19) (the RPC's extraction, ``desired_attitude``),
   the collective thrust ``F . b3`` (along the current body z axis); attitude P on the Euler-angle error
   (yaw wrapped): ``Omega_sp = R_r^{-1} diag(k_att, k_att, k_att,yaw) (eta_d - eta)``, clipped to
   ``max_rate_radps`` per axis;
4. rate PID: ``alpha = k_p,rate e_w + I_w - k_d,rate w_hat'`` with ``e_w = Omega_sp - Omega``,
   ``tau_0 = I_m alpha + Omega x I_m Omega`` (the gyroscopic term as feed-forward), then eq. (9);
   tracking anti-windup ``I_w' = k_i,rate (e_w + (alpha_sat - alpha) / k_p,rate)`` with ``alpha_sat`` the
   angular acceleration of the saturated torque.

``mass_kg`` and ``inertia_kg_m2`` are the nominal model the law uses (Table 1 by default; the
integrators absorb a mismatch). Default gains: PX4's defaults where they are in SI units (MPC_XY_P 0.95,
MPC_Z_P 1.0, MPC_XY_VEL_P_ACC 1.8, MPC_XY_VEL_I_ACC 0.4, MPC_XY_VEL_D_ACC 0.2, MPC_Z_VEL_P_ACC 4.0,
MPC_Z_VEL_I_ACC 2.0, MC_ROLL_P 6.5, MC_YAW_P 2.8), the rate loop scaled to this airframe's inertia
(docs/guide/controllers.md).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax.numpy as jnp
from jax import Array

from landing_jax.control.common import SaturationBounds, safe_norm, saturate
from landing_jax.control.interface import Measurements, phase_reference
from landing_jax.control.rpc import ControlOutput, desired_attitude
from landing_jax.physics.rotations import Vec3, cross3, dot3, map3, matvec, vec3, vectors


class PIDGains(NamedTuple):
    """Cascaded PID gains, () arrays except ``inertia_kg_m2`` (3,).

    kp_pos_xy, kp_pos_z: 1/s.   max_velocity_xy, max_velocity_z: m/s.
    kp_vel_xy, kp_vel_z: 1/s.   ki_vel_xy, ki_vel_z: 1/s^2.   kd_vel_xy, kd_vel_z: dimensionless.
    derivative_cutoff_radps: rad/s (the dirty-derivative filters of both D terms).
    max_tilt_rad: rad.   k_att, k_att_yaw: 1/s.   max_rate_radps: rad/s.
    kp_rate: 1/s.   ki_rate: 1/s^2.   kd_rate: dimensionless.
    descent_speed_mps: m/s.   mass_kg: kg.   inertia_kg_m2: (3,) kg m^2.
    """

    kp_pos_xy: Array
    kp_pos_z: Array
    max_velocity_xy: Array
    max_velocity_z: Array
    kp_vel_xy: Array
    kp_vel_z: Array
    ki_vel_xy: Array
    ki_vel_z: Array
    kd_vel_xy: Array
    kd_vel_z: Array
    derivative_cutoff_radps: Array
    max_tilt_rad: Array
    k_att: Array
    k_att_yaw: Array
    max_rate_radps: Array
    kp_rate: Array
    ki_rate: Array
    kd_rate: Array
    descent_speed_mps: Array
    mass_kg: Array
    inertia_kg_m2: Array


class PIDState(NamedTuple):
    """PID state (``Vec3`` each inside the closed loop, (3,) arrays in results).

    velocity_integral: ``I``, m/s^2 (inertial).   velocity_filter: low-passed relative velocity, m/s.
    rate_integral: ``I_w``, rad/s^2 (body).   rate_filter: low-passed body rate, rad/s.
    """

    velocity_integral: Array
    velocity_filter: Array
    rate_integral: Array
    rate_filter: Array


def _xyz(xy: Array, z: Array) -> Vec3:
    return Vec3(xy, xy, z)


def _clip_norm_xy(v: Vec3, limit: Array) -> Vec3:
    """``v`` with its horizontal part scaled down to norm ``limit`` (z kept)."""
    norm = safe_norm(Vec3(v.x, v.y, jnp.zeros_like(v.x)))
    scale = jnp.where(norm > limit, limit / jnp.where(norm > 0, norm, 1.0), 1.0)
    return Vec3(v.x * scale, v.y * scale, v.z)


def _wrap(angle: Array) -> Array:
    return jnp.remainder(angle + math.pi, 2.0 * math.pi) - math.pi


def pid_init(gains: PIDGains, estimates, meas: Measurements, bounds: SaturationBounds, phase: str) -> PIDState:
    """Integrators at zero, derivative filters at the measured relative velocity and body rate (no kick)."""
    rel, quad = meas.rel, vectors(meas.quad)
    zero = jnp.zeros_like(meas.gravity)
    z3 = Vec3(zero, zero, zero)
    return PIDState(z3, vec3(rel.velocity), z3, vec3(quad.omega))


def thrust_vector_limit(force: Vec3, mass: Array, gravity: Array, max_tilt: Array,
                        bounds: SaturationBounds) -> Vec3:
    """PX4's thrust-vector limits: z in ``[0.1 m g, thrust_max]``, horizontal within the tilt and the rest."""
    fz = jnp.clip(force.z, 0.1 * mass * gravity, bounds.thrust_max)
    room = jnp.sqrt(jnp.maximum(bounds.thrust_max**2 - fz**2, 0.0))
    limit = jnp.minimum(fz * jnp.tan(max_tilt), room)
    return _clip_norm_xy(Vec3(force.x, force.y, fz), limit)


def pid_law(state: PIDState, meas: Measurements, gains: PIDGains, bounds: SaturationBounds,
            phase: str) -> tuple[ControlOutput, PIDState]:
    """Evaluate the cascade: commands, eq. (9) inputs, desired attitude and the state derivative."""
    g, rel = gains, meas.rel
    quad, state = vectors((meas.quad, state))
    p_ref, v_ref, z_weight, yaw = phase_reference(meas, phase, g.descent_speed_mps)
    # 1. position P
    v_sp = v_ref + _xyz(g.kp_pos_xy, z_weight * g.kp_pos_z) * (p_ref - rel.position)
    v_sp = _clip_norm_xy(v_sp, g.max_velocity_xy)
    v_sp = v_sp._replace(z=jnp.clip(v_sp.z, -g.max_velocity_z, g.max_velocity_z))
    # 2. velocity PID, D on the measured (filtered) acceleration
    e_v = v_sp - rel.velocity
    acc_hat = g.derivative_cutoff_radps * (rel.velocity - state.velocity_filter)
    kp_v = _xyz(g.kp_vel_xy, g.kp_vel_z)
    a_sp = kp_v * e_v + state.velocity_integral - _xyz(g.kd_vel_xy, g.kd_vel_z) * acc_hat
    gravity_up = Vec3(jnp.zeros_like(meas.gravity), jnp.zeros_like(meas.gravity), meas.gravity)
    feed = rel.vessel_accel + gravity_up
    force = thrust_vector_limit(g.mass_kg * (a_sp + feed), g.mass_kg, meas.gravity, g.max_tilt_rad, bounds)
    a_lim = force / g.mass_kg - feed
    # 3. attitude P
    eta_d = desired_attitude(force, yaw, g.max_tilt_rad)  # eq. (19)
    thrust_cmd = dot3(force, rel.quad_rotation.column(2))
    att_err = eta_d - quad.euler
    att_err = att_err._replace(z=_wrap(att_err.z))
    rate_sp = matvec(rel.quad_rate_inv, Vec3(g.k_att, g.k_att, g.k_att_yaw) * att_err)
    rate_sp = map3(lambda c: jnp.clip(c, -g.max_rate_radps, g.max_rate_radps), rate_sp)
    # 4. rate PID
    w = quad.omega
    e_w = rate_sp - w
    rate_dot_hat = g.derivative_cutoff_radps * (w - state.rate_filter)
    alpha = g.kp_rate * e_w + state.rate_integral - g.kd_rate * rate_dot_hat
    gyro = cross3(w, g.inertia_kg_m2 * w)
    torque_cmd = alpha * g.inertia_kg_m2 + gyro
    thrust, torque = saturate(thrust_cmd, torque_cmd, bounds)  # eq. (9)
    alpha_sat = (torque - gyro) / g.inertia_kg_m2
    state_dot = PIDState(
        velocity_integral=_xyz(g.ki_vel_xy, g.ki_vel_z) * (e_v + (a_lim - a_sp) / kp_v),
        velocity_filter=g.derivative_cutoff_radps * (rel.velocity - state.velocity_filter),
        rate_integral=g.ki_rate * (e_w + (alpha_sat - alpha) / g.kp_rate),
        rate_filter=g.derivative_cutoff_radps * (w - state.rate_filter),
    )
    return ControlOutput(thrust_cmd, torque_cmd, thrust, torque, eta_d), state_dot


def pid_fastest_mode(gains: PIDGains, inertia: Array, mass: Array) -> Array:
    """1/s: the fastest of the rate loop ``kp_rate`` (times the model-to-plant inertia ratio), the attitude
    loop, the velocity loops and the derivative filters."""
    ratio = jnp.max(jnp.asarray(gains.inertia_kg_m2) / jnp.asarray(inertia))
    mass_ratio = gains.mass_kg / mass
    return jnp.max(jnp.stack([gains.kp_rate * ratio, gains.k_att, gains.k_att_yaw,
                              gains.kp_vel_z * mass_ratio, gains.kp_vel_xy * mass_ratio,
                              gains.derivative_cutoff_radps]))


def pid_project(values: dict[str, float]) -> dict[str, float]:
    """``tune``'s projection for the PID: keep the cascade separated (each inner loop at least twice as
    fast as the loop it serves: ``kp_rate >= 2 k_att``, ``k_att >= 2 kp_vel``, ``kp_vel >= 2 kp_pos`` per
    axis, raising the inner gain) and the derivative filter above the rate loop; no Lyapunov condition is
    claimed (the cascade is tuned by bandwidth separation, not by Theorem 1/2)."""
    out = dict(values)
    # outermost first, so that a raised gain is seen by the loop inside it
    for inner, outer in (("kp_vel_xy", "kp_pos_xy"), ("kp_vel_z", "kp_pos_z"), ("k_att", "kp_vel_xy"),
                         ("kp_rate", "k_att"), ("kp_rate", "k_att_yaw"), ("derivative_cutoff_radps", "kp_rate")):
        if inner in out and outer in out:
            out[inner] = max(out[inner], 2.0 * out[outer])
    return out
