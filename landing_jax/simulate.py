"""Single-trajectory runs: the ``simulate`` command's engine, outputs and summary."""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from landing_jax import config as cfg
from landing_jax import validity
from landing_jax.analysis import criteria
from landing_jax.closed_loop import (
    RUNNING,
    STATUS_NAMES,
    Outcome,
    Params,
    Settings,
    build,
    compiler_options,
    rollout,
    sample_components,
    sea_description,
)
from landing_jax.physics import seas
from landing_jax.physics.rotations import as_arrays, rotation
from landing_jax.prediction import CHANNELS
from landing_jax.provenance import atomic_write, atomic_write_json, run_metadata


@functools.lru_cache(maxsize=8)
def _compiled_rollout(settings: Settings):
    return jax.jit(lambda params, seed, index: rollout(params, settings, seed, index, record=True),
                   compiler_options=compiler_options(None, settings.dtype))


def run_trajectory(params: Params, settings: Settings, seed: int, index: int = 0) -> tuple[Outcome, Any]:
    """Run one recorded trajectory (compiled once per ``settings``)."""
    outcome, history = _compiled_rollout(settings)(params, seed, index)
    return jax.device_get(outcome), jax.device_get(history)


def sea_records(params: Params, settings: Settings, seed: int, index: int, t: np.ndarray, vessel: Any
                ) -> dict[str, np.ndarray]:
    """``deck_position_m`` (N, 3) inertial, m, and ``wave_elevation_m`` (N,) at the reference point, m
    (NaN under Table 2, which has no wave field), at the recorded times ``t``."""
    position, euler = np.asarray(vessel.position, np.float64), np.asarray(vessel.euler, np.float64)
    deck = position.copy()
    if settings.deck is not None:
        rot = np.asarray(as_arrays(jax.vmap(rotation)(jnp.asarray(euler))))  # (N, 3, 3)
        deck = position + rot @ np.asarray(settings.deck)
    out = {"deck_position_m": deck, "wave_elevation_m": np.full(len(t), np.nan)}
    if settings.sea_model == "spectrum":
        comp = jax.device_get(_components_fn(settings)(params, seed, index))
        out["wave_elevation_m"] = seas.elevation(comp, t)
        out["wave_frequency_radps"] = np.asarray(comp.frequency)
        out["wave_encounter_frequency_radps"] = np.asarray(comp.encounter)
        out["wave_component_phase_rad"] = np.asarray(comp.phase)
        out["wave_direction_rad"] = np.asarray(comp.direction)
    return out


@functools.lru_cache(maxsize=8)
def _components_fn(settings: Settings):
    return jax.jit(lambda params, seed, index: sample_components(params, settings, seed, index))


def trajectory_arrays(outcome: Outcome, history: Any, params: Params, settings: Settings, seed: int = 0,
                      index: int = 0) -> dict[str, np.ndarray]:
    """Flatten a recorded history into named NumPy arrays (the ``trajectory.npz`` schema).

    ``seed``, ``index``: the sample's, for the spectral sea's records (``sea_records``)."""
    y, d = history
    n = np.asarray(d.thrust).shape[0]
    t = np.arange(n) * settings.dt * settings.record_every
    phase = np.zeros(n, dtype=np.int32)
    if settings.mode == "rac":
        phase[:] = 1
    elif settings.mode == "mission" and np.isfinite(outcome.descent_time):
        phase[t >= float(outcome.descent_time) - 1e-9] = 1
    arrays = {
        "t": t,
        "quad_position_m": y.quad.position, "quad_euler_rad": y.quad.euler,
        "quad_velocity_body_mps": y.quad.velocity, "quad_omega_body_radps": y.quad.omega,
        "vessel_position_m": y.vessel.position, "vessel_euler_rad": y.vessel.euler,
        "vessel_velocity_body_mps": y.vessel.velocity, "vessel_omega_body_radps": y.vessel.omega,
        "relative_position_m": d.rel_position, "relative_velocity_mps": d.rel_velocity,
        "relative_euler_rad": d.rel_euler, "desired_euler_rad": d.desired_euler,
        "thrust_command_N": d.thrust_cmd, "thrust_N": d.thrust,
        "torque_command_Nm": d.torque_cmd, "torque_Nm": d.torque,
        "wind_force_N": d.wind_force, "wind_torque_Nm": d.wind_torque,
        "mass_estimate_kg": d.mass_est, "drag_estimate_N_s_per_m": d.drag_est,
        "rot_drag_estimate_N_m_s_per_rad": d.rot_drag_est, "inertia_estimate_kg_m2": d.inertia_est,
        "force_bound_estimate": d.force_bound, "torque_bound_estimate": d.torque_bound,
        "phase": phase,
        "thrust_min_N": params.bounds.thrust_min, "thrust_max_N": params.bounds.thrust_max,
        "torque_max_Nm": params.bounds.torque_max,
        "touchdown_time_s": outcome.touchdown.time,
        "wave_phase_rad": outcome.wave_phase,
    }
    if settings.mode != "rac":
        arrays["relative_position_setpoint_m"] = params.rpc.position_setpoint
    if settings.contact:  # touchdown contact: each foot's normal force (N), the first contact (s)
        arrays["foot_force_N"] = d.foot_force
        arrays["first_contact_time_s"] = np.where(np.isfinite(outcome.contact.first_time),
                                                  outcome.contact.first_time, np.nan)
    if y.estimator is not None:
        arrays.update(estimate_records(y.estimator, settings, n))
    arrays.update(sea_records(params, settings, seed, index, t, y.vessel))
    arrays = {k: np.asarray(v) for k, v in arrays.items()}
    if int(outcome.status) != RUNNING:  # the state is frozen after touchdown or divergence: cut it there
        end = int(min(n, np.searchsorted(t, float(outcome.end_time) - 1e-9) + 1))
        arrays = {k: (v[:end] if v.ndim and v.shape[0] == n and k not in _NOT_TIMED else v) for k, v in arrays.items()}
    return arrays


def estimate_records(est: Any, settings: Settings, n: int) -> dict[str, np.ndarray]:
    """The ``[sensing]`` filter's records (``estimate_*``): row i holds the estimate in effect at the start of
    recorded step i, made at the control instant before it (``estimate_time_s``; row 0: the prior at t = 0);
    the relative position m and velocity m/s (inertial frame, of the drone against the deck point), the
    accelerometer bias m/s^2 (body frame), each with its standard deviation (``*_std_*``); the sensors' true
    biases (``accel_bias_m_per_s2``, ``gyro_bias_radps``) and the MRU reading the drone has at the start of the
    step (``mru_*``: ``prediction.CHANNELS``, after the link's delay). Under ``sensing.attitude = "estimated"`` also
    the attitude estimator's ZYX Euler angles ``estimate_roll_rad``, ``estimate_pitch_rad``, ``estimate_yaw_rad``
    (rad) with their ``*_std_rad`` and its gyro bias estimate ``estimate_gyro_bias_radps`` (body, rad/s)."""
    out = np.asarray(est.output)
    aux = np.asarray(est.aux)
    mru = np.asarray(est.mru)[:, 0]
    steps = np.arange(n) * settings.record_every
    period = settings.control_period_steps
    instant = np.where(steps > 0, ((steps - 1) // period) * period, 0)
    if est.attitude is not None:
        a, x = np.asarray(est.attitude.out), np.asarray(est.attitude.x)
        extra = {f"estimate_{name}_rad": a[:, c] for c, name in enumerate(("roll", "pitch", "yaw"))}
        extra.update({f"estimate_{name}_std_rad": a[:, 3 + c] for c, name in enumerate(("roll", "pitch", "yaw"))})
        extra["estimate_gyro_bias_radps"] = x[:, 4:7]
    else:
        extra = {}
    return {
        **extra,
        "estimate_time_s": instant * settings.dt,
        "estimate_relative_position_m": out[:, 0:3], "estimate_relative_velocity_mps": out[:, 3:6],
        "estimate_accel_bias_m_per_s2": out[:, 6:9],
        "estimate_relative_position_std_m": out[:, 9:12], "estimate_relative_velocity_std_mps": out[:, 12:15],
        "estimate_accel_bias_std_m_per_s2": out[:, 15:18],
        "accel_bias_m_per_s2": aux[:, 6:9], "gyro_bias_radps": aux[:, 9:12],
        **{f"mru_{name}": mru[:, c] for c, name in enumerate(CHANNELS)},
    }


_NOT_TIMED = ("wave_phase_rad", "first_contact_time_s", "relative_position_setpoint_m", "wave_frequency_radps",
              "wave_encounter_frequency_radps", "wave_component_phase_rad", "wave_direction_rad")


def summarise(outcome: Outcome, arrays: dict[str, np.ndarray], config: cfg.Config) -> dict[str, Any]:
    """The ``summary.json`` content of one trajectory."""
    status = STATUS_NAMES[int(outcome.status)]
    rel = arrays["relative_position_m"]
    final = (np.asarray(outcome.final.quad.position) - arrays["deck_position_m"][-1]).tolist() \
        if any(config["vessel"]["deck_offset_m"]) else \
        (np.asarray(outcome.final.quad.position) - np.asarray(outcome.final.vessel.position)).tolist()
    summary: dict[str, Any] = {
        "status": status,
        "mode": config["simulation"]["mode"],
        "final_relative_position": final,
        "max_abs_relative_position_last_second": np.abs(rel[arrays["t"] >= arrays["t"][-1] - 1.0]).max(0).tolist(),
        "thrust_saturated_fraction": float(np.mean(np.abs(arrays["thrust_command_N"] - arrays["thrust_N"]) > 1e-9)),
        "torque_saturated_fraction": float(np.mean(np.any(
            np.abs(arrays["torque_command_Nm"] - arrays["torque_Nm"]) > 1e-9, axis=-1))),
        "wave_phase_rad": arrays["wave_phase_rad"].tolist(),
    }
    if status == "landed":
        td = outcome.touchdown
        summary["touchdown"] = {
            "time_s": float(td.time),
            "x_m": float(td.rel_position[0]),
            "y_m": float(td.rel_position[1]),
            "radius_m": float(np.hypot(td.rel_position[0], td.rel_position[1])),
            "speed_mps": float(-td.rel_velocity[2]),
            "relative_attitude_rad": np.asarray(td.rel_euler).tolist(),
        }
    summary.update(verdict(outcome, status, config))
    if status == "diverged" and "estimate_relative_position_m" in arrays and not np.all(np.isfinite(
            arrays["estimate_relative_position_m"][-1])):
        summary["diverged_reason"] = "estimator: covariance not positive definite or estimate not finite"
    if np.isfinite(outcome.descent_time):
        summary["descent_start"] = {"time_s": float(outcome.descent_time),
                                    "relative_position_m": np.asarray(outcome.descent_rel_position).tolist(),
                                    "by_timeout": bool(outcome.descent_by_timeout)}
    summary.update(run_metadata(config))
    return summary


def verdict(outcome: Outcome, status: str, config: cfg.Config) -> dict[str, Any]:
    """``{"safe": bool, "fail_reason": str}`` of one trajectory: the safe-landing criteria of
    ``[landing_criteria]`` at its touchdown (``analysis.criteria.judge``, as a sweep's ``safe`` column)."""
    td = outcome.touchdown
    landed = status == "landed"
    nan3 = np.full((1, 3), np.nan)
    vessel_euler = np.asarray(td.vessel_euler, float)[None] if landed else nan3
    rel_euler = np.asarray(td.rel_euler, float)[None] if landed else nan3
    pos = np.asarray(td.rel_position, float)
    radius = np.array([np.hypot(pos[0], pos[1]) if landed else np.nan])
    speed = np.array([-float(td.rel_velocity[2]) if landed else np.nan])
    limits = criteria.LandingCriteria.from_config(config)
    safe, reason = criteria.judge(np.array([status], dtype=object), radius, speed,
                                  criteria.relative_tilt(rel_euler + vessel_euler, vessel_euler),
                                  criteria.deck_inclination(vessel_euler), limits)
    if outcome.contact is not None:  # touchdown contact: the on-deck outcomes first (criteria.judge_contact)
        from landing_jax.montecarlo.engine import contact_columns

        landed_mask = np.array([landed])
        one = jax.tree_util.tree_map(lambda x: np.asarray(x)[None], outcome)
        columns = {"status": np.array([status], dtype=object), **contact_columns(one, landed_mask)}
        safe, reason = criteria.judge_contact(columns, limits, safe, reason)
        out = {"safe": bool(safe[0]), "fail_reason": str(reason[0])}
        out["contact"] = {k: (bool(v[0]) if v.dtype == bool else float(v[0])) for k, v in columns.items()
                          if k != "status"}
        return out
    return {"safe": bool(safe[0]), "fail_reason": str(reason[0])}


def simulate(config: cfg.Config, out_dir: str | Path, plots: bool = True, figure_format: str = "png",
             figure_dpi: float = 120) -> dict[str, Any]:
    """Run one trajectory of ``config`` and write ``trajectory.npz``, ``summary.json`` and figures (file
    format ``figure_format``: png, svg or pdf; png resolution ``figure_dpi``)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    params, settings = build(config)
    outcome, history = run_trajectory(params, settings, config["simulation"]["seed"])
    arrays = trajectory_arrays(outcome, history, params, settings, config["simulation"]["seed"])
    atomic_write(out / "trajectory.npz", lambda handle: np.savez_compressed(handle, **arrays))
    summary = summarise(outcome, arrays, config)
    summary["config"] = config
    summary["sea"] = sea_description(config)
    # the Theorem 1-2 conditions and the RK4 step (validity): non-empty only under --allow-unstable
    summary["stability_violations"] = cfg.stability_violations(config) + validity.stability_problems(config)
    if plots:
        from landing_jax.plotting.labels import sigma_text
        from landing_jax.plotting.trajectory import plot_trajectory

        wind_text = sigma_text(config['wind']['sigma'], config['options'])
        if config["wind"]["model"] == "airspeed":  # wind over deck: its speed and angle (docs/model/wind-over-deck.md)
            from landing_jax.closed_loop.parameters import wod_speed_mps

            wind_text = (f"wind over deck {wod_speed_mps(config) / (1852 / 3600):.3g} kt from "
                         f"{config['wind']['relative_direction_deg']:g}°")
        title = f"{config['simulation']['mode'].upper()}, sea state {config['vessel']['sea_state']}, " \
                f"{wind_text}, seed {config['simulation']['seed']}"
        summary["figures"] = [p.name for p in plot_trajectory(arrays, out, title, figure_format, figure_dpi)]
        if settings.contact:
            from landing_jax.plotting.contact import plot_touchdown

            summary["figures"].append(plot_touchdown(arrays, out, title, figure_format, figure_dpi).name)
        if "estimate_relative_position_m" in arrays:
            from landing_jax.plotting.estimation import plot_estimation

            summary["figures"].append(plot_estimation(arrays, out, f"{title}, sensing {config['sensing']['preset']}",
                                                      figure_format, figure_dpi).name)
        if settings.sea_model == "spectrum":
            from landing_jax.plotting.seas import plot_sea_state

            comp = jax.device_get(_components_fn(settings)(params, config["simulation"]["seed"], 0))
            summary["figures"].append(plot_sea_state(config, comp, out, fmt=figure_format, dpi=figure_dpi).name)
    atomic_write_json(out / "summary.json", summary)
    return summary
