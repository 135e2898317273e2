"""Allocation and actuators stage: from the controllers' commanded thrust and torques to those applied.

The paper's configuration has instant actuators: the applied collective thrust (N, along body z) and torques
(N m, body frame) are the commands, already saturated to eq. (9)'s box by the controllers.
"""

from __future__ import annotations

from landing_jax.closed_loop.state import Settings


def flow(settings: Settings, s: dict) -> dict:
    """Outputs ``thrust`` (() N) and ``torque`` (``Vec3`` N m, body frame) applied to the rigid body."""
    out = s["command"]
    return {"thrust": out.thrust, "torque": out.torque}
