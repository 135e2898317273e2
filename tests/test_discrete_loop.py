"""The loop in discrete time and the rotor airframe, wired (landing_jax/closed_loop/): the zero-order hold at
``control.rate_hz``, the delay line of ``control.latency_s``, the rotors' wrench, convergence of the sampled
controller to the continuous one, and gradients through the whole realistic loop against Ridders' differences."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import load

from landing_jax import closed_loop as cl
from landing_jax.airframe.presets import vehicle_preset
from landing_jax.analysis import sensitivity as sens

SEED = jnp.asarray(0, jnp.uint32)
# The paper's gains are refused on the Iris at 400 Hz (the attitude reaching laws k4/I, k8/I are too fast for
# it: tests/test_vehicle_config.py); these fly: k8 scaled by the inertia ratio, estimates near the Iris's.
IRIS = ['vehicle.preset="iris"', "simulation.dt_s=0.0025", "controller.rac.k8=0.8",
        "controller.estimates.mass_kg=1.6", "controller.estimates.inertia_kg_m2=[0.03, 0.03, 0.06]"]


def _history(*overrides):
    params, settings = cl.build(load(*overrides))
    outcome, (y, d) = jax.jit(lambda i: cl.rollout(params, settings, SEED, i, record=True))(jnp.asarray(0, jnp.int32))
    return params, settings, outcome, jax.tree_util.tree_map(np.asarray, (y, d))


@pytest.fixture(scope="module")
def held_run():
    """Paper vehicle (ideal actuators), 2.5 ms plant step, 0.1 s of the RAC descent, control at 100 Hz (a hold of
    4 plant steps) with 7.5 ms latency (a delay line of 3 plant steps)."""
    return _history("simulation.dt_s=0.0025", "simulation.duration_s=0.1", "control.rate_hz=100.0",
                    "control.latency_s=0.0075")


def test_the_hold_latches_the_law_only_at_control_instants(held_run):
    params, settings, _, (_, d) = held_run
    assert settings.control_period_steps == 4 and settings.delay_steps == 3
    latched = d.thrust_cmd.reshape(-1, 4)  # the law's command latched at the instants (the diagnostics read it)
    np.testing.assert_array_equal(latched, np.repeat(latched[:, :1], 4, axis=1))  # constant inside each period
    assert np.count_nonzero(np.diff(latched[:, 0])) >= len(latched) - 2  # and it moves between periods


def test_the_latency_delays_the_held_command_by_whole_plant_steps(held_run):
    params, settings, _, (_, d) = held_run
    lo, hi, tmax = float(params.bounds.thrust_min), float(params.bounds.thrust_max), float(params.bounds.torque_max)
    held = np.clip(d.thrust_cmd, lo, hi)  # what the hold outputs at each plant step (eq. (9)'s box)
    np.testing.assert_array_equal(d.thrust[3:], held[:-3])  # applied at step k: held at k - 3
    np.testing.assert_array_equal(d.thrust[:3], held[0])  # before t = 0 the line holds the first command
    np.testing.assert_array_equal(d.torque[3:], np.clip(d.torque_cmd, -tmax, tmax)[:-3])
    # the applied command changes 3 steps after each control instant, nowhere else
    changes = np.flatnonzero(np.diff(d.thrust)) + 1
    assert len(changes) >= 5 and np.all(changes % 4 == 3)


@pytest.fixture(scope="module")
def iris_run():
    return _history(*IRIS, "simulation.duration_s=0.2")


def test_the_rotor_wrench_is_the_allocation_of_k_f_w_squared(iris_run):
    """Each step's applied thrust and torques (diagnostics at the step's start) against the rotor speeds of the
    state, through the SDF's geometry written out here: F = sum k_f w^2, tau_x = sum y_i T_i, tau_y = -sum x_i
    T_i, tau_z = -sum s_i k_m T_i (PX4-SITL_gazebo-classic's motor model)."""
    _, settings, _, (y, d) = iris_run
    assert settings.actuators == "rotors" and settings.control_period_steps == 1
    iris = vehicle_preset("iris")
    thrusts = iris.thrust_coefficient * y.rotors.astype(np.float64) ** 2  # (steps, 4) N
    x, yy = iris.rotor_position[:, 0], iris.rotor_position[:, 1]
    np.testing.assert_allclose(d.thrust, thrusts.sum(-1), rtol=1e-5)
    torque = np.stack([thrusts @ yy, -(thrusts @ x), -(thrusts @ (iris.spin_direction * iris.moment_coefficient))], -1)
    np.testing.assert_allclose(d.torque, torque, rtol=1e-5, atol=1e-5 * np.abs(torque).max())
    speeds = y.rotors
    assert speeds.min() >= 100.0 - 1e-3 and speeds.max() <= 1100.0 + 1e-3  # inside idle .. max (SDF)
    assert np.count_nonzero(np.ptp(speeds, axis=0) > 100.0) >= 3  # the rotors work (one may sit at idle: the RAC
    # descends fast at first, commanding little thrust)


def test_the_rotors_lag_their_commands_exactly(iris_run):
    """Between steps each rotor moves toward the mixer's command by the closed-form lag with its spin-up or
    spin-down constant (12.5 / 25 ms): w_{k+1} = w_c + (w_k - w_c) exp(-dt / tau)."""
    _, settings, _, (y, _) = iris_run
    w, command = y.rotors.astype(np.float64), y.held.command.astype(np.float64)
    iris = vehicle_preset("iris")
    # y[k] is the state at step k's start; step k latches the command that y[k + 1].held holds (400 Hz: every
    # step is a control instant) and applies it during the step
    target = np.clip(command[1:], iris.speed_min, iris.speed_max)
    w0, w1 = w[:-1], w[1:]
    tau = np.where(target > w0, iris.time_constant_up, iris.time_constant_down)
    np.testing.assert_allclose(w1, target + (w0 - target) * np.exp(-settings.dt / tau), rtol=1e-5, atol=1e-3)


def test_a_fast_sampled_controller_converges_to_the_continuous_one():
    """The RAC descent on the paper's vehicle: the touchdown point of the controller sampled at 100 and 400 Hz
    (held output, forward-Euler controller states) against the continuous one at the same 2.5 ms plant step;
    the error falls with the period (first order: ~4x from 100 to 400 Hz)."""
    def touchdown(*extra):
        params, settings = cl.build(load("simulation.dt_s=0.0025", "simulation.duration_s=1.0", *extra))
        out = jax.jit(lambda i: cl.rollout_batch(params, settings, SEED, i))(jnp.arange(4, dtype=jnp.int32))
        assert np.all(np.asarray(out.status) == cl.LANDED)
        return np.asarray(out.touchdown.rel_position)[:, :2]

    continuous = touchdown()
    err = {rate: np.abs(touchdown(f"control.rate_hz={rate}") - continuous).max() for rate in (100.0, 400.0)}
    assert err[400.0] < 0.5 * err[100.0], err
    assert err[400.0] < 5e-3, err


def test_gradients_flow_through_the_realistic_loop():
    """d(mean squared landing radius)/d(controller.rac.k6) on the Iris (rotors, 400 Hz hold, 5 ms latency), reverse
    mode through the whole rollout, against Ridders' extrapolated central differences, float64."""
    config = load(*IRIS, 'simulation.dtype="float64"', "simulation.duration_s=1.0", "control.latency_s=0.005")
    params, settings = cl.build(config)
    assert settings.actuators == "rotors" and settings.delay_steps == 2
    indices = jnp.arange(2, dtype=jnp.int32)

    def metric(k6):
        p = params._replace(rac=params.rac._replace(k6=k6))
        out = jax.vmap(lambda i: cl.rollout(p, settings, SEED, i)[0])(indices)
        return jnp.mean(out.touchdown.rel_position[:, 0] ** 2 + out.touchdown.rel_position[:, 1] ** 2)

    value, grad = jax.jit(jax.value_and_grad(metric))(params.rac.k6)
    assert np.isfinite(float(value)) and float(value) > 0
    forward = jax.jit(metric)
    fd, error, _, _ = sens.ridders_differences(lambda v: forward(jnp.asarray(v[0], jnp.float64)),
                                               np.asarray([float(params.rac.k6)]), sens.RIDDERS["float64"])
    assert abs(float(grad) - fd[0]) <= 1e-6 * abs(fd[0]) + 5 * error[0], (float(grad), fd[0], error[0])
    assert abs(fd[0]) > 1e-6  # the landing point depends on k6 (not vacuous)
