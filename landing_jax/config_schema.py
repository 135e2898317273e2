"""What every configuration key means, which models read it, its unit and its allowed range.

One place for the facts that ``config`` enforces and that ``landing-jax config-reference`` and
``landing-jax config show`` print:

* ``READ_WHEN``: the condition under which a model reads a key. A key set explicitly (``--set``, an
  envelope ``--axis``, or a config file value that differs from the default) whose condition does not
  hold is refused by ``config.load_config`` with one line naming the model that would read it, so that
  no setting is a silent no-op. Keys absent from the table are read by every configuration.
* ``COMMAND_KEYS``: keys read by a command rather than by the model (``sweep.samples`` by ``sweep``).
* ``UNITS`` / ``RANGES``: the SI unit and the allowed range of each key, as text; ``config.validate``
  enforces the ranges (``tests/test_config_reference.py`` probes each stated bound against it).
* the meaning of each key is the comment beside it in ``landing_jax/defaults/default.toml``.

This module is data and pure functions over *flattened* configurations (``{"section.key": value}``); it
imports nothing of the package, so every layer may read it.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Mapping, Sequence
from importlib import resources
from typing import Any


@dataclasses.dataclass(frozen=True)
class When:
    """One clause of a read condition: ``flat[key]`` compared with ``values``.

    ``op``: "in" (one of ``values``), "not in", or ">" (greater than ``values[0]``).
    """

    key: str
    values: tuple
    op: str = "in"

    def holds(self, flat: Mapping[str, Any]) -> bool:
        value = flat[self.key]
        if self.op == "in":
            return value in self.values
        if self.op == "not in":
            return value not in self.values
        if self.op == ">":
            return value > self.values[0]
        raise ValueError(f"unknown operator {self.op!r}")  # pragma: no cover

    def text(self) -> str:
        def show(v: Any) -> str:
            return f'"{v}"' if isinstance(v, str) else f"{v:g}" if isinstance(v, float) else str(v)

        if self.op == ">":
            return f"{self.key} > {show(self.values[0])}"
        shown = " or ".join(show(v) for v in self.values)
        return f"{self.key} {'=' if self.op == 'in' else '!='} {shown}"


# A condition: a tuple of clauses that must all hold, or a tuple of such tuples (alternatives: any may hold).
Condition = tuple


def _alternatives(condition: Condition) -> tuple[tuple[When, ...], ...]:
    if condition and isinstance(condition[0], When):
        return (condition,)
    return condition


MISSION = When("simulation.mode", ("mission",))
SPECTRUM = When("vessel.sea_model", ("spectrum",))
TABLE2 = When("vessel.sea_model", ("table2",))
HOVER = When("initial.start", ("hover",))
EXPLICIT = When("initial.start", ("explicit",))
DWELL_TRIGGERS = When("mission.descent_trigger", ("dwell", "quiescence", "predicted", "oracle"))
# The approach law flies unless the run is the descent alone, and the descent law unless it is the approach alone.
APPROACH_FLIES = When("simulation.mode", ("rac",), "not in")
DESCENT_FLIES = When("simulation.mode", ("rpc",), "not in")
# The paper's adaptive laws (RPC and RAC) read the initial estimates and the disturbance-adaptation switch.
PAPER_LAWS = ((When("controller.approach", ("rpc",)), APPROACH_FLIES),
              (When("controller.descent", ("rac",)), DESCENT_FLIES))
# The ideal vehicle of Table 1 reads [quadrotor]'s mass and inertia and [saturation]; a rotor vehicle reads its own
# (airframe/spec.py: vehicle_spec).
PAPER_VEHICLE = When("vehicle.preset", ("paper",))
ROTOR_VEHICLE = When("vehicle.preset", ("paper",), "not in")
AIRSPEED = When("wind.model", ("airspeed",))  # wind over deck (physics/wind_over_deck.py)
PAPER_WIND = When("wind.model", ("paper",))
CONTACT = When("touchdown.model", ("contact",))
CONTACT_KEYS = ("feet_x_m", "feet_y_m", "feet_z_m", "stiffness_N_per_m", "damping_N_s_per_m", "friction",
                "friction_velocity_mps", "thrust_policy", "securing_force_N", "hold_s", "secure_speed_mps",
                "secure_time_s", "bounce_limit_m", "slide_limit_m", "deck_radius_m", "substeps")

SENSORS = When("sensing.preset", ("perfect",), "not in")

READ_WHEN: dict[str, Condition] = {
    "mission.descent_trigger": (MISSION,),
    "mission.descent_trigger_time_s": (MISSION, When("mission.descent_trigger", ("time",))),
    "mission.dwell_tolerance_m": (MISSION, DWELL_TRIGGERS),
    "mission.dwell_time_s": (MISSION, DWELL_TRIGGERS),
    "mission.dwell_timeout_s": (MISSION, DWELL_TRIGGERS),
    "mission.quiescence_time_s": (MISSION, When("mission.descent_trigger", ("quiescence",))),
    # the index's threshold and scales: the reactive and the look-ahead triggers
    **{f"mission.quiescence_{k}": (MISSION, When("mission.descent_trigger", ("quiescence", "predicted", "oracle")))
       for k in ("threshold", "heave_rate_mps", "angle_rad", "rate_radps")},
    **{f"mission.prediction_{k}": (MISSION, When("mission.descent_trigger", ("predicted", "oracle")))
       for k in ("horizon_s", "interval_s", "descent_speed_mps", "hold_s")},
    **{f"mission.prediction_{k}": (MISSION, When("mission.descent_trigger", ("predicted",)))
       for k in ("window_s", "order")},
    "options.wave_amplitude": (TABLE2,),
    "options.centre_wave_displacement": (When("options.zero_mean_rates", (True,)),),
    "options.disturbance_adaptation": PAPER_LAWS,
    **{f"vessel.{k}": (SPECTRUM,) for k in ("significant_wave_height_m", "peak_period_s", "jonswap_gamma",
                                             "wave_heading_deg", "spreading_s", "wave_components",
                                             "forward_speed_mps", "rao_file")},
    **{f"initial.{k}": (EXPLICIT,) for k in ("quad_position_m", "quad_velocity_body_mps", "quad_euler_rad",
                                              "quad_omega_body_radps")},
    "initial.hover_height_m": (HOVER,),
    "initial.vessel_steady_speed": (HOVER,),
    **{f"wind.{k}": (When("wind.sigma", (0.0,), ">"), PAPER_WIND) for k in ("length_scale_m", "airspeed_mps",
                                                                            "noise_intensity")},
    **{f"wind.{k}": (PAPER_WIND,) for k in ("condition", "steady", "gust_amplitude", "gust_frequency_radps", "sigma")},
    "options.turbulence_coupling": (PAPER_WIND,),
    **{f"controller.estimates.{k}": PAPER_LAWS for k in ("drag_N_s_per_m", "mass_kg", "rot_drag_N_m_s_per_rad",
                                                          "inertia_kg_m2", "force_bound", "torque_bound")},
    "quadrotor.mass_kg": (PAPER_VEHICLE,),
    "quadrotor.inertia_kg_m2": (PAPER_VEHICLE,),
    **{f"saturation.{k}": (PAPER_VEHICLE,) for k in ("thrust_min_N", "thrust_max_N", "torque_max_N_m")},
    "vehicle.layout": (ROTOR_VEHICLE,),
    # the delay line sits behind the discrete controller's hold: a rotor preset's rate, or control.rate_hz
    "control.latency_s": ((ROTOR_VEHICLE,), (When("control.rate_hz", (0.0,), ">"),)),
    "vehicle.arm_length_m": (ROTOR_VEHICLE, When("vehicle.layout", ("x", "+"))),
    **{f"wind.{k}": (AIRSPEED,) for k in ("speed_mps", "relative_direction_deg", "reference_height_m",
                                          "profile_exponent", "deck_height_m", "turbulence_height_m",
                                          "body_drag_area_m2", "air_density_kg_m3")},
    "wind.speed_kt": (AIRSPEED, When("wind.speed_mps", (0.0,))),
    "wind.rotor_drag_coefficient": (AIRSPEED, ROTOR_VEHICLE),
    "airwake.model": (AIRSPEED,),
    "landing_criteria.max_sigma_w_mps": (AIRSPEED, When("landing_criteria.turbulence", (True,))),
    "landing_criteria.sigma_w_height_m": (AIRSPEED, When("landing_criteria.turbulence", (True,)),
                                          When("airwake.model", ("table",))),
    "vessel.forward_speed_mps": ((SPECTRUM,), (AIRSPEED,)),  # the encounter frequency and the true wind
    **{f"airwake.{k}": (AIRSPEED, When("airwake.model", ("table",))) for k in ("table", "spot_aft_of_hangar_m",
                                                                                "length_scale_m")},
    **{f"vehicle.{k}": (ROTOR_VEHICLE,) for k in ("mass_kg", "inertia_kg_m2", "thrust_coefficient_N_s2_per_rad2",
                                                   "moment_coefficient_m", "speed_idle_radps", "speed_max_radps",
                                                   "time_constant_up_s", "time_constant_down_s")},
    # touchdown contact (docs/model/contact.md): the gear's keys under "contact", z_touchdown_m under "crossing"
    "touchdown.z_touchdown_m": (When("touchdown.model", ("crossing",)),),
    **{f"touchdown.{k}": (CONTACT,) for k in CONTACT_KEYS},
    "touchdown.thrust_ramp_s": (CONTACT, When("touchdown.thrust_policy", ("ramp",))),
    "touchdown.securing_delay_s": (CONTACT, When("touchdown.securing_force_N", (0.0,), ">")),
    **{f"sensing.{k}": (SENSORS,) for k in (
        "imu_accel_noise_density", "imu_accel_random_walk", "imu_accel_turn_on_bias_m_per_s2", "imu_gyro_noise_density",
        "imu_gyro_random_walk", "imu_gyro_turn_on_bias_radps", "gnss_rate_hz", "gnss_delay_s", "gnss_position_noise_m",
        "gnss_velocity_noise_mps", "height_rate_hz", "height_delay_s", "height_noise_m", "height_noise_per_range",
        "marker_rate_hz", "marker_delay_s", "marker_noise_m", "marker_noise_per_range", "marker_fov_half_angle_deg",
        "marker_dropout_fraction", "mru_delay_s", "mru_angle_noise_rad", "mru_heave_rate_noise_mps",
        "mru_heave_noise_m", "mru_rate_noise_radps")},
    "sensing.attitude": (SENSORS,),
    "sensing.heading_noise_rad": (SENSORS, When("sensing.attitude", ("estimated",))),
}

# Every controller's set point lives in [controller.rpc]; the RPC's other keys are its gains.
SHARED_CONTROLLER_KEYS = ("controller.rpc.position_setpoint_m", "controller.rpc.yaw_setpoint_rad")
# The paper's tables: the paper configurations set them, and [controller.rpc]'s set point is every
# controller's; a key of theirs that no phase reads is explained by its read condition, not as a gain of a
# controller that is not selected (``unread_reason``).
PAPER_CONTROLLER_TABLES = ("rpc", "rac")

# Keys read by commands, not by the model: (the commands, what reads it).
COMMAND_KEYS: dict[str, tuple[str, ...]] = {
    "sweep.samples": ("sweep", "envelope"),
    "sweep.chunk_size": ("sweep", "envelope"),
    "simulation.record_every": ("simulate",),
}


# Keys that the landing verdict reads after the run, not the engine (an envelope axis on them is legitimate
# although every cell flies the same samples).
VERDICT_KEYS = ("landing_criteria.", "touchdown.bounce_limit_m", "touchdown.slide_limit_m")


def read_by_verdict(key: str) -> bool:
    """Whether ``key`` is read by the landing verdict (``analysis/criteria.py``) rather than the engine."""
    return key.startswith(VERDICT_KEYS)


def controller_condition(key: str) -> Condition | None:
    """The read condition of a key of ``[controller.<name>]`` (a controller's gain table), else None.

    A controller's gains are read when it is selected for a phase that flies: ``controller.approach``
    outside ``simulation.mode = "rac"``, or ``controller.descent`` outside ``"rpc"``.
    """
    parts = key.split(".")
    if len(parts) < 3 or parts[0] != "controller" or parts[1] == "estimates" or key in SHARED_CONTROLLER_KEYS:
        return None
    name = parts[1]
    approach = (When("controller.approach", (name,)), APPROACH_FLIES)
    descent = (When("controller.descent", (name,)), DESCENT_FLIES)
    # the paper's laws fly one phase each (RPC the approach, RAC the descent); the baselines fly both
    return approach if name == "rpc" else descent if name == "rac" else (approach, descent)


def condition_of(key: str) -> Condition | None:
    """The read condition of ``key`` (None: every configuration reads it)."""
    return READ_WHEN.get(key) or controller_condition(key)


def is_read(key: str, flat: Mapping[str, Any]) -> bool:
    """Whether the active models of the flattened configuration ``flat`` read ``key``."""
    condition = condition_of(key)
    if condition is None:
        return True
    return any(all(c.holds(flat) for c in clause) for clause in _alternatives(condition))


def condition_text(condition: Condition) -> str:
    """``a = "x" and b = "y"``, alternatives joined with ``, or``."""
    return ", or ".join(" and ".join(c.text() for c in clause) for clause in _alternatives(condition))


def unselected_controller(key: str, flat: Mapping[str, Any]) -> str | None:
    """The controller whose gain table holds ``key`` when neither ``controller.approach`` nor
    ``controller.descent`` names it (the paper's tables aside), else None."""
    if controller_condition(key) is None:
        return None
    name = key.split(".")[1]
    if name in PAPER_CONTROLLER_TABLES or name in (flat["controller.approach"], flat["controller.descent"]):
        return None
    return name


def unread_reason(key: str, flat: Mapping[str, Any]) -> str | None:
    """Why ``key`` is not read under ``flat`` (one line naming the model that would read it), or None.

    A gain of a controller that is not selected says so, with the selection; any other key names its read
    condition and the values here that break it.
    """
    if is_read(key, flat):
        return None
    name = unselected_controller(key, flat)
    if name is not None:
        return (f"config key '{key}' sets a gain of controller '{name}', which is not selected "
                f"(controller.approach = '{flat['controller.approach']}', controller.descent = "
                f"'{flat['controller.descent']}')")
    condition = condition_of(key)
    failed = sorted({c.key for clause in _alternatives(condition) for c in clause if not c.holds(flat)})
    here = ", ".join(f"{k} = {_show(flat[k])}" for k in failed)
    return f"config key '{key}' acts only under {condition_text(condition)} (here {here}), so it would change nothing"


def _show(value: Any) -> str:
    return f'"{value}"' if isinstance(value, str) else str(value).lower() if isinstance(value, bool) else f"{value}"


# ------------------------------------------------------------------ units and ranges

# Units of keys whose name has no unit suffix (or whose suffix needs words).
UNITS: dict[str, str] = {
    "simulation.seed": "-", "simulation.record_every": "steps",
    "mission.quiescence_threshold": "-", "vessel.sea_state": "WMO code", "mission.prediction_order": "samples",
    "vessel.inertia": "kg, kg, kg m^2", "vessel.damping": "kg/s, kg/s, kg m^2/s", "vessel.thrust": "N, N, N m",
    "vessel.disturbance_amplitude": "m/s^2 (rad/s^2 on roll/pitch)", "vessel.rotational_disturbance":
    "rad/s^2, rad/s^2, N m", "vessel.jonswap_gamma": "-", "vessel.spreading_s": "-", "vessel.wave_components": "-",
    "wind.condition": "-", "wind.steady": "N (forces), N m (torques)", "wind.gust_amplitude": "N",
    "wind.sigma": "m/s, rad/s (drag coupling) or N, N m (force coupling)", "wind.noise_intensity": "-",
    "controller.estimates.force_bound": "N", "controller.estimates.torque_bound": "N m",
    "sweep.samples": "samples", "sweep.chunk_size": "samples", "controller.rpc.omega_n": "rad/s",
    "vehicle.thrust_coefficient_N_s2_per_rad2": "N s^2/rad^2", "control.rate_hz": "Hz",
    "wind.speed_kt": "kt", "wind.profile_exponent": "-", "wind.rotor_drag_coefficient": "N s/m per rad/s",
    "wind.air_density_kg_m3": "kg/m^3", "wind.body_drag_area_m2": "m^2", "airwake.table": "path",
    "sensing.imu_accel_noise_density": "m/s^2/sqrt(Hz)", "sensing.imu_accel_random_walk": "m/s^3/sqrt(Hz)",
    "sensing.imu_gyro_noise_density": "rad/s/sqrt(Hz)", "sensing.imu_gyro_random_walk": "rad/s^2/sqrt(Hz)",
    "sensing.gnss_rate_hz": "Hz", "sensing.height_rate_hz": "Hz", "sensing.marker_rate_hz": "Hz",
    "sensing.height_noise_per_range": "m/m", "sensing.marker_noise_per_range": "m/m",
}
_SUFFIX_UNITS = (("_N_m_s_per_rad", "N m s/rad"), ("_N_s_per_m", "N s/m"), ("_kg_m2", "kg m^2"), ("_m_per_s2", "m/s^2"),
                 ("_radps", "rad/s"), ("_mps", "m/s"), ("_N_m", "N m"), ("_kg", "kg"), ("_deg", "deg"),
                 ("_rad", "rad"), ("_s", "s"), ("_m", "m"), ("_N", "N"), ("_fraction", "-"))


def unit(key: str, comment: str = "") -> str:
    """The SI unit of ``key`` (from ``UNITS``, the key's suffix, or a unit column of its comment)."""
    if key in UNITS:
        return UNITS[key]
    leaf = key.rsplit(".", 1)[-1]
    if key.startswith(("controller.rpc.", "controller.rac.")) and leaf not in (
            "position_setpoint_m", "yaw_setpoint_rad", "max_tilt_rad", "omega_n"):
        return "-"  # the paper's gains, as Section 5 gives them
    for suffix, name in _SUFFIX_UNITS:
        if leaf.endswith(suffix):
            return name
    match = re.match(r"^\s*(1/s\^2|1/s|N/m|N s/m|N m/rad|N m s/rad|kg m\^2|m/s|rad/s|rad|kg|-)\s{2,}", comment)
    if match:
        return match.group(1)
    return "-"


def split_unit(key: str) -> tuple[str, str]:
    """(the key's last part without its unit suffix, its unit): ``"vessel.wave_heading_deg"`` -> ``("wave_heading",
    "deg")``; a key without a suffix keeps its name, with the unit of ``unit``."""
    leaf = key.rsplit(".", 1)[-1]
    for suffix, _ in _SUFFIX_UNITS:
        if leaf.endswith(suffix) and len(leaf) > len(suffix):
            return leaf[: -len(suffix)], unit(key)
    return leaf, unit(key)


def _choices_text(choices: Sequence[str]) -> str:
    return "one of " + ", ".join(f'"{c}"' for c in choices)


# Allowed ranges: (low, low_inclusive, high, high_inclusive) for numbers (None: unbounded), or a text.
Range = tuple


def ranges(choices: Mapping[str, Sequence[str]]) -> dict[str, Range | str]:
    """The allowed range of every key that ``config.validate`` bounds (``choices``: ``config.CHOICES``)."""
    pos = (0.0, False, None, False)
    nonneg = (0.0, True, None, False)
    out: dict[str, Range | str] = {k: _choices_text(v) for k, v in choices.items()}
    for key in ("simulation.duration_s", "simulation.dt_s", "quadrotor.mass_kg", "quadrotor.gravity_m_per_s2",
                "wind.airspeed_mps", "saturation.torque_max_N_m", "initial.hover_height_m",
                "controller.estimates.mass_kg", "mission.descent_trigger_time_s", "mission.dwell_tolerance_m",
                "mission.dwell_timeout_s", "landing_criteria.pad_radius_m", "landing_criteria.max_vertical_speed_mps",
                "landing_criteria.max_relative_tilt_deg", "landing_criteria.max_deck_inclination_deg",
                "mission.quiescence_threshold", "mission.quiescence_heave_rate_mps", "mission.quiescence_angle_rad",
                "mission.quiescence_rate_radps", "controller.rpc.omega_n", "controller.rpc.damping_ratio",
                "mission.prediction_interval_s", "mission.prediction_window_s", "mission.prediction_horizon_s",
                "mission.prediction_descent_speed_mps", "landing_criteria.max_sigma_w_mps"):
        out[key] = pos
    out["landing_criteria.sigma_w_height_m"] = nonneg
    out["controller.rpc.max_tilt_rad"] = (0.0, False, 1.5707963267948966, False)
    for key in ("wind.sigma", "wind.noise_intensity", "touchdown.z_touchdown_m", "controller.estimates.force_bound",
                "controller.estimates.torque_bound", "mission.quiescence_time_s", "mission.dwell_time_s",
                "vessel.significant_wave_height_m", "vessel.peak_period_s", "vessel.spreading_s",
                "vessel.forward_speed_mps", "vehicle.arm_length_m", "vehicle.mass_kg",
                "vehicle.thrust_coefficient_N_s2_per_rad2", "vehicle.moment_coefficient_m", "vehicle.speed_idle_radps",
                "vehicle.speed_max_radps", "vehicle.time_constant_up_s", "vehicle.time_constant_down_s",
                "control.rate_hz", "control.latency_s", "mission.prediction_hold_s"):
        out[key] = nonneg
    for key in ("imu_accel_noise_density", "imu_accel_random_walk", "imu_accel_turn_on_bias_m_per_s2",
                "imu_gyro_noise_density", "imu_gyro_random_walk", "imu_gyro_turn_on_bias_radps",
                "gnss_position_noise_m", "gnss_velocity_noise_mps", "height_noise_m", "height_noise_per_range",
                "marker_noise_m", "marker_noise_per_range", "mru_angle_noise_rad", "mru_heave_rate_noise_mps",
                "mru_heave_noise_m", "mru_rate_noise_radps"):
        out[f"sensing.{key}"] = nonneg
    for key in ("gnss_rate_hz", "height_rate_hz", "marker_rate_hz"):
        out[f"sensing.{key}"] = "0 or up to the control rate"
    for key in ("gnss_delay_s", "height_delay_s", "marker_delay_s", "mru_delay_s"):
        out[f"sensing.{key}"] = "0 or below simulation.duration_s"
    out["sensing.marker_fov_half_angle_deg"] = (0.0, True, 90.0, True)
    out["sensing.marker_dropout_fraction"] = (0.0, True, 1.0, False)
    out["sensing.heading_noise_rad"] = nonneg
    for key in ("quadrotor.inertia_kg_m2", "vessel.inertia", "wind.length_scale_m",
                "controller.estimates.inertia_kg_m2"):
        out[key] = "every entry > 0"
    for key in ("quadrotor.drag_N_s_per_m", "quadrotor.rot_drag_N_m_s_per_rad", "vessel.damping",
                "vehicle.inertia_kg_m2"):
        out[key] = "every entry >= 0"
    for key in ("dispersion.mass_fraction", "dispersion.inertia_fraction", "dispersion.drag_fraction",
                "dispersion.rot_drag_fraction"):
        out[key] = (0.0, True, 1.0, False)
    out["simulation.record_every"] = (1, True, None, False)
    out["mission.prediction_order"] = (1, True, None, False)
    out["sweep.samples"] = (1, True, None, False)
    out["sweep.chunk_size"] = (1, True, None, False)
    for key in ("touchdown.stiffness_N_per_m", "touchdown.friction_velocity_mps", "touchdown.hold_s",
                "touchdown.secure_speed_mps", "touchdown.bounce_limit_m", "touchdown.slide_limit_m",
                "touchdown.deck_radius_m"):
        out[key] = pos
    for key in ("touchdown.damping_N_s_per_m", "touchdown.thrust_ramp_s", "touchdown.securing_force_N",
                "touchdown.securing_delay_s", "touchdown.secure_time_s"):
        out[key] = nonneg
    out["touchdown.friction"] = (0.0, True, 2.0, True)
    out["touchdown.substeps"] = (0, True, None, False)
    for key in ("touchdown.feet_x_m", "touchdown.feet_y_m", "touchdown.feet_z_m"):
        out[key] = "all 0 (the preset's gear), or feet below the centre of mass whose support polygon contains it"
    out["vessel.jonswap_gamma"] = (1.0, True, 10.0, True)
    out["vessel.wave_heading_deg"] = (0.0, True, 360.0, False)
    out["vessel.wave_components"] = (1, True, 4096, True)
    out["vessel.sea_state"] = "1..8 under table2 (2 and 6 exact), 0..8 under spectrum"
    out["wind.condition"] = "0, 1 or 2"
    for key in ("wind.speed_kt", "wind.speed_mps", "wind.rotor_drag_coefficient"):
        out[key] = nonneg
    for key in ("wind.reference_height_m", "wind.deck_height_m", "wind.air_density_kg_m3", "airwake.length_scale_m"):
        out[key] = pos
    out["wind.relative_direction_deg"] = (0.0, True, 360.0, False)
    out["wind.profile_exponent"] = (0.0, True, 1.0, False)
    out["wind.turbulence_height_m"] = (3.048, True, 304.8, True)
    out["wind.body_drag_area_m2"] = "every entry >= 0"
    out["vessel.deck_offset_m"] = "every entry within 200 m"
    out["saturation.thrust_min_N"] = "below the hover thrust m g"
    out["saturation.thrust_max_N"] = "above the hover thrust m g"
    out["controller.approach"] = "a registered controller that flies the approach (rpc, pid, geometric, ...)"
    out["controller.descent"] = "a registered controller that flies the descent (rac, pid, geometric, ...)"
    for key in ("rpc.k", "rpc.beta", "rac."):
        out[f"controller.{key}*"] = pos
    return out


def range_text(spec: Range | str | None) -> str:
    """``(0, inf)``, ``[0, 1)``, or the text of a non-interval range; ``any`` when unbounded."""
    if spec is None:
        return "any"
    if isinstance(spec, str):
        return spec
    lo, lo_in, hi, hi_in = spec
    left = "[" if lo_in else "("
    right = "]" if hi_in else ")"
    lo_t = "-inf" if lo is None else f"{lo:g}"
    hi_t = "inf" if hi is None else f"{hi:.6g}"
    return f"{left}{lo_t}, {hi_t}{right}"


def range_of(key: str, table: Mapping[str, Range | str]) -> Range | str | None:
    """The range of ``key`` in ``table`` (``ranges()``), following its ``controller.rpc.k*`` patterns."""
    if key in table:
        return table[key]
    for pattern, spec in table.items():
        if pattern.endswith("*") and key.startswith(pattern[:-1]):
            return spec
    return None


# ------------------------------------------------------------------ meanings from the default file's comments

def default_comments(text: str | None = None) -> dict[str, str]:
    """The comment of every key of ``default.toml`` (continuation lines joined), by dotted key; a
    ``[section]`` header's comment under the section's name."""
    if text is None:
        text = resources.files("landing_jax").joinpath("defaults/default.toml").read_text()
    out: dict[str, str] = {}
    section, last = "", None
    for line in text.splitlines():
        stripped = line.strip()
        header = re.match(r"^\[([A-Za-z0-9_.]+)\]\s*(?:#\s?(.*))?$", stripped)
        if header:
            section = header.group(1)
            out[section] = (header.group(2) or "").strip()
            last = section
            continue
        item = re.match(r"^([A-Za-z0-9_]+)\s*=\s*(.*?)(?:\s+#\s?(.*))?$", stripped)
        if item and not stripped.startswith("#"):
            last = f"{section}.{item.group(1)}"
            out[last] = (item.group(3) or "").strip()
            continue
        if stripped.startswith("#") and line.startswith(" ") and last is not None:  # an indented continuation
            out[last] = f"{out[last]} {stripped.lstrip('#').strip()}".strip()
        else:  # a blank line or a comment block of its own ends the key's comment
            last = None
    return out
