"""The airframe's building blocks (landing_jax/airframe/) against independent references: closed forms, the Iris
SDF text, a linear-programming solve of the mixer's priority, python-control's discrete model of a ZOH loop.

Cheap: no rollout compiles; float64 (tests/conftest.py enables it)."""

from __future__ import annotations

import math
import re
import sys
from pathlib import Path

import control
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.optimize import linprog

from landing_jax.airframe import (
    DelayState,
    MotorParams,
    VehicleParams,
    allocate,
    check_time_constant,
    check_vehicle,
    control_period_steps,
    delay_init,
    delay_step,
    hold_init,
    hold_step,
    is_ideal,
    latency_steps,
    make_mixer,
    motor_params,
    motor_step,
    rotor_speed_command,
    rotor_thrust,
    vehicle_preset,
    wrench_from_thrusts,
)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]

# Verbatim lines of PX4-SITL_gazebo-classic models/iris/iris.sdf.jinja at commit
# 807b67bb3007113ea52fd36ec2cefae4a5fa3f85 (blob a59bae9cb9fd808dc199b88408d051c42f85361c): L4-16 (base link
# inertial), the rotor links' name and pose (L88-89, L153-154, L218-219, L283-284), the motor plugins' parameter
# lines (L353-362, L370-379, L387-396, L404-413) and the first control channel (L470-477).
IRIS_SDF = """
    <link name='base_link'>
      <pose>0 0 0 0 0 0</pose>
      <inertial>
        <pose>0 0 0 0 0 0</pose>
        <mass>1.5</mass>
        <inertia>
          <ixx>0.029125</ixx>
          <ixy>0</ixy>
          <ixz>0</ixz>
          <iyy>0.029125</iyy>
          <iyz>0</iyz>
          <izz>0.055225</izz>
        </inertia>
    <link name='rotor_0'>
      <pose>0.13 -0.22 0.023 0 0 0</pose>
    <link name='rotor_1'>
      <pose>-0.13 0.2 0.023 0 0 0</pose>
    <link name='rotor_2'>
      <pose>0.13 0.22 0.023 0 0 0</pose>
    <link name='rotor_3'>
      <pose>-0.13 -0.2 0.023 0 0 0</pose>
    <plugin name='front_right_motor_model' filename='libgazebo_motor_model.so'>
      <robotNamespace/>
      <jointName>rotor_0_joint</jointName>
      <linkName>rotor_0</linkName>
      <turningDirection>ccw</turningDirection>
      <timeConstantUp>0.0125</timeConstantUp>
      <timeConstantDown>0.025</timeConstantDown>
      <maxRotVelocity>1100</maxRotVelocity>
      <motorConstant>5.84e-06</motorConstant>
      <momentConstant>0.06</momentConstant>
    <plugin name='back_left_motor_model' filename='libgazebo_motor_model.so'>
      <robotNamespace/>
      <jointName>rotor_1_joint</jointName>
      <linkName>rotor_1</linkName>
      <turningDirection>ccw</turningDirection>
      <timeConstantUp>0.0125</timeConstantUp>
      <timeConstantDown>0.025</timeConstantDown>
      <maxRotVelocity>1100</maxRotVelocity>
      <motorConstant>5.84e-06</motorConstant>
      <momentConstant>0.06</momentConstant>
    <plugin name='front_left_motor_model' filename='libgazebo_motor_model.so'>
      <robotNamespace/>
      <jointName>rotor_2_joint</jointName>
      <linkName>rotor_2</linkName>
      <turningDirection>cw</turningDirection>
      <timeConstantUp>0.0125</timeConstantUp>
      <timeConstantDown>0.025</timeConstantDown>
      <maxRotVelocity>1100</maxRotVelocity>
      <motorConstant>5.84e-06</motorConstant>
      <momentConstant>0.06</momentConstant>
    <plugin name='back_right_motor_model' filename='libgazebo_motor_model.so'>
      <robotNamespace/>
      <jointName>rotor_3_joint</jointName>
      <linkName>rotor_3</linkName>
      <turningDirection>cw</turningDirection>
      <timeConstantUp>0.0125</timeConstantUp>
      <timeConstantDown>0.025</timeConstantDown>
      <maxRotVelocity>1100</maxRotVelocity>
      <motorConstant>5.84e-06</motorConstant>
      <momentConstant>0.06</momentConstant>
        <channel name='rotor1'>
          <input_index>0</input_index>
          <input_offset>0</input_offset>
          <input_scaling>1000</input_scaling>
          <zero_position_disarmed>0</zero_position_disarmed>
          <zero_position_armed>100</zero_position_armed>
          <joint_control_type>velocity</joint_control_type>
        </channel>
"""


def _tag(text: str, name: str) -> list[str]:
    return re.findall(rf"<{name}>([^<]*)</{name}>", text)


def _parse_iris(text: str) -> dict:
    """The SDF text's values in VehicleParams order (rotors in motor plugin order, matched to links by name)."""
    poses = dict(re.findall(r"<link name='(rotor_\d)'>\s*<pose>([^<]*)</pose>", text))
    plugins = re.split(r"<plugin ", text)[1:]
    rotors = [
        {
            "link": _tag(p, "linkName")[0],
            "spin": {"ccw": 1.0, "cw": -1.0}[_tag(p, "turningDirection")[0]],
            **{k: float(_tag(p, k)[0]) for k in (
                "timeConstantUp", "timeConstantDown", "maxRotVelocity", "motorConstant", "momentConstant")},
        }
        for p in plugins
    ]
    base = text.split("<link name='rotor_0'>")[0]
    return {
        "mass": float(_tag(base, "mass")[0]),
        "inertia": [float(_tag(base, k)[0]) for k in ("ixx", "iyy", "izz")],
        "products": [float(_tag(base, k)[0]) for k in ("ixy", "ixz", "iyz")],
        "rotor_position": [[float(v) for v in poses[r["link"]].split()[:3]] for r in rotors],
        "pose_angles": [[float(v) for v in poses[r["link"]].split()[3:]] for r in rotors],
        "spin_direction": [r["spin"] for r in rotors],
        "thrust_coefficient": [r["motorConstant"] for r in rotors],
        "moment_coefficient": [r["momentConstant"] for r in rotors],
        "speed_max": [r["maxRotVelocity"] for r in rotors],
        "time_constant_up": [r["timeConstantUp"] for r in rotors],
        "time_constant_down": [r["timeConstantDown"] for r in rotors],
        # armed idle = (0 + input_offset) * input_scaling + zero_position_armed (gazebo_mavlink_interface.cpp L1181)
        "speed_min": float(_tag(text, "input_offset")[0]) * float(_tag(text, "input_scaling")[0])
        + float(_tag(text, "zero_position_armed")[0]),
    }


def test_iris_preset_equals_the_sdf():
    sdf = _parse_iris(IRIS_SDF)
    iris = vehicle_preset("iris")
    assert sdf["products"] == [0.0, 0.0, 0.0] and all(a == [0.0, 0.0, 0.0] for a in sdf["pose_angles"])
    for name in VehicleParams._fields:
        expected = np.broadcast_to(np.asarray(sdf[name], dtype=np.float64), np.shape(getattr(iris, name)))
        np.testing.assert_array_equal(np.asarray(getattr(iris, name)), expected, err_msg=name)


def test_paper_preset_is_table1_and_ideal():
    table1 = tomllib.loads((ROOT / "landing_jax/defaults/default.toml").read_text())["quadrotor"]
    paper = vehicle_preset("paper")
    assert float(paper.mass) == table1["mass_kg"]
    np.testing.assert_array_equal(paper.inertia, table1["inertia_kg_m2"])
    assert is_ideal(paper) and not is_ideal(vehicle_preset("iris"))
    with pytest.raises(ValueError, match="no rotors"):
        make_mixer(paper)


def _one_line(excinfo) -> str:
    message = str(excinfo.value)
    assert "\n" not in message and message
    return message


def test_bad_vehicle_input_is_one_line():
    with pytest.raises(ValueError) as excinfo:
        vehicle_preset("crazyflie")
    assert "iris" in _one_line(excinfo)
    iris = vehicle_preset("iris")
    for tau in (0.0, -0.01, math.nan):
        with pytest.raises(ValueError, match="positive time constant") as excinfo:
            check_vehicle(iris._replace(time_constant_down=np.array([0.025, 0.025, tau, 0.025])))
        _one_line(excinfo)
    with pytest.raises(ValueError, match="speed limits") as excinfo:
        check_vehicle(iris._replace(speed_max=np.full(4, 50.0)))
    _one_line(excinfo)


# ---------------------------------------------------------------------------------------------------- motors

def _lag(tau_up: float, tau_down: float, low: float = 100.0, high: float = 1100.0) -> MotorParams:
    n = 4
    return MotorParams(
        speed_min=jnp.full(n, low), speed_max=jnp.full(n, high), time_constant_up=jnp.full(n, tau_up),
        time_constant_down=jnp.full(n, tau_down), thrust_coefficient=jnp.full(n, 5.84e-06),
    )


def _run_motor(params: MotorParams, speed0, command, dt: float, steps: int):
    def body(speed, _):
        speed = motor_step(speed, command, params, dt)
        return speed, speed

    return jax.jit(lambda s: jax.lax.scan(body, s, None, length=steps))(speed0)[1]


def test_motor_step_response_reaches_63_percent_at_its_time_constant():
    params = motor_params(vehicle_preset("iris"))
    tau_up, tau_down = float(params.time_constant_up[0]), float(params.time_constant_down[0])
    target = 1.0 - math.exp(-1.0)  # 0.632..., the closed form of a first-order lag at t = tau
    low, high = 300.0, 900.0
    steps = 50  # the exact update composes: 50 steps of tau/50 reach the same point as one of tau
    up = _run_motor(params, jnp.full(4, low), jnp.full(4, high), tau_up / steps, steps)
    np.testing.assert_allclose((up[-1] - low) / (high - low), target, rtol=1e-12)
    down = _run_motor(params, jnp.full(4, high), jnp.full(4, low), tau_down / steps, steps)
    np.testing.assert_allclose((high - down[-1]) / (high - low), target, rtol=1e-12)
    # spin-down uses its own (slower) constant: at tau_up it has covered 1 - exp(-tau_up / tau_down) only
    half = _run_motor(params, jnp.full(4, high), jnp.full(4, low), tau_up / steps, steps)
    np.testing.assert_allclose((high - half[-1]) / (high - low), 1 - math.exp(-tau_up / tau_down), rtol=1e-12)
    # mixed directions in one call pick each rotor's constant
    mixed = motor_step(jnp.array([low, high, low, high]), jnp.array([high, low, high, low]), params, tau_up)
    np.testing.assert_allclose(
        (mixed - jnp.array([low, high, low, high])) / jnp.array([1.0, -1.0, 1.0, -1.0]) / (high - low),
        [target, 1 - math.exp(-tau_up / tau_down)] * 2, rtol=1e-12,
    )


def test_motor_saturates_at_its_limits_and_is_stable_for_any_step():
    params = motor_params(vehicle_preset("iris"))
    speeds = _run_motor(params, jnp.full(4, 500.0), jnp.array([5000.0, -50.0, 1100.0, 0.0]), 0.001, 400)
    assert np.all(np.asarray(speeds) <= 1100.0) and np.all(np.asarray(speeds) >= 100.0)
    # the saturated command approached by the closed form: up from 500 with 12.5 ms, down with 25 ms, over 0.4 s
    up, down = 1100.0 - 600.0 * math.exp(-0.4 / 0.0125), 100.0 + 400.0 * math.exp(-0.4 / 0.025)
    np.testing.assert_allclose(speeds[-1], [up, down, up, down], rtol=1e-12)
    for dt in (10.0, 1e6):  # exact: a huge step lands on the saturated command, never beyond it
        np.testing.assert_allclose(
            motor_step(jnp.full(4, 500.0), jnp.array([5000.0, -50.0, 700.0, 300.0]), params, dt),
            [1100.0, 100.0, 700.0, 300.0], rtol=1e-12,
        )
    np.testing.assert_allclose(rotor_thrust(jnp.full(4, 1100.0), params), 5.84e-06 * 1100.0**2)


# ---------------------------------------------------------------------------------------------------- mixer

def _quad_x(arm: float, k_m: float, speed_max: float, speed_min: float = 0.0) -> VehicleParams:
    """An X quadrotor with rotors at (+-arm, +-arm), Iris's numbering and spins, k_f = 1."""
    ones = np.ones(4)
    return VehicleParams(
        mass=np.float64(1.0), inertia=np.array([0.01, 0.01, 0.02]),
        rotor_position=np.array([[arm, -arm, 0.0], [-arm, arm, 0.0], [arm, arm, 0.0], [-arm, -arm, 0.0]]),
        spin_direction=np.array([1.0, 1.0, -1.0, -1.0]), thrust_coefficient=ones, moment_coefficient=k_m * ones,
        speed_min=speed_min * ones, speed_max=speed_max * ones, time_constant_up=0.01 * ones,
        time_constant_down=0.02 * ones,
    )


def _hexa() -> VehicleParams:
    angle = np.arange(6) * np.pi / 3 + np.pi / 6
    ones = np.ones(6)
    return VehicleParams(
        mass=np.float64(2.0), inertia=np.array([0.03, 0.03, 0.05]),
        rotor_position=np.stack([0.3 * np.cos(angle), 0.3 * np.sin(angle), np.zeros(6)], axis=1),
        spin_direction=np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0]), thrust_coefficient=5e-6 * ones,
        moment_coefficient=0.05 * ones, speed_min=100 * ones, speed_max=1000 * ones,
        time_constant_up=0.01 * ones, time_constant_down=0.02 * ones,
    )


@pytest.fixture(scope="module")
def iris_mixer():
    """The Iris preset's mixer (a NamedTuple of arrays: shared by the tests that only read it)."""
    return make_mixer(vehicle_preset("iris"))


@pytest.mark.parametrize("vehicle", [vehicle_preset("iris"), _quad_x(0.2, 0.05, 2.0), _hexa()], ids=str)
def test_allocation_times_its_inverse_is_the_identity(vehicle):
    mixer = make_mixer(vehicle)
    np.testing.assert_allclose(mixer.allocation @ mixer.inverse, np.eye(4), atol=1e-12)
    if mixer.allocation.shape[1] == 4:
        np.testing.assert_allclose(mixer.inverse @ mixer.allocation, np.eye(4), atol=1e-12)


def test_hover_rotor_speed_is_sqrt_mg_over_n_kf():
    iris = vehicle_preset("iris")
    mixer = make_mixer(iris)
    gravity = 9.8  # m/s^2, Table 1's g_s
    weight = float(iris.mass) * gravity
    speed = rotor_speed_command(mixer, allocate(mixer, jnp.array([weight, 0.0, 0.0, 0.0])))
    np.testing.assert_allclose(speed, math.sqrt(1.5 * 9.8 / (4 * 5.84e-06)), rtol=1e-12)  # 793.3 rad/s
    np.testing.assert_allclose(motor_step(speed, speed, motor_params(iris), 0.01), speed, rtol=1e-15)


def test_mixer_inside_the_limits_is_the_inverse(iris_mixer):
    wrench = jnp.array([15.0, 0.3, -0.2, 0.05])
    thrusts = allocate(iris_mixer, wrench)
    np.testing.assert_allclose(thrusts, iris_mixer.inverse @ wrench, rtol=1e-12)
    np.testing.assert_allclose(wrench_from_thrusts(iris_mixer, thrusts), wrench, rtol=1e-12, atol=1e-14)


def test_mixer_priority_hand_worked():
    """X quad, arm 0.25 m, k_m 0.05 m, k_f 1, thrusts in [0, 2] N. Rotor thrusts with roll torque tau_x and yaw
    tau_z: T = F/4 + tau_x/(4 * 0.25) * sign(y) + tau_z/(4 * 0.05) * (-s), s = (+1, +1, -1, -1)."""
    mixer = make_mixer(_quad_x(0.25, 0.05, math.sqrt(2.0)))
    run = jax.jit(lambda w: allocate(mixer, w))
    # yaw given up, thrust and roll kept: (0.5 - 5 tz, 1.5 - 5 tz, 1.5 + 5 tz, 0.5 + 5 tz) in [0, 2] -> tz = 0.1
    thrusts = run(jnp.array([4.0, 0.5, 0.0, 0.2]))
    np.testing.assert_allclose(thrusts, [0.0, 1.0, 2.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(wrench_from_thrusts(mixer, thrusts), [4.0, 0.5, 0.0, 0.1], atol=1e-12)
    # thrust given up for roll (F/4 + 0.5 <= 2 -> F = 6), then yaw has no room left: tz = 0
    thrusts = run(jnp.array([7.5, 0.5, 0.0, 0.2]))
    np.testing.assert_allclose(thrusts, [1.0, 2.0, 2.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(wrench_from_thrusts(mixer, thrusts), [6.0, 0.5, 0.0, 0.0], atol=1e-12)
    # roll and pitch beyond any thrust: both scaled by the same s (delta 2 + 1 per rotor, room 1 -> s = 1/3)
    thrusts = run(jnp.array([4.0, 2.0, 1.0, 0.3]))
    np.testing.assert_allclose(wrench_from_thrusts(mixer, thrusts), [4.0, 2.0 / 3, 1.0 / 3, 0.0], atol=1e-12)


def _lexicographic_reference(allocation: np.ndarray, low: np.ndarray, high: np.ndarray, wrench: np.ndarray):
    """The stated priority solved by three linear programs over the rotor thrusts u (n = 4), independent of the
    mixer's pseudo-inverse and interval arithmetic: 1. max s, A_xy u = s tau_xy, A_z u = 0; 2. min |A_F u - F| at
    that s, A_z u = 0; 3. min |A_z u - tau_z| at that s and F."""
    n = allocation.shape[1]
    bounds = [(lo, hi) for lo, hi in zip(low, high)]
    options = {"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10}
    # 1. variables (u, s)
    a_eq = np.zeros((3, n + 1))
    a_eq[0, :n], a_eq[0, n] = allocation[1], -wrench[1]
    a_eq[1, :n], a_eq[1, n] = allocation[2], -wrench[2]
    a_eq[2, :n] = allocation[3]
    first = linprog(np.r_[np.zeros(n), -1.0], A_eq=a_eq, b_eq=np.zeros(3), bounds=[*bounds, (0.0, 1.0)],
                    method="highs", options=options)
    scale = first.x[n]
    roll_pitch = scale * wrench[1:3]

    def closest(row: int, target: float, a_fix: np.ndarray, b_fix: np.ndarray) -> float:
        # variables (u, e): min e, |A_row u - target| <= e
        a_ub = np.zeros((2, n + 1))
        a_ub[0, :n], a_ub[0, n] = allocation[row], -1.0
        a_ub[1, :n], a_ub[1, n] = -allocation[row], -1.0
        a_eq = np.c_[a_fix, np.zeros(len(a_fix))]
        result = linprog(np.r_[np.zeros(n), 1.0], A_ub=a_ub, b_ub=[target, -target], A_eq=a_eq, b_eq=b_fix,
                         bounds=[*bounds, (0.0, None)], method="highs", options=options)
        return float(allocation[row] @ result.x[:n])

    thrust = closest(0, wrench[0], allocation[1:4], np.r_[roll_pitch, 0.0])
    yaw = closest(3, wrench[3], allocation[0:3], np.r_[thrust, roll_pitch])
    return np.r_[thrust, roll_pitch, yaw], scale


def test_mixer_priority_against_linear_programming(iris_mixer):
    rng = np.random.default_rng(23)
    commands = np.c_[rng.uniform(0.0, 32.0, 60), rng.uniform(-3.0, 3.0, (60, 2)), rng.uniform(-1.5, 1.5, 60)]
    thrusts = np.asarray(jax.jit(jax.vmap(lambda w: allocate(iris_mixer, w)))(jnp.asarray(commands)))
    low, high = np.asarray(iris_mixer.thrust_min), np.asarray(iris_mixer.thrust_max)
    assert np.all(thrusts >= low - 1e-12) and np.all(thrusts <= high + 1e-12)
    achieved = thrusts @ np.asarray(iris_mixer.allocation).T
    kinds = set()
    for command, got in zip(commands, achieved):
        expected, scale = _lexicographic_reference(np.asarray(iris_mixer.allocation), low, high, command)
        np.testing.assert_allclose(got, expected, atol=1e-7, err_msg=str(command))
        kept = np.isclose(got, command, atol=1e-9)
        # never a lower priority kept while a higher one is given up: roll/pitch > thrust > yaw
        if not kept[0]:
            assert kept[1] and kept[2] or scale < 1.0
        if not (kept[1] and kept[2]):
            assert abs(got[3]) <= 1e-9  # scaled roll/pitch leaves no room for yaw
        kinds.add((bool(kept[1] and kept[2]), bool(kept[0]), bool(kept[3])))
    # the sample exercises every stage: all kept, yaw given up, thrust and yaw given up, roll/pitch scaled (which
    # leaves a single thrust, so the thrust moves too)
    assert {(True, True, True), (True, True, False), (True, False, False), (False, False, False)} <= kinds


def test_rank_deficient_geometry_is_refused_in_one_line():
    iris = vehicle_preset("iris")
    inline = iris._replace(rotor_position=np.array([[0.2, 0.0, 0.0], [-0.2, 0.0, 0.0], [0.1, 0.0, 0.0],
                                                    [-0.1, 0.0, 0.0]]))  # all on the x axis: no roll torque
    no_yaw = iris._replace(moment_coefficient=np.zeros(4))  # no drag torque: no yaw
    same_spin = iris._replace(spin_direction=np.ones(4))  # yaw only with thrust: tau_z = -k_m F
    for vehicle, match in ((inline, "three torques"), (no_yaw, "three torques"), (same_spin, "thrust apart")):
        with pytest.raises(ValueError, match=match) as excinfo:
            make_mixer(vehicle)
        _one_line(excinfo)


# ---------------------------------------------------------------------------------------------------- discrete

def test_discrete_validation_is_one_line():
    assert control_period_steps(250.0, 0.001) == 4
    assert control_period_steps(50.0, 0.02) == 1
    assert latency_steps(0.004, 0.001, horizon_s=3.0) == 4 and latency_steps(0.0, 0.02, horizon_s=3.0) == 0
    bad = [
        (lambda: control_period_steps(300.0, 0.001), "does not divide"),
        (lambda: control_period_steps(100.0, 0.02), "does not divide"),
        (lambda: control_period_steps(0.0, 0.02), "rate_hz"),
        (lambda: latency_steps(0.0045, 0.001, horizon_s=3.0), "whole number"),
        (lambda: latency_steps(5.0, 0.001, horizon_s=3.0), "beyond the horizon"),
        (lambda: latency_steps(-0.01, 0.001, horizon_s=3.0), ">= 0"),
        (lambda: check_time_constant("motor time_constant_up", 0.0), "positive time constant"),
        (lambda: check_time_constant("motor time_constant_up", -1.0), "positive time constant"),
        (lambda: control_period_steps(250.0, 0.0), "positive time constant"),
    ]
    for call, match in bad:
        with pytest.raises(ValueError, match=match) as excinfo:
            call()
        _one_line(excinfo)


def _zoh_delay_chain(period_steps: int, delay_steps: int, plant: MotorParams | None, h: float, signal):
    """Plant-step scan: sample ``signal`` (k,) every ``period_steps``, hold, delay; optionally drive ``plant``.
    Returns the applied command and the plant output at the start of each plant step, (k,) each."""

    def body(carry, value):
        hold, delay, output = carry
        hold, held = hold_step(hold, jnp.full(4, value), period_steps)
        delay, applied = delay_step(delay, held)
        new_output = output if plant is None else motor_step(output, applied, plant, h)
        return (hold, delay, new_output), (applied[0], output[0])

    carry = (hold_init(jnp.zeros(4)), delay_init(jnp.zeros(4), delay_steps), jnp.zeros(4))
    _, (applied, output) = jax.jit(lambda s: jax.lax.scan(body, carry, s))(signal)
    return np.asarray(applied), np.asarray(output)


@pytest.mark.parametrize("period_steps,delay_steps", [(1, 0), (4, 0), (4, 3), (5, 12)])
def test_zoh_and_delay_phase_lag_is_the_closed_form(period_steps, delay_steps):
    """A sinusoid sampled every T = N h, held and delayed by L = D h: its fundamental is the input's times
    e^{-j w (T/2 + L)} sin(w T/2)/(w T/2); through a first-order lag tau also / (1 + j w tau). The fundamental is
    the exact Fourier integral of the piecewise-constant (and piecewise-exponential) signals over a window of
    whole periods of both the sinusoid and the control period, so aliases of the hold integrate to zero."""
    h, tau = 0.001, 0.02
    period, latency = period_steps * h, delay_steps * h
    plant = _lag(tau, tau, low=-1e3, high=1e3)  # equal constants and wide limits: a linear first-order lag
    start, window = 1000, 1000  # plant steps: the lag's transient has decayed by e^-50 at 1 s; window 1 s
    t = np.arange(start + window) * h
    for frequency_hz in (1.0, 5.0, 12.5, 25.0):
        w = 2 * np.pi * frequency_hz
        applied, output = _zoh_delay_chain(period_steps, delay_steps, plant, h, jnp.asarray(np.sin(w * t)))
        k = slice(start, start + window)
        step_phase = np.exp(-1j * w * t[k])
        reference = window * h / 2j  # integral of sin(w t) e^{-j w t} over whole periods
        applied_coefficient = np.sum(applied[k] * step_phase) * (1 - np.exp(-1j * w * h)) / (1j * w) / reference
        # y(t) = u + (y_k - u) e^{-(t - t_k)/tau} on each step, integrated exactly against e^{-j w t}
        decay = 1 / tau + 1j * w
        output_coefficient = np.sum(
            step_phase * (applied[k] * (1 - np.exp(-1j * w * h)) / (1j * w)
                          + (output[k] - applied[k]) * (1 - np.exp(-decay * h)) / decay)
        ) / reference
        half = w * period / 2
        expected = np.exp(-1j * w * (period / 2 + latency)) * (np.sin(half) / half)
        np.testing.assert_allclose(applied_coefficient, expected, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(output_coefficient, expected / (1 + 1j * w * tau), rtol=1e-8, atol=1e-12)
        # the phase lag itself, rad: w (T/2 + L) + atan(w tau) (compared modulo 2 pi)
        lag = w * (period / 2 + latency) + math.atan(w * tau)
        assert abs(np.angle(output_coefficient * np.exp(1j * lag))) < 1e-8


def test_zoh_delay_closed_loop_matches_python_control():
    """Proportional control of a first-order lag at T = 10 ms (5 plant steps) with a latency of 2 T: the samples
    y(kT) of the simulated loop equal the step response of the discrete model K G_zoh(z) z^-2 / (1 + ...)."""
    h, steps_per_period, delay_periods, tau, gain = 0.002, 5, 2, 0.05, 2.0
    period = h * steps_per_period
    plant = _lag(tau, tau, low=-1e3, high=1e3)
    n_periods = 120

    def body(carry, _):
        hold, delay, output = carry
        hold, held = hold_step(hold, gain * (1.0 - output), steps_per_period)  # evaluated at every step, latched
        delay, applied = delay_step(delay, held)
        return (hold, delay, motor_step(output, applied, plant, h)), output[0]

    carry = (hold_init(jnp.zeros(4)), delay_init(jnp.zeros(4), delay_periods * steps_per_period), jnp.zeros(4))
    _, output = jax.jit(lambda c: jax.lax.scan(body, c, None, length=n_periods * steps_per_period))(carry)
    sampled = np.asarray(output)[::steps_per_period]
    lag = control.c2d(control.tf([1.0], [tau, 1.0]), period, method="zoh")
    delay = control.tf([1.0], [1.0, 0.0, 0.0], period)  # z^-2
    loop = control.feedback(gain * lag * delay, 1)
    response = control.forced_response(loop, T=np.arange(n_periods) * period, U=np.ones(n_periods))
    np.testing.assert_allclose(sampled, np.squeeze(response.outputs), atol=1e-12)
    assert abs(sampled[-1] - gain / (1 + gain)) < 1e-3  # settled at the P-loop's DC value K / (1 + K)


def test_delay_line_returns_the_command_of_d_steps_ago():
    state = delay_init(jnp.full(2, -1.0), 3)
    assert isinstance(state, DelayState) and state.buffer.shape == (3, 2)
    outputs = []
    for k in range(8):
        state, out = delay_step(state, jnp.full(2, float(k)))
        outputs.append(float(out[0]))
    assert outputs == [-1.0, -1.0, -1.0, 0.0, 1.0, 2.0, 3.0, 4.0]
    passthrough, out = delay_step(delay_init(jnp.zeros(2), 0), jnp.ones(2))
    np.testing.assert_array_equal(out, 1.0)
    hold, outs = hold_init(jnp.zeros(1)), []
    for k in range(7):
        hold, held = hold_step(hold, jnp.full(1, float(k)), 3)
        outs.append(float(held[0]))
    assert outs == [0.0, 0.0, 0.0, 3.0, 3.0, 3.0, 6.0]


def test_gradients_flow_through_mixer_and_motors(iris_mixer):
    """Inside the limits d(achieved wrench)/d(command) is the identity; at a saturated command the Jacobian is
    finite; the exact motor step's derivative in its time constant equals a central finite difference."""
    achieved = jax.jit(jax.jacfwd(lambda w: wrench_from_thrusts(iris_mixer, allocate(iris_mixer, w))))
    np.testing.assert_allclose(achieved(jnp.array([15.0, 0.3, -0.2, 0.05])), np.eye(4), atol=1e-12)
    assert np.all(np.isfinite(achieved(jnp.array([27.0, 2.0, -1.5, 1.0]))))
    speed = jax.jacfwd(lambda w: rotor_speed_command(iris_mixer, allocate(iris_mixer, w)))
    speed_jacobian = speed(jnp.array([15.0, 0, 0, 0.0]))
    assert np.all(np.isfinite(speed_jacobian))

    def after(tau):
        params = _lag(tau, 2 * tau)
        return motor_step(jnp.array([300.0, 900.0, 300.0, 900.0]), jnp.array([900.0, 300.0, 900.0, 300.0]),
                          params, 0.01)

    tau, step = 0.0125, 1e-6
    derivative = jax.jacfwd(after)(tau)
    np.testing.assert_allclose(derivative, (after(tau + step) - after(tau - step)) / (2 * step), rtol=1e-6)
