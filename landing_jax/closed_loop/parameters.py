"""From a validated configuration to the loop's array parameters and static settings (``build``).
"""

from __future__ import annotations

import math
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from landing_jax import config as cfg
from landing_jax import validity
from landing_jax.airframe.mixer import Mixer
from landing_jax.airframe.motors import MotorParams
from landing_jax.airframe.spec import VehicleSpec, allocation_numpy, vehicle_spec
from landing_jax.closed_loop.estimation import (
    ACCEL_TIME_CONSTANT,
    GRAVITY_PERIOD,
    TILT_PRIOR,
    AttitudeParams,
    SensingParams,
    axis_tables,
)
from landing_jax.closed_loop.state import (
    Airframe,
    ContactParams,
    Dispersion,
    InitialConditions,
    InitialEstimates,
    MissionParams,
    Params,
    PredictionParams,
    Settings,
)
from landing_jax.control import registry
from landing_jax.control.common import SaturationBounds
from landing_jax.control.rac import RACGains
from landing_jax.control.rpc import RPCGains
from landing_jax.physics import seas, wind
from landing_jax.physics import wind_over_deck as wod
from landing_jax.physics.contact import GearParams, static_tip_angle
from landing_jax.physics.quadrotor import QuadParams
from landing_jax.physics.rao import default_rao, load_rao
from landing_jax.physics.vessel import (
    VesselParams,
    sea_state_motion,
    wave_acceleration_amplitude,
)
from landing_jax.prediction import PredictorSpec
from landing_jax.sensors.attitude import compensation_factor, motion_sigma
from landing_jax.sensors.spec import (
    ACCEL_BIAS_CORRELATION_S,
    GYRO_BIAS_CORRELATION_S,
    IMU,
    SensingSpec,
    sensing_spec,
)


def _arr(x: Any, dtype) -> Array:
    return jnp.asarray(np.asarray(x, dtype=np.float64), dtype=dtype)

def sensing_parameters(spec: SensingSpec, a) -> SensingParams:
    """The ``Params.sensing`` of a resolved ``[sensing]`` (``a``: the build's array constructor)."""
    v, T = spec.values, spec.control_period_s

    def gauss_markov(random_walk: float, tau: float) -> tuple[float, float]:
        # the exact discrete Gauss-Markov step over T (PX4-SITL_gazebo-classic gazebo_imu_plugin.cpp, Maybeck 4-114)
        return math.sqrt(random_walk**2 * tau / 2.0 * (1.0 - math.exp(-2.0 * T / tau))), math.exp(-T / tau)

    a_step, a_phi = gauss_markov(v["imu_accel_random_walk"], ACCEL_BIAS_CORRELATION_S)
    g_step, g_phi = gauss_markov(v["imu_gyro_random_walk"], GYRO_BIAS_CORRELATION_S)
    trans, noise = axis_tables(T, v["imu_accel_noise_density"], a_step, a_phi, spec.horizon)
    return SensingParams(
        a(v["imu_accel_noise_density"]), a(a_step), a(a_phi), a(v["imu_accel_turn_on_bias_m_per_s2"]),
        a(v["imu_gyro_noise_density"]), a(g_step), a(g_phi), a(v["imu_gyro_turn_on_bias_radps"]),
        a(v["gnss_position_noise_m"]), a(v["gnss_velocity_noise_mps"]), a(v["height_noise_m"]),
        a(v["height_noise_per_range"]), a(v["marker_noise_m"]), a(v["marker_noise_per_range"]),
        a(math.cos(math.radians(v["marker_fov_half_angle_deg"]))), a(v["marker_dropout_fraction"]),
        a(v["mru_angle_noise_rad"]), a(v["mru_heave_rate_noise_mps"]), a(trans), a(noise),
        a(v["mru_heave_noise_m"]), a(v["mru_rate_noise_radps"]))


def attitude_parameters(spec: SensingSpec, a, gravity: float) -> AttitudeParams:
    """The ``Params.attitude`` of ``sensing.attitude = "estimated"``: the heading fix's sigma (rad) and the initial
    tilt's (rad, ``estimation.TILT_PRIOR``), the gravity fix's motion sigma (A7) and compensation factor (A11); the
    IMU's numbers are read from ``Params.sensing``."""
    # the preset's gyro (not an override): the motion's sigma is the vehicle's, set once at the preset's gyro
    fusion = max(1, round(GRAVITY_PERIOD / spec.control_period_s)) * spec.control_period_s  # the fix's period, s
    motion = motion_sigma(IMU["imu_gyro_noise_density"], fusion, ACCEL_TIME_CONSTANT, float(gravity))
    compensation = compensation_factor(fusion, ACCEL_TIME_CONSTANT)  # (A11)
    return AttitudeParams(a(spec.values["heading_noise_rad"]), a(TILT_PRIOR), a(motion), a(compensation))


def build(config: cfg.Config, host: bool = False) -> tuple[Params, Settings]:
    """Turn a validated configuration into array parameters and static settings.

    ``host``: NumPy leaves of the run's dtype instead of device arrays (no transfers; for comparing the engine's
    inputs of two configurations, ``montecarlo.envelope``), bit for bit the values a run gets.
    """
    dtype_name = config["simulation"]["dtype"]
    if dtype_name == "float64" and not jax.config.jax_enable_x64:
        jax.config.update("jax_enable_x64", True)
    dtype = jnp.dtype(dtype_name)
    a = (lambda x: np.asarray(np.asarray(x, dtype=np.float64), dtype)) if host else (lambda x: _arr(x, dtype))  # noqa: E731
    sim, opt, quad, ves, wnd = (config[k] for k in ("simulation", "options", "quadrotor", "vessel", "wind"))
    # Table 2's sinusoids (under "spectrum" they are unused: the components replace them)
    amplitude, frequency, _ = sea_state_motion(ves["sea_state"] if ves["sea_state"] >= 1 else 1)
    zeta = wave_acceleration_amplitude(amplitude, frequency, opt["wave_amplitude"])
    ini, est = config["initial"], config["controller"]["estimates"]
    mis, dis = config["mission"], config["dispersion"]
    rpc_cfg, rac_cfg = config["controller"]["rpc"], config["controller"]["rac"]
    spec = vehicle_spec(config)
    if spec.ideal:  # the paper's vehicle: Table 1's rigid body, eq. (9)'s box (read as they stand: bit for bit)
        mass, inertia = a(quad["mass_kg"]), a(quad["inertia_kg_m2"])
        sat = config["saturation"]
        bounds = SaturationBounds(a(sat["thrust_min_N"]), a(sat["thrust_max_N"]), a(sat["torque_max_N_m"]))
        airframe = None
    else:  # a rotor vehicle: its rigid body; the laws' box from the rotor limits (airframe/spec.py), the mixer
        # enforcing the real limits with PX4's priority (roll/pitch, then thrust, then yaw)
        mass, inertia = a(spec.vehicle.mass), a(spec.vehicle.inertia)
        bounds = SaturationBounds(a(spec.thrust_min_N), a(spec.thrust_max_N), a(max(spec.torque_max_N_m)))
        airframe = airframe_params(spec, a)
    params = Params(
        quad=QuadParams(mass, inertia, a(quad["drag_N_s_per_m"]),
                        a(quad["rot_drag_N_m_s_per_rad"]), a(quad["gravity_m_per_s2"])),
        vessel=VesselParams(a(ves["inertia"]), a(ves["damping"]), a(ves["thrust"]), a(zeta), a(frequency),
                            a(ves["disturbance_amplitude"]), a(ves["disturbance_frequency_radps"]),
                            a(ves["rotational_disturbance"])),
        wind=wind.WindParams(a([wnd["sigma"]] * 6), a(wnd["length_scale_m"]), a(wnd["airspeed_mps"]),
                             a(wnd["noise_intensity"]), a(wnd["steady"]), a(wnd["gust_amplitude"]),
                             a(wnd["gust_frequency_radps"])),
        rpc=RPCGains(**{f: a(rpc_cfg[k]) for f, k in zip(RPCGains._fields, _rpc_keys())}),
        rac=RACGains(**{f: a(rac_cfg[f]) for f in RACGains._fields}),
        bounds=bounds,
        estimates=InitialEstimates(a(est["drag_N_s_per_m"]), a(est["mass_kg"]), a(est["rot_drag_N_m_s_per_rad"]),
                                   a(est["inertia_kg_m2"]), a(est["force_bound"]), a(est["torque_bound"])),
        initial=InitialConditions(
            a(ini["quad_position_m"]), a(ini["quad_velocity_body_mps"]), a(ini["quad_euler_rad"]),
            a(ini["quad_omega_body_radps"]), a(ini["vessel_position_m"]), a(ini["vessel_euler_rad"]),
            a(ini["vessel_velocity_body_mps"]), a(ini["vessel_omega_body_radps"]), a(ini["hover_height_m"]),
            a(1.0 if ini["start"] == "hover" else 0.0), a(1.0 if ini["vessel_steady_speed"] else 0.0)),
        adapt_disturbance=a(1.0 if opt["disturbance_adaptation"] else 0.0),
        # under touchdown contact the gear's first contact replaces the crossing (z_touchdown unread: 0)
        z_touchdown=a(config["touchdown"]["z_touchdown_m"] if config["touchdown"]["model"] == "crossing" else 0.0),
        mission=MissionParams(
            start_descent=a(1.0 if sim["mode"] == "rac" else 0.0),
            trigger_time=a(np.inf if sim["mode"] == "rpc" else mis["descent_trigger_time_s"]),
            use_dwell=a(1.0 if mis["descent_trigger"] == "dwell" and sim["mode"] == "mission" else 0.0),
            dwell_tolerance=a(mis["dwell_tolerance_m"]), dwell_time=a(mis["dwell_time_s"]),
            trigger_timeout=a(np.inf if sim["mode"] == "rpc" else mis["dwell_timeout_s"]),
            time_limit=a(sim["duration_s"]),
            quiescence_threshold=a(mis["quiescence_threshold"]), quiescence_time=a(mis["quiescence_time_s"]),
            heave_rate_scale=a(mis["quiescence_heave_rate_mps"]), angle_scale=a(mis["quiescence_angle_rad"]),
            rate_scale=a(mis["quiescence_rate_radps"]),
            prediction=_prediction_params(mis, a) if _predictor_spec(config) is not None else None,
        ),
        dispersion=Dispersion(a(dis["mass_fraction"]), a(dis["inertia_fraction"]), a(dis["drag_fraction"]),
                              a(dis["rot_drag_fraction"])),
        controllers=_controller_gains_of(config, a),
        sea=sea_parameters(config, dtype) if ves["sea_model"] == "spectrum" else None,
        airframe=airframe,
        air=air_params(config, spec, a) if wnd["model"] == "airspeed" else None,
        contact=contact_params(config, spec, a) if config["touchdown"]["model"] == "contact" else None,
    )
    sensing = sensing_spec(config, spec.period_steps)
    if not sensing.perfect:
        params = params._replace(sensing=sensing_parameters(sensing, a))
    if sensing.attitude == "estimated":
        params = params._replace(attitude=attitude_parameters(sensing, a, quad["gravity_m_per_s2"]))
    n_steps = validity.n_steps(config)
    settings = Settings(
        mode=sim["mode"], dt=float(sim["dt_s"]), n_steps=n_steps, turbulence_coupling=opt["turbulence_coupling"],
        zero_mean_rates=bool(opt["zero_mean_rates"]), centre_wave_displacement=bool(opt["centre_wave_displacement"]),
        record_every=int(sim["record_every"]), dtype=dtype_name,
        approach=config["controller"]["approach"], descent=config["controller"]["descent"],
        sea_model=ves["sea_model"],
        wave_components=int(ves["wave_components"]) if ves["sea_model"] == "spectrum" else 0,
        deck_offset=tuple(float(c) for c in ves["deck_offset_m"]),
        quiescence=sim["mode"] == "mission" and mis["descent_trigger"] == "quiescence",
        actuators="ideal" if spec.ideal else "rotors",
        # the delay line sits behind the hold: a continuous controller has none (control.latency_s unread there)
        control_period_steps=spec.period_steps, delay_steps=spec.delay_steps if spec.period_steps else 0,
        **({"wind_model": "airspeed", "airwake": config["airwake"]["model"]} if wnd["model"] == "airspeed" else {}),
        predictor=_predictor_spec(config),
        contact=config["touchdown"]["model"] == "contact",
        contact_substeps=validity.contact_substeps(config),
        sensing="perfect" if sensing.perfect else "filter", sensing_periods=sensing.periods,
        sensing_delays=sensing.delays,
        sensing_horizon=sensing.horizon,
        mru_delay=sensing.mru_delay,
        attitude=sensing.attitude,
    )
    return params, settings


LOOK_AHEAD_TRIGGERS = ("predicted", "oracle")


def _predictor_spec(config: cfg.Config) -> PredictorSpec | None:
    """``Settings.predictor`` of a mission with a look-ahead trigger (``mission.descent_trigger`` "predicted" or
    "oracle"), else None (validated by ``config.validate``: the interval a whole number of steps)."""
    mis = config["mission"]
    if config["simulation"]["mode"] != "mission" or mis["descent_trigger"] not in LOOK_AHEAD_TRIGGERS:
        return None
    interval = float(mis["prediction_interval_s"])
    decimation = int(round(interval / float(config["simulation"]["dt_s"])))
    return PredictorSpec(kind=mis["descent_trigger"], decimation=decimation,
                         window=int(float(mis["prediction_window_s"]) / interval + 1e-9),
                         order=int(mis["prediction_order"]),
                         steps=int(np.ceil(float(mis["prediction_horizon_s"]) / interval - 1e-9)))


def _prediction_params(mis: dict, a) -> PredictionParams:
    return PredictionParams(interval=a(mis["prediction_interval_s"]), horizon=a(mis["prediction_horizon_s"]),
                            descent_speed=a(mis["prediction_descent_speed_mps"]), hold=a(mis["prediction_hold_s"]))
def contact_params(config: cfg.Config, spec: VehicleSpec, a) -> ContactParams:
    """``Params.contact`` of ``touchdown.model = "contact"`` (docs/model/contact.md): the gear (the preset's feet
    or ``touchdown.feet_*_m``), the thrust policy's ramp and idle thrust, the securing force, the hold and the
    secured test, the static tip-over angle and the pad radius."""
    t = config["touchdown"]
    feet = np.asarray(cfg.gear_feet(config), np.float64)
    gear = GearParams(a(feet), a(t["stiffness_N_per_m"]), a(t["damping_N_s_per_m"]), a(t["friction"]),
                      a(t["friction_velocity_mps"]), a(t["deck_radius_m"]))
    v = spec.vehicle
    idle = 0.0 if spec.ideal else float(np.sum(np.asarray(v.thrust_coefficient) * np.asarray(v.speed_min) ** 2))
    ramp = t["thrust_ramp_s"] if t["thrust_policy"] == "ramp" else 0.0
    return ContactParams(gear, a(ramp), a(idle), a(t["securing_force_N"]), a(t["securing_delay_s"]), a(t["hold_s"]),
                         a(t["secure_speed_mps"]), a(t["secure_time_s"]), a(static_tip_angle(feet)),
                         a(config["landing_criteria"]["pad_radius_m"]))

def airframe_params(spec: VehicleSpec, a) -> Airframe:
    """``Params.airframe`` of a rotor vehicle: its mixer and motors (float64 on the host, then cast by ``a``)."""
    v = spec.vehicle  # checked by vehicle_spec (rank 4, a thrust column raising every rotor): make_mixer's, in NumPy
    allocation = allocation_numpy(v)
    k_f = np.asarray(v.thrust_coefficient, dtype=np.float64)
    mixer = Mixer(allocation, np.linalg.pinv(allocation), k_f * np.asarray(v.speed_min) ** 2,
                  k_f * np.asarray(v.speed_max) ** 2, k_f)
    motors = MotorParams(np.asarray(v.speed_min), np.asarray(v.speed_max), np.asarray(v.time_constant_up),
                         np.asarray(v.time_constant_down), np.asarray(v.thrust_coefficient))
    return Airframe(Mixer(*(a(x) for x in mixer)), MotorParams(*(a(x) for x in motors)))


PAPER_CONTROLLERS = ("rpc", "rac")  # their gains are ``Params.rpc`` and ``Params.rac``

def _controller_gains_of(config: cfg.Config, a) -> dict:
    """``Params.controllers``: the gains of the selected non-paper controllers from their tables."""
    out = {}
    for name in (config["controller"]["approach"], config["controller"]["descent"]):
        if name not in PAPER_CONTROLLERS and name not in out:
            table = config["controller"].get(name)
            if not isinstance(table, dict):
                raise cfg.ConfigError(f"controller '{name}' has no gain table [controller.{name}]")
            out[name] = registry.gains_from_table(registry.get(name), table, a)
    return out

def controller_gains(params: Params, name: str) -> Any:
    """The gains of controller ``name`` in ``params`` (``params.rpc``/``params.rac`` for the paper's)."""
    if name == "rpc":
        return params.rpc
    if name == "rac":
        return params.rac
    return params.controllers[name]

def rao_table(config: cfg.Config):
    """The RAO table of a config: ``vessel.rao_file`` or the default vessel's."""
    path = config["vessel"]["rao_file"]
    return load_rao(path) if path else default_rao()

def sea_description(config: cfg.Config) -> dict[str, Any]:
    """The sea model actually used (``summary.json``): model, sea state, Hs, Tp, gamma, heading, ..."""
    ves = config["vessel"]
    out: dict[str, Any] = {"sea_model": ves["sea_model"], "sea_state": ves["sea_state"],
                           "deck_offset_m": list(ves["deck_offset_m"])}
    if ves["sea_model"] == "spectrum":
        hs, tp = seas.sea_state_parameters(ves["sea_state"], ves["significant_wave_height_m"], ves["peak_period_s"])
        out.update(significant_wave_height_m=hs, peak_period_s=tp, jonswap_gamma=ves["jonswap_gamma"],
                   wave_heading_deg=ves["wave_heading_deg"], spreading_s=ves["spreading_s"],
                   wave_components=ves["wave_components"], forward_speed_mps=ves["forward_speed_mps"],
                   rao=rao_table(config).name, rao_file=ves["rao_file"],
                   table_source="Lee, Bales & Voelker (1981), DTNSRDC/SPD-0919-01 (STANAG 4194), "
                                "open-ocean North Atlantic" if ves["significant_wave_height_m"] <= 0
                   or ves["peak_period_s"] <= 0 else "explicit")
    return out

def sea_parameters(config: cfg.Config, dtype) -> seas.SeaParams:
    """``SeaParams`` of a config's spectral sea (sea-state table unless Hs / Tp are given)."""
    ves = config["vessel"]
    hs, tp = seas.sea_state_parameters(ves["sea_state"], ves["significant_wave_height_m"], ves["peak_period_s"])
    return seas.sea_params(hs, tp, ves["jonswap_gamma"], ves["wave_heading_deg"], ves["spreading_s"],
                           int(ves["wave_components"]), ves["forward_speed_mps"], rao_table(config), dtype)

def _rpc_keys() -> tuple[str, ...]:
    return ("position_setpoint_m", "yaw_setpoint_rad", "max_tilt_rad") + RPCGains._fields[3:]


def wod_speed_mps(config: cfg.Config) -> float:
    """The wind-over-deck speed of a config, m/s (``wind.speed_mps`` if set, else ``wind.speed_kt``)."""
    return wod.config_wod_speed_mps(config)


def air_params(config: cfg.Config, spec: VehicleSpec, a) -> wod.AirParams:
    """``Params.air`` of ``wind.model = "airspeed"`` (docs/model/wind-over-deck.md), host float64 then cast by ``a``:
    the WOD vector (WOD-1), the Dryden sigmas and time constants at the turbulence height (D-1), the drag
    coefficients of the vehicle, the vessel's mean drift and, under ``airwake.model = "table"``, the table sliced at
    the WOD angle."""
    w, ves, aw = config["wind"], config["vessel"], config["airwake"]
    res = wod.resolve_dryden(config)
    vec, speed, direction, u_ship = res.wod, res.speed, res.direction, res.ship_speed
    z_r, alpha = float(w["reference_height_m"]), float(w["profile_exponent"])
    sigma, length, v_c = res.sigma, res.length, res.convection
    if spec.ideal:  # the paper's vehicle: its friction K_t is the only linear drag (read on the air-relative velocity)
        rotor = np.zeros(3)
    else:  # gazebo_motor_model.cpp: -|w| lambda v_perp per rotor, at the hover speed sqrt(m g / (n k_f))
        k_f = np.asarray(spec.vehicle.thrust_coefficient, float)
        mass = float(np.asarray(spec.vehicle.mass))
        hover = np.sqrt(mass * float(config["quadrotor"]["gravity_m_per_s2"]) / (k_f.size * k_f))
        lam = float(w["rotor_drag_coefficient"]) * float(np.sum(hover))
        rotor = np.array([lam, lam, 0.0])
    body = 0.5 * float(w["air_density_kg_m3"]) * np.asarray(w["body_drag_area_m2"], float)
    drift = np.array([ves["thrust"][0] / ves["damping"][0] if ves["damping"][0] > 0 else 0.0,
                      ves["thrust"][1] / ves["damping"][1] if ves["damping"][1] > 0 else 0.0, 0.0])
    wake = None
    if aw["model"] == "table":
        table = wod.load_table(aw["table"])
        mean, intensity = wod.slice_angle(table, direction)
        wake = wod.AirwakeTable(a(table["x_m"]), a(table["y_m"]), a(table["z_m"]), a(mean), a(intensity))
    return wod.AirParams(
        wod=a(vec), ship_speed=a(u_ship), reference_height=a(z_r), exponent=a(alpha),
        deck_height=a(float(w["deck_height_m"])), sigma=a(sigma), time_constant=a(length / v_c),
        axes=a(wod.wod_axes(vec)), rotor_drag=a(rotor), body_drag=a(body), drift=a(drift), wake_speed=a(speed),
        # without an airwake its filters still run (unread) with T = 1 s, and the spot's position is unused
        wake_time_constant=a(float(aw["length_scale_m"]) / v_c if wake is not None else 1.0),
        spot_aft=a(float(aw["spot_aft_of_hangar_m"]) if wake is not None else 0.0),
        wake=wake)
