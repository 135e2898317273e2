"""``[sensing]``: the sensor presets (values and their sources, docs/model/sensing.md) resolved into a spec.

Every preset other than ``"perfect"`` flies on an IMU and a relative-state Kalman filter, which run at the discrete
controller's instants (``control.rate_hz`` or a rotor preset's rate), so those presets need the discrete controller.

Sources (each number's file and parameter, docs/model/sensing.md):

- IMU noise densities: PX4-SITL_gazebo-classic@807b67bb ``include/gazebo_imu_plugin.h``
  (``kDefaultGyroscopeNoiseDensity = 0.0008726646`` rad/s/sqrt(Hz), ``kDefaultAccelerometerNoiseDensity = 0.00637``
  m/s^2/sqrt(Hz), the IIM42653 defaults that ``models/iris/iris.sdf.jinja``'s ``rotors_gazebo_imu_plugin`` uses: it
  sets none of its own); bias correlation times 1000 s (gyro), 300 s (accelerometer), same file. That version sets
  the random walks and turn-on biases to 0 (commit 70683dc7, "Remove random walk from IMU noise model"); the values
  before it (ec8641d4, the ADIS16448 defaults) are the ones taken here: gyro random walk 2 * 4 / 3600 / 180 * pi =
  3.879e-5 rad/s^2/sqrt(Hz), turn-on bias 0.5 deg/s = 8.727e-3 rad/s; accelerometer random walk 2 * 3e-3 = 6e-3
  m/s^3/sqrt(Hz), turn-on bias 20e-3 * 9.8 = 0.196 m/s^2.
- GNSS: PX4-Autopilot@dd0e187e ``src/modules/ekf2/params_gnss.yaml``: ``EKF2_GPS_P_NOISE`` 0.5 m,
  ``EKF2_GPS_V_NOISE`` 0.3 m/s, ``EKF2_GPS_DELAY`` 110 ms; rate 5 Hz, PX4-SITL_gazebo-classic
  ``include/gazebo_gps_plugin.h`` ``kDefaultUpdateRate``.
- RTK: centimetre level (u-blox ZED-F9P integration manual UBX-18010802, "centimeter level accuracy"): 0.02 m and
  0.05 m/s are this project's choice inside it; rate and delay as GNSS.
- Height above the deck (a rangefinder): ``params_range_finder.yaml``: ``EKF2_RNG_NOISE`` 0.1 m, ``EKF2_RNG_SFE``
  0.05 m/m (noise growing with range), ``EKF2_RNG_DELAY`` 5 ms; 50 Hz (iris.sdf.jinja's barometer ``pubRate``).
- Ship MRU: CAP 437 / HCA HMS standard (Rev. 8c and 9b): pitch/roll < 0.1 deg RMS, heave rate < 0.1 m/s RMS;
  heave 0.05 m (Kongsberg Seatex MRU 5: "5 cm or 5 %, whichever is highest"); roll/pitch rates 0.1 deg/s, this
  project's choice (the angle accuracy times a 1 rad/s wave frequency, the scale the energy index gives the rates).
- Attitude (``sensing.attitude = "estimated"``, ``sensors/attitude.py``): the heading fix of a dual-antenna GNSS
  (PX4-Autopilot ``src/modules/ekf2/params_gnss.yaml``: ``EKF2_GPS_CTRL`` bit 3 "Dual antenna heading"; a ship's
  steel deck rules the magnetometer out) at the GNSS rate, sigma 1 deg: this project's choice, stated, not a
  datasheet's.
- Vision marker fix: this project's choices (1 cm + 1 % of the range, 20 Hz, 50 ms, a 45 deg half-angle cone
  about the body's down axis, 5 % random dropout); field reports of ~0.06 m touchdown errors with ArUco markers
  at sea are the order of magnitude (issue 24).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

from landing_jax.config_defaults import ConfigError

PRESETS = ("perfect", "rtk", "gnss", "vision")

# IMU (all presets but "perfect"): noise density, random walk, turn-on bias sigma, bias correlation time.
IMU = {
    "imu_accel_noise_density": 0.00637,  # m/s^2/sqrt(Hz)
    "imu_accel_random_walk": 2.0 * 3.0e-3,  # m/s^3/sqrt(Hz)
    "imu_accel_turn_on_bias_m_per_s2": 20.0e-3 * 9.8,
    "imu_gyro_noise_density": 0.0008726646,  # rad/s/sqrt(Hz)
    "imu_gyro_random_walk": 2.0 * 4.0 / 3600.0 / 180.0 * math.pi,  # rad/s^2/sqrt(Hz)
    "imu_gyro_turn_on_bias_radps": 0.5 / 180.0 * math.pi,
}
ACCEL_BIAS_CORRELATION_S = 300.0
GYRO_BIAS_CORRELATION_S = 1000.0

_GNSS = {"gnss_rate_hz": 5.0, "gnss_delay_s": 0.110, "gnss_position_noise_m": 0.5, "gnss_velocity_noise_mps": 0.3}
_RTK = {"gnss_rate_hz": 5.0, "gnss_delay_s": 0.110, "gnss_position_noise_m": 0.02, "gnss_velocity_noise_mps": 0.05}
_HEIGHT = {"height_rate_hz": 50.0, "height_delay_s": 0.005, "height_noise_m": 0.1, "height_noise_per_range": 0.05}
_MARKER = {"marker_rate_hz": 20.0, "marker_delay_s": 0.050, "marker_noise_m": 0.01, "marker_noise_per_range": 0.01,
           "marker_fov_half_angle_deg": 45.0, "marker_dropout_fraction": 0.05}
_MRU = {"mru_delay_s": 0.1, "mru_angle_noise_rad": 0.1 / 180.0 * math.pi, "mru_heave_rate_noise_mps": 0.1,
        "mru_heave_noise_m": 0.05, "mru_rate_noise_radps": 0.1 / 180.0 * math.pi}
_OFF_MARKER = {k: 0.0 for k in _MARKER}
_HEADING = {"heading_noise_rad": math.radians(1.0)}  # the attitude estimator's heading fix (a choice, see above)
ATTITUDE_MODES = ("true", "estimated")  # sensing.attitude: the laws read the true attitude, or the AHRS's

PRESET_VALUES: dict[str, dict[str, float]] = {
    "rtk": {**IMU, **_RTK, **_HEIGHT, **_OFF_MARKER, **_MRU, **_HEADING},
    "gnss": {**IMU, **_GNSS, **_HEIGHT, **_OFF_MARKER, **_MRU, **_HEADING},
    "vision": {**IMU, **_GNSS, **_HEIGHT, **_MARKER, **_MRU, **_HEADING},  # marker plus IMU, GNSS as the fallback
}
# The override keys of [sensing] (0: the preset's value), in the table's order.
KEYS = tuple(PRESET_VALUES["vision"])
RATE_KEYS = ("gnss_rate_hz", "height_rate_hz", "marker_rate_hz")
DELAY_KEYS = ("gnss_delay_s", "height_delay_s", "marker_delay_s", "mru_delay_s")


class SensingSpec(NamedTuple):
    """A resolved ``[sensing]`` table.

    preset: the preset's name.   values: ``{key: float}`` (SI, ``KEYS``), the preset's with the overrides.
    control_period_s: the discrete controller's period T, s (the IMU's sample period and the filter's step).
    periods: (gnss, height, marker) sample periods in control periods (0: that sensor is off).
    delays: (gnss, height, marker) delays in control periods.
    horizon: the fusion horizon, control periods: the largest delay of a sensor that is on.
    mru_delay: the MRU link's delay, plant steps (the MRU samples the deck at every plant step).
    attitude: ``sensing.attitude``: "true" (the laws read the true attitude) or "estimated" (``sensors.attitude``).
    """

    preset: str
    values: dict
    control_period_s: float
    periods: tuple[int, int, int]
    delays: tuple[int, int, int]
    horizon: int
    mru_delay: int
    attitude: str = "true"

    @property
    def perfect(self) -> bool:
        return self.preset == "perfect"


def _fail(key: str, message: str) -> ConfigError:
    return ConfigError(f"config key '{key}' {message}")


def sensing_spec(config: dict[str, Any], control_period_steps: int) -> SensingSpec:
    """The :class:`SensingSpec` of a configuration (``control_period_steps``: the discrete controller's plant steps
    per period, 0 = continuous); one-line :class:`ConfigError` naming the key for an unknown preset, a preset
    other than "perfect" without the discrete controller, a negative value, a sensor rate above the control rate,
    or a delay beyond the horizon."""
    table = config.get("sensing", {})
    preset = table.get("preset", "perfect")
    if preset not in PRESETS:
        raise _fail("sensing.preset", f"must be one of {', '.join(PRESETS)}; got {preset!r}")
    attitude = table.get("attitude", "true")
    if attitude not in ATTITUDE_MODES:
        raise _fail("sensing.attitude", f"must be one of {', '.join(ATTITUDE_MODES)}; got {attitude!r}")
    if preset == "perfect":
        if attitude != "true":
            raise _fail("sensing.attitude", '= "estimated" needs a sensing.preset other than "perfect" (its gyro, '
                        "accelerometer and GNSS heading feed the attitude estimator)")
        return SensingSpec(preset, {}, 0.0, (0, 0, 0), (0, 0, 0), 0, 0)
    dt, horizon_s = float(config["simulation"]["dt_s"]), float(config["simulation"]["duration_s"])
    if control_period_steps <= 0:
        raise _fail("sensing.preset", f"= {preset!r} needs the discrete controller (its IMU and filter run at the "
                    "control instants): set control.rate_hz > 0 or a rotor preset (vehicle.preset = \"iris\")")
    period = control_period_steps * dt
    values = dict(PRESET_VALUES[preset])
    for key in KEYS:
        v = float(table.get(key, 0.0))
        if not (math.isfinite(v) and v >= 0):
            raise _fail(f"sensing.{key}", f"must be non-negative (0 = the preset's value); got {v:g}")
        if v > 0:
            values[key] = v
    if values["marker_dropout_fraction"] >= 1.0:
        raise _fail("sensing.marker_dropout_fraction", f"must be below 1; got {values['marker_dropout_fraction']:g}")
    if values["marker_fov_half_angle_deg"] > 90.0:
        raise _fail("sensing.marker_fov_half_angle_deg", "must not exceed 90 deg")
    control_rate = 1.0 / period
    periods = []
    for key in RATE_KEYS:
        rate = values[key]
        if rate > control_rate * (1 + 1e-9):
            raise _fail(f"sensing.{key}", f"({rate:g} Hz) is above the control rate {control_rate:g} Hz: a sensor is "
                        "read at the control instants only")
        periods.append(0 if rate == 0 else max(1, round(control_rate / rate)))
    delays = []
    for key in DELAY_KEYS:
        d = values[key]
        if d >= horizon_s:
            raise _fail(f"sensing.{key}", f"({d:g} s) is beyond the horizon simulation.duration_s = {horizon_s:g} s")
        delays.append(round(d / period))
    on = [dl for dl, p in zip(delays[:3], periods) if p > 0]
    mru_delay = round(values["mru_delay_s"] / dt)  # the MRU's link, in plant steps
    return SensingSpec(preset, values, period, tuple(periods), tuple(delays[:3]), max(on, default=0), mru_delay,
                       attitude)
