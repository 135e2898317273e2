"""The control loop in discrete time: a zero-order hold at the control rate and a transport delay line.

The plant integrates with its step ``h`` (s); the controller runs every ``N = T / h`` plant steps (``T`` the
control period, s) and its output is held in between (zero-order hold); the held command then passes a delay line
of ``D = L / h`` plant steps (``L`` the latency, s). Both are whole numbers by construction: the helpers below
refuse a period or a latency that is not a whole number of plant steps, with a one-line ValueError.

In the frequency domain the pair acts on the fundamental of a sampled sinusoid of angular frequency ``w`` as the
hold's transfer function ``(1 - e^{-sT}) / (sT)`` times the delay ``e^{-sL}`` at ``s = j w`` (below the Nyquist
frequency ``pi / T``; tests/test_airframe.py checks it against the exact Fourier integral):

    u_applied / u = e^{-j w (T/2 + L)} * sin(w T / 2) / (w T / 2)

i.e. a phase lag of ``w (T/2 + L)`` rad and a gain ``sinc``. The states are pytrees of fixed shape, so both blocks
sit inside a ``lax.scan`` over plant steps; ``N`` and ``D`` are static (they set a modulus and a buffer length).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax.numpy as jnp
from jax import Array

_WHOLE_TOLERANCE = 1e-9  # relative: a ratio within this of an integer is that integer (float seconds in configs)


def check_time_constant(name: str, value: float) -> float:
    """``value`` (s) if it is a finite positive time constant, else a one-line ValueError naming ``name``."""
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a positive time constant in s, got {value}")
    return value


def _whole_steps(duration_s: float, plant_step_s: float) -> int | None:
    ratio = duration_s / plant_step_s
    steps = round(ratio)
    return steps if abs(ratio - steps) <= _WHOLE_TOLERANCE * max(1.0, abs(ratio)) else None


def control_period_steps(rate_hz: float, plant_step_s: float) -> int:
    """Plant steps per control period ``N = (1 / rate_hz) / plant_step_s``, refused unless a whole number >= 1."""
    rate_hz, plant_step_s = float(rate_hz), float(plant_step_s)
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"control.rate_hz must be positive, got {rate_hz}")
    check_time_constant("the plant step dt_s", plant_step_s)
    period = 1.0 / rate_hz
    steps = _whole_steps(period, plant_step_s)
    if steps is None or steps < 1:
        raise ValueError(
            f"the plant step dt_s = {plant_step_s:g} s does not divide the control period 1/rate_hz = {period:g} s"
        )
    return steps


def latency_steps(latency_s: float, plant_step_s: float, horizon_s: float) -> int:
    """Plant steps of the delay line ``D = latency_s / plant_step_s``; refused when negative, not a whole number
    of plant steps, or beyond ``horizon_s`` (the run's duration, s)."""
    latency_s, plant_step_s, horizon_s = float(latency_s), float(plant_step_s), float(horizon_s)
    check_time_constant("the plant step dt_s", plant_step_s)
    if not (math.isfinite(latency_s) and latency_s >= 0):
        raise ValueError(f"control.latency_s must be >= 0 s, got {latency_s}")
    if latency_s > horizon_s:
        raise ValueError(f"control.latency_s = {latency_s:g} s is beyond the horizon of {horizon_s:g} s")
    steps = _whole_steps(latency_s, plant_step_s)
    if steps is None:
        raise ValueError(
            f"control.latency_s = {latency_s:g} s is not a whole number of plant steps dt_s = {plant_step_s:g} s"
        )
    return steps


class HoldState(NamedTuple):
    """Zero-order hold.

    held: (m,) the command latched at the last control instant (units of the command).
    phase: () int32, plant steps since that instant, in ``[0, N)``; 0 means "sample now".
    """

    held: Array
    phase: Array


def hold_init(command: Array) -> HoldState:
    """A hold whose next plant step is a control instant; ``command`` (m,) fills it until then."""
    return HoldState(held=jnp.asarray(command), phase=jnp.zeros((), dtype=jnp.int32))


def is_sample_step(state: HoldState) -> Array:
    """() bool: the controller runs at this plant step (the caller may skip evaluating it otherwise)."""
    return state.phase == 0


def hold_step(state: HoldState, command: Array, period_steps: int) -> tuple[HoldState, Array]:
    """One plant step of the hold: latch ``command`` (m,) at a control instant, else keep the held value.

    Returns the new state and the (m,) command applied during this plant step. ``period_steps`` is ``N``
    (static). With ``N = 1`` the command passes through unchanged.
    """
    held = jnp.where(is_sample_step(state), command, state.held)
    return HoldState(held=held, phase=(state.phase + 1) % period_steps), held


class DelayState(NamedTuple):
    """Transport delay line of ``D`` plant steps (ring buffer).

    buffer: (D, m) the last ``D`` commands that entered, oldest at ``index``.
    index: () int32 slot read (the command of ``D`` steps ago) and then overwritten at the next step.
    """

    buffer: Array
    index: Array


def delay_init(command: Array, steps: int) -> DelayState:
    """A delay line of ``steps`` plant steps (static, >= 0) holding ``command`` (m,) as its past."""
    command = jnp.asarray(command)
    return DelayState(
        buffer=jnp.broadcast_to(command, (steps, *command.shape)), index=jnp.zeros((), dtype=jnp.int32)
    )


def delay_step(state: DelayState, command: Array) -> tuple[DelayState, Array]:
    """One plant step: push ``command`` (m,), return the new state and the command of ``D`` steps ago.

    ``y_k = u_{k-D}``; with ``D = 0`` the command passes through.
    """
    steps = state.buffer.shape[0]
    if steps == 0:
        return state, command
    delayed = state.buffer[state.index]
    buffer = state.buffer.at[state.index].set(command)
    return DelayState(buffer=buffer, index=(state.index + 1) % steps), delayed
