"""The NumPy baseline against the engine: same landing points on a few samples of the whole mission.

Not in the default test run (``testpaths = ["tests"]``); run with ``python -m pytest benchmarks -q``.
Tolerances: float64 landing points (touchdown x, y in m and time in s) within 1e-6 (measured: ~2e-15), float32
within 1e-4 (measured: ~4e-7 m), the same status and descent times for every sample.
"""

from __future__ import annotations

import jax
import pytest

from benchmarks._against_engine import MISSION, TOLERANCE, landing_point_difference
from landing_jax.baselines import numpy_loop as nl


@pytest.mark.parametrize("dtype", ["float64", "float32"])
def test_mission_landing_points_match_the_engine(dtype):
    jax.config.update("jax_enable_x64", True)
    diff = landing_point_difference(nl.simulate, MISSION, dtype, [0, 1, 2])
    assert diff < TOLERANCE[dtype], diff


def test_sea_state_6_descent_with_dispersion_matches_the_engine():
    jax.config.update("jax_enable_x64", True)
    overrides = ["simulation.duration_s=1.5", "vessel.sea_state=6", "dispersion.mass_fraction=0.1",
                 "dispersion.inertia_fraction=0.1", "dispersion.drag_fraction=0.2",
                 'options.turbulence_coupling="force"']
    assert landing_point_difference(nl.simulate, overrides, "float64", [3, 4]) < TOLERANCE["float64"]
