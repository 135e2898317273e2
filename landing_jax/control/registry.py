"""The controller interface: a controller is a gains ``NamedTuple`` of arrays and pure functions, registered by name.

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


_REGISTRY: dict[str, Controller] = {}
_BUILTINS_LOADED = False


class ControllerError(ValueError):
    """A controller definition or choice problem (a ``config.ConfigError`` subclass is raised to users)."""


def register(controller: Controller, replace: bool = False) -> Controller:
    """Add ``controller`` to the registry under ``controller.name`` and return it.

    A controller with ``defaults`` gets the configuration table ``[controller.<name>]`` with them (so
    ``--set controller.<name>.<gain>=...`` works). Raises ``config.ConfigError`` (one line) for a name
    already taken (unless ``replace``), a phase that is not "approach"/"descent", or defaults that miss
    or add a gain of ``gains_type``.
    """
    from landing_jax import config as cfg

    _load_builtins()
    name = controller.name
    if not name.isidentifier() or name in ("estimates", "approach", "descent"):
        raise cfg.ConfigError(f"controller name {name!r} must be an identifier other than estimates/approach/descent")
    if name in _REGISTRY and not replace:
        raise cfg.ConfigError(f"controller '{name}' is already registered")
    bad = [p for p in controller.phases if p not in PHASES]
    if bad or not controller.phases:
        raise cfg.ConfigError(f"controller '{name}': phases must be among {PHASES}, got {controller.phases!r}")
    if controller.defaults is not None:
        check_gains(name, controller.gains_type, controller.defaults)
        cfg.register_controller_table(name, dict(controller.defaults))
    _REGISTRY[name] = controller
    return controller


def unregister(name: str) -> None:
    """Remove a registered controller and its configuration table (tests, notebooks); built-ins stay."""
    from landing_jax import config as cfg

    if name in ("rpc", "rac", "pid", "geometric"):
        raise cfg.ConfigError(f"controller '{name}' is built in")
    controller = _REGISTRY.pop(name, None)
    if controller is not None and controller.defaults is not None:
        cfg.unregister_controller_table(name)


def check_gains(name: str, gains_type: type, values: Mapping[str, Any]) -> None:
    """Raise ``config.ConfigError`` if ``values`` misses a gain of ``gains_type`` or has one it does not know."""
    from landing_jax import config as cfg

    missing = [f for f in gains_type._fields if f not in values]
    if missing:
        raise cfg.ConfigError(f"controller '{name}' is missing gain '{missing[0]}' (config key "
                              f"'controller.{name}.{missing[0]}')")
    extra = [k for k in values if k not in gains_type._fields]
    if extra:
        raise cfg.ConfigError(f"controller '{name}' has no gain '{extra[0]}' (its gains: "
                              f"{', '.join(gains_type._fields)})")


def get(name: str) -> Controller:
    """The registered controller ``name``; ``config.ConfigError`` naming the known ones otherwise."""
    from landing_jax import config as cfg

    _load_builtins()
    if name not in _REGISTRY:
        raise cfg.ConfigError(f"unknown controller '{name}' (registered: {', '.join(sorted(_REGISTRY))})")
    return _REGISTRY[name]


def names() -> tuple[str, ...]:
    """Names of the registered controllers."""
    _load_builtins()
    return tuple(_REGISTRY)


def gains_from_table(controller: Controller, table: Mapping[str, Any], to_array: Callable[[Any], Array]) -> Any:
    """The gains NamedTuple of ``controller`` from its configuration table (every gain through ``to_array``)."""
    check_gains(controller.name, controller.gains_type, table)
    return controller.gains_type(**{f: to_array(table[f]) for f in controller.gains_type._fields})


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


def _load_builtins() -> None:
    global _BUILTINS_LOADED
    if not _BUILTINS_LOADED:
        _BUILTINS_LOADED = True
        from landing_jax.control import builtin  # noqa: F401  (registers rpc, rac, pid, geometric)
