"""When the gear is evaluated (docs/model/contact.md, "When the gear is evaluated"): the loop integrates a step
without the gear where a sample cannot touch during it (``contact.flow_clear``, ``contact.gear_needed`` false), and
takes the short contact outcomes where no sample can have touched (``contact.clear_events``); both must give the
numbers of the full contact stage bit for bit. The references are the programs that evaluate the gear and the full
outcomes at every step (``contact.GEAR_LEVER = False``, read at trace time), on small batches that approach, touch,
bounce and slide; and the batch independence of a sample's result under the batch-level branches.
"""

from __future__ import annotations

import contextlib
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from landing_jax import bench
from landing_jax import config as cfg
from landing_jax.closed_loop import build
from landing_jax.closed_loop import contact as contact_stage

jax.config.update("jax_enable_x64", True)

ROOT = Path(__file__).resolve().parents[1]

# The paper's vehicle descending (RAC) from a 1.6 m hover onto Table 2's sea state 6 in wind condition 1: about
# 0.15 s with every foot more than GEAR_MARGIN_M above the deck, first contacts at 0.43-0.44 s, every sample lifts
# off (bounces) and slides, and is secured within the 1 s hold.
DROP = ["simulation.mode=rac", "simulation.duration_s=2.0", "vessel.sea_state=6", "wind.condition=1",
        "initial.hover_height_m=1.6", "touchdown.model=contact", "touchdown.hold_s=1.0"]

# The bench's realistic record (the Iris, 400 Hz discrete loop with a 5 ms latency, 2.5 ms steps, contact), float32,
# as a mission whose samples descend at different times (a dwell trigger in turbulence): while some land, the others
# still hover 1.6 m above the deck, so the batch passes through steps with near and far samples mixed.
MIXED = [*bench.REALISTIC_OVERRIDES, 'simulation.dtype="float32"', 'simulation.mode="mission"',
         "simulation.duration_s=2.5", 'mission.descent_trigger="dwell"', "mission.dwell_tolerance_m=0.3",
         "mission.dwell_time_s=0.1", "mission.dwell_timeout_s=1.2",
         "controller.rpc.position_setpoint_m=[0.3, 0.0, 1.6]", "initial.hover_height_m=1.6", "wind.sigma=8.0",
         "vessel.sea_state=6", "touchdown.hold_s=0.5"]

CASES = {
    "float32, 20 ms with 5 substeps": [*DROP, "simulation.dtype=float32", "simulation.dt_s=0.02"],
    "float32, the realistic record's loop": MIXED,
}


@contextlib.contextmanager
def lever(on: bool):
    """``contact.GEAR_LEVER`` set to ``on`` while programs are traced inside."""
    before = contact_stage.GEAR_LEVER
    contact_stage.GEAR_LEVER = on
    try:
        yield
    finally:
        contact_stage.GEAR_LEVER = before


def model(overrides):
    """``(params, settings)`` of the default configuration with ``overrides``."""
    return build(cfg.load_config(None, overrides=list(overrides)))


def program(settings, on=True):
    """``f(params, indices) -> Outcome``: ``rollout_batch`` traced with the lever ``on`` or off."""
    from landing_jax.closed_loop.rollout import rollout_batch

    fn = jax.jit(lambda p, idx: rollout_batch(p, settings, jnp.uint32(3), idx))

    def run(params, indices):
        with lever(on):
            return jax.device_get(fn(params, jnp.asarray(indices, jnp.int32)))
    return run


def batch(params, settings, indices, on=True):
    """``rollout_batch`` of ``indices`` (NumPy leaves), traced with the lever ``on`` or off."""
    return program(settings, on)(params, indices)


def assert_bitwise(a, b):
    """Every leaf equal bit for bit (NaN where NaN, the sign of zeros included)."""
    leaves_a, tree_a = jax.tree_util.tree_flatten_with_path(a)
    leaves_b, tree_b = jax.tree_util.tree_flatten(b)
    assert tree_a == tree_b
    for (path, x), y in zip(leaves_a, leaves_b):
        x, y = np.asarray(x), np.asarray(y)
        assert x.dtype == y.dtype and x.shape == y.shape, jax.tree_util.keystr(path)
        assert np.array_equal(np.atleast_1d(x).view(np.uint8), np.atleast_1d(y).view(np.uint8)), \
            jax.tree_util.keystr(path)


@pytest.fixture(scope="module", params=list(CASES))
def lever_pair(request):
    """One case's batch of 8 with the lever on and off, its model and the lever's program (``program``)."""
    params, settings = model(CASES[request.param])
    indices = np.arange(8)
    on = program(settings, True)
    return request.param, params, settings, on(params, indices), batch(params, settings, indices, False), on


def test_the_gear_skipped_where_clear_changes_nothing_bitwise(lever_pair):
    """The outcomes with the gear evaluated only where it may touch equal those with it evaluated at every step, bit
    for bit: status, the touchdown record, every ContactTrack field, the final state, the end time. The batch
    really starts clear of the deck (no sample needs the gear at step 0), touches, bounces and slides."""
    from landing_jax.closed_loop.rollout import sample_start

    name, params, settings, on, off, _ = lever_pair
    assert_bitwise(on, off)
    c = on.contact
    assert np.all(on.status == 1) and np.all(np.isfinite(c.first_time))
    assert np.all(c.first_time > 0.3) and np.any(c.lifted) and np.all(c.slide > 0)
    dt = jnp.asarray(settings.dt, params.quad.mass.dtype)

    @jax.jit
    def needed(p):
        start = jax.vmap(lambda i: sample_start(p, settings, jnp.uint32(3), i)[1])(jnp.arange(8, dtype=jnp.int32))
        return jax.vmap(lambda s: contact_stage.gear_needed(p, settings, s, dt))(start)

    assert not np.any(needed(params))
    if settings.contact_substeps > 1:
        assert settings.contact_substeps == 5


@pytest.mark.parametrize("lever_pair", ["float32, the realistic record's loop"], indirect=True)
def test_a_samples_result_does_not_depend_on_its_batch_mates(lever_pair):
    """Under the lever's batch-level branches (the gear for all where one sample may touch, then each keeps its own
    choice) a sample's outcome in a batch of copies of itself (never mixed: every step takes its own branch) equals
    its outcome in the batch of 8 whose mates descend and land at other times, bit for bit (the realistic record's
    loop, float32; the same batch size, so the same vectorised code, as ``engine.padded_size`` keeps it)."""
    _, params, _, mates, _, run = lever_pair
    # the mates land at different times: steps with some samples in contact and others hovering clear of the deck
    assert np.ptp(mates.contact.first_time) > 0.2 and np.all(mates.status == 1)
    for k in (int(np.argmin(mates.contact.first_time)), int(np.argmax(mates.contact.first_time))):
        alone = run(params, np.full(8, k))
        assert_bitwise(jax.tree_util.tree_map(lambda x: x[0], alone),
                       jax.tree_util.tree_map(lambda x, k=k: x[k], mates))


def test_rollout_with_the_lever_equals_rollout_without():
    """``rollout`` (``make_stepper``: the sample's own ``lax.cond`` between the step with and without the gear, and
    between the full and the short outcomes) with the lever on and off, bit for bit, with its recorded history
    (the gear's foot forces included), at 20 ms with 5 substeps near and in contact, float64."""
    from landing_jax.closed_loop import rollout

    params, settings = model([*DROP, "simulation.dtype=float64", "simulation.dt_s=0.02"])
    runs = []
    for on in (True, False):
        with lever(on):
            runs.append(jax.device_get(jax.jit(lambda p: rollout(p, settings, jnp.uint32(3), jnp.int32(2),
                                                                 record=True))(params)))
    assert_bitwise(runs[0], runs[1])
    (out, (states, diag)), _ = runs
    assert int(out.status) == 1 and bool(out.contact.lifted)
    assert np.max(np.asarray(diag.foot_force)) > 0 and np.asarray(diag.foot_force)[0].max() == 0


def test_the_clear_step_and_outcomes_are_the_full_ones_where_the_gear_is_clear():
    """One step of the loop from 24 states of the drop, the drone moved from 1.6 m below (on the deck) to 1.6 m above
    its hover: where ``gear_needed`` is false the step without the gear (``flow_clear``) equals the step with it, and
    where ``events_needed`` is false the short outcomes (``clear_events``) equal ``contact_events``'s, bit for bit;
    where the gear touches, the two steps differ (the comparison sees the gear)."""
    from landing_jax.closed_loop.contact import (
        clear_events,
        contact_events,
        contact_start,
        events_needed,
        gear_after,
        gear_needed,
        relative_state,
    )
    from landing_jax.closed_loop.rollout import integrate_step, sample_start, step_is_active
    from landing_jax.physics.contact import GEAR_MARGIN_M, gear_contact, lowest_clearance, may_touch

    params, settings = model([*DROP, "simulation.dtype=float64", "simulation.dt_s=0.0025"])
    # the feet hover 1.55 m above the deck: 4 states with them 1-7 cm in it, 20 from 0.15 m to 3.15 m above it
    shifts = jnp.concatenate([jnp.linspace(-1.62, -1.56, 4), jnp.linspace(-1.4, 1.6, 20)])

    @jax.jit
    def one_step(p):
        def one(k, dz):
            ctx, carry = sample_start(p, settings, jnp.uint32(3), k)
            q = carry.y.quad
            y = carry.y._replace(quad=q._replace(position=q.position._replace(z=q.position.z + dz)))
            carry = carry._replace(y=y, contact=contact_start(p, settings, y), gear_near=gear_after(p, settings, y)[1])
            # gear_after's pair from one evaluation of the feet is the lowest clearance and may_touch of the gear's
            # own evaluations
            gear = p.contact.gear
            separate = (lowest_clearance(gear_contact(y.quad, y.vessel, settings.deck, gear)),
                        may_touch(y.quad, y.vessel, settings.deck, gear, jnp.asarray(settings.dt, jnp.float64),
                                  band=GEAR_MARGIN_M, reach=GEAR_MARGIN_M))
            i = jnp.int32(40)
            dt = jnp.asarray(settings.dt, jnp.float64)
            t = i.astype(jnp.float64) * dt
            full, _ = integrate_step(p, settings, ctx, carry, i)
            clear, _ = integrate_step(p, settings, ctx, carry, i, gear=False)
            active = step_is_active(p, settings, carry, i)
            low = gear_after(p, settings, full)[0]
            events = contact_events(p, settings, carry, t, dt, active, full, relative_state(full, settings.deck), None)
            short = clear_events(carry, t, dt, active, low)
            return (gear_needed(p, settings, carry, dt), events_needed(carry, active, low), full, clear, events,
                    short, carry.contact.clearance, (gear_after(p, settings, y), separate))
        return jax.vmap(one)(jnp.arange(24, dtype=jnp.int32), shifts)

    near, need, full, clear, events, short, start, (together, separate) = jax.device_get(one_step(params))
    assert_bitwise(together, separate)
    far, calm = ~near, ~need
    assert far.sum() >= 8 and calm.sum() >= 8 and need.sum() >= 4
    pick = lambda tree, m: jax.tree_util.tree_map(lambda x: np.asarray(x)[m], tree)  # noqa: E731
    assert_bitwise(pick(full, far), pick(clear, far))
    (contact, track), (contact_s, track_s) = events, short
    assert_bitwise(pick((contact.crossed, contact.frac, contact.now.time, contact.touchdown, track), calm),
                   pick((contact_s.crossed, contact_s.frac, contact_s.now.time, contact_s.touchdown, track_s), calm))
    touching = start < 0  # a foot in the deck at the step's start: the gear pushes throughout the step
    assert touching.sum() == 4
    assert np.all(np.asarray(full.quad.velocity.z)[touching] != np.asarray(clear.quad.velocity.z)[touching])


def test_one_evaluation_of_the_feet_gives_the_lowest_clearance_and_the_gear_test_bitwise():
    """``physics.contact.clearance_ahead`` (one pair of rotations) against ``lowest_clearance(gear_contact(...))``
    and ``may_touch(..., band=reach=GEAR_MARGIN_M)`` (the gear's own evaluations), bit for bit, on 256 random drone
    and deck states (positions within 3 m of a 2 m deck, some beyond it, tilts to 0.6 rad, speeds to 10 m/s), and
    the test's margin: a state 0.9 m above the deck is near, 1.1 m above it at rest is not."""
    from landing_jax.physics.contact import GEAR_MARGIN_M, clearance_ahead, gear_contact, lowest_clearance, may_touch
    from landing_jax.physics.quadrotor import QuadState
    from landing_jax.physics.vessel import VesselState

    gear = contact_rig_gear()
    rng = np.random.default_rng(29)
    u = lambda lo, hi: jnp.asarray(rng.uniform(lo, hi, (256, 3)))  # noqa: E731
    quad = QuadState(u(-3, 3).at[:, 2].set(jnp.asarray(rng.uniform(-0.2, 2.5, 256))), u(-0.6, 0.6), u(-10, 10),
                     u(-3, 3))
    vessel = VesselState(u(-0.5, 0.5), u(-0.2, 0.2), u(-2, 2), u(-0.3, 0.3))
    dt = jnp.asarray(0.02, jnp.float64)

    @jax.jit
    def both(q, v):
        def one(q, v):
            together = clearance_ahead(q, v, (-1.0, 0.0, 0.5), gear, dt)
            separate = (lowest_clearance(gear_contact(q, v, (-1.0, 0.0, 0.5), gear)),
                        may_touch(q, v, (-1.0, 0.0, 0.5), gear, dt, band=GEAR_MARGIN_M, reach=GEAR_MARGIN_M))
            return together, separate
        return jax.vmap(one)(q, v)

    together, separate = jax.device_get(both(quad, vessel))
    assert_bitwise(together, separate)
    assert 20 < np.sum(together[1]) < 236  # both kinds of state
    zero, still = jnp.zeros((2, 3), jnp.float64), VesselState(*[jnp.zeros(3, jnp.float64)] * 4)
    level = QuadState(jnp.asarray([[0.0, 0.0, 0.95], [0.0, 0.0, 1.15]]), zero, zero, zero)  # feet 0.05 m below
    _, near = jax.vmap(lambda q: clearance_ahead(q, still, None, gear, dt))(level)
    assert np.array_equal(np.asarray(near), [True, False])


def contact_rig_gear():
    """The paper's square gear on a 2 m deck, float64 (tests/contact_rig.py)."""
    import contact_rig as rig

    return rig.gear(deck_radius=2.0)
