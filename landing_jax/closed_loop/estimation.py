"""Estimation stage: the state the controllers act on, estimated from the measurements.

The paper's configuration has no estimator: the estimate is the measurement (perfect state knowledge).
"""

from __future__ import annotations

from landing_jax.closed_loop.state import Settings


def flow(settings: Settings, s: dict) -> dict:
    """Output ``estimate``: the ``registry.Measurements`` the laws read (here the measurement itself)."""
    return {"estimate": s["meas"]}
