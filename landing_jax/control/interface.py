"""The controller interface: a controller is a gains ``NamedTuple`` of arrays and pure functions, registered
by name in ``control.registry``.

The closed loop evaluates one controller per phase: ``controller.approach`` (phase 0; "rpc" by default)
and ``controller.descent`` (phase 1; "rac" by default). Both are static (compiled per choice); the gains
are array leaves of ``Params`` (gradients flow through them). A controller measures only through
:class:`Measurements`, i.e. the deck-relative :class:`~landing_jax.physics.relative.RelativeMotion` plus
its own state and the quadrotor's attitude and body rates (docs/model/deck.md), and every law's commands
pass through the same saturation, eq. (9) (``control.common.saturate``).

A :class:`Controller` is

- ``gains_type``: the NamedTuple class of its gains (() or (3,) float arrays).
- ``defaults``: ``{gain name: float or list}``, the ``[controller.<name>]`` table of the configuration
  (``None``: the gains live in a table of another name, the paper's controllers).
- ``init_state(gains, estimates, meas, bounds, phase) -> state``: its state at t = 0 (a NamedTuple of
  () scalars and ``Vec3``); ``estimates`` are the shared ``controller.estimates`` (Section 5.1).
- ``law(state, meas, gains, bounds, phase) -> (ControlOutput, state_dot)``: the commands, the inputs
  saturated by eq. (9), the desired attitude and the state derivative (the same structure as ``state``).
- ``estimates(state) -> dict | None``: its parameter estimates for the diagnostics (``mass_est``,
  ``drag_est``, ``rot_drag_est``, ``inertia_est``, ``force_bound``, ``torque_bound``); ``None``: NaN.
- ``fastest_mode(gains, inertia, mass) -> ()``: the fastest closed-loop rate of the law, 1/s, for the
  RK4 step-size check (``dt * fastest_mode`` must stay well inside RK4's stability interval, 2.78).
- ``project(values) -> values``: the projection ``tune`` applies to tuned gains after each step
  (``{gain: float}`` -> the same keys); the identity where no condition is known.
- ``phases``: the phases it can fly, ``("approach", "descent")`` or one of them.

``phase`` is ``"approach"`` (hold the set point ``xi_d``, yaw ``psi_1d``) or ``"descent"`` (land on the
deck point; see :func:`phase_reference`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, NamedTuple

import jax.numpy as jnp
from jax import Array

from landing_jax.physics.quadrotor import QuadState
from landing_jax.physics.relative import RelativeMotion
from landing_jax.physics.vec3 import Vec3
from landing_jax.physics.vessel import VesselState

PHASES = ("approach", "descent")


class Measurements(NamedTuple):
    """What a control law may read (``Vec3`` vectors inside the closed loop).

    rel: the deck-relative motion (position and velocity of the quadrotor relative to the deck point,
        inertial frame, m and m/s; the deck point's known acceleration ``vessel_accel``, m/s^2; attitudes,
        rates, rotations and their sines and cosines).
    quad: the quadrotor's own state (``euler`` rad, body ``velocity`` m/s, body ``omega`` rad/s); its
        inertial ``position`` must not be used for relative quantities (use ``rel``).
    vessel: the vessel state (the RAC's relative-attitude terms read its attitude).
    gravity: () ``g_s``, m/s^2.
    adapt_disturbance: () 1.0 full method, 0.0 WDAE (MODEL_NOTES 20); baselines ignore it.
    setpoint: the approach set point ``xi_d`` relative to the deck point (``Vec3``), m.
    yaw_setpoint: () ``psi_1d``, rad.
    """

    rel: RelativeMotion
    quad: QuadState
    vessel: VesselState
    gravity: Array
    adapt_disturbance: Array
    setpoint: Vec3
    yaw_setpoint: Array


class Controller(NamedTuple):
    """A registered controller (see the module docstring for the contract of each function)."""

    name: str
    gains_type: type
    defaults: Mapping[str, Any] | None
    init_state: Callable[..., Any]
    law: Callable[..., Any]
    fastest_mode: Callable[..., Any]
    estimates: Callable[[Any], dict | None] = lambda state: None
    project: Callable[[dict], dict] = lambda values: dict(values)
    phases: tuple[str, ...] = PHASES


def phase_reference(meas: Measurements, phase: str, descent_speed: Array) -> tuple[Vec3, Vec3, Array, Array]:
    """The reference a baseline tracks in ``phase``: ``(position, velocity, z_weight, yaw)``.

    approach: hold ``xi_d`` (relative position, m) at zero relative velocity, yaw ``psi_1d``.
    descent: hold ``xi_d``'s x and y, descend at ``descent_speed`` m/s relative to the deck point (the
    z position error is not fed back: ``z_weight`` 0), and turn to the vessel's yaw so that the relative
    yaw at touchdown is zero (as the RAC aligns the relative attitude). Vectors are ``Vec3`` (inertial).
    """
    sp = meas.setpoint
    zero = jnp.zeros_like(meas.yaw_setpoint)
    if phase == "approach":
        return sp, Vec3(zero, zero, zero), jnp.ones_like(zero), meas.yaw_setpoint
    vessel_yaw = meas.quad.euler[2] - meas.rel.euler[2]
    return Vec3(sp.x, sp.y, zero), Vec3(zero, zero, -descent_speed + zero), zero, vessel_yaw


def nan_estimates(like: Array) -> dict[str, Any]:
    """The diagnostics' estimate fields, all NaN (a controller without parameter estimates)."""
    nan = jnp.full_like(like, jnp.nan)
    nan3 = Vec3(nan, nan, nan)
    return {"mass_est": nan, "drag_est": nan3, "rot_drag_est": nan3, "inertia_est": nan3, "force_bound": nan,
            "torque_bound": nan}
