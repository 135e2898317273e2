"""The attitude estimator in the closed loop (issue 24, ``sensing.attitude``, docs/model/sensing.md "Attitude"):
the default reads the true attitude and carries nothing new; "estimated" flies the Iris on RTK with the estimate
within its stated accuracy of the truth."""

from __future__ import annotations

from types import SimpleNamespace

import jax
import jax.numpy as jnp
import numpy as np

from landing_jax import config as cfg
from landing_jax.closed_loop import build

IRIS_RTK = ['vehicle.preset="iris"', "simulation.dt_s=0.0025", 'sensing.preset="rtk"', 'controller.approach="pid"',
            'controller.descent="pid"', 'simulation.mode="rpc"', "controller.pid.mass_kg=1.5",
            "controller.pid.inertia_kg_m2=[0.029125, 0.029125, 0.055225]"]


def test_the_default_attitude_is_true_and_adds_no_state():
    """``sensing.attitude`` defaults to "true": no ``Params.attitude``, ``Settings.attitude`` "true" (the loop's
    ``EstimatorState.attitude`` stays None: ``estimation.initial`` adds it only under "estimated")."""
    params, settings = build(cfg.load_config(overrides=IRIS_RTK))
    assert settings.attitude == "true" and params.attitude is None
    params, settings = build(cfg.load_config(overrides=[*IRIS_RTK, 'sensing.attitude="estimated"']))
    assert settings.attitude == "estimated" and params.attitude.heading_noise == np.float32(np.radians(1.0))


def test_the_loop_flies_on_the_estimated_attitude():
    """8 seeds of the Iris on RTK holding its set point for 1 s (400 Hz, float32 as the sweeps run) on the estimated
    attitude: every sample still flying; after the first 0.1 s the roll and pitch errors' RMS is below 0.03 rad
    (the accelerometer's turn-on bias, 0.196 m/s^2, alone tilts the gravity fix by up to 0.02 rad) and the yaw's
    below 0.01 rad (a 1 deg heading fix at 5 Hz); the estimate's standard deviations are positive and finite."""
    from landing_jax.closed_loop import rollout

    params, settings = build(cfg.load_config(overrides=[*IRIS_RTK, 'sensing.attitude="estimated"',
                                                        "simulation.duration_s=1.0"]))
    M = 8
    out, (y, _) = jax.jit(jax.vmap(lambda i: rollout(params, settings, jnp.asarray(0), i, record=True)))(jnp.arange(M))
    assert np.all(np.asarray(out.status) == 0)
    est = np.asarray(y.estimator.attitude.out, np.float64)  # row k + 1: the estimate made at instant k
    truth = np.asarray(y.quad.euler, np.float64)  # row k: the state at instant k
    err = est[:, 41:, :3] - truth[:, 40:-1]
    rms = np.sqrt((err**2).mean(axis=(0, 1)))
    assert np.all(rms[:2] < 0.03) and rms[2] < 0.01, rms
    assert np.all(np.isfinite(est[:, 1:, 3:])) and np.all(est[:, 1:, 3:] > 0)


def test_simulate_records_the_attitude_estimate_and_the_figure_reads_it(tmp_path):
    """``simulate.estimate_records`` writes ``estimate_roll/pitch/yaw_rad``, their ``*_std_rad`` and the gyro bias
    estimate from ``EstimatorState.attitude`` (columns of its ``out`` and ``x``); ``plotting.estimation``'s
    ``attitude_error`` is the estimate minus the interpolated truth, the yaw wrapped (no compile: arrays only)."""
    from landing_jax.closed_loop.estimation import AttitudeState, EstimatorState
    from landing_jax.plotting.estimation import attitude_error, plot_estimation
    from landing_jax.simulate import estimate_records

    n = 5
    out = np.tile(np.array([0.1, -0.2, 3.1, 0.01, 0.02, 0.03]), (n, 1))
    x = np.tile(np.concatenate([[1.0, 0, 0, 0], [0.004, 0.005, 0.006], np.zeros(6)]), (n, 1))
    est = EstimatorState(*(np.zeros((n, 18)),) * 5, np.zeros((n, 2, 6)), np.zeros((n, 18)), np.zeros((n, 25)),
                         AttitudeState(x, np.zeros((n, 6, 6)), out))
    rec = estimate_records(est, SimpleNamespace(dt=0.0025, control_period_steps=1, record_every=1), n)
    assert rec["estimate_yaw_rad"].tolist() == [3.1] * n and rec["estimate_pitch_std_rad"].tolist() == [0.02] * n
    np.testing.assert_array_equal(rec["estimate_gyro_bias_radps"], x[:, 4:7])
    traj = {**rec, "t": np.arange(n) * 0.0025, "quad_euler_rad": np.tile([0.0, 0.0, -3.1], (n, 1)),
            "relative_position_m": np.zeros((n, 3)), "relative_velocity_mps": np.zeros((n, 3))}
    err, std = attitude_error(traj)
    np.testing.assert_allclose(err, np.tile([0.1, -0.2, 6.2 - 2 * np.pi], (n, 1)), atol=1e-12)
    np.testing.assert_array_equal(std[:, 2], 0.03)
    assert plot_estimation(traj, tmp_path).exists()


def test_the_estimate_is_consistent_under_a_manoeuvre():
    """benchmarks/attitude_consistency.py's manoeuvre (the Iris on RTK from 1 m off its set point, 3 s, float32,
    tilting to ~0.5 rad) over 32 seeds on the 9-state AHRS with the compensation's noise (A9)-(A11): the attitude
    NEES averaged over the seeds lies inside ``chi2(3 M) / M``'s 95 % band at >= 85 % of the instants after 0.1 s
    (89 % measured; the 6-state cascade of before: 0 %, its median NEES 38 against 3), roll and pitch lie inside
    3 sigma at >= 97 % of the (seed, instant) pairs (57 % and 65 % before), the gyro and accelerometer bias errors
    inside 3 sigma at >= 97 %."""
    from benchmarks.attitude_consistency import run

    ((_, res, _, status),) = run("nine", 32, 3.0, 1.0, "float32")
    assert np.all(status == 0)
    assert res["nees_inside"] >= 0.85 and np.all(res["inside3"][:2] >= 0.97), (res["nees_inside"], res["inside3"])
    assert res["bg_inside3"] >= 0.97 and res["ba_inside3"] >= 0.97, (res["bg_inside3"], res["ba_inside3"])
