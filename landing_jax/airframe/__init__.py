"""The airframe's building blocks: vehicle presets, motor lag, control allocation, and the
discrete-time control loop (zero-order hold and transport delay).

One concept per module:

- :mod:`~landing_jax.airframe.presets`: :class:`VehicleParams` and the ``"paper"`` / ``"iris"`` presets;
- :mod:`~landing_jax.airframe.motors`: first-order rotor-speed lag with spin-up / spin-down constants;
- :mod:`~landing_jax.airframe.mixer`: allocation matrix, its inverse, PX4-style prioritised desaturation;
- :mod:`~landing_jax.airframe.discrete`: zero-order hold, delay line and their validation helpers;
- :mod:`~landing_jax.airframe.spec`: ``[vehicle]`` and ``[control]`` resolved into a :class:`VehicleSpec`
  (:func:`vehicle_spec`, called by ``config.validate``).

Every function is pure and acts on one sample (vmap at the driver). The loop's stages use them
(``landing_jax/closed_loop/``: ``parameters.build`` reads ``vehicle_spec``, the actuators stage the motors and
the mixer's matrix, ``pipeline.control_instant`` the mixer, ``rollout`` ``motor_step`` and the delay line). The loop
latches the controller at its instants with a batch-uniform ``lax.cond`` on the step index, which is what
``hold_step`` does per sample; ``hold_step`` serves the hold's frequency-domain check in tests/test_airframe.py.

Frames and units: the body frame is the project's (``physics/quadrotor.py``): x forward, y left, z up, thrust
along +z body; SI units throughout (kg, m, s, rad, N, N m).
"""

from landing_jax.airframe.discrete import (
    DelayState,
    HoldState,
    check_time_constant,
    control_period_steps,
    delay_init,
    delay_step,
    hold_init,
    hold_step,
    is_sample_step,
    latency_steps,
)
from landing_jax.airframe.mixer import (
    Mixer,
    allocate,
    allocation_matrix,
    make_mixer,
    rotor_speed_command,
    wrench_from_thrusts,
)
from landing_jax.airframe.motors import MotorParams, motor_params, motor_step, rotor_thrust
from landing_jax.airframe.presets import PRESETS, VehicleParams, check_vehicle, is_ideal, vehicle_preset

__all__ = [
    "PRESETS",
    "DelayState",
    "HoldState",
    "Mixer",
    "MotorParams",
    "VehicleParams",
    "allocate",
    "allocation_matrix",
    "check_time_constant",
    "check_vehicle",
    "control_period_steps",
    "delay_init",
    "delay_step",
    "hold_init",
    "hold_step",
    "is_ideal",
    "is_sample_step",
    "latency_steps",
    "make_mixer",
    "motor_params",
    "motor_step",
    "rotor_speed_command",
    "rotor_thrust",
    "vehicle_preset",
    "wrench_from_thrusts",
]
