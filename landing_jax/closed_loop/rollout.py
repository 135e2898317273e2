"""Rollouts: fixed-step RK4 under ``lax.scan``, with the step's contact and events.
"""

from __future__ import annotations

import functools
from typing import Any

import jax
import jax.numpy as jnp
from jax import Array

from landing_jax import rng
from landing_jax.airframe.discrete import delay_init, delay_step
from landing_jax.airframe.motors import motor_step
from landing_jax.closed_loop import contact as contact_stage
from landing_jax.closed_loop import estimation
from landing_jax.closed_loop.contact import (
    clear_events,
    contact_events,
    contact_start,
    events_needed,
    gear_after,
    gear_needed,
    needs_substeps,
    relative_state,
    substepped,
    touchdown,
)
from landing_jax.closed_loop.events import descent_trigger, freeze
from landing_jax.closed_loop.pipeline import control_instant, initial_state, replace_fn, stages, vector_field
from landing_jax.closed_loop.sampling import disperse, draw_wave_phase, sample_keys, step_noise, with_lines
from landing_jax.closed_loop.state import (
    RUNNING,
    LoopState,
    Outcome,
    Params,
    SampleContext,
    Settings,
    StepCarry,
    Touchdown,
    loop_arrays,
)
from landing_jax.integrate import rk4_step
from landing_jax.physics import seas, wind_over_deck
from landing_jax.physics.rotations import (
    Vec3,
    vec3,
    where3,
)
from landing_jax.prediction import init_state


def sample_start(params: Params, settings: Settings, seed: Array, index: Array) -> tuple[SampleContext, StepCarry]:
    """The context and initial scan carry of sample ``index`` of master seed ``seed``."""
    dtype = params.quad.mass.dtype
    wave_key, noise_key, dispersion_key = sample_keys(seed, index)
    quad = disperse(params.quad, params.dispersion, dispersion_key)
    comp = wave_ctx = None
    if settings.sea_model == "spectrum":
        params = with_lines(params, settings, seed)
        comp = seas.components_of(params.lines, seas.draw_phases(jax.random.fold_in(wave_key, 1),
                                                                 settings.wave_components, dtype))
        wave_ctx = seas.phasor(comp.phase)
    ctx = SampleContext(quad._replace(inertia=vec3(quad.inertia), drag=vec3(quad.drag),
                                      rot_drag=vec3(quad.rot_drag)), rng.split_key(noise_key), wave_ctx)
    if settings.sensing != "perfect":
        ctx = ctx._replace(sensor_keys=estimation.stream_keys(ctx.noise_key))
    params = ctx.params(params)
    wave_phase = draw_wave_phase(wave_key, dtype)
    y0 = initial_state(params, settings, wave_phase, comp)
    if settings.wind_model == "airspeed":  # the turbulence filters start stationary, drawn from the sample's own key
        y0 = y0._replace(wind=wind_over_deck.stationary_state(jax.random.fold_in(dispersion_key, 1), params.air))
    mission = params.mission
    if settings.mode == "mission":
        phase0 = (mission.start_descent > 0.5).astype(jnp.int32)
    else:
        phase0 = jnp.asarray(1 if settings.mode == "rac" else 0, jnp.int32)
    nan = jnp.full((), jnp.nan, dtype)
    nan3 = Vec3(nan, nan, nan)
    rel0, _, _ = relative_state(y0, settings.deck)
    td0 = Touchdown(nan, nan3, nan3, nan3, nan3)
    zero = jnp.zeros((), dtype)
    carry0 = StepCarry(
        y=y0, phase=phase0, status=jnp.asarray(RUNNING, jnp.int32), touchdown=td0,
        descent_time=jnp.where(phase0 == 1, zero, nan), descent_rel_position=where3(phase0 == 1, rel0, nan3),
        descent_by_timeout=jnp.asarray(False), dwell=zero, quiet=zero, end_time=zero, wave_phase=vec3(wave_phase),
    )
    if settings.discrete:
        carry0 = carry0._replace(y=discrete_start(params, settings, ctx, carry0))
    if settings.predictor is not None:  # the look-ahead trigger's empty history
        carry0 = carry0._replace(y=carry0.y._replace(predictor=init_state(settings.predictor, dtype)))
    if settings.contact:
        carry0 = carry0._replace(contact=contact_start(params, settings, carry0.y))
    if gear_lever(settings):  # whether the first step evaluates the gear (contact.gear_needed)
        carry0 = carry0._replace(gear_near=gear_after(params, settings, carry0.y)[1])
    return ctx, carry0


def _wave(params: Params, ctx: SampleContext, carry: StepCarry, t: Array, dt: Array) -> Any:
    """The wave forcing of the step from ``t``: Table 2's phases, or the spectral sea's ``step_forcing``."""
    return carry.wave_phase if ctx.waves is None else seas.step_forcing(params.lines, ctx.waves, t, dt)


def discrete_start(params: Params, settings: Settings, ctx: SampleContext, carry: StepCarry) -> LoopState:
    """The initial state's discrete-loop parts: the output latched at t = 0 (the controllers' states kept; step
    0 is a control instant and latches it again, advancing them), the delay line filled with its command (the
    commands before t = 0), and with rotors their speeds at that command (the motors in steady state)."""
    y = carry.y
    dtype = params.quad.mass.dtype
    t0, dt = jnp.zeros((), dtype), jnp.asarray(settings.dt, dtype)
    if settings.sensing != "perfect":
        y = y._replace(estimator=estimation.initial(settings, params, y, ctx.noise_key))
    y = control_instant(settings, settings.mode, params, y, t0, _wave(params, ctx, carry, t0, dt), carry.phase,
                        advance=False)
    command = y.held.command
    if settings.delay_steps > 0:
        y = y._replace(delay=delay_init(command, settings.delay_steps))
    if settings.actuators == "rotors":
        motors = params.airframe.motors
        y = y._replace(rotors=jnp.clip(command, motors.speed_min, motors.speed_max))
    return y


def step_is_active(params: Params, settings: Settings, carry: StepCarry, i: Array) -> Array:
    """() bool: step ``i`` advances the sample (still running and before its time limit)."""
    dtype = params.quad.mass.dtype
    dt = jnp.asarray(settings.dt, dtype)
    t = i.astype(dtype) * dt
    return (carry.status == RUNNING) & (t + 0.5 * dt < params.mission.time_limit)

def _field(settings: Settings, law: str, gear: bool):
    """The vector field under ``law``; ``gear=False`` (touchdown contact): its contact stage is ``contact.flow_clear``
    (the gear not evaluated: for a step that cannot touch, ``contact.gear_needed`` false)."""
    if gear or not settings.contact:
        return vector_field(settings, law)
    return vector_field(settings, law, pipeline=replace_fn(stages(settings), "contact", contact_stage.flow_clear))


def gear_lever(settings: Settings) -> bool:
    """Whether the programs of ``settings`` integrate a step without the gear where it cannot touch and take the
    short contact outcomes where no sample can have touched (touchdown contact, ``contact.GEAR_LEVER``; read at
    trace time)."""
    return bool(settings.contact) and contact_stage.GEAR_LEVER


def integrate_step(params: Params, settings: Settings, ctx: SampleContext, carry: StepCarry, i: Array,
                   law: str | None = None, record: bool = False, substeps: bool = False,
                   gear: bool = True) -> tuple[LoopState, Any]:
    """One RK4 step of the closed loop from ``carry.y`` at ``t = i dt``: ``(y_next, diagnostics or None)``.

    Under the spectral sea ``params`` must hold its lines (``with_lines``).

    ``substeps`` (touchdown contact with ``Settings.contact_substeps`` > 1): the step as that many RK4 substeps
    with the contact outcomes after each (``contact.substepped``); returns ``(y_next, diagnostics, (Contact,
    ContactTrack))`` for ``finish_step``'s ``sub``.

    ``law`` as in ``vector_field``: under "rpc" ("rac") a phase-0 (phase-1) sample takes the step that
    "mission", which evaluates both controllers, gives it (the same arithmetic; another compiled program
    can round differently, by float32 round-off).

    ``gear=False`` (touchdown contact, not with ``substeps``): the step without the gear (``contact.flow_clear``),
    for a sample whose ``contact.gear_needed`` is false; the same numbers as the step with it there.
    """
    params = ctx.params(params)
    dtype = params.quad.mass.dtype
    dt = jnp.asarray(settings.dt, dtype)
    t = i.astype(dtype) * dt
    noise_scale = jnp.sqrt(params.wind.noise_intensity / dt)  # MODEL_NOTES 9
    noise = tuple(noise_scale * n.astype(dtype) for n in step_noise(ctx.noise_key, i, settings.noise_substeps))
    law = law or settings.mode
    if settings.discrete:
        return _discrete_step(params, settings, ctx, carry, i, t, dt, noise, law, record, substeps, gear)
    # A single law leaves the idle controller's state out of the RK4 step: it is held exactly as the
    # zero slope of "mission" holds it (y + 0 = y), and costs nothing.
    idle = {"rpc": "descent", "rac": "approach"}.get(law)
    y = carry.y if idle is None else carry.y._replace(**{idle: None})
    if settings.predictor is not None:  # set by the events stage, not integrated
        y = y._replace(predictor=None)
    field = _field(settings, law, gear)

    def advance(y, t0, h, t_contact, aux):
        args = (params, noise, _wave(params, ctx, carry, t0, h), carry.phase)
        if settings.contact and gear:  # the contact stage reads the sample's first-contact time
            args = (*args, {"t_contact": t_contact})
        return rk4_step(field, t0, y, h, args, aux=aux)

    if substeps:
        y_next, diag, sub = substepped(params, settings, carry, t, dt, step_is_active(params, settings, carry, i), y,
                                       advance, record)
    else:
        y_next, diag = advance(y, t, dt, carry.contact.first_time if settings.contact else None, record)
    if idle is not None:
        y_next = y_next._replace(**{idle: getattr(carry.y, idle)})
    if settings.predictor is not None:
        y_next = y_next._replace(predictor=carry.y.predictor)
    return (y_next, diag, sub) if substeps else (y_next, diag)


def _discrete_step(params: Params, settings: Settings, ctx: SampleContext, carry: StepCarry, i: Array, t: Array,
                   dt: Array, noise: tuple, law: str, record: bool, substeps: bool = False,
                   gear: bool = True) -> tuple[LoopState, Any]:
    """One plant step of the discrete loop (``Settings.discrete``): at a control instant (every
    ``control_period_steps``-th step, the same for every sample: a ``lax.cond``) the controller latches its
    output (``control.control_instant``); the held command passes the delay line (``delay_steps`` plant steps,
    ``airframe.discrete.delay_step``); RK4 integrates the rigid body, the vessel and the wind with it applied
    (the rotor speeds in closed form inside the step); the rotors advance by their exact lag."""
    y = carry.y
    wave = _wave(params, ctx, carry, t, dt)
    period = settings.control_period_steps

    def instant(y):
        if settings.sensing != "perfect":  # the sensors and the filter, then the laws on their estimate
            y = estimation.update(settings, params, y, ctx.noise_key, i, ctx.sensor_keys)
        return control_instant(settings, law, params, y, t, wave, carry.phase)

    y = jax.lax.cond(i % period == 0, instant, lambda y: y, y)
    delay, applied = (y.delay, y.held.command) if settings.delay_steps == 0 else delay_step(y.delay, y.held.command)
    step = {"held": y.held, "applied": applied, "rotors0": y.rotors, "t0": t}
    if settings.contact and gear:  # the land detector: the controllers' states held after first contact (contact.flow);
        # the contact stage reads the sample's first-contact time
        after = t >= carry.contact.first_time
        keep = lambda new, old: jax.tree_util.tree_map(lambda n, o: jnp.where(after, o, n), new, old)  # noqa: E731
        y = y._replace(approach=keep(y.approach, carry.y.approach), descent=keep(y.descent, carry.y.descent))
        step["t_contact"] = carry.contact.first_time
    inner = y._replace(approach=None, descent=None, rotors=None, held=None, delay=None, predictor=None,
                       estimator=None)
    field = _field(settings, law, gear)
    sub = None
    if substeps:  # the held command, the delay line's output and the rotors' closed form from t over every substep
        def advance(inner, t0, h, t_contact, aux):
            args = (params, noise, _wave(params, ctx, carry, t0, h), carry.phase, {**step, "t_contact": t_contact})
            return rk4_step(field, t0, inner, h, args, aux=aux)

        y_next, diag, sub = substepped(params, settings, carry, t, dt, step_is_active(params, settings, carry, i),
                                       inner, advance, record)
    else:
        y_next, diag = rk4_step(field, t, inner, dt, (params, noise, wave, carry.phase, step), aux=record)
    rotors = None if y.rotors is None else motor_step(y.rotors, applied, params.airframe.motors, dt)
    y_next = y_next._replace(approach=y.approach, descent=y.descent, rotors=rotors, held=y.held, delay=delay,
                             predictor=y.predictor, estimator=y.estimator)
    if settings.sensing != "perfect":  # the ship's MRU reads the deck at the step's end, into its link
        y_next = estimation.mru_step(settings, params, y_next, ctx.noise_key, i, ctx.sensor_keys)
    return (y_next, diag, sub) if substeps else (y_next, diag)


def finish_step(params: Params, settings: Settings, carry: StepCarry, i: Array, y_next: LoopState,
                diag: Any, record: bool = False, approach_only: bool = False,
                ctx: SampleContext | None = None, sub: Any = None, gear_next: tuple[Array, Array] | None = None,
                clear: bool = False) -> tuple[StepCarry, Any]:
    """The after-step stages of step ``i``: contact (touchdown), then the events (divergence, freezing and the
    mission's phase switch); ``(carry, out)``.

    A sample that is not active at step ``i`` (``step_is_active``) comes out unchanged.
    ``approach_only``: the caller knows every active sample is in phase 0, so none can touch down
    (only phase 1 lands); the touchdown test and its interpolation are left out, which changes nothing.
    ``sub``: the substepped step's ``(Contact, ContactTrack)`` (``integrate_step(..., substeps=True)``), which
    replace the contact outcomes of the whole step. ``gear_next``: ``contact.gear_after(y_next)`` (the lowest
    foot's clearance and the next step's ``gear_needed`` test) when the caller has it; ``clear``: the caller knows
    ``contact.events_needed`` is false, the short outcomes (``contact.clear_events``, the same numbers) are taken.
    """
    dtype = params.quad.mass.dtype
    dt = jnp.asarray(settings.dt, dtype)
    t = i.astype(dtype) * dt
    y = carry.y
    active = step_is_active(params, settings, carry, i)
    pos1, vel1, eul1 = relative_state(y_next, settings.deck)
    if settings.contact:  # the gear's outcomes; a sample finishes after its hold (contact.contact_events)
        if carry.gear_near is not None and gear_next is None:  # the gear's lever: the next step's test
            gear_next = gear_after(params, settings, y_next)
        low = None if gear_next is None else gear_next[0]
        if sub is not None:
            contact, track = sub
        elif clear:
            contact, track = clear_events(carry, t, dt, active, low)
        else:
            contact, track = contact_events(params, settings, carry, t, dt, active, y_next, (pos1, vel1, eul1), diag,
                                            record, low)
        carry = carry._replace(contact=track)
        if carry.gear_near is not None:
            carry = carry._replace(gear_near=jnp.where(active, gear_next[1], carry.gear_near))
        carry, advance = freeze(params, carry, t, dt, active, y_next, contact)
    else:
        contact = touchdown(params, settings, carry, t, dt, active, y_next, (pos1, vel1, eul1), diag, record,
                            approach_only)
        carry, advance = freeze(params, carry, t, dt, active, y_next, contact, approach_only)
    if settings.mode == "mission":
        carry = descent_trigger(params, settings, carry, t, dt, advance, y_next, pos1, i,
                                None if ctx is None else ctx.waves)
    if record and settings.predictor is not None:  # the history stays out of the recorded states
        y = y._replace(predictor=y.predictor._replace(history=None))
    out = loop_arrays((y, diag)) if record else None
    return carry, out


def make_stepper(params: Params, settings: Settings, seed: Array, index: Array, record: bool = False):
    """The initial scan carry of one sample and its step function ``step(carry, i) -> (carry, out)``.

    ``rollout`` scans ``step`` over ``i = 0 .. n_steps - 1``; tests call it step by step. A sample stops
    advancing once it has landed, diverged or reached ``params.mission.time_limit``.
    """
    params = with_lines(params, settings, seed)
    ctx, carry0 = sample_start(params, settings, seed, index)

    def step(carry: StepCarry, i):
        y_next, diag = integrate_step(params, settings, ctx, carry, i, record=record)
        return finish_step(params, settings, carry, i, y_next, diag, record, ctx=ctx)

    if gear_lever(settings):  # the gear where it may touch, the full outcomes where one may have (the sample's own)
        dtype = params.quad.mass.dtype

        def finish(carry: StepCarry, i, y_next, diag):
            gear_next = gear_after(params, settings, y_next)
            need = events_needed(carry, step_is_active(params, settings, carry, i), gear_next[0])
            return jax.lax.cond(
                need, lambda: finish_step(params, settings, carry, i, y_next, diag, record, ctx=ctx,
                                          gear_next=gear_next),
                lambda: finish_step(params, settings, carry, i, y_next, diag, record, ctx=ctx, gear_next=gear_next,
                                    clear=True))

        def with_gear(carry: StepCarry, i):
            return finish(carry, i, *integrate_step(params, settings, ctx, carry, i, record=record))

        def without(carry: StepCarry, i):
            return finish(carry, i, *integrate_step(params, settings, ctx, carry, i, record=record, gear=False))

        def step(carry: StepCarry, i):
            # not gated by the step's activity: a finished sample's step is discarded, but its diagnostics are
            # recorded (with ``record``), and after its first contact they are the gear's (the thrust policy)
            near = gear_needed(params, settings, carry, jnp.asarray(settings.dt, dtype))
            return jax.lax.cond(near, with_gear, without, carry, i)

    if settings.contact and settings.contact_substeps > 1:  # the sample's own choice (under vmap: both, selected)
        coarse = step

        def fine(carry: StepCarry, i):
            y_next, diag, sub = integrate_step(params, settings, ctx, carry, i, record=record, substeps=True)
            return finish_step(params, settings, carry, i, y_next, diag, record, ctx=ctx, sub=sub)

        def step(carry: StepCarry, i):
            dt = jnp.asarray(settings.dt, params.quad.mass.dtype)
            near = step_is_active(params, settings, carry, i) & needs_substeps(params, settings, carry, dt)
            return jax.lax.cond(near, fine, coarse, carry, i)

    return carry0, step

def outcome_of(carry: StepCarry) -> Outcome:
    """The ``Outcome`` held in a scan carry, with (3,) arrays."""
    return loop_arrays(Outcome(carry.y, carry.status, carry.phase, carry.touchdown, carry.descent_time,
                               carry.descent_rel_position, carry.descent_by_timeout, carry.wave_phase,
                               carry.end_time, carry.contact))

def rollout(params: Params, settings: Settings, seed: Array, index: Array, record: bool = False):
    """Simulate one sample; returns ``Outcome`` and, with ``record``, per-step ``(LoopState, Diagnostics)``.

    Args:
        seed: () master seed.   index: () the sample's global index.
        record: keep the time history (every ``settings.record_every``-th step).
    """
    carry0, step = make_stepper(params, settings, seed, index, record)
    carry, history = jax.lax.scan(step, carry0, jnp.arange(settings.n_steps, dtype=jnp.int32))
    if record and settings.record_every > 1:
        history = jax.tree_util.tree_map(lambda x: x[:: settings.record_every], history)
    return outcome_of(carry), history

def rollout_outcome(params: Params, settings: Settings, seed: Array, index: Array, block: int = 100) -> Outcome:
    """Like ``rollout`` without history, but stops once the sample is done: ``rollout_batch`` of one sample.

    Steps run in blocks of ``block``; the loop ends when the sample has landed, diverged or reached its
    time limit (under ``vmap``: when every sample of the batch is, finished samples frozen). Not
    reverse-differentiable: use ``rollout``.
    """
    out = rollout_batch(params, settings, seed, jnp.reshape(index, (1,)), block)
    return jax.tree_util.tree_map(lambda x: x[0], out)

def rollout_batch(params: Params, settings: Settings, seed: Array, indices: Array, block: int = 100) -> Outcome:
    """``vmap(rollout_outcome)`` over ``indices`` (B,), with the controllers chosen for the whole batch.

    Each step integrates the batch with a law only if some active sample needs it (``lax.cond``): RPC
    alone while every running sample is approaching, RAC alone once all descend, both (each over the
    whole batch, then selected per sample by its phase) only while phases are mixed, and nothing once
    every sample is done. A sample's step is always its own law's code, whatever its batch-mates, so
    its result does not depend on them, bit for bit (tests); it agrees with ``rollout``'s (both laws
    evaluated, selected per sample, another program) to float32 rounding.

    A mission program (``approach_loop``) first runs the approach loop: RPC-only steps, one at a time, while every
    active sample is in phase 0 (the same arithmetic as the RPC's branch of the general step, bit for bit), then
    the general block loop from the step after the first descent.

    Under touchdown contact with ``Settings.contact_substeps`` > 1 the substepped step (``contact.substepped``) is
    likewise computed only in the steps where some active sample needs it (``contact.needs_substeps``), and each
    sample keeps the step it chose, so the coarse step's saving holds under ``vmap``.
    """
    params = with_lines(params, settings, seed)  # the spectral sea's lines: once per batch, not per sample
    ctx, carry0 = jax.vmap(lambda i: sample_start(params, settings, seed, i))(indices)
    n_blocks = -(-settings.n_steps // block)
    per_sample = functools.partial(jax.vmap, in_axes=(0, None, 0))

    def integrate(law, gear=True):
        def run(carry, i):
            return per_sample(lambda s, i, c: integrate_step(params, settings, c, s, i, law, gear=gear)[0])(
                carry, i, ctx)
        return run

    def finish(approach_only, gear_next=None, clear=False):
        if settings.predictor is not None and settings.predictor.kind == "oracle":  # it reads the sample's waves
            def run(carry, i, y_next):
                return jax.vmap(lambda s, i, y, c, g: finish_step(params, settings, s, i, y, None,
                                                                  approach_only=approach_only, ctx=c, gear_next=g,
                                                                  clear=clear)[0],
                                in_axes=(0, None, 0, 0, 0))(carry, i, y_next, ctx, gear_next)
            return run

        if gear_next is not None:  # the gear's lever (below): contact.gear_after at the step's end
            def run(carry, i, y_next):
                return jax.vmap(lambda s, i, y, g: finish_step(params, settings, s, i, y, None,
                                                               approach_only=approach_only, gear_next=g,
                                                               clear=clear)[0],
                                in_axes=(0, None, 0, 0))(carry, i, y_next, gear_next)
            return run

        def run(carry, i, y_next):
            return per_sample(lambda s, i, y: finish_step(params, settings, s, i, y, None,
                                                          approach_only=approach_only)[0])(carry, i, y_next)
        return run

    if gear_lever(settings):
        # The gear (contact.flow) only in the steps where some active sample may touch (contact.gear_needed), and
        # the full contact outcomes only where some may have touched (contact.events_needed): branches for the whole
        # batch; inside the gear's branch each sample keeps the step it chose itself (a select, as the substeps),
        # so that its result does not depend on its batch-mates.
        plain_integrate, plain_finish = integrate, finish
        dtype = params.quad.mass.dtype

        def integrate(law):
            clear = plain_integrate(law, gear=False)

            def run(carry, i):
                dt = jnp.asarray(settings.dt, dtype)
                near = jax.vmap(lambda s: step_is_active(params, settings, s, i)
                                & gear_needed(params, settings, s, dt))(carry)

                def both(carry, i):
                    y_gear, y_clear = plain_integrate(law)(carry, i), clear(carry, i)
                    return jax.vmap(lambda n, g, c: jax.tree_util.tree_map(lambda u, v: jnp.where(n, u, v), g, c))(
                        near, y_gear, y_clear)

                return jax.lax.cond(jnp.any(near), both, clear, carry, i)
            return run

        def finish(approach_only):
            def run(carry, i, y_next):
                gear_next = jax.vmap(lambda y: gear_after(params, settings, y))(y_next)
                need = jax.vmap(lambda s, lo: events_needed(s, step_is_active(params, settings, s, i), lo))(
                    carry, gear_next[0])
                return jax.lax.cond(jnp.any(need), plain_finish(approach_only, gear_next),
                                    plain_finish(approach_only, gear_next, clear=True), carry, i, y_next)
            return run

    def hold(carry, i):
        return carry.y

    def advance(carry, i, active):
        if settings.discrete:  # the laws run at the control instants only: one RK4 step for the whole batch
            return finish(settings.mode == "rpc")(carry, i, integrate(settings.mode)(carry, i))
        if settings.mode != "mission":
            return finish(settings.mode == "rpc")(carry, i, integrate(settings.mode)(carry, i))
        need_rpc, need_rac = jnp.any(active & (carry.phase == 0)), jnp.any(active & (carry.phase == 1))
        y_rpc = jax.lax.cond(need_rpc, integrate("rpc"), hold, carry, i)
        y_rac = jax.lax.cond(need_rac, integrate("rac"), hold, carry, i)
        y_next = jax.vmap(lambda d, r, p: jax.tree_util.tree_map(lambda u, v: jnp.where(d, u, v), r, p))(
            carry.phase == 1, y_rac, y_rpc)
        return jax.lax.cond(need_rac, finish(False), finish(True), carry, i, y_next)

    if settings.contact and settings.contact_substeps > 1:
        # Substeps: a branch taken for the whole batch when any active sample needs them (none: the coarse step
        # alone); inside it each sample keeps the step it chose itself (a select), so that its result does not
        # depend on its batch-mates (and is rollout's choice).
        coarse = advance

        def fine(carry, i, active, near):
            y_next, sub = jax.vmap(lambda s, i, c: _fine_step(params, settings, c, s, i), in_axes=(0, None, 0))(
                carry, i, ctx)
            refined = jax.vmap(lambda s, i, y, b, c: finish_step(params, settings, s, i, y, None, ctx=c, sub=b)[0],
                               in_axes=(0, None, 0, 0, 0))(carry, i, y_next, sub, ctx)
            plain = coarse(carry, i, active)
            return jax.vmap(lambda n, f, c: jax.tree_util.tree_map(lambda u, v: jnp.where(n, u, v), f, c))(
                near, refined, plain)

        def advance(carry, i, active):
            dt = jnp.asarray(settings.dt, params.quad.mass.dtype)
            near = active & jax.vmap(lambda s: needs_substeps(params, settings, s, dt))(carry)
            return jax.lax.cond(jnp.any(near), fine, lambda c, i, a, n: coarse(c, i, a), carry, i, active, near)

    def step(carry, i):
        active = jax.vmap(lambda s: step_is_active(params, settings, s, i))(carry)
        return jax.lax.cond(jnp.any(active), advance, lambda carry, i, active: carry, carry, i, active), None

    def running(state):
        b, carry = state
        first = (b * block).astype(jnp.int32)
        active = jax.vmap(lambda s: step_is_active(params, settings, s, first))(carry)
        return (b < n_blocks) & jnp.any(active)

    def body(state):
        b, carry = state
        carry, _ = jax.lax.scan(step, carry, b * block + jnp.arange(block, dtype=jnp.int32))
        return b + 1, carry

    if not approach_loop(settings):
        _, carry = jax.lax.while_loop(running, body, (jnp.asarray(0, jnp.int32), carry0))
        return jax.vmap(outcome_of)(carry)

    # The approach loop (``Settings.approach_loop``): while every active sample is in phase 0 (the RPC approach),
    # the step is the RPC's alone, with no lax.cond per law, no state passed through the idle law's branch and no
    # per-leaf select by phase (about 240 of the ~1265 kernels of a mission step). It stops at the first step after
    # which some active sample descends (or none is active); the block loop above then goes on from that step. The
    # step's values go through an optimization barrier, as out of the RPC's branch in ``advance``, so that its
    # fusions (and float32 rounding) are those of the general step: the same outcome, bit for bit (tests).
    horizon = n_blocks * block

    def approaching(state):
        i, carry = state
        active = jax.vmap(lambda s: step_is_active(params, settings, s, i))(carry)
        return (i < horizon) & jnp.any(active) & ~jnp.any(active & (carry.phase == 1))

    def approach_step(state):
        i, carry = state
        y_next = jax.lax.optimization_barrier(integrate("rpc")(carry, i))
        return i + 1, finish(True)(carry, i, y_next)

    first, carry = jax.lax.while_loop(approaching, approach_step, (jnp.asarray(0, jnp.int32), carry0))

    def running_from(state):
        b, carry = state
        i = (first + b * block).astype(jnp.int32)
        active = jax.vmap(lambda s: step_is_active(params, settings, s, i))(carry)
        return (i < horizon) & jnp.any(active)

    def body_from(state):
        b, carry = state
        carry, _ = jax.lax.scan(step, carry, first + b * block + jnp.arange(block, dtype=jnp.int32))
        return b + 1, carry

    _, carry = jax.lax.while_loop(running_from, body_from, (jnp.asarray(0, jnp.int32), carry))
    return jax.vmap(outcome_of)(carry)


def approach_loop(settings: Settings) -> bool:
    """Whether ``rollout_batch`` of ``settings`` takes the approach loop: asked for (``Settings.approach_loop``, which
    the sweep driver sets for programs of many missions) and a continuous mission program (both laws, phase chosen
    per sample) without touchdown contact (whose steps choose their gear and substeps) or the discrete loop (which
    integrates the batch under both laws at once)."""
    return settings.approach_loop and settings.mode == "mission" and not settings.discrete and not settings.contact


def _fine_step(params: Params, settings: Settings, ctx: SampleContext, carry: StepCarry, i: Array):
    """``integrate_step`` substepped under the run's law (``settings.mode``: "mission" evaluates both controllers,
    as ``rollout`` does): ``(y_next, (Contact, ContactTrack))``."""
    y_next, _, sub = integrate_step(params, settings, ctx, carry, i, substeps=True)
    return y_next, sub


def rollout_checkpointed(params: Params, settings: Settings, seed: Array, index: Array, block: int = 50) -> Outcome:
    """``rollout`` for reverse-mode gradients with bounded memory (no history).

    Steps are grouped in blocks of ``block``; each block is a ``jax.checkpoint``-ed scan of
    ``jax.checkpoint``-ed steps, so the backward pass stores one carry per block plus, transiently,
    one per step of the block being recomputed: memory ~ ``(n_steps / block + block)`` carries per
    sample instead of ``n_steps`` times every intermediate. Steps past ``params.mission.time_limit``
    (padding to a whole number of blocks) leave the state unchanged.
    """
    carry0, step = make_stepper(params, settings, seed, index)
    n_blocks = -(-settings.n_steps // block)
    inner = jax.checkpoint(lambda c, i: (step(c, i)[0], None))

    @jax.checkpoint
    def run_block(carry, b):
        steps = b * block + jnp.arange(block, dtype=jnp.int32)
        carry, _ = jax.lax.scan(inner, carry, steps)
        return carry, None

    carry, _ = jax.lax.scan(run_block, carry0, jnp.arange(n_blocks, dtype=jnp.int32))
    return outcome_of(carry)
