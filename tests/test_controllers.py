"""The controller interface and the baselines (issue 14): the paper's controllers bit for bit through the
interface, baseline hover and steady-wind rejection against theory, saturation, gradients against finite
differences, and the custom-controller example."""

from __future__ import annotations

import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from landing_jax import config as cfg
from landing_jax.analysis import sensitivity as sens
from landing_jax.closed_loop import LANDED, build, rollout
from landing_jax.control import registry
from landing_jax.montecarlo import engine
from landing_jax.montecarlo.study import load_study
from landing_jax.physics.rotations import as_arrays, rotation

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "tests" / "data" / "paper_controllers_b6be2ce.npz"
BASELINES = ("pid", "geometric")


def test_paper_controllers_bit_for_bit_with_the_pre_interface_engine():
    """The default study's engine (one compiled group, mission mode, 30 s horizon) through the interface
    gives the landings the engine written around RPC/RAC gave (commit b6be2ce, saved in tests/data)."""
    ref = np.load(REFERENCE)
    study = load_study(None)
    models = engine.group_models(study.scenarios)
    for name in ("w1_ss2", "w1_ss2_wdae", "mission_w1_ss2"):
        params, settings = models[name]
        assert (settings.approach, settings.descent) == ("rpc", "rac")
        out = engine.run_batch(params, settings, 0, np.arange(32))
        got = {"status": out.status, "touchdown.time": out.touchdown.time,
               "touchdown.rel_position": out.touchdown.rel_position,
               "touchdown.rel_velocity": out.touchdown.rel_velocity, "end_time": out.end_time,
               "descent_time": out.descent_time, "final.quad.position": out.final.quad.position}
        for leaf, value in got.items():
            expected = ref[f"{name}.{leaf}"]
            assert value.dtype == expected.dtype
            np.testing.assert_array_equal(value, expected, err_msg=f"{name}.{leaf}")
        assert (out.status == LANDED).sum() >= 30


def _calm(*overrides: str) -> cfg.Config:
    """Approach-only hover start over a still deck: no waves (set in the params), no vessel forcing."""
    return cfg.load_config(None, ["simulation.mode=rpc", "simulation.duration_s=30.0", "simulation.dtype=float64",
                                  "wind.sigma=0.0", "wind.gust_amplitude=[0.0, 0.0, 0.0]",
                                  "vessel.disturbance_amplitude=[0.0, 0.0]", "vessel.thrust=[0.0, 0.0, 0.0]",
                                  *overrides])


def _run(config: cfg.Config):
    params, settings = build(config)
    params = params._replace(vessel=params.vessel._replace(wave_accel=jnp.zeros_like(params.vessel.wave_accel)))
    outcome, (states, diag) = jax.jit(lambda p: rollout(p, settings, 0, 0, record=True))(params)
    return params, settings, outcome, states, diag


@pytest.fixture(scope="module")
def hover_runs():
    return {name: _run(_calm("wind.steady=0.0", f"controller.approach={name}")) for name in BASELINES}


@pytest.fixture(scope="module")
def wind_runs():
    return {name: _run(_calm("wind.steady=0.5", f"controller.approach={name}")) for name in BASELINES}


@pytest.mark.parametrize("name", BASELINES)
def test_baseline_hover_holds_in_zero_wind(hover_runs, name):
    params, _, _, _, diag = hover_runs[name]
    error = np.asarray(diag.rel_position) - np.asarray(params.rpc.position_setpoint)
    assert np.abs(error).max() < 1e-3  # the whole 30 s, including the turn to psi_1d = pi/8
    assert abs(float(np.asarray(diag.rel_euler)[-1, 2]) - np.pi / 8) < 1e-3


def test_pid_rejects_a_steady_wind_step_with_zero_steady_state_error(wind_runs):
    params, _, _, _, diag = wind_runs["pid"]
    error = np.linalg.norm(np.asarray(diag.rel_position) - np.asarray(params.rpc.position_setpoint), axis=-1)
    assert error[: len(error) // 3].max() > 5e-3  # the step does push it off the set point ...
    assert error[-50:].max() < 1e-3  # ... and the integrators take it back (last second of 30 s)


def test_geometric_steady_wind_offset_matches_the_linearised_equilibrium(wind_runs):
    """Lee's law has no integrator: at rest ``e_x = R (d_f + m g (e_R x e3)) / k_x`` with ``e_R = d_m / k_R``
    (the steady torque tilts the thrust), ``d_f = d_m = 0.5`` on every body axis."""
    params, _, outcome, _, diag = wind_runs["geometric"]
    g = params.controllers["geometric"]
    k_x, k_r, m, grav = (float(g.k_x), float(g.k_R), float(g.mass_kg), float(params.quad.gravity))
    d = np.full(3, 0.5)
    e_r = d / k_r
    tilt = m * grav * np.cross(e_r, [0.0, 0.0, 1.0])
    rot = np.asarray(as_arrays(rotation(jnp.asarray(outcome.final.quad.euler))))
    predicted = rot @ (d + tilt) / k_x
    error = np.asarray(diag.rel_position)[-1] - np.asarray(params.rpc.position_setpoint)
    assert np.linalg.norm(predicted) > 0.05
    np.testing.assert_allclose(error, predicted, rtol=0.03, atol=2e-3)


@pytest.mark.parametrize("name", BASELINES)
def test_baselines_fly_the_paper_runs_within_saturation(name):
    """Section 5.1's approach from 7 m away settles; Section 5.2's descent lands; eq. (9) and the tilt bound
    hold throughout."""
    approach = cfg.load_config(ROOT / "configs/paper/rpc_sea_state_2.toml", [f"controller.approach={name}"])
    params, settings = build(approach)
    outcome, (states, diag) = jax.jit(lambda p: rollout(p, settings, 0, 0, record=True))(params)
    bounds, max_tilt = params.bounds, float(params.controllers[name].max_tilt_rad)
    torque, thrust = np.asarray(diag.torque), np.asarray(diag.thrust)
    desired_tilt = np.abs(np.asarray(diag.desired_euler)[:, :2]).max()
    assert np.abs(torque).max() <= float(bounds.torque_max)
    assert float(bounds.thrust_min) <= thrust.min() and thrust.max() <= float(bounds.thrust_max)
    assert desired_tilt <= max_tilt + 1e-5
    assert np.abs(np.asarray(states.quad.euler)[:, :2]).max() < max_tilt + 0.1
    final = np.asarray(diag.rel_position)[-50:] - np.asarray(params.rpc.position_setpoint)
    assert np.linalg.norm(final, axis=-1).max() < 0.2  # settled near xi_d (steady wind 0.5, waves, turbulence)
    descent = cfg.load_config(ROOT / "configs/paper/rac_wind1_sea_state_2.toml", [f"controller.descent={name}"])
    params, settings = build(descent)
    outcome, _ = jax.jit(lambda p: rollout(p, settings, 0, 0))(params)
    assert int(outcome.status) == LANDED
    assert 0.1 < -float(outcome.touchdown.rel_velocity[2]) < 0.6  # sinks at about descent_speed_mps


@pytest.mark.parametrize("name", BASELINES)
def test_baseline_tilt_limit_is_reached_and_respected(name):
    """From 7 m away with 40 N of thrust the tilt bound, not the thrust left, limits the thrust vector: the
    commanded tilt reaches max_tilt_rad and never exceeds it; the torques stay within eq. (9). The whole 20 s
    approach of Section 5.1: the program of ``test_baselines_fly_the_paper_runs_within_saturation`` (the
    thrust bound is a parameter), so it is compiled once for both."""
    config = cfg.load_config(ROOT / "configs/paper/rpc_sea_state_2.toml",
                             [f"controller.approach={name}", "saturation.thrust_max_N=40.0"])
    params, settings = build(config)
    _, (states, diag) = jax.jit(lambda p: rollout(p, settings, 0, 0, record=True))(params)
    max_tilt = float(params.controllers[name].max_tilt_rad)
    desired = np.asarray(diag.desired_euler)[:, :2]
    tilt = np.arccos(np.cos(desired[:, 0]) * np.cos(desired[:, 1]))  # angle of the commanded b3 to vertical
    assert abs(tilt.max() - max_tilt) < 1e-3
    assert np.abs(desired).max() <= max_tilt + 1e-5
    assert np.abs(np.asarray(diag.torque)).max() <= float(params.bounds.torque_max)
    assert np.abs(np.asarray(states.quad.euler)[:, :2]).max() < max_tilt + 0.15


@pytest.mark.parametrize("name,gains", [("pid", ("kp_vel_xy", "ki_vel_z")), ("geometric", ("k_v",))])
def test_baseline_gain_gradient_matches_float64_finite_differences(name, gains):
    # w1_ss2 of the Fig. 8 study (the default config: wind condition 1, sea state 2, hover start, descent); not
    # the whole study, whose WDAE scenarios set options.disturbance_adaptation, which a baseline does not read
    from landing_jax.montecarlo.study import Scenario

    scenario = Scenario("w1_ss2", cfg.load_config(None, ['simulation.dtype="float64"', "simulation.duration_s=3.0",
                                                         f"controller.descent={name}"]))
    params, settings = engine.scenario_model(scenario, mode="rac")
    keys = [f"controller.{name}.{gain}" for gain in gains]
    spec = sens.MetricSpec("mean_sq_radius")
    j = jax.jit(sens.objective(params, settings, keys, spec, 0, np.arange(3), checkpointed=False))
    value = sens.get_values(params, keys)
    grad = np.asarray(jax.jit(jax.grad(j))(value))  # every gain's derivative from one reverse pass
    for i, gain in enumerate(gains):  # central differences, one gain at a time, through one compiled forward
        h = 1e-4 * float(value[i])
        step = np.zeros(len(gains))
        step[i] = h
        fd = (float(j(value + step)) - float(j(value - step))) / (2 * h)
        assert abs(fd) > 1e-6, gain
        np.testing.assert_allclose(float(grad[i]), fd, rtol=2e-4, err_msg=gain)


def test_registry_errors_are_one_line_config_errors():
    with pytest.raises(cfg.ConfigError, match="unknown controller 'nope'"):
        registry.get("nope")
    pid = registry.get("pid")
    table = dict(cfg.default_config()["controller"]["pid"])
    del table["kp_rate"]
    with pytest.raises(cfg.ConfigError, match="controller 'pid' is missing gain 'kp_rate'") as err:
        registry.gains_from_table(pid, table, jnp.asarray)
    assert "\n" not in str(err.value)
    with pytest.raises(cfg.ConfigError, match="missing gain 'kp_rate'"):
        registry.register(pid._replace(name="pid_copy", defaults=table))
    # the default config carries every baseline's table: those are not "a table for an unselected controller"
    assert cfg.load_config(None)["controller"]["approach"] == "rpc"
    with pytest.raises(cfg.ConfigError, match="which is not selected"):
        cfg.load_config(None, ["controller.geometric.k_x=3"])


def test_fastest_modes():
    """The step-size check's rates: RPC k4 / I_x (76 1/s, README), geometric's attitude root, PID's filter."""
    config = cfg.default_config()
    params, _ = build(cfg.load_config(None, ["controller.approach=pid", "controller.descent=geometric"]))
    inertia, mass = params.quad.inertia, params.quad.mass
    assert float(registry.get("rpc").fastest_mode(params.rpc, inertia, mass)) == pytest.approx(95.0 / 1.2416)
    geo = params.controllers["geometric"]
    roots = np.roots([1.2416, float(geo.k_W), float(geo.k_R)])
    expected = max(np.abs(roots).max(), np.abs(np.roots([2.0, float(geo.k_v), float(geo.k_x)])).max())
    assert float(registry.get("geometric").fastest_mode(geo, inertia, mass)) == pytest.approx(expected, rel=1e-6)
    assert float(registry.get("pid").fastest_mode(params.controllers["pid"], inertia, mass)) == pytest.approx(
        config["controller"]["pid"]["derivative_cutoff_radps"])


def test_pid_projection_keeps_the_cascade_separated():
    out = registry.get("pid").project({"kp_rate": 5.0, "k_att": 6.5, "kp_vel_xy": 4.0, "kp_pos_xy": 0.95})
    assert out["kp_rate"] >= 2 * out["k_att"] and out["k_att"] >= 2 * out["kp_vel_xy"]
    assert out["kp_pos_xy"] == 0.95


def test_tune_projection_is_per_controller():
    from landing_jax.analysis.tuning import controller_projection

    config = cfg.load_config(None, ["controller.approach=pid"])
    keys = ["controller.pid.kp_rate", "controller.rac.k8", "controller.rac.kc7"]
    labels = ["controller.pid.kp_rate", "k8", "kc7"]
    out = controller_projection(keys, labels, config)({"controller.pid.kp_rate": 3.0, "k8": 5.0, "kc7": 20.0})
    assert out["controller.pid.kp_rate"] == 2 * config["controller"]["pid"]["k_att"]  # the PID's separation
    assert out["k8"] == pytest.approx(1.05 * 20.0 / 2)  # Theorem 2 with the 5 % margin


def test_custom_controller_example_sweeps(tmp_path):
    sys.path.insert(0, str(ROOT / "examples"))
    try:
        import custom_controller
    finally:
        sys.path.pop(0)
    study = tmp_path / "study.toml"
    study.write_text('[simulation]\nduration_s = 3.0\n\n[[scenarios]]\nname = "w1_ss2"\n'
                     'overrides = { "wind.condition" = 1, "vessel.sea_state" = 2 }\n')
    try:
        summary = custom_controller.sweep_with_lqr(tmp_path / "out", study, samples=32)
    finally:
        registry.unregister("lqr")
    assert "lqr" not in cfg.default_config()["controller"] and "lqr" not in registry.names()
    entry = summary["scenarios"]["w1_ss2"]
    assert summary["configs"]["w1_ss2"]["controller"]["descent"] == "lqr"
    assert entry["landed"] == 32 and entry["r50"] < 0.5
    assert (tmp_path / "out" / "landings.csv").exists()
