"""Allocation and actuators stage: from the controllers' commands to the thrust and torques applied.

- Ideal actuators (``vehicle.preset = "paper"``), continuous control: the applied collective thrust (N, along
  body z) and torques (N m, body frame) are the commands, already inside eq. (9)'s box (the controllers saturate).
- Ideal actuators, discrete control: the held (and delayed) wrench ``[F_total, tau_x, tau_y, tau_z]``.
- Rotors (``vehicle.preset = "iris"``): the mixer turned the wrench into rotor speed commands at the control
  instant (``control.control_instant``); each rotor's speed follows its held command through a first-order lag
  with separate spin-up and spin-down constants (``airframe/motors.py``, PX4-SITL_gazebo-classic's
  ``FirstOrderFilter``). Inside a plant step the command is constant, so the speed is known in closed form at every
  RK4 stage time, ``w(t) = w_c + (w_0 - w_c) exp(-(t - t_0) / tau)`` (the multirate scheme: the lag exactly, the
  rigid body by RK4); the thrusts ``T_i = k_f w_i^2`` give the wrench through the allocation matrix
  (``airframe/mixer.py``: ``tau_x = y_i T_i``, ``tau_y = -x_i T_i``, ``tau_z = -s_i k_m T_i``). The rotor speeds
  advance by ``airframe.motors.motor_step`` (the same closed form at ``t_0 + dt``) after the step.
"""

from __future__ import annotations

from landing_jax.airframe.mixer import wrench_from_thrusts
from landing_jax.airframe.motors import motor_step, rotor_thrust
from landing_jax.closed_loop.state import Settings
from landing_jax.physics.rotations import Vec3


def flow(settings: Settings, s: dict) -> dict:
    """Outputs ``thrust`` (() N, body z) and ``torque`` (``Vec3`` N m, body frame) applied to the rigid body;
    with rotors also ``rotor_thrust`` ((n,) N)."""
    if settings.actuators == "rotors":
        airframe = s["params"].airframe
        # the lag's closed form at the stage time: motor_step over the time elapsed since the step's start
        speeds = motor_step(s["rotors0"], s["applied"], airframe.motors, s["t"] - s["t0"])
        thrusts = rotor_thrust(speeds, airframe.motors)
        wrench = wrench_from_thrusts(airframe.mixer, thrusts)
        return {"thrust": wrench[0], "torque": Vec3(wrench[1], wrench[2], wrench[3]), "rotor_thrust": thrusts}
    if settings.discrete:
        w = s["applied"]
        return {"thrust": w[0], "torque": Vec3(w[1], w[2], w[3])}
    out = s["command"]
    return {"thrust": out.thrust, "torque": out.torque}
