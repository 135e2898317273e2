"""Geometric tracking control on SE(3) (Lee, Leok and McClamroch, CDC 2010, "Geometric tracking control of
a quadrotor UAV on SE(3)", eqs. (15)-(16) and (11)-(14) there) on the deck-relative motion.

Written in this simulator's frames (inertial z up, ``R = R_t1`` body to inertial, ``b3 = R e3``), with
``e_x = p - p_ref`` and ``e_v = v - v_ref`` the position and velocity errors relative to the deck point
(docs/model/deck.md) and the deck point's known acceleration ``a_deck`` (``rel.vessel_accel``) as the reference
acceleration ``x_d''``:

- ``A = -k_x e_x - k_v e_v + m g e3 + m a_deck``  (Lee's (15) with e3 up), its horizontal part limited to the
  tilt ``max_tilt_rad`` and its vertical part kept above ``0.1 m g`` (the baselines' shared thrust-vector
  limits, ``pid.thrust_vector_limit``; Lee has no tilt limit);
- ``b3d = A / |A|``, ``b2d = b3d x b1c / |b3d x b1c|`` with ``b1c = (cos psi_d, sin psi_d, 0)``,
  ``R_d = [b2d x b3d, b2d, b3d]``; thrust ``f = A . R e3``;
- ``e_R = vee(R_d^T R - R^T R_d) / 2``, ``e_W = Omega - R^T R_d Omega_d``;
  ``M = -k_R e_R - k_W e_W + Omega x J Omega`` (Lee's (16) with ``Omega_d = Omega_d' = 0``: the desired
  attitude's own rate and acceleration are neglected, as in most flown implementations);
- then eq. (9) on ``f`` and ``M``.

The law is stateless (Lee's has no integral term), so a steady disturbance force ``d`` leaves the position
offset ``d / k_x`` (tested). ``mass_kg`` and ``inertia_kg_m2`` are the model the law uses (Table 1).
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
from jax import Array

from landing_jax.control.common import SaturationBounds, safe_norm, saturate
from landing_jax.control.interface import Measurements, phase_reference
from landing_jax.control.pid import thrust_vector_limit
from landing_jax.control.rpc import ControlOutput
from landing_jax.physics.rotations import Mat3, Vec3, arcsin, cross3, dot3, sincos, vectors


class GeometricGains(NamedTuple):
    """Gains of the SE(3) controller, () arrays except ``inertia_kg_m2`` (3,).

    k_x: N/m.   k_v: N s/m.   k_R: N m/rad.   k_W: N m s/rad.   max_tilt_rad: rad.
    descent_speed_mps: m/s.   mass_kg: kg.   inertia_kg_m2: (3,) kg m^2.
    """

    k_x: Array
    k_v: Array
    k_R: Array
    k_W: Array
    max_tilt_rad: Array
    descent_speed_mps: Array
    mass_kg: Array
    inertia_kg_m2: Array


class GeometricState(NamedTuple):
    """The law is stateless; one unused () scalar keeps the state a non-empty NamedTuple (held at 0)."""

    unused: Array


def _columns(b1: Vec3, b2: Vec3, b3: Vec3) -> Mat3:
    """The matrix with columns b1, b2, b3 (as ``Mat3`` rows)."""
    return Mat3(Vec3(b1.x, b2.x, b3.x), Vec3(b1.y, b2.y, b3.y), Vec3(b1.z, b2.z, b3.z))


def _normalise(v: Vec3) -> Vec3:
    n = safe_norm(v)
    return v / jnp.where(n > 0, n, 1.0)


def _euler_of(r: Mat3) -> Vec3:
    """Roll-pitch-yaw of ``R_t`` (eq. (1)): theta = -asin(R31), phi, psi from the third row and first column
    (for the diagnostics' desired attitude only)."""
    pitch = -arcsin(jnp.clip(r.r2.x, -0.999999, 0.999999))
    roll = jnp.arctan2(r.r2.y, r.r2.z)
    yaw = jnp.arctan2(r.r1.x, r.r0.x)
    return Vec3(roll, pitch, yaw)


def geometric_init(gains: GeometricGains, estimates, meas: Measurements, bounds: SaturationBounds,
                   phase: str) -> GeometricState:
    return GeometricState(jnp.zeros_like(meas.gravity))


def geometric_law(state: GeometricState, meas: Measurements, gains: GeometricGains, bounds: SaturationBounds,
                  phase: str) -> tuple[ControlOutput, GeometricState]:
    """Evaluate Lee et al.'s law: commands, eq. (9) inputs, desired attitude, zero state derivative."""
    g, rel = gains, meas.rel
    quad = vectors(meas.quad)
    p_ref, v_ref, z_weight, yaw = phase_reference(meas, phase, g.descent_speed_mps)
    e_x = rel.position - p_ref
    e_x = e_x._replace(z=z_weight * e_x.z)
    e_v = rel.velocity - v_ref
    zero = jnp.zeros_like(meas.gravity)
    a_cmd = -g.k_x * e_x - g.k_v * e_v + g.mass_kg * (rel.vessel_accel + Vec3(zero, zero, meas.gravity))  # (15)
    a_cmd = thrust_vector_limit(a_cmd, g.mass_kg, meas.gravity, g.max_tilt_rad, bounds)
    rot = rel.quad_rotation
    b3d = _normalise(a_cmd)
    sy, cy = sincos(yaw)
    b1c = Vec3(cy, sy, zero)
    b2d = _normalise(cross3(b3d, b1c))
    b1d = cross3(b2d, b3d)
    rot_d = _columns(b1d, b2d, b3d)
    thrust_cmd = dot3(a_cmd, rot.column(2))
    # (R_d^T R)_ij = b_i^d . r_j, r_j the columns of R
    r_cols = (rot.column(0), rot.column(1), rot.column(2))
    d_cols = (b1d, b2d, b3d)
    m = [[dot3(d_cols[i], r_cols[j]) for j in range(3)] for i in range(3)]  # R_d^T R
    # vee(M - M^T) / 2 with M = R_d^T R (then R^T R_d = M^T)
    e_r = Vec3(0.5 * (m[2][1] - m[1][2]), 0.5 * (m[0][2] - m[2][0]), 0.5 * (m[1][0] - m[0][1]))
    w = quad.omega
    e_w = w  # Omega_d = 0
    torque_cmd = -g.k_R * e_r - g.k_W * e_w + cross3(w, g.inertia_kg_m2 * w)  # (16)
    thrust, torque = saturate(thrust_cmd, torque_cmd, bounds)  # eq. (9)
    return ControlOutput(thrust_cmd, torque_cmd, thrust, torque, _euler_of(rot_d)), GeometricState(zero)


def geometric_fastest_mode(gains: GeometricGains, inertia: Array, mass: Array) -> Array:
    """1/s: the fastest root of the linearised attitude and position loops,
    ``J s^2 + k_W s + k_R`` and ``m s^2 + k_v s + k_x`` (the larger root magnitude of each), with the plant's
    ``inertia`` (3,) and ``mass``."""
    j = jnp.min(jnp.asarray(inertia))

    def fastest(a, b, c):  # max |root| of a s^2 + b s + c
        disc = b * b - 4 * a * c
        real = (b + jnp.sqrt(jnp.maximum(disc, 0.0))) / (2 * a)
        return jnp.where(disc >= 0, real, jnp.sqrt(c / a))

    return jnp.maximum(fastest(j, gains.k_W, gains.k_R), fastest(mass, gains.k_v, gains.k_x))
