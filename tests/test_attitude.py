"""The attitude estimator (issue 24, ``sensors/attitude.py``, docs/model/sensing.md "Attitude") against closed forms:
the propagation of a constant rate equals its exact integral, the noise-free estimate equals the truth, the
attitude error's NEES over seeds lies in its chi-square band, the gyro bias estimate converges to the turn-on
bias, gradients are finite. Float64 (tests/conftest.py enables x64), synthetic truth (a rigid rotation at a
constant body rate, the accelerometer reading gravity), one compiled scan shared by the tests."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import stats
from scipy.spatial.transform import Rotation

from landing_jax.sensors import attitude as att

T = 0.0025  # s: the Iris's 400 Hz control period
G = 9.80665
HEADING_EVERY = 80  # instants: a 5 Hz heading fix at 400 Hz
# the sensing presets' IMU (sensors/spec.py IMU, Gauss-Markov step over T with tau = 1000 s), heading 1 deg
GYRO_ND, ACCEL_ND = 0.0008726646, 0.00637
GYRO_RW, GYRO_TAU = 2.0 * 4.0 / 3600.0 / 180.0 * np.pi, 1000.0
GYRO_STEP = float(np.sqrt(GYRO_RW**2 * GYRO_TAU / 2.0 * (1.0 - np.exp(-2.0 * T / GYRO_TAU))))
NOISE = att.AttitudeNoise(*(jnp.asarray(v, jnp.float64) for v in (
    GYRO_ND, GYRO_STEP, np.exp(-T / GYRO_TAU), ACCEL_ND, 0.0, np.radians(1.0), G)))


def _truth_rotation(eta0: np.ndarray, omega: np.ndarray, t: float) -> np.ndarray:
    """R(t) = R(eta0) expm([omega]x t) (scipy): a constant body rate ``omega`` rad/s from ``eta0`` (ZYX)."""
    r0 = Rotation.from_euler("ZYX", eta0[::-1])
    return (r0 * Rotation.from_rotvec(omega * t)).as_matrix()


@functools.partial(jax.jit, static_argnames=("n",))
def _run(key, eta0, omega, b0, dtheta0, sigma0, noise, n, live=1.0):
    """The estimator over ``n`` instants on a rigid rotation at the constant body rate ``omega`` from ``eta0``
    (exact truth by quaternions), the gyro's turn-on bias ``b0`` (a Gauss-Markov walk from it), the filter started
    at the truth rotated by ``dtheta0`` with ``P0 = diag(sigma0^2)`` (6,) and zero bias. Returns per instant the
    error state ``[dtheta, db]`` (truth against estimate, (n, 6)), ``P`` (n, 6, 6), the estimate's Euler angles
    and the truth's ((n, 3) each). ``live`` 0.0: the truth's sensors and bias walk without noise (the filter's
    noise model unchanged)."""
    q_true0 = att.euler_to_quat(eta0)
    q0 = att.quat_mul(q_true0, att.quat_exp(dtheta0))
    P0 = jnp.diag(sigma0**2)

    def body(carry, k):
        q, b, P, q_true, b_true, omega_prev = carry
        kk = jax.random.fold_in(key, k)
        n = live * jax.random.normal(kk, (10,), jnp.float64)
        q_true = att.quat_mul(q_true, att.quat_exp(omega * T))
        b_next = noise.gyro_phi * b_true + noise.gyro_bias_step * n[0:3]
        R_true = att.quat_to_rotation(q_true)
        f = G * R_true[2, :] + noise.accel_noise / jnp.sqrt(T) * n[3:6]
        psi = att.rotation_to_euler(R_true)[2] + noise.heading_noise * n[6]
        q, b, P = att.step(q, b, P, omega_prev, f, psi, T, noise, jnp.asarray(True), k % HEADING_EVERY == 0)
        omega_meas = omega + b_next + noise.gyro_noise / jnp.sqrt(T) * n[7:10]
        R_err = att.quat_to_rotation(q).T @ R_true
        e = jnp.concatenate([_log(R_err), b_next - b])  # the bias of the next reading against the estimate's
        out = (e, P, att.euler_estimate(q, P, 0.0)[:3], att.rotation_to_euler(R_true))
        return (q, b, P, q_true, b_next, omega_meas), out

    n0 = jax.random.normal(jax.random.fold_in(key, 10**6), (3,))
    omega_meas0 = omega + b0 + live * noise.gyro_noise / jnp.sqrt(T) * n0
    carry = (q0, jnp.zeros(3), P0, q_true0, b0, omega_meas0)
    return jax.lax.scan(body, carry, jnp.arange(1, n + 1))[1]


def _log(R):
    """(3,) rotation vector of a small rotation ``R`` (3, 3) (vee of its antisymmetric part, exact to O(|theta|^3))."""
    return 0.5 * jnp.stack([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])


def test_propagation_equals_the_exact_integral_of_a_constant_rate():
    """(A1) over 400 periods of a constant 0.7 rad/s rate (bias 0.01 rad/s estimated exactly) equals
    ``R0 expm([omega]x t)`` (scipy's rotation) to 1e-12; (A2)'s covariance equals the closed form
    ``P_bb = phi^2k P0 + ...`` in the bias block."""
    eta0, omega, b = np.array([0.1, -0.2, 0.5]), np.array([0.3, -0.5, 0.4]), np.array([0.01, -0.02, 0.005])
    q = att.euler_to_quat(jnp.asarray(eta0))
    P = jnp.zeros((6, 6))
    step = jax.jit(lambda q, P: att.propagate(q, jnp.asarray(b), P, jnp.asarray(omega + b), T, NOISE))
    for _ in range(400):
        q, _, P = step(q, P)
    np.testing.assert_allclose(np.asarray(att.quat_to_rotation(q)), _truth_rotation(eta0, omega, 400 * T), atol=1e-12)
    phi2 = float(NOISE.gyro_phi) ** 2
    want = GYRO_STEP**2 * (1 - phi2**400) / (1 - phi2)
    np.testing.assert_allclose(np.diag(np.asarray(P))[3:], want, rtol=1e-12)
    np.testing.assert_allclose(np.asarray(att.euler_to_quat(jnp.asarray(eta0))),
                               Rotation.from_euler("ZYX", eta0[::-1]).as_quat(scalar_first=True), atol=1e-15)


def test_noise_free_estimate_equals_the_truth(hover_runs):
    """With no noise and no bias, started at the truth, the estimate equals the truth to 1e-9 rad (error state and
    Euler angles) over 2 s of a 0.5 rad/s rotation with the accelerometer and heading fixes fused."""
    e, est, truth = hover_runs[3]
    assert np.max(np.abs(e)) < 1e-9
    np.testing.assert_allclose(np.asarray(att.wrap(jnp.asarray(est - truth))), 0.0, atol=1e-9)


N_INSTANTS = 800  # 2 s at 400 Hz


@pytest.fixture(scope="module")
def hover_runs():
    """One compiled batch: 64 seeds of 2 s of a slow rotation (0.05 rad/s) at hover with the presets' gyro and
    accelerometer noise, each seed's turn-on bias drawn from the prior (0.5 deg/s) and the filter's initial error
    from its prior (tilt 0.01 rad, heading 1 deg); then one noise-free sample (no sensor noise, no bias, started at
    the truth) of a 0.5 rad/s rotation at yaw 3 rad (across the +-pi wrap)."""
    M = 64
    sigma0 = jnp.asarray([0.01, 0.01, np.radians(1.0)] + [np.radians(0.5)] * 3)
    keys = jax.random.split(jax.random.PRNGKey(24), M + 1)
    draws = jax.vmap(lambda k: jax.random.normal(jax.random.fold_in(k, 7), (6,)))(keys) * sigma0
    draws = draws.at[M].set(0.0)
    eta0 = jnp.tile(jnp.asarray([0.02, 0.01, 0.3]), (M + 1, 1)).at[M].set(jnp.asarray([0.05, -0.1, 3.0]))
    omega = jnp.tile(jnp.asarray([0.03, -0.02, 0.05]), (M + 1, 1)).at[M].set(jnp.asarray([0.2, 0.1, 0.4]))
    live = jnp.ones(M + 1).at[M].set(0.0)
    run = jax.vmap(lambda k, e0, w, d, lv: _run(k, e0, w, d[3:], d[:3], sigma0, NOISE, N_INSTANTS, lv))
    e, P, est, truth = run(keys, eta0, omega, draws, live)
    e, P, est, truth = (np.asarray(a) for a in (e, P, est, truth))
    return e[:M], P[:M], np.asarray(draws[:M]), (e[M], est[M], truth[M])


def test_attitude_nees_over_seeds_stays_in_its_chi_square_band(hover_runs):
    """The attitude error's NEES ``dtheta^T P_theta^-1 dtheta``, averaged over the 64 seeds, lies inside its
    chi-square 95 % band ``chi2(3 M) / M`` at >= 90 % of the instants (95 % expected of a consistent filter); so does
    the full 6-state NEES at >= 85 %."""
    e, P, _, _ = hover_runs
    M = e.shape[0]
    for dims, need in ((slice(0, 3), 0.9), (slice(0, 6), 0.85)):
        k = dims.stop - dims.start
        lo, hi = stats.chi2.ppf([0.025, 0.975], k * M) / M
        ee, PP = e[:, :, dims], P[:, :, dims, dims]
        nees = np.einsum("mti,mti->mt", ee, np.linalg.solve(PP, ee[..., None])[..., 0]).mean(axis=0)
        inside = (nees >= lo) & (nees <= hi)
        assert inside.mean() >= need, (k, inside.mean(), nees.min(), nees.max())


def test_gyro_bias_estimate_converges_toward_the_turn_on_bias(hover_runs):
    """After 2 s the bias error's RMS over the seeds is below 0.35 of the turn-on bias's (the prior's) RMS on the
    body x and y axes (observed through the gravity fix at 400 Hz) and below 0.85 on z (near vertical at hover:
    observed through the 5 Hz heading fix only, slower), and within 3 sigma of its own covariance for >= 95 % of
    the seed-axes."""
    e, P, draws, _ = hover_runs
    err_end, b0 = e[:, -1, 3:], draws[:, 3:]
    ratio = np.sqrt((err_end**2).mean(axis=0)) / np.sqrt((b0**2).mean(axis=0))
    assert np.all(ratio < [0.35, 0.35, 0.85]), ratio
    sig = np.sqrt(np.diagonal(P[:, -1], axis1=1, axis2=2)[:, 3:])
    assert (np.abs(err_end) <= 3 * sig).mean() >= 0.95


def test_gradients_through_the_estimator_are_finite_and_match_finite_differences():
    """d(final attitude error^2)/d(heading noise sigma, accelerometer density) through 100 instants (forward mode,
    both directions in one program) is finite and equals central finite differences (float64) to 1e-5 relative."""
    eta0, omega = jnp.asarray([0.02, 0.01, 0.3]), jnp.asarray([0.03, -0.02, 0.05])

    def loss(theta):
        noise = NOISE._replace(heading_noise=theta[0], accel_noise=theta[1])
        e, _, _, _ = _run(jax.random.PRNGKey(3), eta0, omega, jnp.full((3,), 0.005), jnp.full((3,), 0.01),
                          jnp.full((6,), 0.01), noise, 100)
        return jnp.sum(e[-1, :3] ** 2)

    theta = jnp.asarray([np.radians(1.0), ACCEL_ND])
    h = 1e-6 * theta
    dirs = jnp.diag(h)
    grad = np.asarray(jax.jit(jax.vmap(lambda d: jax.jvp(loss, (theta,), (d,))[1]))(dirs)) / np.asarray(h)
    values = np.asarray(jax.jit(jax.vmap(loss))(jnp.concatenate([theta + dirs, theta - dirs])))
    fd = (values[:2] - values[2:]) / (2 * np.asarray(h))
    assert np.all(np.isfinite(grad))
    np.testing.assert_allclose(grad, fd, rtol=1e-5)


def test_gravity_fix_is_gated_and_inflated_under_acceleration():
    """(A4) inflates the gravity fix's variance by ((| |f| - g | - 3 sigma) / g)^2 beyond its 3-sigma dead zone;
    outside 0.9 g < |f| < 1.1 g the fix is not fused (estimate and covariance unchanged)."""
    white = ACCEL_ND / np.sqrt(T)
    scales = jnp.asarray([1.0, 1.05, 1.0 + white / G, 1.2])  # level, inflated, inside the dead zone, gated out

    @jax.jit
    def run():  # one program: the noise of each |f| and the update at 1.2 g (gated) and at 1 g (fused)
        q, b, P = att.euler_to_quat(jnp.asarray([0.1, 0.0, 0.0])), jnp.zeros(3), jnp.eye(6) * 1e-4
        f = scales[:, None] * jnp.asarray([0.0, 0.0, G])
        var = jax.vmap(lambda f: att.gravity_noise(f, T, NOISE))(f)
        update = jax.vmap(lambda f: att.gravity_update(q, b, P, f, T, NOISE, jnp.asarray(True)))
        q2, _, P2 = update(f[jnp.asarray([3, 0])])
        roll = att.rotation_to_euler(att.quat_to_rotation(q2[1]))[0]
        return var, q, P, q2, P2, roll

    var, q, P, q2, P2, roll = (np.asarray(x) for x in run())
    base = ACCEL_ND**2 / T / G**2
    inflated = [((0.05 * G - 3 * white) / G) ** 2, (0.2 - 3 * white / G) ** 2]
    np.testing.assert_allclose(var, [base, base + inflated[0], base, base + inflated[1]], rtol=1e-10)
    np.testing.assert_array_equal(q2[0], q)
    np.testing.assert_array_equal(P2[0], P)
    assert roll < 0.1 and np.trace(P2[1]) < 6e-4


# The manoeuvre (issue 24's consistency under manoeuvres): a scripted attitude manoeuvre with the true specific
# force, the gravity fix reading ``R^T g e3 + b_a`` (the acceleration compensated exactly, the accelerometer biased
# by its turn-on draw), roll and pitch swinging to 0.17 rad at 0.5 Hz while the yaw turns at 0.3 rad/s.
MANOEUVRE_AMPLITUDE, MANOEUVRE_HZ, MANOEUVRE_YAW_RATE = 0.17, 0.5, 0.3
ACCEL_ON, ACCEL_TAU, ACCEL_RW = 0.196, 300.0, 2.0 * 3.0e-3
ACCEL_STEP = float(np.sqrt(ACCEL_RW**2 * ACCEL_TAU / 2.0 * (1.0 - np.exp(-2.0 * T / ACCEL_TAU))))
NOISE_BIASED = NOISE._replace(accel_bias=jnp.asarray(ACCEL_ON), accel_bias_step=jnp.asarray(ACCEL_STEP),
                              accel_phi=jnp.asarray(np.exp(-T / ACCEL_TAU)))
N_MANOEUVRE = 1600  # 4 s at 400 Hz


def _manoeuvre_rate(k):
    """(3,) the body rate over period ``k`` -> ``k + 1``, rad/s: roll and pitch rates of a 0.17 rad swing at
    0.5 Hz (in quadrature) and a constant yaw rate."""
    w, t = 2 * np.pi * MANOEUVRE_HZ, jnp.asarray(k, jnp.float64) * T
    return jnp.stack([MANOEUVRE_AMPLITUDE * w * jnp.cos(w * t), MANOEUVRE_AMPLITUDE * w * jnp.sin(w * t),
                      jnp.full_like(t, MANOEUVRE_YAW_RATE)])


def _run_manoeuvre(key, b0, dtheta0, sigma0, noise, n, nine):
    """The estimator over ``n`` instants of the manoeuvre from level at yaw 0.3 rad, the truth's gyro bias from
    ``b0[:3]`` and its accelerometer bias from ``b0[3:]`` (Gauss-Markov walks), the filter started at the truth
    rotated by ``dtheta0`` with ``P0 = diag(sigma0^2)`` ((9,): the 6-state filter takes its first six) and zero
    biases. ``nine``: the 9-state filter (the accelerometer bias estimated) or the 6-state one. Returns per instant
    the error state (truth against estimate, (n, 9): the accelerometer bias's error is the truth's bias under the
    6-state filter) and ``P`` ((n, 9, 9) or (n, 6, 6))."""
    m = 9 if nine else 6
    q_true0 = att.euler_to_quat(jnp.asarray([0.0, 0.0, 0.3]))
    q0 = att.quat_mul(q_true0, att.quat_exp(dtheta0))

    def body(carry, k):
        q, b, P, q_true, bg, ba, omega_prev = carry
        n_ = jax.random.normal(jax.random.fold_in(key, k), (13,), jnp.float64)
        q_true = att.quat_mul(q_true, att.quat_exp(_manoeuvre_rate(k - 1) * T))
        bg_next = noise.gyro_phi * bg + noise.gyro_bias_step * n_[0:3]
        ba = noise.accel_phi * ba + noise.accel_bias_step * n_[10:13]
        R_true = att.quat_to_rotation(q_true)
        f = G * R_true[2, :] + ba + noise.accel_noise / jnp.sqrt(T) * n_[3:6]
        psi = att.rotation_to_euler(R_true)[2] + noise.heading_noise * n_[6]
        q, b, P = att.step(q, b, P, omega_prev, f, psi, T, noise, jnp.asarray(True), k % HEADING_EVERY == 0)
        omega_meas = _manoeuvre_rate(k) + bg_next + noise.gyro_noise / jnp.sqrt(T) * n_[7:10]
        b_a_est = b[3:] if nine else jnp.zeros(3)
        e = jnp.concatenate([_log(att.quat_to_rotation(q).T @ R_true), bg_next - b[:3], ba - b_a_est])
        return (q, b, P, q_true, bg_next, ba, omega_meas), (e, P)

    n0 = jax.random.normal(jax.random.fold_in(key, 10**6), (3,))
    omega_meas0 = _manoeuvre_rate(0) + b0[:3] + noise.gyro_noise / jnp.sqrt(T) * n0
    carry = (q0, jnp.zeros(m - 3), jnp.diag(sigma0[:m] ** 2), q_true0, b0[:3], b0[3:], omega_meas0)
    return jax.lax.scan(body, carry, jnp.arange(1, n + 1))[1]


@pytest.fixture(scope="module")
def manoeuvre_runs():
    """One compiled program: 64 seeds of the 4 s manoeuvre through the 9-state filter and the 6-state one (the
    same draws: the truth's biases, initial errors and sensor noise), each seed's turn-on biases and initial
    error drawn from the prior."""
    M = 64
    sigma0 = jnp.asarray([0.01, 0.01, np.radians(1.0)] + [np.radians(0.5)] * 3 + [ACCEL_ON] * 3)
    keys = jax.random.split(jax.random.PRNGKey(2024), M)
    draws = jax.vmap(lambda k: jax.random.normal(jax.random.fold_in(k, 7), (9,)))(keys) * sigma0

    @jax.jit
    def run(keys, draws):
        one = jax.vmap(lambda k, d, nine: _run_manoeuvre(k, d[3:], d[:3], sigma0, NOISE_BIASED, N_MANOEUVRE, nine),
                       in_axes=(0, 0, None))
        return one(keys, draws, True), one(keys, draws, False)

    (e9, P9), (e6, P6) = run(keys, draws)
    return tuple(np.asarray(a) for a in (e9, P9, e6, P6)) + (np.asarray(draws),)


def _nees_inside(e, P, dims, settle):
    """The fraction of instants (after ``settle``) whose NEES over ``dims`` averaged over the seeds lies inside
    ``chi2(k M) / M``'s 95 % band, and that mean NEES's median."""
    M, k = e.shape[0], len(dims)
    lo, hi = stats.chi2.ppf([0.025, 0.975], k * M) / M
    ee, PP = e[:, settle:, dims], P[:, settle:][:, :, dims][:, :, :, dims]
    nees = np.einsum("mti,mti->mt", ee, np.linalg.solve(PP, ee[..., None])[..., 0]).mean(axis=0)
    return ((nees >= lo) & (nees <= hi)).mean(), float(np.median(nees))


def test_manoeuvre_nees_of_the_nine_state_filter_stays_in_its_band(manoeuvre_runs):
    """Under the manoeuvre with a biased accelerometer, the 9-state filter's attitude NEES averaged over 64 seeds
    lies inside ``chi2(3 M) / M``'s 95 % band at >= 90 % of the instants after the first 0.1 s, its full 9-state
    NEES at >= 85 %; the 6-state filter of before (the bias in (A4)'s white noise) does not (below 50 %, its NEES
    median above the band's top: the tilt carries ``b_a / g``, which its covariance does not)."""
    e9, P9, e6, P6, _ = manoeuvre_runs
    settle = 40
    inside, _ = _nees_inside(e9, P9, [0, 1, 2], settle)
    assert inside >= 0.9, inside
    inside9, _ = _nees_inside(e9, P9, list(range(9)), settle)
    assert inside9 >= 0.85, inside9
    inside6, median6 = _nees_inside(e6, P6, [0, 1, 2], settle)
    hi = stats.chi2.ppf(0.975, 3 * e6.shape[0]) / e6.shape[0]
    assert inside6 < 0.5 and median6 > hi, (inside6, median6)


def test_manoeuvre_bias_estimates_converge(manoeuvre_runs):
    """After the 4 s manoeuvre the 9-state filter's accelerometer bias error's RMS over the seeds is below 0.5 of
    the turn-on bias's (0.196 m/s^2) on the body x and y axes (separated from the tilt by the yaw's turn and the
    swing) and its gyro bias error's below 0.35 of the turn-on's on every axis; both within 3 sigma of their
    covariance for >= 95 % of the seed-axes."""
    e9, P9, _, _, draws = manoeuvre_runs
    end = e9[:, -1]
    sig = np.sqrt(np.diagonal(P9[:, -1], axis1=1, axis2=2))
    ratio_g = np.sqrt((end[:, 3:6] ** 2).mean(axis=0)) / np.sqrt((draws[:, 3:6] ** 2).mean(axis=0))
    ratio_a = np.sqrt((end[:, 6:9] ** 2).mean(axis=0)) / ACCEL_ON
    assert np.all(ratio_g < 0.35) and np.all(ratio_a[:2] < 0.5), (ratio_g, ratio_a)
    assert (np.abs(end[:, 3:9]) <= 3 * sig[:, 3:9]).mean() >= 0.95
