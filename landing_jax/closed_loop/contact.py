"""Contact and touchdown: the interpolated crossing of ``z_touchdown`` (MODEL_NOTES 23).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from landing_jax.closed_loop.state import LoopState, Params, Settings, StepCarry, Touchdown
from landing_jax.physics.relative import deck_point
from landing_jax.physics.rotations import (
    Vec3,
    matvec,
    rotation,
    vectors,
)


def relative_state(y: LoopState, deck_offset: tuple[float, float, float] | None = None) -> tuple[Vec3, Vec3, Vec3]:
    """Relative position m, inertial relative velocity m/s and relative attitude rad (``Vec3`` each), of the
    quadrotor against the vessel's reference point or, with ``deck_offset`` (body frame, m), the deck point."""
    q, v = vectors((y.quad, y.vessel))
    if deck_offset is not None:
        deck_pos, deck_vel = deck_point(v, deck_offset)
        return q.position - deck_pos, matvec(rotation(q.euler), q.velocity) - deck_vel, q.euler - v.euler
    vel = matvec(rotation(q.euler), q.velocity) - matvec(rotation(v.euler), v.velocity)
    return q.position - v.position, vel, q.euler - v.euler

def crossing(z0: Array, z1: Array, level: Array) -> tuple[Array, Array]:
    """Whether a step from altitude ``z0`` to ``z1`` crosses down through ``level``, and where.

    Returns ``(crossed, frac)`` with the crossing at ``t + frac dt`` by linear interpolation inside the
    step (MODEL_NOTES 23); ``frac`` is in [0, 1].
    """
    crossed = (z0 > level) & (z1 <= level)
    frac = jnp.clip((z0 - level) / jnp.where(crossed, z0 - z1, 1.0), 0.0, 1.0)
    return crossed, frac


class Contact(NamedTuple):
    """The contact stage's verdict on one step: ``crossed`` (() bool, touched down during the step), ``frac``
    (() in [0, 1], where inside the step), ``now`` (the interpolated ``Touchdown`` of this step) and ``touchdown``
    (the sample's, updated if it crossed)."""

    crossed: Array
    frac: Array
    now: Touchdown
    touchdown: Touchdown


def touchdown(params: Params, settings: Settings, carry: StepCarry, t: Array, dt: Array, active: Array,
              y_next: LoopState, rel_next: tuple[Vec3, Vec3, Vec3], diag: Any, record: bool = False,
              approach_only: bool = False) -> Contact:
    """Touchdown during the step from ``carry.y`` at ``t`` to ``y_next`` at ``t + dt`` (s): the relative altitude
    crosses ``params.z_touchdown`` (m) downward in the descent phase; the state at the crossing is interpolated
    linearly (MODEL_NOTES 23). ``rel_next``: ``relative_state(y_next)``; ``diag``: the step's diagnostics when
    ``record`` (their relative motion at ``t`` is reused). ``approach_only``: no sample can touch down (all in
    phase 0), the test is left out."""
    y, phase = carry.y, carry.phase
    pos1, vel1, eul1 = rel_next
    if approach_only:
        crossed = jnp.zeros_like(active)
        return Contact(crossed, None, carry.touchdown, carry.touchdown)  # never selected (crossed is all False)
    pos0, vel0, eul0 = ((diag.rel_position, diag.rel_velocity, diag.rel_euler) if record
                        else relative_state(y, settings.deck))
    crossed, frac = crossing(pos0[2], pos1[2], params.z_touchdown)
    crossed = active & (phase == 1) & crossed
    lerp = lambda a, b: a + frac * (b - a)  # noqa: E731
    td_now = Touchdown(t + frac * dt, lerp(pos0, pos1), lerp(vel0, vel1), lerp(eul0, eul1),
                       lerp(y.vessel.euler, y_next.vessel.euler))
    td = jax.tree_util.tree_map(lambda new, old: jnp.where(crossed, new, old), td_now, carry.touchdown)
    return Contact(crossed, frac, td_now, td)
