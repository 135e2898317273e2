"""Landing-gear contact against a moving, tilting deck plane (docs/model/contact.md).

Each foot ``i`` sits at ``r_i`` in the drone's body frame (m). The deck is the plane through the helideck point
``p_d = xi_2 + R_t2 r_d`` with normal ``n = R_t2 e_3`` (the vessel's body z axis, inertial frame). Per foot:

* clearance ``h_i = (xi_1 + R_t1 r_i - p_d) . n`` (m; penetration ``delta_i = -h_i``), eq. (C1);
* relative velocity ``u_i = R_t1 (V_1 + Omega_1 x r_i) - [R_t2 V_2 + w_2 x (p_i - xi_2)]`` with ``w_2 = R_t2
  Omega_2`` (m/s, inertial), its normal part ``u_n = u_i . n`` and tangential part ``u_t = u_i - u_n n``, (C2);
* normal force (Kelvin-Voigt spring-damper, while ``h_i < 0``) ``N_i = -k h_i - c u_n`` (N), (C3);
* Coulomb friction regularised smoothly, ``F_t = -mu max(N_i, 0) u_t / sqrt(|u_t|^2 + eps^2)`` (N), (C4);
* both only where the foot is over the deck: within ``deck_radius`` of the helideck point in the deck plane.

The wrench on the drone is the sum of ``N_i n + F_t`` at the feet, returned in the body frame (force N, torque
about the centre of mass N m). Pure functions of one sample (``Vec3`` of () scalars, each foot's quantities (n,)
arrays); nothing here depends on the closed loop.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
from jax import Array

from landing_jax.physics.quadrotor import QuadState
from landing_jax.physics.rotations import Vec3, cross3, dot3, matvec, rotation, vectors
from landing_jax.physics.vessel import VesselState


class GearParams(NamedTuple):
    """The landing gear and the deck surface (() arrays unless stated).

    feet: (n, 3) foot positions in the body frame, m (x forward, y left, z up: the feet have z < 0).
    stiffness: normal stiffness k of one foot, N/m.   damping: normal damping c of one foot, N s/m.
    friction: Coulomb coefficient mu of foot on deck.   friction_velocity: regularisation width eps, m/s (C4).
    deck_radius: the deck's extent, m: a foot farther than this from the helideck point, in the deck plane, is over
        the sea and feels no force (the plane is not infinite).
    """

    feet: Array
    stiffness: Array
    damping: Array
    friction: Array
    friction_velocity: Array
    deck_radius: Array


class GearContact(NamedTuple):
    """One evaluation of the gear: ``force`` and ``torque`` (``Vec3``, body frame, N and N m about the centre of
    mass), ``normal`` ((n,) N, each foot's normal force, 0 when clear), ``clearance`` ((n,) m, eq. (C1)),
    ``normal_axis`` (``Vec3``, the deck normal, inertial), ``deck_velocity`` (``Vec3`` m/s: the deck's velocity
    at the centre of mass's position, inertial), ``on_deck`` ((n,) bool: the foot is over the deck) and
    ``normal_speed`` ((n,) m/s: each foot's velocity relative to the deck along the normal, ``u_n`` of (C2); < 0
    approaching)."""

    force: Vec3
    torque: Vec3
    normal: Array
    clearance: Array
    normal_axis: Vec3
    deck_velocity: Vec3
    on_deck: Array
    normal_speed: Array


def _scaled(v: Vec3, s: Array) -> Vec3:
    """``v s`` for a per-foot (n,) array ``s`` (``Vec3`` arithmetic takes scalars and (3,) arrays only)."""
    return Vec3(v.x * s, v.y * s, v.z * s)


def transpose_apply(m, v: Vec3) -> Vec3:
    """``m^T v`` (``Mat3`` ``m``) for a ``Vec3`` of per-foot (n,) components."""
    return Vec3(m.r0.x * v.x + m.r1.x * v.y + m.r2.x * v.z, m.r0.y * v.x + m.r1.y * v.y + m.r2.y * v.z,
                m.r0.z * v.x + m.r1.z * v.y + m.r2.z * v.z)


def deck_normal(vessel_rotation) -> Vec3:
    """The deck normal ``n = R_t2 e_3`` (inertial) from the vessel's rotation ``R_t2`` (``Mat3``)."""
    return vessel_rotation.column(2)


def deck_velocity_at(vessel: VesselState, vessel_rotation, point: Vec3) -> Vec3:
    """Inertial velocity (m/s) of the deck's material point at inertial position ``point`` (m):
    ``R_t2 V_2 + (R_t2 Omega_2) x (point - xi_2)``."""
    omega = matvec(vessel_rotation, vessel.omega)
    return matvec(vessel_rotation, vessel.velocity) + cross3(omega, point - vessel.position)


def gear_contact(quad: QuadState, vessel: VesselState, deck_offset: tuple[float, float, float] | None,
                 gear: GearParams) -> GearContact:
    """The gear's wrench on the drone, eqs. (C1)-(C4), for one sample's drone and vessel states (``deck_offset``:
    the helideck point ``r_d`` in the vessel body frame, m; None = the vessel's reference point)."""
    quad, vessel = vectors(quad), vectors(vessel)
    rq, rv = rotation(quad.euler), rotation(vessel.euler)
    feet = Vec3(gear.feet[:, 0], gear.feet[:, 1], gear.feet[:, 2])  # (n,) each
    deck = vessel.position if deck_offset is None else vessel.position + matvec(rv, Vec3(*deck_offset))
    n = deck_normal(rv)
    arm = matvec(rq, feet)  # R_t1 r_i, inertial (n,)
    foot = quad.position + arm
    foot_velocity = matvec(rq, quad.velocity + cross3(quad.omega, feet))
    offset = foot - deck
    clearance = dot3(offset, n)  # (C1)
    on_deck = dot3(offset, offset) - clearance**2 <= gear.deck_radius**2  # in-plane distance within the deck
    u = foot_velocity - deck_velocity_at(vessel, rv, foot)  # (C2)
    u_n = dot3(u, n)
    u_t = u - _scaled(n, u_n)
    touching = (clearance < 0) & on_deck
    normal = jnp.where(touching, -gear.stiffness * clearance - gear.damping * u_n, 0.0)  # (C3)
    scale = gear.friction * jnp.maximum(normal, 0.0) / jnp.sqrt(dot3(u_t, u_t) + gear.friction_velocity**2)
    force_i = _scaled(n, normal) - _scaled(u_t, scale)  # (C3) + (C4), inertial, (n,)
    body_i = transpose_apply(rq, force_i)  # R_t1^T F_i
    torque_i = cross3(feet, body_i)
    force = Vec3(*(jnp.sum(c, axis=-1) for c in body_i))
    torque = Vec3(*(jnp.sum(c, axis=-1) for c in torque_i))
    return GearContact(force, torque, normal, clearance, n, deck_velocity_at(vessel, rv, quad.position), on_deck,
                       u_n)


# The substep band (docs/model/contact.md, "Substeps"): a step is refined when a foot within the deck's radius plus
# SUBSTEP_REACH_M may touch during it: its clearance, carried on at twice its normal closing speed over the step,
# falls below SUBSTEP_BAND_M (the factor 2 and the band cover the accelerations inside a step: 0.5 a dt^2 is 4 mm at
# 2 g and 20 ms).
SUBSTEP_BAND_M = 0.02
SUBSTEP_REACH_M = 0.25


def may_touch(quad: QuadState, vessel: VesselState, deck_offset: tuple[float, float, float] | None,
              gear: GearParams, dt: Array, band: float = SUBSTEP_BAND_M, reach: float = SUBSTEP_REACH_M) -> Array:
    """() bool: a foot may reach the deck during the step of ``dt`` s from this state (its clearance, carried on
    at twice its closing speed over ``dt``, below ``band`` m), or touches it now; the feet beyond the deck's radius
    plus ``reach`` m do not count. The defaults are the substep band; ``GEAR_MARGIN_M`` for both gives the test
    of the gear's evaluation (docs/model/contact.md, "When the gear is evaluated")."""
    wide = gear_contact(quad, vessel, deck_offset, gear._replace(deck_radius=gear.deck_radius + reach))
    ahead = wide.clearance + 2.0 * dt * jnp.minimum(wide.normal_speed, 0.0)
    return jnp.any(wide.on_deck & (ahead < band))


# When the gear is evaluated (docs/model/contact.md): a sample that has not touched and whose feet are all farther
# than GEAR_MARGIN_M from the deck (carried on at twice their closing speed over the step), or beyond the deck's
# radius plus GEAR_MARGIN_M, feels no gear force anywhere inside its RK4 step: an RK4 stage's state is the step's
# start plus at most a step's motion (a foot would need 200 m/s at 2.5 ms, or an acceleration of 5000 m/s^2 over
# 20 ms, to close it), so its step is integrated without the gear (force and torque exactly 0, thrust factor 1).
GEAR_MARGIN_M = 1.0


def clearance_ahead(quad: QuadState, vessel: VesselState, deck_offset: tuple[float, float, float] | None,
                    gear: GearParams, dt: Array, band: float = GEAR_MARGIN_M,
                    reach: float = GEAR_MARGIN_M) -> tuple[Array, Array]:
    """``(lowest_clearance(gear_contact(...)), may_touch(..., dt, band, reach))`` from one evaluation of the feet's
    clearances (C1) and closing speeds (C2) (one pair of rotations instead of two): () m and () bool, the same
    arithmetic as each, so the same numbers bit for bit."""
    quad, vessel = vectors(quad), vectors(vessel)
    rq, rv = rotation(quad.euler), rotation(vessel.euler)
    feet = Vec3(gear.feet[:, 0], gear.feet[:, 1], gear.feet[:, 2])  # (n,) each
    deck = vessel.position if deck_offset is None else vessel.position + matvec(rv, Vec3(*deck_offset))
    n = deck_normal(rv)
    foot = quad.position + matvec(rq, feet)
    foot_velocity = matvec(rq, quad.velocity + cross3(quad.omega, feet))
    offset = foot - deck
    clearance = dot3(offset, n)  # (C1)
    plane = dot3(offset, offset) - clearance**2  # squared in-plane distance from the helideck point
    low = jnp.min(jnp.where(plane <= gear.deck_radius**2, clearance, 1e3), axis=-1)
    u_n = dot3(foot_velocity - deck_velocity_at(vessel, rv, foot), n)  # (C2)
    ahead = clearance + 2.0 * dt * jnp.minimum(u_n, 0.0)
    near = jnp.any((plane <= (gear.deck_radius + reach) ** 2) & (ahead < band))
    return low, near


def lowest_clearance(contact: GearContact) -> Array:
    """() m: the lowest clearance of the feet over the deck (a foot over the sea counts as 1 km clear)."""
    return jnp.min(jnp.where(contact.on_deck, contact.clearance, 1e3), axis=-1)


def thrust_factor(t: Array, t_contact: Array, ramp_time: Array) -> Array:
    """() in [0, 1]: the fraction of the commanded thrust and torques kept at time ``t`` (s) after the first
    contact at ``t_contact`` (s; +inf before it): 1 before, a linear ramp to 0 over ``ramp_time`` (s), and 0 at
    once for ``ramp_time = 0`` (a motor cut)."""
    after = t >= t_contact
    elapsed = jnp.where(after, t - t_contact, 0.0)
    ramp = jnp.clip(1.0 - elapsed / jnp.where(ramp_time > 0, ramp_time, 1.0), 0.0, 1.0)
    return jnp.where(after, jnp.where(ramp_time > 0, ramp, 0.0), 1.0)


def spring_energy(clearance: Array, stiffness: Array) -> Array:
    """() J: the energy stored in the feet's springs, ``sum k h_i^2 / 2`` over the feet in contact."""
    return jnp.sum(jnp.where(clearance < 0, 0.5 * stiffness * clearance**2, 0.0), axis=-1)


def restitution(zeta: float) -> float:
    """The linear spring-damper's coefficient of restitution ``exp(-zeta pi / sqrt(1 - zeta^2))`` (0 <= zeta < 1):
    the rebound speed over the impact speed of a mass on it (contact ending at zero penetration)."""
    import math

    return math.exp(-zeta * math.pi / math.sqrt(1.0 - zeta**2))


def support_polygon(feet_xy) -> list[int]:
    """Indices of the feet on the convex hull of their (n, 2) body-frame (x, y) positions, counter-clockwise
    (NumPy, host side; Andrew's monotone chain)."""
    import numpy as np

    pts = np.asarray(feet_xy, float)
    order = sorted(range(len(pts)), key=lambda i: (pts[i, 0], pts[i, 1]))

    def cross(o, a, b):
        return (pts[a, 0] - pts[o, 0]) * (pts[b, 1] - pts[o, 1]) - (pts[a, 1] - pts[o, 1]) * (pts[b, 0] - pts[o, 0])

    lower: list[int] = []
    for i in order:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], i) <= 1e-12:
            lower.pop()
        lower.append(i)
    upper: list[int] = []
    for i in reversed(order):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], i) <= 1e-12:
            upper.pop()
        upper.append(i)
    return lower[:-1] + upper[:-1]


def edge_distances(feet) -> list[float]:
    """Distances (m) from the centre of mass's projection (body origin) to each edge of the support polygon
    of the (n, 3) feet, positive inside (NumPy, host side); a polygon of fewer than 3 vertices gives []."""
    import numpy as np

    pts = np.asarray(feet, float)[:, :2]
    hull = support_polygon(pts)
    if len(hull) < 3:
        return []
    out = []
    for a, b in zip(hull, hull[1:] + hull[:1]):
        edge = pts[b] - pts[a]
        # counter-clockwise hull: the origin is inside when it lies left of every edge
        out.append(float((edge[0] * (0 - pts[a, 1]) - edge[1] * (0 - pts[a, 0])) / np.hypot(*edge)))
    return out


def static_tip_angle(feet) -> float:
    """rad: the static tip-over angle of a rigid drone on its gear, ``atan(d / h)`` with ``d`` the distance from
    the centre of mass's projection to the nearest edge of the support polygon and ``h`` the centre of mass's
    height above the feet's plane (``-mean z_i``) (NumPy, host side)."""
    import math

    import numpy as np

    d = min(edge_distances(feet))
    h = -float(np.mean(np.asarray(feet, float)[:, 2]))
    return math.atan2(d, h)
