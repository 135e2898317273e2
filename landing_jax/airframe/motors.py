"""Motor dynamics: each rotor's speed follows its command through a first-order lag.

    tau_i dw_i/dt = w_cmd,i - w_i,   tau_i = tau_up if w_cmd,i > w_i else tau_down,

with the command saturated to ``[speed_min, speed_max]`` first. Over a plant step ``h`` with the command held
(zero-order hold) the speed moves monotonically toward the command and never crosses it, so the branch of
``tau`` cannot change inside the step and the exact solution is

    w_i(t + h) = w_cmd,i + (w_i(t) - w_cmd,i) exp(-h / tau_i).

This is the discretisation PX4-SITL_gazebo-classic uses (``include/common.h`` ``FirstOrderFilter::updateFilter``,
commit 807b67bb3007113ea52fd36ec2cefae4a5fa3f85, L142-160, "discretized system (ZoH)"), with the same branch
rule (spin-up when the command exceeds the present speed). Being exact, it is stable for any step ``h``: the
new speed is a convex combination of the old speed and the command, so a speed inside the limits stays inside.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
from jax import Array

from landing_jax.airframe.presets import VehicleParams


class MotorParams(NamedTuple):
    """Parameters of the ``n`` motors (array leaves).

    speed_min: (n,) idle speed, rad/s.    speed_max: (n,) maximum speed, rad/s.
    time_constant_up: (n,) spin-up constant, s.    time_constant_down: (n,) spin-down constant, s.
    thrust_coefficient: (n,) ``k_f`` in ``T = k_f w^2``, N s^2/rad^2.
    """

    speed_min: Array
    speed_max: Array
    time_constant_up: Array
    time_constant_down: Array
    thrust_coefficient: Array


def motor_params(vehicle: VehicleParams) -> MotorParams:
    """The motor part of a vehicle."""
    return MotorParams(
        speed_min=jnp.asarray(vehicle.speed_min),
        speed_max=jnp.asarray(vehicle.speed_max),
        time_constant_up=jnp.asarray(vehicle.time_constant_up),
        time_constant_down=jnp.asarray(vehicle.time_constant_down),
        thrust_coefficient=jnp.asarray(vehicle.thrust_coefficient),
    )


def motor_step(speed: Array, command: Array, params: MotorParams, dt: float | Array) -> Array:
    """Rotor speeds after one step ``dt`` (s) with ``command`` held, exact (module docstring).

    Args:
        speed: (n,) rotor speeds at the start of the step, rad/s (inside the limits).
        command: (n,) commanded speeds, rad/s; saturated to ``[speed_min, speed_max]``.
    Returns:
        (n,) rotor speeds at the end of the step, rad/s.
    """
    target = jnp.clip(command, params.speed_min, params.speed_max)
    tau = jnp.where(target > speed, params.time_constant_up, params.time_constant_down)
    return target + (speed - target) * jnp.exp(-dt / tau)


def rotor_thrust(speed: Array, params: MotorParams) -> Array:
    """(n,) rotor thrusts ``T_i = k_f w_i^2`` along +z body, N (``gazebo_motor_model.cpp`` L202)."""
    return params.thrust_coefficient * speed * speed
