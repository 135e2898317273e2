"""Sensing stage: what the drone measures.

The paper's configuration measures perfectly: the control laws read the true state and its motion relative to
the deck (``registry.Measurements``).
"""

from __future__ import annotations

from typing import Any

from landing_jax.closed_loop.state import LoopState, Params, Settings
from landing_jax.control import registry
from landing_jax.physics.rotations import (
    vec3,
)


def measurements(params: Params, y: LoopState, rel: Any) -> registry.Measurements:
    """What the control laws read (``registry.Measurements``) from the state ``y`` and its relative motion."""
    return registry.Measurements(rel=rel, quad=y.quad, vessel=y.vessel, gravity=params.quad.gravity,
                                 adapt_disturbance=params.adapt_disturbance,
                                 setpoint=vec3(params.rpc.position_setpoint), yaw_setpoint=params.rpc.yaw_setpoint)


def flow(settings: Settings, s: dict) -> dict:
    """Output ``meas``: ``measurements`` of the state ``y`` and its relative motion ``rel``."""
    return {"meas": measurements(s["params"], s["y"], s["rel"])}
