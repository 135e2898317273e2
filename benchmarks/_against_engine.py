"""The check that a baseline loop (NumPy, Numba) lands where the engine does, shared by their tests."""

from __future__ import annotations

import numpy as np

from landing_jax import config as cfg
from landing_jax.baselines import numpy_loop as nl
from landing_jax.closed_loop import LANDED, build
from landing_jax.montecarlo import engine

# float64 landing points (touchdown x, y in m and time in s) within 1e-6, float32 within 1e-4
TOLERANCE = {"float64": 1e-6, "float32": 1e-4}
MISSION = ['simulation.mode="mission"', 'initial.start="explicit"', "simulation.duration_s=30.0",
           'mission.descent_trigger="dwell"', "wind.steady=0.5", "wind.sigma=8.0"]


def landing_point_difference(simulate, overrides: list[str], dtype: str, indices) -> float:
    """Max |difference| of the landing points (x, y, time) between the engine and ``simulate`` (a baseline's
    ``simulate(params, settings, seed, indices) -> (carry, timing)``) on the samples ``indices`` of the
    config with ``overrides``; asserts first that both give the same status (every sample landed), descent
    times within ``TOLERANCE`` and the same descent-by-timeout flags."""
    params, settings = build(cfg.load_config(None, [*overrides, f'simulation.dtype="{dtype}"']))
    out = engine.run_batch(params, settings, 0, np.asarray(indices))
    carry, _ = simulate(params, settings, 0, indices)
    assert np.array_equal(np.asarray(out.status), carry.status)
    assert np.all(carry.status == LANDED)
    np.testing.assert_allclose(carry.descent_time, out.descent_time, atol=TOLERANCE[dtype])
    np.testing.assert_array_equal(carry.descent_by_timeout, np.asarray(out.descent_by_timeout))
    td = out.touchdown
    expected = np.stack([td.rel_position[:, 0], td.rel_position[:, 1], td.time], axis=1)
    return float(np.max(np.abs(nl.landing_points(carry) - expected)))
