"""The closed loop as a pipeline of named stages (landing_jax/closed_loop/): the stage order, the editing
helpers, and that an edited pipeline computes what the equivalent configuration computes."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import load

from landing_jax import closed_loop
from landing_jax.closed_loop import pipeline
from landing_jax.closed_loop.state import LoopState

STAGE_ORDER = ["environment", "sensing", "estimation", "control", "actuators", "rigid_body"]


def _slope(config, stages=None):
    """The vector field's slope and diagnostics at t = 0 on sample 0's initial state (mission law)."""
    params, settings = closed_loop.build(config)
    ctx, carry = closed_loop.sample_start(params, settings, jnp.asarray(0, jnp.uint32), jnp.asarray(0, jnp.int32))
    params = ctx.params(params)
    noise = tuple(jnp.asarray(0.3 * k, params.quad.mass.dtype) for k in range(6))
    f = closed_loop.vector_field(settings, "mission", pipeline=stages)
    dy, diag = f(jnp.zeros((), params.quad.mass.dtype), carry.y, (params, noise, carry.wave_phase, carry.phase))
    return settings, closed_loop.loop_arrays(dy), closed_loop.loop_arrays(diag)


def _leaves(tree):
    return [np.asarray(x) for x in jax.tree_util.tree_leaves(tree)]


def test_the_paper_pipeline_is_the_diagram_in_order():
    settings = closed_loop.build(load())[1]
    assert [s.name for s in pipeline.stages(settings)] == STAGE_ORDER


def test_editing_helpers_place_and_refuse_by_name():
    stages = pipeline.stages(closed_loop.build(load())[1])
    extra = pipeline.Stage("probe", lambda settings, s: {})
    assert [s.name for s in pipeline.insert_before(stages, "control", extra)][3] == "probe"
    assert [s.name for s in pipeline.insert_after(stages, "control", extra)][4] == "probe"
    replaced = pipeline.replace_fn(stages, "sensing", extra.fn)
    assert [s.name for s in replaced] == STAGE_ORDER and replaced[1].fn is extra.fn
    with pytest.raises(ValueError, match="no stage named 'nope'"):
        pipeline.insert_before(stages, "nope", extra)


def test_a_stage_that_removes_the_wind_equals_a_config_without_wind():
    """A stage inserted after the environment that zeroes the wind's force and torque on the drone gives the
    rigid body's slope of a configuration whose wind is switched off (steady, gust and turbulence zero); the
    vessel's slope is untouched by either. An independent route to the same numbers through the stage seam."""
    windy = load("simulation.mode=\"mission\"")
    calm = load("simulation.mode=\"mission\"", "wind.steady=0.0", "wind.sigma=0.0",
                "wind.gust_amplitude=[0.0, 0.0, 0.0]")

    def no_wind(settings, s):
        zero = jax.tree_util.tree_map(jnp.zeros_like, s["force_dist"])
        return {"force_dist": zero, "torque_dist": jax.tree_util.tree_map(jnp.zeros_like, s["torque_dist"])}

    settings = closed_loop.build(windy)[1]
    edited = pipeline.insert_after(pipeline.stages(settings), "environment", pipeline.Stage("no_wind", no_wind))
    _, dy_edit, diag_edit = _slope(windy, edited)
    _, dy_calm, diag_calm = _slope(calm)
    _, dy_windy, diag_windy = _slope(windy)
    assert np.abs(np.asarray(diag_windy.wind_force)).max() > 0.1  # the default wind acts (not vacuous)
    for a, b in zip(_leaves(dy_edit.quad), _leaves(dy_calm.quad)):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)
    assert not all(np.allclose(a, b) for a, b in zip(_leaves(dy_windy.quad), _leaves(dy_calm.quad)))
    for a, b in zip(_leaves(dy_edit.vessel), _leaves(dy_windy.vessel)):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(np.asarray(diag_edit.wind_force), 0.0)


def test_the_slope_has_one_entry_per_state_field():
    _, dy, _ = _slope(load("simulation.mode=\"mission\""))
    assert isinstance(dy, LoopState)
    assert all(getattr(dy, f) is not None for f in ("quad", "vessel", "wind", "approach", "descent"))
