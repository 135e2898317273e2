"""Closed loop (Sections 4-5): RPC approach, RAC descent, saturation, scan vs loop, dtype agreement."""

import jax
import jax.numpy as jnp
import numpy as np
from conftest import load

from landing_jax.closed_loop import LANDED, RUNNING, build, make_stepper, outcome_of, rollout
from landing_jax.simulate import trajectory_arrays


def test_rpc_reaches_hover_point(rpc_run):
    params, settings, outcome, (y, d) = rpc_run
    assert int(outcome.status) == RUNNING  # RPC never "lands"
    err = np.asarray(d.rel_position) - np.array([0.0, 0.0, 0.5])
    norm = np.linalg.norm(err, axis=-1)
    assert norm[0] > 8.0  # starts 5 m off in x, y and 4.5 m in z
    # Measured: 0.20 m at 20 s (paper: "converges within 15 s"). The residual is the steady wind
    # (0.5 N) against the soft position gain k1 = 0.3, see README "Reproduction".
    assert norm[-1] < 0.3
    assert norm[-1] < norm[len(norm) // 2]


def test_rpc_attitude_tracks_command_within_about_3s(rpc_run):
    params, settings, outcome, (y, d) = rpc_run
    t = np.arange(np.asarray(d.thrust).shape[0]) * settings.dt
    att_err = np.abs(np.asarray(y.quad.euler) - np.asarray(d.desired_euler)).max(-1)
    late = t > 3.5
    assert att_err[0] > np.radians(20)  # a real transient: 22.5 deg of yaw and ~35 deg of pitch command
    assert att_err[late].max() < np.radians(1.0)  # paper: attitude synchronised within 3 s


def test_saturation_is_respected(rpc_run, rac_runs):
    for params, _settings, _outcome, (_y, d) in [rpc_run, rac_runs["float32"]]:
        thrust, cmd = np.asarray(d.thrust), np.asarray(d.thrust_cmd)
        tau, tau_cmd = np.asarray(d.torque), np.asarray(d.torque_cmd)
        lo, hi, tmax = (float(x) for x in params.bounds)
        assert thrust.min() >= lo and thrust.max() <= hi
        assert np.abs(tau).max() <= tmax
        inside = (cmd > lo) & (cmd < hi)
        np.testing.assert_array_equal(thrust[inside], cmd[inside])
        np.testing.assert_array_equal(tau[np.abs(tau_cmd) < tmax], tau_cmd[np.abs(tau_cmd) < tmax])
        # the limits are actually hit in both runs (the test is not vacuous)
        assert np.any(~inside) or np.any(np.abs(tau_cmd) > tmax)


def test_rac_touches_down_in_under_a_second(rac_runs):
    params, settings, outcome, history = rac_runs["float32"]
    assert int(outcome.status) == LANDED
    td = outcome.touchdown
    assert 0.2 < float(td.time) < 1.0
    assert np.hypot(*np.asarray(td.rel_position[:2])) < 0.1
    assert abs(float(td.rel_position[2]) - float(params.z_touchdown)) < 1e-6  # interpolated crossing
    assert np.abs(np.asarray(td.rel_euler)).max() < np.radians(2)  # attitude synchronised with the deck
    assert float(td.rel_velocity[2]) < 0  # descending at contact


def test_float32_and_float64_agree_on_landing_point(rac_runs):
    p32 = np.asarray(rac_runs["float32"][2].touchdown.rel_position)
    p64 = np.asarray(rac_runs["float64"][2].touchdown.rel_position)
    assert rac_runs["float32"][2].touchdown.rel_position.dtype == jnp.float32
    assert rac_runs["float64"][2].touchdown.rel_position.dtype == jnp.float64
    np.testing.assert_allclose(p32, p64, atol=1e-4)  # stated tolerance: 0.1 mm (measured ~2e-5 m)
    t32, t64 = float(rac_runs["float32"][2].touchdown.time), float(rac_runs["float64"][2].touchdown.time)
    assert abs(t32 - t64) < 1e-4


def test_scan_equals_step_by_step_loop():
    config = load('simulation.dtype="float64"', "simulation.duration_s=0.2")
    params, settings = build(config)
    scanned, _ = jax.jit(lambda p: rollout(p, settings, 3, 5))(params)
    carry, step = make_stepper(params, settings, 3, 5)
    step = jax.jit(step)
    for i in range(settings.n_steps):
        carry, _ = step(carry, jnp.asarray(i, jnp.int32))
    looped = outcome_of(carry)
    for a, b in zip(jax.tree_util.tree_leaves(scanned), jax.tree_util.tree_leaves(looped)):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-12, atol=1e-14)


def test_wdae_holds_disturbance_bounds_at_zero():
    params, settings = build(load("options.disturbance_adaptation=false", "simulation.duration_s=0.3"))
    outcome, (y, d) = jax.jit(lambda p: rollout(p, settings, 0, 0, record=True))(params)
    assert np.all(np.asarray(d.force_bound) == 0) and np.all(np.asarray(d.torque_bound) == 0)
    params_full, _ = build(load("simulation.duration_s=0.3"))
    _, (_, d_full) = jax.jit(lambda p: rollout(p, settings, 0, 0, record=True))(params_full)
    assert float(np.asarray(d_full.force_bound)[-1]) > 0.01  # the full method does adapt


def test_touchdown_is_recorded_and_history_cut(rac_runs):
    params, settings, outcome, history = rac_runs["float32"]
    arrays = trajectory_arrays(outcome, history, params, settings)
    assert arrays["t"][-1] >= float(outcome.touchdown.time) > arrays["t"][-2]
    z = arrays["relative_position_m"][:, 2]
    assert z[-2] > float(params.z_touchdown) >= z[-1] - 1e-6 or z[-1] > float(params.z_touchdown) > 0


def test_mission_switches_to_rac_then_lands():
    config = load("simulation.mode=mission", "simulation.duration_s=21.5", "mission.descent_trigger_time_s=20",
                  path="configs/paper/rpc_sea_state_2.toml")
    params, settings = build(config)
    outcome, _ = jax.jit(lambda p: rollout(p, settings, 0, 0))(params)
    assert int(outcome.status) == LANDED
    assert abs(float(outcome.descent_time) - 20.0) < settings.dt + 1e-9
    assert 20.0 < float(outcome.touchdown.time) < 21.0
    # The landing error is the hover error at the start of descent plus the drift during it.
    hover_error = np.asarray(outcome.descent_rel_position[:2])
    landing = np.asarray(outcome.touchdown.rel_position[:2])
    assert np.linalg.norm(landing - hover_error) < 0.1


def test_materialize_is_exact_and_stays_an_xla_loop_under_the_engine_compiler_options():
    """From 2048 samples per device XLA:CPU handed every ``materialize`` reduction to YNNPACK, one
    library call each (~230 per step, 3x slower); ``compiler_options()`` keeps them XLA loops, and
    ``materialize`` stays the identity bit for bit (NaN, infinities, -0.0 as +0.0)."""
    from landing_jax.closed_loop import compiler_options, materialize

    x = np.linspace(-3.0, 3.0, 8192).astype(np.float32)
    x[:4] = [np.nan, np.inf, -np.inf, -0.0]
    flag = jnp.asarray(False)

    def f(x, flag):
        return materialize((x * 2, x > 0), flag)

    compiled = jax.jit(f).lower(x, flag).compile(compiler_options=compiler_options())
    common = {"xla_cpu_experimental_ynn_fusion_type": "", "xla_cpu_copy_insertion_use_region_analysis": True}
    assert compiler_options() == common  # this CPU jaxlib knows them
    assert compiler_options("cpu", "float32") == compiler_options()  # float32 programs: LLVM's vector width
    assert compiler_options("cpu", "float64") == {**common, "xla_cpu_prefer_vector_width": "512"}
    assert "__ynn_fusion" not in compiled.as_text()
    doubled, positive = compiled(x, flag)
    expect = x * 2
    expect[3] = 0.0  # -0.0 + 0 = +0.0
    np.testing.assert_array_equal(np.asarray(doubled).view(np.uint32), expect.view(np.uint32))
    np.testing.assert_array_equal(np.asarray(positive), x > 0)
