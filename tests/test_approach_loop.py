"""The mission's approach loop (``Settings.approach_loop``, which ``engine.group_models`` turns on for programs of
many missions): RPC-only steps while no active sample descends, then the general block loop from the step after the
first descent. It must change nothing: the outcome of every sample equal, bit for bit, to that of the general loop
alone, for the time trigger (every sample descends at one step) and the dwell trigger (each at its own step: mixed
phases after the approach loop), on the envelope's sea."""

import dataclasses
import importlib

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from landing_jax import config as cfg
from landing_jax.closed_loop import LANDED, build

rollout_mod = importlib.import_module("landing_jax.closed_loop.rollout")  # the package exports a function of that name
CONFIG = "configs/envelope/spectral_mission.toml"
BASE = ["vessel.sea_state=4", "wind.steady=1.0", "vessel.wave_heading_deg=60.0"]
TRIGGERS = {"time": ['mission.descent_trigger="time"', "mission.descent_trigger_time_s=3.0"],
            "dwell": ['mission.descent_trigger="dwell"', "mission.dwell_tolerance_m=2.0", "mission.dwell_time_s=0.3"]}


def program(settings, loop: bool):
    """``f(params) -> Outcome`` (NumPy leaves): ``rollout_batch`` of samples 0..7 with the approach loop on or off
    (``Settings.approach_loop``)."""
    settings = dataclasses.replace(settings, approach_loop=loop)
    assert rollout_mod.approach_loop(settings) is loop
    fn = jax.jit(lambda p, idx: rollout_mod.rollout_batch(p, settings, jnp.uint32(5), idx))
    return lambda params: jax.device_get(fn(params, jnp.arange(8, dtype=jnp.int32)))


@pytest.fixture(scope="module")
def programs():
    """The two programs (loop on, off) of the envelope's mission, shared by the triggers (an array parameter)."""
    _, settings = build(cfg.load_config(CONFIG, [*BASE, *TRIGGERS["time"]]))
    assert not rollout_mod.approach_loop(settings)  # off unless asked for (the driver, for many missions)
    return settings, program(settings, True), program(settings, False)


@pytest.mark.parametrize("trigger", list(TRIGGERS))
def test_approach_loop_changes_no_outcome_bitwise(programs, trigger):
    params, settings = build(cfg.load_config(CONFIG, [*BASE, *TRIGGERS[trigger]]))
    reference, loop_on, loop_off = programs
    assert settings == reference
    on, off = loop_on(params), loop_off(params)
    for (path, a), b in zip(jax.tree_util.tree_flatten_with_path(on)[0], jax.tree_util.tree_leaves(off)):
        a, b = np.atleast_1d(np.asarray(a)), np.atleast_1d(np.asarray(b))
        assert a.dtype == b.dtype and a.shape == b.shape, jax.tree_util.keystr(path)
        assert np.array_equal(a.view(np.uint8), b.view(np.uint8)), jax.tree_util.keystr(path)
    status, descent = np.asarray(on.status), np.asarray(on.descent_time)
    assert np.all(status == LANDED)  # every sample approached, descended and landed
    if trigger == "time":  # one step for all: the approach loop ends there
        assert np.all(descent == descent[0])
    else:  # each its own step: the block loop goes on with phases mixed
        assert len(np.unique(descent)) > 1


def test_the_driver_takes_the_approach_loop_for_many_missions_only():
    """``engine.group_models``: a mission program's missions (its scenarios' samples, summed) at or above
    ``APPROACH_LOOP_MISSIONS`` take the approach loop; fewer (the default sweep's 1000 a scenario) do not."""
    from landing_jax.montecarlo import engine
    from landing_jax.montecarlo import envelope as env

    study = env.build_study(CONFIG, [*BASE[1:], *TRIGGERS["time"]], [env.parse_axis("vessel.sea_state=3,4")],
                            None, None)
    assert len(study.scenarios) == 2
    for samples, expected in ((1000, False), (engine.APPROACH_LOOP_MISSIONS // 2 - 1, False),
                              (engine.APPROACH_LOOP_MISSIONS // 2, True)):
        models = engine.group_models(study.scenarios, samples)
        assert [rollout_mod.approach_loop(s) for _, s in models.values()] == [expected] * 2, samples
    _, fig8 = build(cfg.load_config(None, []))  # the default config (the paper's first run, one scenario)
    assert not rollout_mod.approach_loop(fig8)
