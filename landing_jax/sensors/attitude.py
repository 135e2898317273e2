"""The drone's attitude estimator (AHRS): a multiplicative (error-state) extended Kalman filter of the attitude and
the gyro bias, decoupled from the relative-state filter (``closed_loop.estimation``), as autopilots split the AHRS
from the position filter (docs/model/sensing.md, "Attitude", eqs. (A1)-(A6)).

Design: the error-state Kalman filter of Sola 2017 ("Quaternion kinematics for the error-state Kalman filter",
arXiv:1711.02508; sec. 7, the local (body-frame) angular error, the same as Markley's multiplicative EKF, J. Guid.
Control Dyn. 26(2), 2003) restricted to the attitude and the gyro bias: the nominal state is a unit quaternion
``q`` (body to inertial, ``[w, x, y, z]``, Hamilton) and the bias estimate ``b`` (body frame, rad/s); the error
state ``dx = [dtheta (3), db (3)]`` with ``R_true = R(q) Exp(dtheta)``, ``b_true = b + db``, covariance ``P``
(6, 6). With the accelerometer bias (PX4 EKF2's ``_state.gyro_bias`` and ``_state.accel_bias``, restricted to the
attitude; its gravity fusion corrects the reading by the latter), ``b`` is (6,) ``[b_g rad/s, b_a m/s^2]`` and
``dx = [dtheta, db_g, db_a]``, ``P`` (9, 9): the gravity fix then reads ``g R^T e3 + b_a``, so that the tilt's
covariance carries the horizontal accelerometer bias's share, which the fix alone cannot separate from it (A9)-(A11).
Every function takes either form; the shape of ``P`` (static) chooses. Propagation with the (noisy, biased) gyro
at the control rate, corrections from the accelerometer's direction of gravity (gated and inflated under
acceleration, as PX4 does: ``attitude_estimator_q_main.cpp`` and EKF2's ``gravity_fusion.cpp`` fuse it only for
``0.9 g < |f| < 1.1 g``) and from a heading fix.

Frames: inertial z up (the project's), so at rest the accelerometer reads ``f = R^T g e3`` (body frame, m/s^2).
Euler angles are ZYX ``(phi, theta, psi)`` with ``R = Rz(psi) Ry(theta) Rx(phi)`` (``physics.rotations.rotation``).

Every function is pure JAX on one sample's arrays (vmap and scan it); shapes are stated; SI units throughout.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
from jax import Array

from landing_jax.sensors import kalman

N_ERROR = 6  # [dtheta (3) rad, db (3) rad/s]
N_ERROR_ACCEL = 9  # [dtheta (3) rad, db_g (3) rad/s, db_a (3) m/s^2]
ACCEL_GATE = 0.1  # fuse the gravity direction only for | |f| - g | < 0.1 g (PX4 attitude_estimator_q, EKF2 gravity)


class AttitudeNoise(NamedTuple):
    """The estimator's noise model (() arrays; docs/model/sensing.md, "Attitude").

    gyro_noise: gyro white-noise density, rad/s/sqrt(Hz).   gyro_bias_step: the bias's Gauss-Markov step over one
    control period, rad/s.   gyro_phi: its transition ``exp(-T / tau)``.   accel_noise: accelerometer white-noise
    density, m/s^2/sqrt(Hz).   accel_bias: accelerometer turn-on bias sigma, m/s^2 (added to the gravity fix's noise:
    not estimated here).   heading_noise: the heading fix's sigma, rad.   gravity: g, m/s^2.   motion: the
    unmodelled acceleration's sigma per sample, m/s^2 (the accelerometer reads ``R^T (a + g e3)``: an acceleration
    ``a`` tilts the gravity fix; 0 at rest; ``motion_sigma`` sets it from PX4's complementary gain).
    accel_bias_step: the accelerometer bias's Gauss-Markov step over one control period, m/s^2, and accel_phi its
    transition (read only by the 9-state filter, which estimates the bias; ``accel_bias`` is then its prior only).
    """

    gyro_noise: Array
    gyro_bias_step: Array
    gyro_phi: Array
    accel_noise: Array
    accel_bias: Array
    heading_noise: Array
    gravity: Array
    motion: Array = 0.0
    accel_bias_step: Array = 0.0
    accel_phi: Array = 1.0


def skew(w: Array) -> Array:
    """(3, 3) ``[w]x`` of ``w`` (3,): ``[w]x v = w x v``."""
    z = jnp.zeros_like(w[0])
    return jnp.stack([jnp.stack([z, -w[2], w[1]]), jnp.stack([w[2], z, -w[0]]), jnp.stack([-w[1], w[0], z])])


def quat_exp(theta: Array) -> Array:
    """(4,) ``q{theta} = [cos(|theta|/2), sin(|theta|/2) theta/|theta|]`` of a rotation vector ``theta`` (3,) rad
    (Sola eq. (101)); the series below 1e-8 rad keeps it and its gradient finite at 0."""
    a2 = jnp.sum(theta**2)
    small = a2 < 1e-16
    a = jnp.sqrt(jnp.where(small, 1.0, a2))
    half_sinc = jnp.where(small, 0.5 - a2 / 48.0, jnp.sin(0.5 * a) / a)
    return jnp.concatenate([jnp.where(small, 1.0 - a2 / 8.0, jnp.cos(0.5 * a))[None], half_sinc * theta])


def quat_mul(p: Array, q: Array) -> Array:
    """(4,) Hamilton product ``p (x) q`` (Sola eq. (12))."""
    pw, pv, qw, qv = p[0], p[1:], q[0], q[1:]
    return jnp.concatenate([(pw * qw - pv @ qv)[None], pw * qv + qw * pv + jnp.cross(pv, qv)])


def quat_to_rotation(q: Array) -> Array:
    """(3, 3) body-to-inertial ``R(q)`` of a unit quaternion ``q`` (4,) (Sola eq. (115))."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    return jnp.stack([
        jnp.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)]),
        jnp.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)]),
        jnp.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]),
    ])


def euler_to_quat(eta: Array) -> Array:
    """(4,) the quaternion of ZYX Euler angles ``eta = (phi, theta, psi)`` (3,) rad: ``q{psi e3} q{theta e2}
    q{phi e1}``, whose rotation is ``physics.rotations.rotation(eta)``."""
    h = 0.5 * eta
    cr, sr, cp, sp, cy, sy = jnp.cos(h[0]), jnp.sin(h[0]), jnp.cos(h[1]), jnp.sin(h[1]), jnp.cos(h[2]), jnp.sin(h[2])
    return jnp.stack([cy * cp * cr + sy * sp * sr, cy * cp * sr - sy * sp * cr, cy * sp * cr + sy * cp * sr,
                      sy * cp * cr - cy * sp * sr])


def rotation_to_euler(R: Array) -> Array:
    """(3,) ZYX Euler angles ``(phi, theta, psi)`` rad of a rotation ``R`` (3, 3), ``psi`` in (-pi, pi]."""
    return jnp.stack([jnp.arctan2(R[2, 1], R[2, 2]), jnp.arcsin(jnp.clip(-R[2, 0], -1.0, 1.0)),
                      jnp.arctan2(R[1, 0], R[0, 0])])


def euler_rate_matrix(eta: Array) -> Array:
    """(3, 3) ``d eta = E(eta) dtheta`` for a local (body-frame) small rotation ``dtheta``: the Euler-rate matrix
    of body rates, ``physics.rotations.euler_rate_matrix`` (eq. (1)'s ``R_r``) on arrays."""
    sf, cf, ct, tt = jnp.sin(eta[0]), jnp.cos(eta[0]), jnp.cos(eta[1]), jnp.tan(eta[1])
    one, zero = jnp.ones_like(sf), jnp.zeros_like(sf)
    return jnp.stack([jnp.stack([one, sf * tt, cf * tt]), jnp.stack([zero, cf, -sf]),
                      jnp.stack([zero, sf / ct, cf / ct])])


def wrap(angle: Array) -> Array:
    """``angle`` rad wrapped to [-pi, pi)."""
    return jnp.mod(angle + jnp.pi, 2.0 * jnp.pi) - jnp.pi


def propagate(q: Array, b: Array, P: Array, omega_meas: Array, T: Array, noise: AttitudeNoise
              ) -> tuple[Array, Array, Array]:
    """One control period ``T`` (s) of the gyro (rate ``omega_meas`` (3,) rad/s, held over the period)::

        q <- q (x) q{(omega_meas - b) T},   b <- phi b                                                         (A1)
        P <- F P F^T + Q,   F = [[R{(omega_meas - b) T}^T, -T I], [0, phi I]],
        Q = diag(sigma_g^2 T I, sigma_b^2 I)                                                                   (A2)

    (Sola eqs. (260), (269), the angular random walk of a rate noise ``sigma_g / sqrt(T)`` per sample held over
    ``T``; the bias as the sensors' Gauss-Markov step). Exact for a constant true rate and bias (the nominal
    integral of (A1) is the closed form of a constant rate). ``q`` (4,), ``b`` (3,), ``P`` (6, 6).

    With the accelerometer bias (``b`` (6,), ``P`` (9, 9)) it walks as the sensors' Gauss-Markov process::

        b_a <- phi_a b_a,   F = [[R{.}^T, -T I, 0], [0, phi I, 0], [0, 0, phi_a I]],   Q_aa = sigma_ab^2 I      (A9)
    """
    w = (omega_meas - b[:3]) * T
    dq = quat_exp(w)
    q = quat_mul(q, dq)
    q = q / jnp.sqrt(jnp.sum(q**2))
    eye, zero = jnp.eye(3, dtype=P.dtype), jnp.zeros((3, 3), P.dtype)
    if P.shape[0] == N_ERROR:
        F = jnp.block([[quat_to_rotation(dq).T, -T * eye], [zero, noise.gyro_phi * eye]])
        Q = jnp.block([[noise.gyro_noise**2 * T * eye, zero], [zero, noise.gyro_bias_step**2 * eye]])
        return q, noise.gyro_phi * b, F @ P @ F.T + Q
    F = jnp.block([[quat_to_rotation(dq).T, -T * eye, zero], [zero, noise.gyro_phi * eye, zero],
                   [zero, zero, noise.accel_phi * eye]])
    Q = jnp.diag(jnp.concatenate([jnp.full((3,), noise.gyro_noise**2 * T), jnp.full((3,), noise.gyro_bias_step**2),
                                  jnp.full((3,), noise.accel_bias_step**2)]).astype(P.dtype))
    b = jnp.concatenate([noise.gyro_phi * b[:3], noise.accel_phi * b[3:]])
    return q, b, F @ P @ F.T + Q


def _inject(q: Array, b: Array, P: Array, dx: Array) -> tuple[Array, Array, Array]:
    """The error state ``dx`` (6,) or (9,) into the nominal one and the reset (Sola eqs. (282)-(287)): ``q <- q (x)
    q{dtheta}``, ``b <- b + db``, ``P <- G P G^T`` with ``G = blockdiag(I - [dtheta / 2]x, I)``."""
    q = quat_mul(q, quat_exp(dx[:3]))
    q = q / jnp.sqrt(jnp.sum(q**2))
    eye, zero = jnp.eye(3, dtype=P.dtype), jnp.zeros((3, 3), P.dtype)
    if P.shape[0] == N_ERROR:
        G = jnp.block([[eye - skew(0.5 * dx[:3]), zero], [zero, eye]])
    else:
        G = jnp.block([[eye - skew(0.5 * dx[:3]), zero, zero], [zero, eye, zero], [zero, zero, eye]])
    P = G @ P @ G.T
    return q, b + dx[3:], 0.5 * (P + P.T)


def gravity_noise(f: Array, T: Array, noise: AttitudeNoise, bias_estimated: bool = False) -> Array:
    """() the variance of one component of the gravity direction ``f / |f|`` (unitless, per axis)::

        sigma_z^2 = (sigma_a^2 / T + sigma_ba^2 + sigma_m^2) / g^2 + (max(| |f| - g | - 3 sigma_a / sqrt(T), 0) / g)^2
                                                                                                               (A4)

    the accelerometer's white noise per sample, its turn-on bias (not estimated here) and the unmodelled motion's
    acceleration ``sigma_m`` (``AttitudeNoise.motion``, ``motion_sigma``), plus the inflation by
    the specific force's departure from ``g`` beyond what the noise explains (3 sigma of one sample: a dead zone,
    so that at rest the fix's noise is the sensor's; outside it a lower bound of the unmodelled acceleration's
    share). ``bias_estimated`` (static): the 9-state filter's, whose state carries the bias: its sigma leaves
    the noise (A10)."""
    g, white = noise.gravity, noise.accel_noise / jnp.sqrt(T)
    excess = jnp.maximum(jnp.abs(jnp.sqrt(jnp.sum(f**2)) - g) - 3.0 * white, 0.0) / g
    bias = 0.0 if bias_estimated else noise.accel_bias**2
    return (white**2 + bias + noise.motion**2) / g**2 + excess**2


def motion_sigma(gyro_noise: float, T: float, tau: float, gravity: float) -> float:
    """The unmodelled acceleration ``sigma_m`` (m/s^2) that gives the gravity fix the steady-state tilt time
    constant ``tau`` (s) against the gyro's angle random walk: the scalar random-walk-plus-white-noise filter's
    steady gain is ``K ~ sqrt(Q / R)`` per step (for ``Q << R``), so ``K / T = 1 / tau`` gives
    ``R = Q tau^2 / T^2`` with ``Q = sigma_g^2 T``, i.e. ``sigma_m = g sigma_g tau / sqrt(T)``                (A7)

    (``tau = 1 / ATT_W_ACC = 5 s``: PX4's ``attitude_estimator_q`` complementary weight; 0.86 m/s^2 for the presets'
    gyro at 400 Hz). A multirotor's accelerometer reads mostly its thrust direction while it accelerates; a slow
    gravity fix is right on average, as PX4's is."""
    return gravity * gyro_noise * tau / T**0.5


def compensation_factor(T_fix: float, tau: float) -> float:
    """The factor ``kappa`` on the compensation's error covariance in the gravity fix's per-fix variance (A11): the
    fix reads the relative-state filter's accelerometer bias estimate (the cascade, (A8)), whose error is nearly
    constant over the fix's averaging time ``tau`` (s); a first-order average over ``tau`` of fixes every ``T_fix``
    (s) passes a constant error whole and white noise of variance ``r`` as ``r T_fix / (2 tau)`` (its equivalent
    noise bandwidth ``1 / (4 tau)``), so the white-equivalent variance of an error of covariance ``C`` is::

        kappa C,   kappa = 2 tau / T_fix                                                                      (A11)

    (1000 for the 5 s fix at 100 Hz)."""
    return 2.0 * tau / T_fix


def gravity_update(q: Array, b: Array, P: Array, f: Array, T: Array, noise: AttitudeNoise, valid: Array,
                   extra: Array | None = None) -> tuple[Array, Array, Array]:
    """The accelerometer's gravity direction (EKF2 ``gravity_fusion.cpp``'s measurement, up instead of NED's
    down)::

        z = f / |f|,   h = R(q)^T e3,   H = [[h]x, 0]   (R^T e3 = Exp(-dtheta) R(q)^T e3 ~ h + [h]x dtheta)     (A3)

    with the noise (A4), fused as three scalar rows (``kalman.update_sequential`` on the error state), only when
    ``valid`` and ``| |f| - g | < ACCEL_GATE g`` (PX4's gate). ``f`` (3,) the specific force, body frame, m/s^2.

    With the accelerometer bias in the state (``b`` (6,), ``P`` (9, 9)) the fix predicts the biased reading's
    direction (EKF2's ``gravity_fusion.cpp``, PX4-Autopilot 1d0b530, fuses ``unit(f - b_a_hat)`` against the
    gravity direction with a Jacobian in the attitude alone, its bias observed by the velocity fusion; here the
    gravity fix is the AHRS's only observation of ``b_a``, so its Jacobian carries the bias's column)::

        u = g h + b_a,   h_z = u / |u|,   Pi = (I - h_z h_z^T) / |u|,   H = [g Pi [h]x, 0, Pi]                 (A10)

    (``d(u / |u|) = Pi du``; at ``b_a = 0`` ``Pi g [h]x = [h]x``: (A3)'s rows), its noise (A4) without the bias's
    sigma (the state carries it). ``extra`` (3, 3) m^2/s^4, body frame: the white-equivalent covariance of an
    error of ``f`` beyond the noise (the compensation's, ``kappa C`` of ``compensation_factor``), added through
    ``Pi`` to the rows' variances (their diagonal)::

        r_i <- r_i + (Pi kappa C Pi^T)_ii                                                                      (A11)
    """
    R = quat_to_rotation(q)
    h = R[2, :]  # R^T e3
    nf = jnp.sqrt(jnp.sum(f**2))
    z = f / jnp.where(nf > 0, nf, 1.0)
    n = P.shape[0]
    if n == N_ERROR:
        H = jnp.concatenate([skew(h), jnp.zeros((3, 3), P.dtype)], axis=1)
    else:  # (A10)
        u = noise.gravity * h + b[3:]
        nu = jnp.sqrt(jnp.sum(u**2))
        hz = u / nu
        Pi = (jnp.eye(3, dtype=P.dtype) - jnp.outer(hz, hz)) / nu
        H = jnp.concatenate([noise.gravity * Pi @ skew(h), jnp.zeros((3, 3), P.dtype), Pi], axis=1)
        h = hz
    r = jnp.full((3,), gravity_noise(f, T, noise, n != N_ERROR))
    if extra is not None:
        r = r + jnp.diagonal(Pi @ extra @ Pi.T)
    ok = valid & (jnp.abs(nf - noise.gravity) < ACCEL_GATE * noise.gravity)
    dx, P_new = kalman.update_sequential(jnp.zeros((n,), P.dtype), P, z - h, H, r, jnp.full((3,), ok))
    q_new, b_new, P_new = _inject(q, b, P_new, dx)
    return jnp.where(ok, q_new, q), jnp.where(ok, b_new, b), jnp.where(ok, P_new, P)


def heading_update(q: Array, b: Array, P: Array, psi_meas: Array, noise: AttitudeNoise, valid: Array
                   ) -> tuple[Array, Array, Array]:
    """A heading fix ``psi_meas`` () rad (a dual-antenna GNSS heading, docs/model/sensing.md)::

        z = psi_meas,   h = psi(R(q)),   H = [0, sin(phi) / cos(theta), cos(phi) / cos(theta), 0, 0, 0]        (A5)

    (the last row of the Euler-rate matrix: a local rotation ``dtheta`` moves ``psi`` as a body rate does), the
    innovation wrapped to [-pi, pi); fused when ``valid``."""
    eta = rotation_to_euler(quat_to_rotation(q))
    n = P.shape[0]
    H = jnp.concatenate([euler_rate_matrix(eta)[2], jnp.zeros((n - 3,), P.dtype)])[None, :]
    innov = wrap(psi_meas - eta[2])[None]
    r = (noise.heading_noise**2)[None]
    dx, P_new = kalman.update_sequential(jnp.zeros((n,), P.dtype), P, innov, H, r, valid[None])
    q_new, b_new, P_new = _inject(q, b, P_new, dx)
    return jnp.where(valid, q_new, q), jnp.where(valid, b_new, b), jnp.where(valid, P_new, P)


def euler_estimate(q: Array, P: Array, psi_prev: Array) -> Array:
    """(6,) ``[phi, theta, psi, std phi, std theta, std psi]`` rad of the estimate: the Euler angles of ``R(q)``
    with ``psi`` unwrapped next to ``psi_prev`` (the previous estimate: continuous, as the truth's is), their
    standard deviations from ``E P_theta E^T`` (``euler_rate_matrix``, first order)::

        Sigma_eta = E(eta) P[0:3, 0:3] E(eta)^T                                                                (A6)
    """
    eta = rotation_to_euler(quat_to_rotation(q))
    psi = psi_prev + wrap(eta[2] - psi_prev)
    E = euler_rate_matrix(eta)
    var = jnp.sum((E @ P[0:3, 0:3]) * E, axis=1)
    return jnp.concatenate([eta[:2], psi[None], jnp.sqrt(jnp.maximum(var, 0.0))])


def step(q: Array, b: Array, P: Array, omega_prev: Array, f: Array, psi_meas: Array, T: Array,
         noise: AttitudeNoise, accel_valid: Array, heading_valid: Array) -> tuple[Array, Array, Array]:
    """One control instant: (A1)-(A2) with the previous instant's gyro reading ``omega_prev`` (3,) rad/s, then the
    gravity direction of the accelerometer's ``f`` (3,) m/s^2 (A3)-(A4) when ``accel_valid``, then the heading
    ``psi_meas`` () rad (A5) when ``heading_valid``. Returns ``(q (4,), b (3,), P (6, 6))``."""
    q, b, P = propagate(q, b, P, omega_prev, T, noise)
    q, b, P = gravity_update(q, b, P, f, T, noise, accel_valid)
    return heading_update(q, b, P, psi_meas, noise, heading_valid)
