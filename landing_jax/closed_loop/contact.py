"""Contact and touchdown: the interpolated crossing of ``z_touchdown`` (MODEL_NOTES 23), the paper's; or, under
``touchdown.model = "contact"`` (``Settings.contact``), the landing gear's contact with the deck (``flow``, a stage
of the vector field) and its outcomes after each step (``contact_events``), docs/model/contact.md.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from landing_jax.closed_loop.state import (
    DIVERGENCE_TILT_RAD,
    ContactTrack,
    LoopState,
    Params,
    Settings,
    StepCarry,
    Touchdown,
)
from landing_jax.control.common import safe_norm
from landing_jax.physics.contact import (
    GEAR_MARGIN_M,
    clearance_ahead,
    gear_contact,
    lowest_clearance,
    may_touch,
    thrust_factor,
    transpose_apply,
)
from landing_jax.physics.relative import deck_point
from landing_jax.physics.rotations import (
    Vec3,
    cross3,
    dot3,
    matvec,
    rmatvec,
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


# --- Touchdown contact (``Settings.contact``, ``touchdown.model = "contact"``, docs/model/contact.md) -------------

def flow(settings: Settings, s: dict) -> dict:
    """The contact stage of the vector field (between the actuators and the rigid body): the gear's wrench on the
    drone (``physics.contact.gear_contact``, eqs. (C1)-(C4)), the thrust policy after first contact (``thrust``
    and ``torque`` scaled by ``thrust_factor`` toward the idle thrust) and the securing force (``securing_force``
    along ``-n`` from ``securing_delay`` after first contact). Outputs ``thrust`` (() N), ``torque`` (``Vec3`` N m),
    ``contact_force`` and ``contact_torque`` (``Vec3``, body frame, N and N m) and ``foot_force`` ((n,) N).

    Reads ``t_contact`` (() s, the sample's first contact, +inf before it; the step's input, ``rollout``)."""
    y, params, t = s["y"], s["params"], s["t"]
    c = params.contact
    t_contact = s["t_contact"]
    gear = gear_contact(y.quad, y.vessel, settings.deck, c.gear)
    keep = thrust_factor(t, t_contact, c.ramp_time)
    thrust = keep * s["thrust"] + (1.0 - keep) * c.idle_thrust
    torque = s["torque"] * keep
    secure = jnp.where(t >= t_contact + c.securing_delay, c.securing_force, 0.0)
    pull = rmatvec(rotation(y.quad.euler), gear.normal_axis * (-secure))  # body frame
    out = {"thrust": thrust, "torque": torque, "contact_force": gear.force + pull, "contact_torque": gear.torque,
           "foot_force": gear.normal}
    # the land detector: after first contact the controllers' states are held (an adaptive law fed a drone that
    # cannot follow it winds up, overflows and reads as divergence)
    after = t >= t_contact
    for slot in ("approach_dot", "descent_dot"):
        if s.get(slot) is not None:
            out[slot] = jax.tree_util.tree_map(lambda d: jnp.where(after, jnp.zeros_like(d), d), s[slot])
    return out


# --- When the gear is evaluated (docs/model/contact.md, "When the gear is evaluated") --------------------------
# ``rollout`` integrates a step without the gear (``flow_clear``) for a sample that cannot touch during it
# (``gear_needed`` false), and after a step takes the short outcomes (``clear_events``) where no sample can have
# touched (``events_needed`` false). Both give the same numbers as the full stage bit for bit (tests/
# test_contact_lever.py); GEAR_LEVER = False (a private switch for those tests and benchmarks/realistic_ab.py,
# read when a program is traced) evaluates the gear and the full outcomes at every step, as before.
GEAR_LEVER = True


def flow_clear(settings: Settings, s: dict) -> dict:
    """The contact stage for a sample whose gear is clear of the deck throughout the step and which has not touched
    (``gear_needed`` false): what ``flow`` gives there, without evaluating the gear: ``thrust`` and ``torque``
    unchanged (``thrust_factor`` is 1 before first contact), ``contact_force`` and ``contact_torque`` zero (no foot
    touches: every normal force of (C3) is 0, so is the friction (C4)), no securing force (it acts after first
    contact), the controllers' slopes unchanged (the land detector acts after first contact); ``foot_force`` (n,)
    zeros."""
    y, params = s["y"], s["params"]
    zero = jnp.zeros_like(y.quad.position.x)
    feet = jnp.zeros(params.contact.gear.feet.shape[:1], zero.dtype)
    return {"thrust": s["thrust"], "torque": s["torque"], "contact_force": Vec3(zero, zero, zero),
            "contact_torque": Vec3(zero, zero, zero), "foot_force": feet}


def gear_needed(params: Params, settings: Settings, carry: StepCarry, dt: Array) -> Array:
    """() bool: the step of ``dt`` s from ``carry`` evaluates the gear: the sample has touched, or a foot within the
    deck's radius plus ``GEAR_MARGIN_M`` comes within ``GEAR_MARGIN_M`` of the deck at twice its closing speed
    over the step (``physics.contact.may_touch``; ``carry.gear_near``, computed after the step before by
    ``gear_after``, where the carry has it). Where false, ``flow_clear`` is ``flow``."""
    touched = jnp.isfinite(carry.contact.first_time)
    if carry.gear_near is not None:
        return touched | carry.gear_near
    return touched | may_touch(carry.y.quad, carry.y.vessel, settings.deck, params.contact.gear, dt,
                               band=GEAR_MARGIN_M, reach=GEAR_MARGIN_M)


def gear_after(params: Params, settings: Settings, y_next: LoopState) -> tuple[Array, Array]:
    """``(low, near)`` at ``y_next``: the lowest clearance over the deck of the feet (() m,
    ``physics.contact.lowest_clearance``) and the test of ``gear_needed`` for the step from it (() bool,
    ``may_touch`` with ``GEAR_MARGIN_M``), from one evaluation of the feet (``physics.contact.clearance_ahead``)."""
    dt = jnp.asarray(settings.dt, params.quad.mass.dtype)
    return clearance_ahead(y_next.quad, y_next.vessel, settings.deck, params.contact.gear, dt)


def lowest_after(params: Params, settings: Settings, y_next: LoopState) -> Array:
    """() m: the lowest clearance over the deck of the feet at ``y_next`` (``gear_after``'s first)."""
    return gear_after(params, settings, y_next)[0]


def events_needed(carry: StepCarry, active: Array, low: Array) -> Array:
    """() bool: ``contact_events`` may change more than the lowest clearance: the sample is active and has touched,
    or its lowest foot's clearance ``low`` (m, after the step) is at or below the deck (a first contact)."""
    return active & (jnp.isfinite(carry.contact.first_time) | (low <= 0))


def clear_events(carry: StepCarry, t: Array, dt: Array, active: Array, low: Array) -> tuple[Contact, ContactTrack]:
    """``contact_events`` of a step where ``events_needed`` is false (no first contact, not touched before): the
    record keeps all but the lowest clearance (``low``, m) and the quiet time (0 while not touched), and the
    sample does not finish; the same values as ``contact_events``'s there, bit for bit."""
    track = carry.contact
    new = track._replace(clearance=jnp.where(active, low, track.clearance),
                         quiet=jnp.where(active, jnp.zeros_like(track.quiet), track.quiet))
    td = carry.touchdown
    return Contact(jnp.zeros_like(active), jnp.ones_like(low), td._replace(time=t + dt), td), new


def contact_start(params: Params, settings: Settings, y: LoopState) -> ContactTrack:
    """The contact record of a sample before its first contact (its lowest foot's clearance at ``y``)."""
    dtype = params.quad.mass.dtype
    gear = gear_contact(y.quad, y.vessel, settings.deck, params.contact.gear)
    zero, false = jnp.zeros((), dtype), jnp.asarray(False)
    return ContactTrack(first_time=jnp.full((), jnp.inf, dtype), first_speed=jnp.full((), jnp.nan, dtype),
                        clearance=lowest_clearance(gear), origin_x=zero, origin_y=zero, bounce=zero, lifted=false,
                        slide=zero, off_pad=false, max_tilt=zero, tipped=false, quiet=zero, secured=false)


def _deck_frame(y: LoopState, deck_offset) -> tuple[Vec3, Vec3, Any]:
    """The centre of mass's position relative to the deck point in the deck frame (m), the drone's body z axis
    (inertial) and the vessel's rotation."""
    q, v = vectors((y.quad, y.vessel))
    rv = rotation(v.euler)
    deck, _ = deck_point(v, deck_offset or (0.0, 0.0, 0.0))
    return rmatvec(rv, q.position - deck), rotation(q.euler).column(2), rv


def contact_events(params: Params, settings: Settings, carry: StepCarry, t: Array, dt: Array, active: Array,
                   y_next: LoopState, rel_next: tuple[Vec3, Vec3, Vec3], diag: Any, record: bool = False,
                   low: Array | None = None) -> tuple[Contact, ContactTrack]:
    """The contact outcomes after the step from ``carry.y`` at ``t`` to ``y_next`` at ``t + dt`` (s).

    First contact: the lowest foot's clearance crosses 0 downward (interpolated inside the step as the crossing is);
    the ``Touchdown`` record (relative position, velocity, attitude, deck attitude) is taken there, and the closing
    speed along the deck normal. After it, every step updates the bounce (lowest foot's clearance > 0: every foot
    off), the slide (deck-frame displacement from the first-contact position), a foot off the pad, the largest
    drone-deck tilt, tip-over (that tilt past ``tip_angle``) and secured (every foot down, the relative speed below
    ``secure_speed`` for ``secure_time``). The sample finishes (``Contact.crossed``: frozen as ``LANDED`` by
    ``events.freeze``) ``hold`` after first contact, at tip-over, or at its time limit once it has touched.
    ``low``: ``lowest_after(params, settings, y_next)`` when the caller has it."""
    c = params.contact
    track = carry.contact
    y = carry.y
    pos1, vel1, eul1 = rel_next
    pos0, vel0, eul0 = ((diag.rel_position, diag.rel_velocity, diag.rel_euler) if record
                        else relative_state(y, settings.deck))
    gear = gear_contact(y_next.quad, y_next.vessel, settings.deck, c.gear)
    if low is None:  # of the feet over the deck (a foot over the sea touches nothing); or the caller's, the same
        low = lowest_clearance(gear)
    before = ~jnp.isfinite(track.first_time)
    hit, frac = crossing(track.clearance, low, jnp.zeros_like(low))
    first = active & before & (hit | (low <= 0))  # (a start in contact touches at once)
    frac = jnp.where(hit, frac, 0.0)
    lerp = lambda a, b: a + frac * (b - a)  # noqa: E731
    td_now = Touchdown(t + frac * dt, lerp(pos0, pos1), lerp(vel0, vel1), lerp(eul0, eul1),
                       lerp(y.vessel.euler, y_next.vessel.euler))
    td = jax.tree_util.tree_map(lambda new, old: jnp.where(first, new, old), td_now, carry.touchdown)
    deck0, _, _ = _deck_frame(y, settings.deck)
    deck1, axis1, rv1 = _deck_frame(y_next, settings.deck)
    n1 = gear.normal_axis
    q1 = vectors(y_next.quad)
    rel_v = matvec(rotation(q1.euler), q1.velocity) - gear.deck_velocity
    first_time = jnp.where(first, td_now.time, track.first_time)
    origin_x = jnp.where(first, lerp(deck0.x, deck1.x), track.origin_x)
    origin_y = jnp.where(first, lerp(deck0.y, deck1.y), track.origin_y)
    after = active & ~before | first
    cosine = jnp.clip(dot3(axis1, n1), -1.0, 1.0)
    tilt = jnp.arctan2(safe_norm(cross3(axis1, n1)), cosine)
    slide = safe_norm(Vec3(deck1.x - origin_x, deck1.y - origin_y, jnp.zeros_like(deck1.x)))
    feet = c.gear.feet
    rq = rotation(q1.euler)
    arm = matvec(rq, Vec3(feet[:, 0], feet[:, 1], feet[:, 2]))
    feet_deck = transpose_apply(rv1, arm) + deck1  # deck frame (n,)
    off = jnp.any(feet_deck.x**2 + feet_deck.y**2 > c.pad_radius**2)
    down = jnp.all((gear.clearance <= 0) & gear.on_deck)
    still = down & (safe_norm(rel_v) < c.secure_speed)
    quiet = jnp.where(after & still, track.quiet + dt, 0.0)
    t1 = t + dt
    new = ContactTrack(
        first_time=first_time,
        first_speed=jnp.where(first, lerp(-dot3(vel0, n1), -dot3(vel1, n1)), track.first_speed),
        clearance=jnp.where(active, low, track.clearance),
        origin_x=origin_x, origin_y=origin_y,
        # a lift-off over the deck (a drone that slid off the deck's edge has no feet over it: not a bounce)
        bounce=jnp.where(after & jnp.any(gear.on_deck), jnp.maximum(track.bounce, low), track.bounce),
        lifted=track.lifted | (after & jnp.any(gear.on_deck) & (low > 0)),
        slide=jnp.where(after, jnp.maximum(track.slide, slide), track.slide),
        off_pad=track.off_pad | (after & off),
        max_tilt=jnp.where(after, jnp.maximum(track.max_tilt, tilt), track.max_tilt),
        # past the static angle relative to the deck, or (on a rolled deck) near the divergence tilt absolutely: a
        # drone on its side is tipped over, not diverged (events.freeze would call it diverged at 1.5 rad)
        tipped=track.tipped | (after & ((tilt > c.tip_angle) | (jnp.maximum(jnp.abs(q1.euler.x), jnp.abs(q1.euler.y))
                                                                > DIVERGENCE_TILT_RAD - 0.1))),
        quiet=jnp.where(active, quiet, track.quiet),
        secured=track.secured | (after & (quiet >= c.secure_time - 0.5 * dt)),
    )
    limit = params.mission.time_limit
    finished = after & ((t1 >= first_time + c.hold - 0.5 * dt) | new.tipped | (t1 + 1.5 * dt > limit))
    now = td_now._replace(time=t1)
    return Contact(finished, jnp.ones_like(low), now, td), new


# --- Substeps near and in contact (``Settings.contact_substeps`` > 1, docs/model/contact.md "Substeps") -----------

def needs_substeps(params: Params, settings: Settings, carry: StepCarry, dt: Array) -> Array:
    """() bool: the step of ``dt`` s from ``carry`` is to be refined: the sample has touched (its gear is in contact
    or may come back to it until it finishes) or a foot may reach the deck during the step
    (``physics.contact.may_touch``)."""
    touched = jnp.isfinite(carry.contact.first_time)
    return touched | may_touch(carry.y.quad, carry.y.vessel, settings.deck, params.contact.gear, dt)


def substepped(params: Params, settings: Settings, carry: StepCarry, t: Array, dt: Array, active: Array,
               y: LoopState, advance, record: bool = False) -> tuple[LoopState, Any, tuple[Contact, ContactTrack]]:
    """The step from ``t`` (s) as ``n = settings.contact_substeps`` RK4 substeps of ``h = dt / n`` with the contact
    outcomes after each (``contact_events`` at ``h``: the first contact, found inside a substep, cuts the thrust
    and holds the controllers from the next substep on, as a uniform step ``h`` would); a sample that finishes in a
    substep keeps that substep's state. ``advance(y, t0, h, t_contact, aux) -> (y_next, diagnostics or None)``: one
    RK4 step of the integrated state ``y`` (the step's inputs held: noise, controller output, wave forcing at the
    substep's own nodes) with the first-contact time ``t_contact``. Returns ``(y_next, diagnostics at t or None,
    (Contact, ContactTrack))`` for ``events.freeze``."""
    n = settings.contact_substeps
    h = dt / n

    def sub(state, k):
        y, track, td, done, end = state
        t_k = t + k.astype(dt.dtype) * h
        live = active & ~done
        y_new, diag = advance(y, t_k, h, track.first_time, record)
        c = carry._replace(y=y, contact=track, touchdown=td)
        contact, new = contact_events(params, settings, c, t_k, h, live, y_new, relative_state(y_new, settings.deck),
                                      None)
        keep = lambda a, b: jax.tree_util.tree_map(lambda u, v: jnp.where(live, u, v), a, b)  # noqa: E731
        finished = live & contact.crossed
        state = (keep(y_new, y), keep(new, track), contact.touchdown, done | finished,
                 jnp.where(finished, contact.now.time, end))
        return state, diag

    start = (y, carry.contact, carry.touchdown, jnp.zeros_like(active), t + dt)
    (y, track, td, done, end), diags = jax.lax.scan(sub, start, jnp.arange(n, dtype=jnp.int32))
    diag = jax.tree_util.tree_map(lambda a: a[0], diags) if record else None
    return y, diag, (Contact(done, jnp.ones_like(end), td._replace(time=end), td), track)
