"""Control allocation: from the wrench ``(F_total, tau_x, tau_y, tau_z)`` to rotor thrusts and speed commands.

Allocation matrix (body frame x fwd, y left, z up; rotor ``i`` at ``r_i = (x_i, y_i, z_i)`` m with thrust ``T_i``
N along +z body, so its moment is ``r_i x (0, 0, T_i) = (y_i T_i, -x_i T_i, 0)``, plus the drag torque
``-s_i k_m,i T_i`` about +z, ``s_i`` = +1 ccw / -1 cw, see presets.py)::

    [F_total]   [   1        1      ...]
    [tau_x  ] = [  y_1      y_2     ...]  [T_1, T_2, ...]^T          (4, n) @ (n,)
    [tau_y  ]   [ -x_1     -x_2     ...]
    [tau_z  ]   [-s_1 k_m1 -s_2 k_m2 ...]

Its Moore-Penrose pseudo-inverse ``B`` (n, 4) maps a wrench to thrusts (the exact inverse for n = 4). A geometry
whose matrix has rank < 4 cannot produce every wrench and is refused (:func:`make_mixer`).

Saturation (each ``T_i`` in ``[k_f w_idle^2, k_f w_max^2]``) follows the order of PX4's sequential
desaturation, ``src/modules/control_allocator/ControlAllocation/ControlAllocationSequentialDesaturation.cpp``
(PX4/PX4-Autopilot, commit 1bdcb161cead7bb7e48ba8f27aec3c7c674500b4), ``mixAirmodeRP()`` then ``mixYaw()``:
roll and pitch are mixed with the thrust and desaturated by moving the collective thrust, then yaw is added
and given up (scaled toward zero) until the rotors fit, so the priority is roll/pitch > thrust > yaw.
Each stage is solved exactly here instead of by PX4's desaturation-gain heuristic:

1. roll/pitch: the largest ``s`` in [0, 1] such that some thrust ``F`` fits ``s (tau_x, tau_y)`` with no yaw
   (``s = 1``, roll/pitch kept exactly, whenever any thrust allows it; otherwise both scaled by the same ``s``,
   keeping the torque's direction: PX4's fallback, with airmode off, reduces roll and pitch one after the other);
2. thrust: the commanded ``F`` clipped to the interval that fits stage 1's torques (PX4's
   ``desaturateActuators(_actuator_sp, thrust_z)``);
3. yaw: the commanded ``tau_z`` clipped to the interval that fits stages 1 and 2 (PX4's
   ``desaturateActuators(_actuator_sp, yaw)`` in ``mixYaw()``).

Where this differs from PX4: no 15 % headroom above the maximum for yaw followed by a thrust-only reduction
(``mixYaw()``), no 0.2 effectiveness threshold or half-gain second pass (``computeDesaturationGain``), and thrusts
rather than normalised actuator set points (a perfectly linearised thrust curve). For n > 4 rotors the allocation
stays in the range of the pseudo-inverse, as PX4's ``ControlAllocationPseudoInverse`` does.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np
from jax import Array

from landing_jax.airframe.presets import VehicleParams, check_vehicle, is_ideal


class Mixer(NamedTuple):
    """Allocation of ``n`` rotors (array leaves).

    allocation: (4, n) wrench from rotor thrusts, rows ``F_total`` (N), ``tau_x, tau_y, tau_z`` (N m).
    inverse: (n, 4) its pseudo-inverse, rotor thrusts (N) from a wrench.
    thrust_min: (n,) ``k_f w_idle^2``, N.    thrust_max: (n,) ``k_f w_max^2``, N.
    thrust_coefficient: (n,) ``k_f``, N s^2/rad^2.
    """

    allocation: Array
    inverse: Array
    thrust_min: Array
    thrust_max: Array
    thrust_coefficient: Array


def allocation_matrix(vehicle: VehicleParams) -> Array:
    """(4, n) allocation matrix of the module docstring (traceable: geometry may carry gradients)."""
    position = jnp.asarray(vehicle.rotor_position)
    return jnp.stack(
        [
            jnp.ones_like(position[:, 0]),
            position[:, 1],  # tau_x = y T
            -position[:, 0],  # tau_y = -x T
            -jnp.asarray(vehicle.spin_direction) * jnp.asarray(vehicle.moment_coefficient),  # drag torque
        ]
    )


def make_mixer(vehicle: VehicleParams) -> Mixer:
    """The mixer of a concrete vehicle; one-line ValueError for a geometry that cannot produce every wrench."""
    if is_ideal(vehicle):
        raise ValueError("the ideal vehicle (preset 'paper') has no rotors to allocate to")
    check_vehicle(vehicle)
    allocation = allocation_matrix(vehicle)
    matrix = np.asarray(allocation, dtype=np.float64)
    torque_rank = int(np.linalg.matrix_rank(matrix[1:]))
    if torque_rank < 3:
        raise ValueError(f"rotor geometry cannot produce all three torques (torque rows have rank {torque_rank} < 3)")
    rank = int(np.linalg.matrix_rank(matrix))
    if rank < 4:
        raise ValueError(f"rotor geometry cannot set thrust apart from the torques (allocation rank {rank} < 4)")
    inverse = jnp.linalg.pinv(allocation)
    thrust_column = np.asarray(inverse, dtype=np.float64)[:, 0]
    if not np.all(thrust_column > 0):
        raise ValueError("rotor geometry: collective thrust must raise every rotor (pseudo-inverse thrust column > 0)")
    k_f = jnp.asarray(vehicle.thrust_coefficient)
    thrust_min = k_f * jnp.asarray(vehicle.speed_min) ** 2
    thrust_max = k_f * jnp.asarray(vehicle.speed_max) ** 2
    low, high = np.asarray(thrust_min) / thrust_column, np.asarray(thrust_max) / thrust_column
    if low.max() > high.min():
        raise ValueError("rotor limits leave no collective thrust with zero torque (idle and max speeds too close)")
    return Mixer(allocation, inverse, thrust_min, thrust_max, k_f)


def _interval(base: Array, direction: Array, low: Array, high: Array) -> tuple[Array, Array]:
    """The () interval of ``x`` with ``low <= base + x direction <= high`` (all (n,)); rotors with a zero
    ``direction`` entry do not constrain ``x`` (the callers' ``base`` already fits them)."""
    scale = jnp.max(jnp.abs(direction))
    active = jnp.abs(direction) > 1e-12 * scale
    safe = jnp.where(active, direction, 1.0)
    to_low, to_high = (low - base) / safe, (high - base) / safe
    lower = jnp.where(active, jnp.minimum(to_low, to_high), -jnp.inf)
    upper = jnp.where(active, jnp.maximum(to_low, to_high), jnp.inf)
    return jnp.max(lower), jnp.min(upper)


def allocate(mixer: Mixer, wrench: Array) -> Array:
    """(n,) rotor thrusts (N) for the wrench command ``[F_total, tau_x, tau_y, tau_z]`` (4,), N and N m.

    Inside the attainable set this is ``inverse @ wrench``; outside it, the module docstring's priority:
    roll/pitch kept, then thrust moved, then yaw given up.
    """
    low, high = mixer.thrust_min, mixer.thrust_max
    thrust_dir, roll_dir, pitch_dir, yaw_dir = (mixer.inverse[:, k] for k in range(4))
    roll_pitch = roll_dir * wrench[1] + pitch_dir * wrench[2]  # (n,) thrusts of the commanded roll/pitch, N
    # 1. largest s in [0, 1] with some F fitting F d + s r in the box (d > 0, make_mixer): for every pair (i, j)
    #    (low_i - s r_i) / d_i <= (high_j - s r_j) / d_j, i.e. s (r_j/d_j - r_i/d_i) <= high_j/d_j - low_i/d_i.
    ratio = roll_pitch / thrust_dir
    slope = ratio[None, :] - ratio[:, None]  # (n, n): [i, j]
    room = (high / thrust_dir)[None, :] - (low / thrust_dir)[:, None]
    positive = slope > 0
    bound = jnp.where(positive, room / jnp.where(positive, slope, 1.0), jnp.inf)
    scale = jnp.clip(jnp.min(bound), 0.0, 1.0)
    base = scale * roll_pitch
    # 2. thrust: the command clipped to what fits stage 1's torques
    f_low, f_high = _interval(base, thrust_dir, low, high)
    thrust = jnp.clip(wrench[0], f_low, f_high)
    base = base + thrust * thrust_dir
    # 3. yaw: the command clipped to what fits stages 1 and 2
    y_low, y_high = _interval(base, yaw_dir, low, high)
    yaw = jnp.clip(wrench[3], y_low, y_high)
    return jnp.clip(base + yaw * yaw_dir, low, high)  # the clip removes rounding only


def wrench_from_thrusts(mixer: Mixer, thrusts: Array) -> Array:
    """(4,) ``[F_total, tau_x, tau_y, tau_z]`` (N, N m) produced by rotor thrusts (n,) N."""
    return mixer.allocation @ thrusts


def rotor_speed_command(mixer: Mixer, thrusts: Array) -> Array:
    """(n,) rotor speed commands ``w_i = sqrt(T_i / k_f)``, rad/s, for thrusts (n,) N (0 where ``T_i <= 0``,
    with a finite gradient)."""
    positive = thrusts > 0
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, thrusts, 1.0) / mixer.thrust_coefficient), 0.0)
