"""``[vehicle]`` and ``[control]`` resolve into ``airframe.spec.VehicleSpec``: the paper default is the ideal vehicle
with eq. (9)'s bounds, the Iris preset gets the rotor-derived bounds, and every bad input is one ConfigError
naming its key (docs/model/airframe.md, Configuration)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from landing_jax import config as cfg
from landing_jax.airframe import presets
from landing_jax.airframe.mixer import allocation_matrix, make_mixer
from landing_jax.airframe.spec import (
    LAYOUTS,
    PRESET_CONTROL_RATE_HZ,
    VehicleSpec,
    allocation_numpy,
    layout_geometry,
    rotor_bounds,
    vehicle_spec,
)

IRIS = ['vehicle.preset="iris"', "simulation.dt_s=0.0025"]  # 400 Hz needs a plant step dividing 2.5 ms


def _spec(*overrides: str) -> VehicleSpec:
    return vehicle_spec(cfg.load_config(None, list(overrides)))


def test_choices_are_the_presets_and_layouts():
    assert cfg.CHOICES["vehicle.preset"] == tuple(presets.PRESETS)
    assert cfg.CHOICES["vehicle.layout"] == LAYOUTS
    assert set(PRESET_CONTROL_RATE_HZ) == set(presets.PRESETS)


def test_paper_default_is_the_ideal_vehicle_with_eq9_bounds():
    config = cfg.default_config()
    spec = vehicle_spec(config)
    sat, quad = config["saturation"], config["quadrotor"]
    assert spec.preset == "paper" and spec.ideal
    assert spec.rate_hz == 0.0 and spec.period_steps == 0 and spec.latency_s == 0.0 and spec.delay_steps == 0
    assert spec.thrust_min_N == sat["thrust_min_N"] and spec.thrust_max_N == sat["thrust_max_N"]
    assert spec.torque_max_N_m == (sat["torque_max_N_m"],) * 3
    assert float(spec.vehicle.mass) == quad["mass_kg"]
    assert np.array_equal(spec.vehicle.inertia, quad["inertia_kg_m2"])
    assert spec.vehicle.rotor_position.shape == (0, 3)
    assert all(np.asarray(leaf).dtype == np.float64 for leaf in spec.vehicle)


def test_paper_follows_quadrotor_and_saturation_and_a_discrete_rate():
    spec = _spec("quadrotor.mass_kg=2.2", "saturation.torque_max_N_m=20", "control.rate_hz=50",
                 "control.latency_s=0.04")
    assert float(spec.vehicle.mass) == 2.2 and spec.torque_max_N_m == (20.0, 20.0, 20.0)
    assert spec.rate_hz == 50.0 and spec.period_steps == 1 and spec.delay_steps == 2


def test_iris_bounds_are_the_closed_forms():
    spec = _spec(*IRIS)
    assert spec.preset == "iris" and not spec.ideal
    v = spec.vehicle
    assert v.rotor_position.shape == (4, 3)
    assert all(np.asarray(leaf).dtype == np.float64 for leaf in v)
    k_f, w_idle, w_max = 5.84e-06, 100.0, 1100.0
    assert spec.thrust_min_N == pytest.approx(4 * k_f * w_idle**2, rel=1e-12)
    assert spec.thrust_max_N == pytest.approx(4 * k_f * w_max**2, rel=1e-12)
    assert all(t > 0 for t in spec.torque_max_N_m)
    assert spec.rate_hz == presets.IRIS_CONTROL_RATE_HZ == 400.0 and spec.period_steps == 1
    assert spec.latency_s == 0.0 and spec.delay_steps == 0
    assert float(v.mass) == 1.5 and np.array_equal(v.inertia, [0.029125, 0.029125, 0.055225])


def test_torque_bound_is_where_a_rotor_saturates_at_hover():
    spec = _spec(*IRIS)
    v = spec.vehicle
    inverse = np.linalg.pinv(allocation_numpy(v))
    low = v.thrust_coefficient * v.speed_min**2
    high = v.thrust_coefficient * v.speed_max**2
    weight = float(v.mass) * 9.8
    for axis, bound in enumerate(spec.torque_max_N_m, start=1):
        for sign in (1.0, -1.0):
            wrench = np.zeros(4)
            wrench[0], wrench[axis] = weight, sign * bound
            thrusts = inverse @ wrench
            assert np.all(thrusts >= low - 1e-9) and np.all(thrusts <= high + 1e-9)
        # at the bound one direction has a rotor at a limit: 1 % more is out of the box
        outside = [inverse @ np.array([weight, *(s * 1.01 * bound * (np.arange(1, 4) == axis))])
                   for s in (1.0, -1.0)]
        assert any(np.any(t < low - 1e-9) or np.any(t > high + 1e-9) for t in outside)


def test_numpy_allocation_is_the_mixers():
    vehicle = presets.vehicle_preset("iris")
    assert np.allclose(allocation_numpy(vehicle), np.asarray(allocation_matrix(vehicle)))
    make_mixer(vehicle)  # the mixer accepts what the spec accepts


def test_x_layout_places_rotors_on_the_diagonals_with_px4_spins():
    arm = 0.25
    spec = _spec(*IRIS, 'vehicle.layout="x"', f"vehicle.arm_length_m={arm}")
    p = spec.vehicle.rotor_position
    c = arm / math.sqrt(2)
    assert np.allclose(p, [[c, -c, 0], [-c, c, 0], [c, c, 0], [-c, -c, 0]])  # PX4 1 FR, 2 RL, 3 FL, 4 RR
    assert np.array_equal(spec.vehicle.spin_direction, [1, 1, -1, -1])  # 1, 2 ccw; 3, 4 cw
    assert spec.torque_max_N_m[0] == pytest.approx(spec.torque_max_N_m[1], rel=1e-12)  # symmetric
    position, spin = layout_geometry("+", arm)
    assert np.allclose(position, [[0, -arm, 0], [0, arm, 0], [arm, 0, 0], [-arm, 0, 0]])
    assert np.array_equal(spin, [1, 1, -1, -1])


def test_overrides_replace_the_preset_values():
    spec = _spec(*IRIS, "vehicle.mass_kg=1.2", "vehicle.inertia_kg_m2=[0.03, 0, 0]", "vehicle.speed_max_radps=1000",
                 "vehicle.time_constant_up_s=0.02", "control.latency_s=0.005")
    v = spec.vehicle
    assert float(v.mass) == 1.2 and np.array_equal(v.inertia, [0.03, 0.029125, 0.055225])
    assert np.all(v.speed_max == 1000.0) and np.all(v.time_constant_up == 0.02)
    assert np.all(v.time_constant_down == 0.025)
    assert spec.thrust_max_N == pytest.approx(4 * 5.84e-06 * 1000.0**2)
    assert spec.delay_steps == 2


@pytest.mark.parametrize(("overrides", "key", "text"), [
    (['vehicle.preset="nope"'], "vehicle.preset", "must be one of paper, iris"),
    ([*IRIS, 'vehicle.layout="h"'], "vehicle.layout", "must be one of preset, x, +"),
    ([*IRIS, "vehicle.time_constant_down_s=-0.01"], "vehicle.time_constant_down_s", "must be non-negative"),
    ([*IRIS, "vehicle.inertia_kg_m2=[0.1, -1, 0]"], "vehicle.inertia_kg_m2", "must be non-negative"),
    (['vehicle.preset="iris"'], "control.rate_hz", "set simulation.dt_s = 0.0025"),
    (["control.rate_hz=300"], "control.rate_hz", "simulation.dt_s = 0.02 s does not divide it"),
    (["control.rate_hz=-1"], "control.rate_hz", "must be non-negative"),
    (["control.rate_hz=50", "control.latency_s=0.03"], "control.latency_s", "not a whole number of plant steps"),
    (["control.rate_hz=50", "control.latency_s=4"], "control.latency_s", "beyond the horizon"),
    ([*IRIS, "vehicle.moment_coefficient_m=1e-30"], "vehicle.moment_coefficient_m", "rank 3 < 4"),
    ([*IRIS, 'vehicle.layout="x"'], "vehicle.arm_length_m", "must be positive"),
    ([*IRIS, "vehicle.mass_kg=5"], "vehicle.mass_kg", "hover thrust"),
    ([*IRIS, "vehicle.speed_idle_radps=1200"], "vehicle.speed_max_radps", "idle < max"),
])
def test_bad_vehicle_input_is_one_line_naming_the_key(overrides, key, text):
    with pytest.raises(cfg.ConfigError) as info:
        cfg.load_config(None, overrides)  # validate calls vehicle_spec
    message = str(info.value)
    assert f"'{key}'" in message and text in message and "\n" not in message


def test_preset_time_constants_must_be_positive(monkeypatch):
    broken = presets._iris()._replace(time_constant_up=np.zeros(4))
    monkeypatch.setitem(presets.PRESETS, "iris", lambda: broken)
    with pytest.raises(cfg.ConfigError, match="'vehicle.time_constant_up_s' .*must be a positive time constant"):
        cfg.load_config(None, IRIS)


def _vehicle(position, spin, k_m=0.06):
    iris = presets.vehicle_preset("iris")
    n = len(spin)
    return iris._replace(rotor_position=np.asarray(position, dtype=np.float64),
                         spin_direction=np.asarray(spin, dtype=np.float64),
                         moment_coefficient=np.full(n, k_m), **{f: np.full(n, getattr(iris, f)[0]) for f in (
                             "thrust_coefficient", "speed_min", "speed_max", "time_constant_up", "time_constant_down")})


@pytest.mark.parametrize(("position", "spin", "k_m", "key"), [
    ([[0.2, 0, 0], [-0.2, 0, 0], [0.1, 0, 0], [-0.1, 0, 0]], [1, 1, -1, -1], 0.06, "vehicle.layout"),  # in a line
    ([[0.2, 0.2, 0], [-0.2, -0.2, 0], [0.2, -0.2, 0], [-0.2, 0.2, 0]], [1, 1, 1, 1], 0.06,
     "vehicle.moment_coefficient_m"),  # all spins the same: no yaw
    ([[0.2, 0.2, 0], [-0.2, -0.2, 0], [0.2, -0.2, 0], [-0.2, 0.2, 0]], [1, 1, -1, -1], 0.0,
     "vehicle.moment_coefficient_m"),  # no drag torque
])
def test_rotor_geometry_without_every_torque_is_refused(position, spin, k_m, key):
    with pytest.raises(cfg.ConfigError, match=f"'{key}'.*rank"):
        rotor_bounds(_vehicle(position, spin, k_m), 9.8)
