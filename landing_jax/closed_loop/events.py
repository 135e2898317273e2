"""The step's events after contact: divergence and the mission's descent triggers.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
from jax import Array

from landing_jax.closed_loop.contact import Contact
from landing_jax.closed_loop.estimation import mru_motion, unchecked_buffers
from landing_jax.closed_loop.state import (
    DIVERGED,
    DIVERGENCE_DEPTH_M,
    DIVERGENCE_TILT_RAD,
    LANDED,
    LoopState,
    MissionParams,
    Params,
    Settings,
    StepCarry,
)
from landing_jax.closed_loop.xla import materialize, runtime_false
from landing_jax.control.common import safe_norm
from landing_jax.integrate import rk4_step
from landing_jax.physics import seas
from landing_jax.physics.rotations import Vec3, where3
from landing_jax.physics.vessel import (
    VesselState,
    vessel_derivative,
)
from landing_jax.prediction import (
    forecast,
    measured_deck_motion,
    motion_index,
    peak_index,
    push,
    span_mask,
    true_deck_motion,
)
from landing_jax.quiescence import deck_energy_index


def _is_diverged(y: LoopState) -> Array:
    """() bool: the integrated state is not finite, or the drone is past the tilt or depth limit. The discrete
    controller's latch (``held``: its diagnostics hold NaN for estimates a law does not make) and the delay line
    are commands, not state: the state they drive shows a failure one step later. The estimator's buffers are
    left out (``estimation.unchecked_buffers``: rows of states already checked)."""
    y = y._replace(held=None, delay=None, predictor=None)
    if y.estimator is not None:
        y = y._replace(estimator=unchecked_buffers(y.estimator))
    finite = jnp.all(jnp.stack([jnp.all(jnp.isfinite(x)) for x in jax.tree_util.tree_leaves(y)]))
    tilt = jnp.maximum(jnp.abs(y.quad.euler[0]), jnp.abs(y.quad.euler[1]))
    depth = y.quad.position[2] - y.vessel.position[2]
    return ~finite | (tilt > DIVERGENCE_TILT_RAD) | (depth < -DIVERGENCE_DEPTH_M)

def quiescence_ready(mission: MissionParams, vessel: VesselState, dwell: Array, quiet: Array, advance: Array,
                     t1: Array, dt: Array, deck_offset: tuple[float, float, float] | None = None,
                     mru: Array | None = None) -> tuple[Array, Array, Array]:
    """The "quiescence" trigger after a step ending at ``t1``: ``(ready, quiet, quiesced)``.

    ``quiet`` (s) counts how long the deck energy index of ``vessel`` (the state at ``t1``, nothing
    later; heave at the helideck ``deck_offset``, ``Settings.deck``) has stayed below
    ``mission.quiescence_threshold``; ``quiesced``: the hover error has dwelled (``dwell``) AND the deck
    has been quiet for ``mission.quiescence_time`` AND is below the threshold now; ``ready``: quiesced or
    the timeout ``mission.trigger_timeout`` reached. ``mru`` (6,): the ship's MRU reading the drone has at
    ``t1`` (``estimation.mru_motion``; sensing not "perfect"): the index is then that reading's, not the true
    state's.
    """
    if mru is None:
        index = deck_energy_index(vessel, mission, deck_offset)
    else:
        index = motion_index(mru, mission)
    below = index < mission.quiescence_threshold
    quiet = jnp.where(below & advance, quiet + dt, jnp.where(advance, 0.0, quiet))
    quiesced = ((dwell >= mission.dwell_time - 0.5 * dt) & (quiet >= mission.quiescence_time - 0.5 * dt) & below)
    return quiesced | (t1 >= mission.trigger_timeout - 0.5 * dt), quiet, quiesced


def oracle_vessel_motion(params: Params, settings: Settings, wave_ctx: Any, vessel: VesselState, t1: Array,
                         phase_rho: Any) -> Array:
    """ORACLE, NOT REALISABLE: the true future deck motion (6, J) (``prediction.true_deck_motion`` at
    ``t1 + j interval``, j = 1 .. J) of the vessel state ``vessel`` at ``t1``, integrated ahead with its own RK4
    (``PredictorSpec.oracle_substeps`` steps per interval) under the sample's own future waves: Table 2's phases
    ``phase_rho`` or the spectral sea's phasors ``wave_ctx`` (``SampleContext.waves``) and ``params.lines``. The
    vessel's equations do not depend on the drone, so this is the motion the loop will meet, to the oracle's
    step's RK4 error."""
    spec = settings.predictor
    dtype = t1.dtype
    h = params.mission.prediction.interval / spec.oracle_substeps

    def forcing(t):
        return phase_rho if wave_ctx is None else seas.step_forcing(params.lines, wave_ctx, t, h)

    def sub(state, k):
        t = t1 + k.astype(dtype) * h
        wave = forcing(t)

        def f(tt, v, _):
            return vessel_derivative(tt, v, params.vessel, wave), None

        state, _ = rk4_step(f, t, state, h, None, aux=False)
        return state, None

    def interval(state, j):
        ks = j * spec.oracle_substeps + jnp.arange(spec.oracle_substeps, dtype=jnp.int32)
        state, _ = jax.lax.scan(sub, state, ks)
        return state, true_deck_motion(state, settings.deck)

    _, motion = jax.lax.scan(interval, vessel, jnp.arange(spec.steps, dtype=jnp.int32))
    return motion.T


def predicted_ready(params: Params, settings: Settings, carry: StepCarry, y_next: LoopState, pos1: Vec3,
                    dwell: Array, advance: Array, i: Array, t1: Array, dt: Array, wave_ctx: Any = None
                    ) -> tuple[Array, Any, Array]:
    """The look-ahead triggers ("predicted", "oracle") after step ``i`` ending at ``t1``: ``(ready, predictor,
    go)``.

    At each decimated sample (every ``PredictorSpec.decimation`` steps; between them nothing is decided) the
    deck motion now (``measured_deck_motion``: the MRU's reading, ``estimation.mru_motion``, when sensing is not
    "perfect", else the true motion of ``y_next.vessel``) enters the history; the decision checks the
    deck energy index on the grid ``t1 + j interval`` over the span ``min(horizon, h / descent_speed + hold)``
    (h: the height ``pos1.z`` above the deck, m; ``prediction.span_mask``): the index now and, "predicted", the
    AR forecast of the history (``prediction.forecast``, once it holds ``min_count`` samples) or, "oracle", the
    true future (``oracle_vessel_motion``: not realisable). ``go``: the hover has dwelled AND the largest index
    over the span is below ``mission.quiescence_threshold``; ``ready``: go or the timeout.
    """
    mission, spec = params.mission, settings.predictor
    pp = mission.prediction
    state = y_next.predictor
    sample_now = (i + 1) % spec.decimation == 0
    dwelled = dwell >= mission.dwell_time - 0.5 * dt

    def decide(state):
        now = measured_deck_motion(y_next.vessel, settings.deck, mru_motion(y_next))
        new = push(state, now)
        if spec.kind == "predicted":
            future = forecast(new, spec.order, spec.steps)
            trusted = new.count >= spec.min_count
        else:
            future = oracle_vessel_motion(params, settings, wave_ctx, y_next.vessel, t1, carry.wave_phase)
            trusted = jnp.asarray(True)
        indices = motion_index(jnp.concatenate([now[:, None], future], axis=1), mission)  # (J + 1,)
        height = jnp.maximum(pos1.z, 0.0)
        span = jnp.minimum(pp.horizon, height / pp.descent_speed + pp.hold)
        peak = peak_index(indices, span_mask(spec, pp.interval, span))
        new = new._replace(peak=peak)
        new = jax.tree_util.tree_map(lambda n, o: jnp.where(advance, n, o), new, state)
        return new, trusted & (peak < mission.quiescence_threshold)

    def skip(state):
        return state, jnp.asarray(False)

    state, quiet = jax.lax.cond(sample_now, decide, skip, state)
    go = quiet & dwelled & sample_now
    return go | (t1 >= mission.trigger_timeout - 0.5 * dt), state, go


def freeze(params: Params, carry: StepCarry, t: Array, dt: Array, active: Array, y_next: LoopState,
           contact: Contact, approach_only: bool = False) -> tuple[StepCarry, Array]:
    """Divergence (a non-finite state, a tilt beyond ``DIVERGENCE_TILT_RAD`` or a depth below the deck beyond
    ``DIVERGENCE_DEPTH_M``), then the carry after the step: an active sample that neither landed nor diverged
    advances to ``y_next``; a landed or diverged one is frozen. Returns ``(carry, advance)``."""
    crossed, frac = contact.crossed, contact.frac
    diverged = active & ~crossed & _is_diverged(y_next)
    advance = active & ~diverged
    # computed once per step, not once per state leaf (see materialize)
    if approach_only:  # crossed and frac are constants
        diverged, advance, active = materialize((diverged, advance, active), runtime_false(params))
    else:
        crossed, frac, diverged, advance, active = materialize((crossed, frac, diverged, advance, active),
                                                               runtime_false(params))
    y_new = jax.tree_util.tree_map(lambda n, o: jnp.where(advance, n, o), y_next, carry.y)
    status = jnp.where(crossed, LANDED, jnp.where(diverged, DIVERGED, carry.status)).astype(jnp.int32)
    end_time = jnp.where(active, jnp.where(crossed, contact.now.time, t + dt), carry.end_time)
    return carry._replace(y=y_new, status=status, touchdown=contact.touchdown, end_time=end_time), advance


def descent_trigger(params: Params, settings: Settings, carry: StepCarry, t: Array, dt: Array, advance: Array,
                    y_next: LoopState, pos1: Vec3, i: Array | None = None, wave_ctx: Any = None) -> StepCarry:
    """The mission's switch from the approach to the descent phase after the step ending at ``t + dt``: at
    ``mission.trigger_time``, after the hover error ``|pos1 - xi_d|`` (m) has dwelled inside its tolerance, or when
    the deck is also quiet ("quiescence"), or will stay quiet over the descent ("predicted", "oracle":
    ``predicted_ready``; they need the step index ``i`` and, "oracle", ``SampleContext.waves``), or at the timeout
    (``MissionParams``)."""
    mission, phase = params.mission, carry.phase
    t1 = t + dt
    inside = safe_norm(pos1 - params.rpc.position_setpoint) < mission.dwell_tolerance
    dwell = jnp.where(inside & advance, carry.dwell + dt, jnp.where(advance, 0.0, carry.dwell))
    dwelled = (dwell >= mission.dwell_time - 0.5 * dt) | (t1 >= mission.trigger_timeout - 0.5 * dt)
    by_time = t1 >= mission.trigger_time - 0.5 * dt
    ready = jnp.where(mission.use_dwell > 0.5, dwelled, by_time)
    if settings.quiescence:
        ready, quiet, quiesced = quiescence_ready(mission, y_next.vessel, dwell, carry.quiet, advance, t1, dt,
                                                  settings.deck, mru_motion(y_next))
        carry = carry._replace(quiet=quiet)
    if settings.predictor is not None:
        ready, predictor, quiesced = predicted_ready(params, settings, carry, y_next, pos1, dwell, advance, i, t1,
                                                     dt, wave_ctx)
        carry = carry._replace(y=carry.y._replace(predictor=predictor))
    switch = advance & (phase == 0) & ready
    if settings.quiescence or settings.predictor is not None:
        timed_out = switch & ~quiesced
    else:
        timed_out = switch & (mission.use_dwell > 0.5) & (dwell < mission.dwell_time - 0.5 * dt)
    return carry._replace(
        phase=jnp.where(switch, 1, phase).astype(jnp.int32),
        descent_time=jnp.where(switch, t1, carry.descent_time),
        descent_rel_position=where3(switch, pos1, carry.descent_rel_position),
        descent_by_timeout=carry.descent_by_timeout | timed_out,
        dwell=dwell,
    )
