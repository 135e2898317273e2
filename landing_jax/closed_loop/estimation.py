"""Estimation stage: the state the controllers act on, estimated from the measurements.

The paper's configuration has no estimator: the estimate is the measurement (perfect state knowledge, ``flow``).
Under a ``[sensing]`` preset other than "perfect" (``Settings.sensing``) a relative-state Kalman filter runs at
the discrete controller's instants (``update``, called by ``rollout`` before the laws) and ``flow`` hands the laws
its estimate in place of the true relative position and velocity (docs/model/sensing.md).

The filter (under ``sensing.attitude = "true"``, the default, the attitude is read as true, a perfect AHRS; under
"estimated" an attitude estimator runs beside it, ``sensors/attitude.py``, and ``R_k`` below is its estimate) has the
state
``x = [p (3), v (3), b_a (3)]``: the drone's position and velocity relative to the deck point (inertial frame,
m, m/s) and the accelerometer bias (body frame, m/s^2). Between control instants ``k-1`` and ``k`` (period T)::

    v_k = v_{k-1} + T (u_k - R_k b_{k-1}),   p_k = p_{k-1} + T v_{k-1} + T^2/2 (u_k - R_k b_{k-1}),
    b_k = phi b_{k-1} + w_b,                 u_k = R_k f_k - g e_3 - (V_deck,k - V_deck,k-1) / T          (E1)

with the IMU's specific force ``f_k`` (body frame, the accelerometer, ``sensing.imu``), the drone's attitude
``R_k`` and the deck point's velocity increment over the period from the ship's link. Measurements (E2): GNSS or
RTK relative position and velocity ``[p, v]``, the marker fix ``p``, the height above the deck ``p_z``.

Delays: a delayed fusion horizon with an output predictor (PX4 EKF2's scheme). The filter runs ``D`` control
periods behind (``D`` = the largest delay of a sensor that is on): at instant ``k`` it predicts to stamp
``k - D`` with that stamp's buffered IMU input and fuses every measurement stamped ``k - D`` (each arrived, since
its delay is at most ``D``); the estimate the laws read is that state propagated to ``k`` through the ``D``
buffered IMU inputs (E1, the horizon's bias), its covariance by (E1)'s transition and noise over ``D`` steps
with the attitude held at ``R_k`` (``Params.sensing.transition`` / ``noise`` tables).

Cost (docs/model/sensing.md, "Cost"): the buffers are rings indexed by the control instant (the same for every
sample, so the index stays a scalar under ``vmap``); the output predictor reads running sums over the buffered
inputs (``EstimatorState.window``, (E3)) instead of looping over the ``D`` of them, and only the diagonal of its
covariance; the horizon filter's prediction is (E1) written blockwise (no 9 x 9 products); a sensor's update rows
run inside a ``lax.cond`` on its stamp (``fuse``'s ``due``, the same for every sample: a real branch under
``vmap``), so the update's arithmetic is skipped between stamps; the sensors' keys and normals are computed once
(``once``: XLA would duplicate their hashes into every fusion that reads them), and the sample's constant keys
once per flight (``stream_keys``, not at every step); the divergence check leaves the buffers out
(``unchecked_buffers``); the output predictor's tables are read at the loop's count.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from landing_jax import rng
from landing_jax.closed_loop.contact import relative_state
from landing_jax.closed_loop.state import Settings
from landing_jax.physics.relative import relative_motion
from landing_jax.physics.rotations import Vec3, as_array, matvec, rotation, vec3
from landing_jax.prediction import true_deck_motion
from landing_jax.sensors import attitude as ahrs
from landing_jax.sensors import kalman

N_STATE = 9
N_MEAS = 10  # [gnss p (3), gnss v (3), marker p (3), height (1)]
# normals drawn per control instant (``sensing.draw``): accel 3, accel bias 3, gyro 3, gyro bias 3, gnss 6,
# marker 3, height 1 (the MRU draws its own per plant step: ``mru_draw``)
N_NORMALS = 22
SENSE_STREAM = 0x5E45  # folded into the sample's noise key: the sensors' stream (never the turbulence's)
MRU_STREAM = 0x4D5255  # folded into the sensors' key: the MRU's own stream (``mru_draw``)


class SensingParams(NamedTuple):
    """The sensors' and the filter's numbers (``Params.sensing``; () arrays unless stated; docs/model/sensing.md).

    accel_noise: accelerometer noise density, m/s^2/sqrt(Hz).   accel_bias_step: the bias's Gauss-Markov step
    standard deviation over one control period, m/s^2.   accel_phi: its transition ``exp(-T / tau)``.
    accel_turn_on: turn-on bias sigma, m/s^2.   gyro_*: the same for the gyroscope (rad/s).
    gnss_position, gnss_velocity: GNSS noise standard deviations, m, m/s.   height_noise, height_per_range: the
    height sensor's ``sigma = a + b h``, m and m/m.   marker_noise, marker_per_range: the marker fix's
    ``sigma = a + b |p|`` per axis.   marker_cos_fov: cosine of the camera cone's half angle.
    marker_dropout: probability that a fix inside the cone is lost.   mru_angle, mru_heave_rate: the MRU's
    noise, rad and m/s.   transition, noise: (D + 1, 3, 3) per-axis output-predictor tables ``A^m``,
    ``sum_{j<m} A^j Q A^jT`` of (E1) (m valid IMU steps after the horizon).   mru_heave, mru_rate: the MRU's
    heave and roll/pitch-rate noise, m and rad/s.
    """

    accel_noise: Array
    accel_bias_step: Array
    accel_phi: Array
    accel_turn_on: Array
    gyro_noise: Array
    gyro_bias_step: Array
    gyro_phi: Array
    gyro_turn_on: Array
    gnss_position: Array
    gnss_velocity: Array
    height_noise: Array
    height_per_range: Array
    marker_noise: Array
    marker_per_range: Array
    marker_cos_fov: Array
    marker_dropout: Array
    mru_angle: Array
    mru_heave_rate: Array
    transition: Array
    noise: Array
    mru_heave: Array
    mru_rate: Array


class EstimatorState(NamedTuple):
    """The sensors' and the filter's state (``LoopState.estimator``; shapes never (3,), which the loop would turn
    into ``Vec3``).

    x: (9,) the estimate at the fusion horizon ``[p m, v m/s, b_a m/s^2]``.   P: (9, 9) its covariance.
    inputs: (D, 13) the buffered IMU inputs after the horizon: ``u`` (3, m/s^2), ``R`` (9, row-major), valid (1).
    fixes: (D, 13) the buffered measurements (10) and their three valid flags (gnss, marker, height); in the loop
    the per-sensor rings instead (``empty_fixes``: each sensor's stamps only, ``FIX_COLUMNS`` of a fix).
    aux: (15,) ``[V_quad (3) m/s and V_deck (3) m/s inertial at the last instant, b_a (3), b_g (3) the sensors'
    true biases, omega_meas (3) rad/s the gyro's reading]``.
    mru: (D_mru + 1, 6) the MRU readings in the link (one per plant step, ``mru_step``), the oldest first (the
    true reading of t = 0 before the first): ``prediction.CHANNELS`` ``[heave m, heave rate m/s, roll rad, pitch
    rad, roll rate rad/s, pitch rate rad/s]``.
    output: (18,) what the laws read: ``[p, v, b_a, std p, std v, std b_a]`` at the current instant.
    window: (25,) the output predictor's running sums (E3) over the valid buffered IMU inputs, ``n = 0`` the oldest:
    ``[S1 = sum u (3) m/s^2, S2 = sum n u (3), M1 = sum phi^n R (9, row-major), M2 = sum n phi^n R (9), m (1) their
    count]``.

    ``inputs`` and ``fixes`` are rings: at instant ``k`` row ``k mod D`` holds stamp ``k - D`` (``advance``).
    """

    x: Array
    P: Array
    inputs: Array
    fixes: Array
    aux: Array
    mru: Array
    output: Array
    window: Array
    attitude: Any = None  # ``AttitudeState`` under ``sensing.attitude = "estimated"``, else None


class MRUReading(NamedTuple):
    """The ship's motion reference unit as the drone receives it (after the link's delay; () each), in the frames
    and signs of ``prediction.true_deck_motion``.

    heave: the deck point's inertial vertical position, m (up).   heave_rate: its vertical velocity, m/s (up).
    roll, pitch: the deck's roll and pitch (``eta_2``), rad.   roll_rate, pitch_rate: its body rates p, q, rad/s.
    """

    heave: Array
    heave_rate: Array
    roll: Array
    pitch: Array
    roll_rate: Array
    pitch_rate: Array


def axis_tables(T: float, accel_noise: float, bias_step: float, phi: float, horizon: int) -> tuple[np.ndarray, ...]:
    """Per-axis (E1) over ``m = 0 .. horizon`` steps, float64: ``(A^m, sum_{j<m} A^j Q A^jT)``, each (D + 1, 3, 3)
    on one axis's ``[p, v, b]`` (bias in the inertial frame; ``predict_output`` turns it to the body frame)."""
    A = np.array([[1.0, T, -0.5 * T * T], [0.0, 1.0, -T], [0.0, 0.0, phi]])
    q = accel_noise**2
    Q = np.array([[T**3 * q / 4, T**2 * q / 2, 0.0], [T**2 * q / 2, T * q, 0.0], [0.0, 0.0, bias_step**2]])
    trans, noise = [np.eye(3)], [np.zeros((3, 3))]
    for _ in range(horizon):
        noise.append(A @ noise[-1] @ A.T + Q)
        trans.append(A @ trans[-1])
    return np.stack(trans), np.stack(noise)


def step_model(T: Array, R: Array, params: SensingParams) -> tuple[Array, Array, Array]:
    """(E1) of one control period with attitude ``R`` (3, 3): ``(F (9, 9), G (9, 3) the input's, Q (9, 9))``."""
    dtype = R.dtype
    eye, zero = jnp.eye(3, dtype=dtype), jnp.zeros((3, 3), dtype)
    F = jnp.block([[eye, T * eye, -0.5 * T * T * R], [zero, eye, -T * R], [zero, zero, params.accel_phi * eye]])
    G = jnp.concatenate([0.5 * T * T * eye, T * eye, zero])
    q = params.accel_noise**2
    Q = jnp.block([[T**3 * q / 4 * eye, T**2 * q / 2 * eye, zero], [T**2 * q / 2 * eye, T * q * eye, zero],
                   [zero, zero, params.accel_bias_step**2 * eye]])
    return F, G, Q


H_MEAS = np.zeros((N_MEAS, N_STATE))
H_MEAS[0:3, 0:3] = np.eye(3)
H_MEAS[3:6, 3:6] = np.eye(3)
H_MEAS[6:9, 0:3] = np.eye(3)
H_MEAS[9, 2] = 1.0


def measurement_noise(params: SensingParams, p_est: Array, dtype) -> Array:
    """(10,) standard deviations of (E2) at the estimated relative position ``p_est`` (3,) m."""
    rng = jnp.sqrt(jnp.sum(p_est**2))
    marker = params.marker_noise + params.marker_per_range * rng
    height = params.height_noise + params.height_per_range * jnp.maximum(p_est[2], 0.0)
    one = jnp.ones((3,), dtype)
    return jnp.concatenate([params.gnss_position * one, params.gnss_velocity * one, marker * one, height[None]])


def _valid_rows(flags: Array) -> Array:
    """(10,) bool rows of (E2) measured, from the three flags (gnss, marker, height)."""
    g, m, h = flags[0] > 0.5, flags[1] > 0.5, flags[2] > 0.5
    return jnp.concatenate([jnp.full((6,), g), jnp.full((3,), m), h[None]])


def predict(x: Array, P: Array, u: Array, R: Array, T: Array, params: SensingParams) -> tuple[Array, Array]:
    """(E1)'s time update ``x <- F x + G u``, ``P <- F P F^T + Q`` (``step_model``'s F, G, Q) with the attitude's
    part apart: ``F = F0 + E``, ``F0 = [[I, T I, 0], [0, I, 0], [0, 0, phi I]]`` (blockwise scalar arithmetic),
    ``E = e (x) [0, 0, R]`` with ``e = (-T^2/2, -T, 0)``, so that
    ``F P F^T = F0 P F0^T + e (x) (W F0^T) + its transpose + e e^T (x) (W_b R^T)``, ``W = R P[b, :]`` (3, 9): two
    small products in place of two 9 x 9 ones (a step of the batched loop ~2x cheaper, docs/model/sensing.md).
    ``x`` (9,), ``P`` (9, 9), ``u`` (3,) m/s^2, ``R`` (3, 3) the attitude of the step."""
    phi, dtype = params.accel_phi, P.dtype
    Ppp, Ppv, Ppb = P[0:3, 0:3], P[0:3, 3:6], P[0:3, 6:9]
    Pvv, Pvb, Pbb = P[3:6, 3:6], P[3:6, 6:9], P[6:9, 6:9]
    n00 = Ppp + T * (Ppv + Ppv.T) + T * T * Pvv
    n01 = Ppv + T * Pvv
    n02 = phi * (Ppb + T * Pvb)
    base = jnp.block([[n00, n01, n02], [n01.T, Pvv, phi * Pvb], [n02.T, phi * Pvb.T, phi * phi * Pbb]])
    W = R @ P[6:9, :]
    U = jnp.concatenate([W[:, 0:3] + T * W[:, 3:6], W[:, 3:6], phi * W[:, 6:9]], axis=1)  # W F0^T
    V = W[:, 6:9] @ R.T
    e0, e1 = -0.5 * T * T, -T
    z3 = jnp.zeros((3, 3), dtype)
    EPF = jnp.concatenate([e0 * U, e1 * U, jnp.zeros_like(U)], axis=0)
    EPE = jnp.block([[e0 * e0 * V, e0 * e1 * V, z3], [e0 * e1 * V, e1 * e1 * V, z3], [z3, z3, z3]])
    q = params.accel_noise**2
    eye = jnp.eye(3, dtype=dtype)
    Q = jnp.block([[T**3 * q / 4 * eye, T**2 * q / 2 * eye, z3], [T**2 * q / 2 * eye, T * q * eye, z3],
                   [z3, z3, params.accel_bias_step**2 * eye]])
    p, v, b = x[:3], x[3:6], x[6:]
    Rb = R @ b
    xp = jnp.concatenate([p + T * v + e0 * Rb + 0.5 * T * T * u, v + e1 * Rb + T * u, phi * b])
    return xp, base + EPF + EPF.T + EPE + Q


SENSOR_ROWS = ((0, 1, 2, 3, 4, 5), (6, 7, 8), (9,))  # (E2)'s rows of (gnss, marker, height)


def fuse(x: Array, P: Array, imu: Array, fix: Array, T: Array, params: SensingParams,
         on: tuple[bool, bool, bool] = (True, True, True),
         due: tuple[Array, Array, Array] | None = None) -> tuple[Array, Array]:
    """The horizon filter's step: predict with one buffered IMU input ``imu`` (13,) (skipped when it is not valid:
    no interval before the first instant), then fuse the measurements ``fix`` (13,) stamped at that instant.
    ``on`` (static): which of (gnss, marker, height) the preset has (the others' rows are never traced).
    ``due``: () bools, whether each sensor has a stamp at this instant, the same for every sample (the loop's
    schedule): its rows then run inside ``lax.cond(due)`` (a real branch under ``vmap``, its predicate not
    batched), skipped between stamps; None: always traced, masked by the flags alone."""
    R = imu[3:12].reshape(3, 3)
    xp, Pp = predict(x, P, imu[:3], R, T, params)
    go = imu[12] > 0.5
    x, P = jnp.where(go, xp, x), jnp.where(go, Pp, P)
    sigma = measurement_noise(params, x[:3], x.dtype)
    valid = _valid_rows(fix[N_MEAS:])
    H = jnp.asarray(H_MEAS, x.dtype)
    for group in range(3):
        if not on[group]:
            continue

        def rows(xP, group=group):
            return kalman.update_sequential(xP[0], xP[1], fix[:N_MEAS], H, sigma**2, valid, SENSOR_ROWS[group])
        x, P = rows((x, P)) if due is None else jax.lax.cond(due[group], rows, lambda xP: xP, (x, P))
    return x, P


def _window_slide(window: Array, old: Array, new: Array, phi: Array) -> Array:
    """(E3)'s running sums after the ring's oldest IMU row ``old`` (13,) leaves (it is fused at the horizon) and
    ``new`` (13,) enters: the leaving row is ``n = 0`` when valid, so the others' ``n`` fall by one (``M`` divided
    by ``phi``); the entering row is ``n = m``. Invalid rows (before the first instant) count for nothing."""
    S1, S2, M1, M2, m = window[0:3], window[3:6], window[6:15], window[15:24], window[24]
    vo, vn = old[12], new[12]
    S1 = S1 - vo * old[:3]
    S2 = S2 - vo * S1
    scale = phi ** (-vo)
    M1 = (M1 - vo * old[3:12]) * scale
    M2 = (M2 - vo * phi * M1) * scale
    m = m - vo
    w = vn * phi**m
    S1, S2 = S1 + vn * new[:3], S2 + vn * m * new[:3]
    M1, M2 = M1 + w * new[3:12], M2 + w * m * new[3:12]
    return jnp.concatenate([S1, S2, M1, M2, (m + vn)[None]])


def predict_output(x: Array, P: Array, window: Array | None, R_now: Array, T: Array, params: SensingParams,
                   count: Array | None = None) -> Array:
    """The output predictor: the horizon estimate ``(x, P)`` propagated through the buffered IMU inputs to the
    current instant from their running sums ``window`` (25,) (E3) (None: no buffer, horizon 0); returns
    ``output`` (18,) ``[p, v, b, std p, std v, std b]``.

    Mean, exactly (E1) over the ``m`` valid inputs ``j`` (``n_j`` = 0 .. m - 1, bias ``phi^n b`` at each step's
    start, ``a_j = u_j - phi^{n_j} R_j b``)::

        v_now = v + T sum a,   p_now = p + m T v + T^2 ((m - 1/2) sum a - sum n a),   b_now = phi^m b,
        sum a = S1 - M1 b,     sum n a = S2 - M2 b                                                          (E3)

    Covariance: only its diagonal (the standard deviations), ``diag(A P A^T + N^T (Q_m x I) N)`` with the
    per-axis tables ``A_m = transition[m]``, ``Q_m = noise[m]`` (upper triangular ``A_m``: the bias is not driven
    by p, v) and ``N = blockdiag(I, I, R_now)``. ``count``: ``m`` as a () int the same for every sample (the loop's
    ``min(instant, D)``: every advancing sample has that many valid inputs), so that the tables are read by a
    dynamic slice, not a per-sample gather under ``vmap``; None: ``round(m)`` of the window.
    """
    if window is None:
        return jnp.concatenate([x, jnp.sqrt(jnp.diag(P))])
    p, v, b = x[:3], x[3:6], x[6:]
    S1, S2, M1, M2, m = window[0:3], window[3:6], window[6:15].reshape(3, 3), window[15:24].reshape(3, 3), window[24]
    sum_a, sum_na = S1 - M1 @ b, S2 - M2 @ b
    v_now = v + T * sum_a
    p_now = p + m * T * v + T * T * ((m - 0.5) * sum_a - sum_na)
    mi = jnp.round(m).astype(jnp.int32) if count is None else count
    Am, Qm = params.transition[mi], params.noise[mi]
    b_now = Am[2, 2] * b
    R = R_now
    d = jnp.diagonal
    dpp, dpv, dvv, dbb = d(P[0:3, 0:3]), d(P[0:3, 3:6]), d(P[3:6, 3:6]), d(P[6:9, 6:9])
    cpb = jnp.sum(P[0:3, 6:9] * R, axis=1)  # (P_pb R^T)_ii
    cvb = jnp.sum(P[3:6, 6:9] * R, axis=1)
    rbr = jnp.sum((R @ P[6:9, 6:9]) * R, axis=1)  # (R P_bb R^T)_ii
    a00, a01, a02, a11, a12, a22 = Am[0, 0], Am[0, 1], Am[0, 2], Am[1, 1], Am[1, 2], Am[2, 2]
    var_p = (a00 * a00 * dpp + 2 * a00 * a01 * dpv + a01 * a01 * dvv + 2 * a00 * a02 * cpb + 2 * a01 * a02 * cvb
             + a02 * a02 * rbr + Qm[0, 0])
    var_v = a11 * a11 * dvv + 2 * a11 * a12 * cvb + a12 * a12 * rbr + Qm[1, 1]
    var_b = a22 * a22 * dbb + Qm[2, 2]
    std = jnp.sqrt(jnp.maximum(jnp.concatenate([var_p, var_v, var_b]), 0.0))
    return jnp.concatenate([p_now, v_now, b_now, std])


def _push(buffer: Array, row: Array) -> tuple[Array, Array]:
    """``(oldest row, buffer shifted by one with row appended)``; a zero-length buffer gives ``row`` back."""
    if buffer.shape[0] == 0:
        return row, buffer
    return buffer[0], jnp.concatenate([buffer[1:], row[None]], axis=0)


FIX_COLUMNS = ((0, 1, 2, 3, 4, 5, 10), (6, 7, 8, 11), (9, 12))  # a fix's (13,) columns of (gnss, marker, height)


def fix_slots(periods: tuple[int, int, int], horizon: int) -> tuple[int, int, int]:
    """Slots of each sensor's fix ring (gnss, marker, height; 0: off): a fix stamped ``s`` waits ``D`` instants
    (written at ``s``, fused at ``s + D``), and its slot is next written at ``s + n p``, so ``n = ceil((D + 1) / p)``
    (GNSS at 5 Hz with D = 44 at 400 Hz: 1; height at 50 Hz: 6)."""
    return tuple(0 if p == 0 else -(-(horizon + 1) // p) for p in periods)


def empty_fixes(periods: tuple[int, int, int], horizon: int, dtype) -> tuple[Array, ...]:
    """The empty per-sensor fix rings (``EstimatorState.fixes`` of the loop): (n, 7), (n, 4), (n, 2)."""
    return tuple(jnp.zeros((n, len(cols)), dtype) for n, cols in zip(fix_slots(periods, horizon), FIX_COLUMNS))


def _fix_rings(rings: tuple[Array, ...], fix: Array, instant: Array, horizon: int,
               periods: tuple[int, int, int]) -> tuple[Array, tuple[Array, ...]]:
    """``(the fix stamped instant - D (13,), the rings with instant's fix written)``: each sensor's ring holds only
    its stamps (``s mod p = 0``, slot ``(s // p) mod n``): the same rows as the (D, 13) ring, a fraction of its
    size. Indices are the instant's (the same for every sample)."""
    pieces, out = [], []
    for ring, cols, p in zip(rings, FIX_COLUMNS, periods):
        if p == 0:
            pieces.append(jnp.zeros((len(cols),), fix.dtype))
            out.append(ring)
            continue
        n = ring.shape[0]
        pieces.append(jax.lax.dynamic_index_in_dim(ring, ((instant - horizon) // p) % n, 0, keepdims=False))
        row = jnp.concatenate([fix[cols[0]:cols[-2] + 1], fix[cols[-1]:cols[-1] + 1]])  # static slices, no gather
        w = (instant // p) % n
        kept = jax.lax.dynamic_index_in_dim(ring, w, 0, keepdims=False)
        out.append(jax.lax.dynamic_update_index_in_dim(ring, jnp.where(instant % p == 0, row, kept), w, 0))
    g, m, h = pieces
    old = jnp.concatenate([g[:6], m[:3], h[:1], g[6:], m[3:], h[1:]])  # back in a fix's (13,) order
    return old, tuple(out)


def _ring(buffer: Array, row: Array, slot: Array) -> tuple[Array, Array]:
    """``(row at slot, buffer with row written there)``: the ring's oldest entry out, the newest in (``slot`` ()
    int, the same for every sample); a zero-length buffer gives ``row`` back."""
    if buffer.shape[0] == 0:
        return row, buffer
    old = jax.lax.dynamic_index_in_dim(buffer, slot, 0, keepdims=False)
    return old, jax.lax.dynamic_update_index_in_dim(buffer, row, slot, 0)


def _truth(settings: Settings, y: Any) -> tuple[Array, Array, Array, Array, Array, Array]:
    """At the instant: relative position, relative velocity (3,) each, the drone's inertial velocity (3,),
    its attitude ``R`` (3, 3), its body rates (3,) and the deck's ``[roll, pitch]`` (2,)."""
    pos, vel, _ = relative_state(y, settings.deck)
    R = rotation(vec3(y.quad.euler))
    quad_vel = as_array(matvec(R, vec3(y.quad.velocity)))
    Rm = jnp.stack([as_array(r) for r in R], axis=0)
    return (as_array(pos), as_array(vel), quad_vel, Rm, as_array(vec3(y.quad.omega)),
            as_array(vec3(y.vessel.euler))[:2])


def once(tree: Any) -> Any:
    """``tree`` unchanged, computed once: an ``optimization_barrier``, so that XLA does not duplicate a cheap
    elementwise producer (a key's threefry hashes, the normals' ``erf_inv``) into every fusion that reads it. The
    sensors' draws were recomputed per consumer, each element with its key's hashes again (the instant's 12
    normals in ~5 fusions, the MRU's 6 with 3 fold-in hashes each: docs/model/sensing.md, "Cost"); bit for bit
    the same numbers."""
    return jax.lax.optimization_barrier(tree)


def sense_key(noise_key: tuple[Array, Array]) -> Array:
    """The sensors' key of a sample (its noise key with ``SENSE_STREAM`` folded in): independent of the batch.
    ``jax.random.fold_in(key, SENSE_STREAM)`` computed on the key's two words (``rng.threefry2x32``)."""
    k1, k2 = (jnp.asarray(w).astype(jnp.uint32) for w in noise_key)
    w1, w2 = rng.threefry2x32(k1, k2, jnp.zeros((), jnp.uint32), jnp.asarray(SENSE_STREAM, jnp.uint32))
    return once(jnp.stack([w1, w2]))


def stream_keys(noise_key: tuple[Array, Array]) -> tuple[Array, tuple[Array, Array]]:
    """The sensors' keys of a sample, constant along its flight (``SampleContext.sensor_keys``): ``(sense_key (2,),
    the MRU stream's key words fold_in(sense_key, MRU_STREAM))``. Computed once per sample, so that the loop's steps
    do not hash them again (three threefry hashes per plant step at 400 Hz: the instant's ``sense_key``, the MRU's
    two fold-ins); the same keys, so the same draws."""
    key = sense_key(noise_key)
    zero = jnp.zeros_like(key[0])
    return key, rng.threefry2x32(key[0], key[1], zero, zero + np.uint32(MRU_STREAM))


def draw(key: Array, i: Array, dtype, due: tuple[Array, Array, Array] | None = None) -> tuple[Array, Array]:
    """The sensors' draws of control instant ``i``: ``N_NORMALS`` standard normals and one uniform on [0, 1), bit
    for bit ``jax.random.normal(fold_in(key, i), (N_NORMALS,))`` and ``jax.random.uniform(fold_in(fold_in(key, i),
    1))`` (threefry2x32, partitionable), computed in structure-of-arrays form on the key's words (``rng``: every
    word a (B, n) block under ``vmap``, the hash's rounds straight-line code; cheaper than ``jax.random`` on a
    batched key, docs/model/sensing.md).

    ``due``: () bools, whether (gnss, marker, height) read at this instant, the same for every sample (the loop's
    schedule): their normals (and the marker's uniform) are drawn inside ``lax.cond(due)`` and are 0 otherwise
    (``sense`` flags those readings as not taken, so they are never used); None: all drawn."""
    k1, k2 = once(rng.threefry2x32(key[0], key[1], jnp.zeros((), jnp.uint32), jnp.asarray(i).astype(jnp.uint32)))

    def gated(flag, n, start, fn=rng.normals_of):
        if due is None:
            return fn((k1, k2), n, start)
        return jax.lax.cond(flag, lambda: fn((k1, k2), n, start), lambda: jnp.zeros(k1.shape + (n,), jnp.float32))

    def marker_uniform(key, n, start):
        c1, c2 = rng.threefry2x32(key[0], key[1], jnp.zeros_like(key[0]), jnp.ones_like(key[0]))  # fold_in(k, 1)
        return rng.uniform_of((c1, c2), 1)

    g, m, h = (None, None, None) if due is None else due
    normals = jnp.concatenate([rng.normals_of((k1, k2), 12), gated(g, 6, 12), gated(m, 3, 18), gated(h, 1, 21)],
                              axis=-1)
    uniform = gated(m, 1, 0, marker_uniform)[..., 0]
    return once((normals.astype(dtype), uniform.astype(dtype)))


def sense(settings: Settings, params: Any, truth: tuple, aux: Array, normals: Array, uniform: Array,
          first: Array, i: Array) -> tuple[Array, Array, Array, Array]:
    """The sensors at control instant ``i`` (``first``: the initial instant, no interval before it).

    Returns ``(imu (13,), fix (13,), aux (15,))``: the filter's input ``[u, R, valid]`` (E1) from the
    accelerometer's specific force (noise density ``sigma_d / sqrt(T)`` per sample, the Gauss-Markov bias of
    PX4-SITL_gazebo-classic's IMU plugin, Maybeck 4-114), the measurements (E2) with their flags (each sensor at
    its period; the marker inside its camera cone and not dropped) and the updated ``aux`` (the gyro's reading
    ``omega + b_g + noise``). The ship's MRU is read at every plant step, not here (``mru_step``).
    """
    sp = params.sensing
    dtype = aux.dtype
    T = jnp.asarray(settings.control_period_steps * settings.dt, dtype)
    pos, vel, quad_vel, R, omega, _ = truth
    deck_vel = quad_vel - vel
    prev_quad, prev_deck, b_a, b_g = aux[0:3], aux[3:6], aux[6:9], aux[9:12]
    g = params.quad.gravity
    e3 = jnp.asarray([0.0, 0.0, 1.0], dtype)
    accel = (quad_vel - prev_quad) / T
    f = R.T @ (accel + g * e3) + b_a + sp.accel_noise / jnp.sqrt(T) * normals[0:3]  # specific force, body frame
    u = R @ f - g * e3 - (deck_vel - prev_deck) / T
    valid = jnp.where(first, 0.0, 1.0).astype(dtype)
    imu = jnp.concatenate([jnp.where(first, 0.0, u), R.reshape(9), valid[None]])
    omega_meas = omega + b_g + sp.gyro_noise / jnp.sqrt(T) * normals[6:9]
    b_a = jnp.where(first, b_a, sp.accel_phi * b_a + sp.accel_bias_step * normals[3:6])
    b_g = jnp.where(first, b_g, sp.gyro_phi * b_g + sp.gyro_bias_step * normals[9:12])
    gnss_p, height_p, marker_p = settings.sensing_periods
    on = lambda period: jnp.asarray(False) if period == 0 else (i % period == 0)  # noqa: E731
    rng = jnp.sqrt(jnp.sum(pos**2))
    sm = sp.marker_noise + sp.marker_per_range * rng
    sh = sp.height_noise + sp.height_per_range * jnp.maximum(pos[2], 0.0)
    z = jnp.concatenate([pos + sp.gnss_position * normals[12:15], vel + sp.gnss_velocity * normals[15:18],
                         pos + sm * normals[18:21], (pos[2] + sh * normals[21])[None]])
    # the marker is seen when the line of sight from the drone to it (-p) lies inside the cone about the body's
    # down axis (-R e3): cos(angle) = (R e3 . p) / |p|
    in_cone = R[:, 2] @ pos >= sp.marker_cos_fov * rng
    seen = on(marker_p) & in_cone & (uniform >= sp.marker_dropout)
    flags = jnp.stack([on(gnss_p), seen, on(height_p)]).astype(dtype)
    fix = jnp.concatenate([z, flags])
    aux = jnp.concatenate([quad_vel, deck_vel, b_a, b_g, omega_meas])
    return imu, fix, aux


def initial(settings: Settings, params: Any, y: Any, noise_key: tuple[Array, Array]) -> EstimatorState:
    """The sensors' and the filter's state at t = 0: the sensors' turn-on biases ``N(0, sigma_on^2)``, the
    filter's estimate drawn from its prior ``N(truth, P0)`` with ``P0 = diag(sigma_gnss,p^2, sigma_gnss,v^2,
    sigma_on^2)`` (so that the filter is consistent from the start), the buffers empty (not valid), then the
    instant-0 measurement fused by ``update`` at step 0."""
    sp = params.sensing
    dtype = params.quad.mass.dtype
    truth = _truth(settings, y)
    pos, vel, quad_vel = truth[0], truth[1], truth[2]
    k = jax.random.fold_in(sense_key(noise_key), 0x7FFFFFFF)
    n = jax.random.normal(k, (15,), jnp.float32).astype(dtype)
    b_a, b_g = sp.accel_turn_on * n[9:12], sp.gyro_turn_on * n[12:15]
    sig0 = jnp.concatenate([jnp.full((3,), sp.gnss_position), jnp.full((3,), sp.gnss_velocity),
                            jnp.full((3,), sp.accel_turn_on)]).astype(dtype)
    x0 = jnp.concatenate([pos + sig0[:3] * n[:3], vel + sig0[3:6] * n[3:6], jnp.zeros((3,), dtype)])
    P0 = jnp.diag(sig0**2)
    D = settings.sensing_horizon
    aux = jnp.concatenate([quad_vel, quad_vel - vel, b_a, b_g, truth[4]])
    mru = mru_link(settings, y)
    output = jnp.concatenate([x0, sig0])  # what the initial latch reads (step 0 then fuses instant 0)
    gnss, height, marker = settings.sensing_periods
    fixes = jnp.zeros((0, 13), dtype) if D == 0 else empty_fixes((gnss, marker, height), D, dtype)
    est = EstimatorState(x0, P0, jnp.zeros((D, 13), dtype), fixes, aux, mru, output, jnp.zeros((25,), dtype))
    return attitude_initial(settings, params, y, noise_key, est) if settings.attitude == "estimated" else est


def _sensed(settings: Settings, params: Any, y: Any, noise_key: tuple[Array, Array], i: Array,
            keys: Any = None) -> tuple:
    """The sensors at plant step ``i`` (a control instant), shared by both ``update`` paths: ``(est, T, instant,
    truth, now, imu, fix, aux)``: the estimator state, the control period (s), the control instant, ``_truth``,
    the () bools (gnss, marker, height) read at the instant, and ``sense``'s IMU row, measurement row and aux.
    ``keys``: ``stream_keys(noise_key)`` when the caller has them (None: computed here)."""
    est: EstimatorState = y.estimator
    dtype = est.x.dtype
    T = jnp.asarray(settings.control_period_steps * settings.dt, dtype)
    instant = i // settings.control_period_steps
    truth = _truth(settings, y)
    gnss_p, height_p, marker_p = settings.sensing_periods
    now = tuple(jnp.asarray(False) if period == 0 else instant % period == 0 for period in (gnss_p, marker_p, height_p))
    normals, uniform = draw(sense_key(noise_key) if keys is None else keys[0], instant, dtype, now)
    imu, fix, aux = sense(settings, params, truth, est.aux, normals, uniform, instant == 0, instant)
    return est, T, instant, truth, now, imu, fix, aux


def update(settings: Settings, params: Any, y: Any, noise_key: tuple[Array, Array], i: Array,
           keys: Any = None) -> Any:
    """``y`` with its estimator advanced to control instant ``i`` (plant step index; ``i == 0`` the first):
    the sensors read (``sense``), the IMU input and measurements enter their buffers, the horizon filter fuses
    the oldest (``fuse``), the output predictor gives the current estimate (``predict_output``). A covariance with
    a non-positive diagonal entry, or a non-finite estimate, turns the estimate into NaN: the divergence check
    (``events``) then marks the sample ``diverged`` (the summary's ``diverged_reason`` names the estimator).
    ``keys``: the sample's ``stream_keys`` (``SampleContext.sensor_keys``; None: hashed from ``noise_key`` here)."""
    if settings.attitude == "estimated":
        return _update_estimated_attitude(settings, params, y, noise_key, i, keys)
    est, T, instant, truth, _, imu, fix, aux = _sensed(settings, params, y, noise_key, i, keys)
    gnss, height, marker = settings.sensing_periods
    stamp = instant - settings.sensing_horizon  # the horizon's stamp, fused now (the same for every sample)
    due = tuple(jnp.asarray(False) if period == 0 else (stamp >= 0) & (stamp % period == 0)
                for period in (gnss, marker, height))
    return y._replace(estimator=advance(est, imu, fix, aux, truth[3], T, params.sensing,
                                        (gnss > 0, marker > 0, height > 0), instant=instant, due=due,
                                        periods=(gnss, marker, height)))


def advance(est: EstimatorState, imu: Array, fix: Array, aux: Array, R_now: Array, T: Array,
            params: SensingParams, on: tuple[bool, bool, bool] = (True, True, True), instant: Array | None = None,
            due: tuple[Array, Array, Array] | None = None,
            periods: tuple[int, int, int] | None = None) -> EstimatorState:
    """The filter's step at control instant ``instant`` (() int, the same for every sample) from the sensors' rows
    (``sense``): the IMU input ``imu`` (13,) and the measurements ``fix`` (13,) enter their rings (length D,
    ``Settings.sensing_horizon``; row ``instant mod D``, whose previous entry, stamp ``instant - D``, leaves), the
    leaving ones are fused at the horizon (``fuse``; ``due`` its schedule), the running sums (E3) slide and the
    output predictor gives the current estimate (the MRU's link is left as it is: ``mru_step``). ``R_now``: the drone's
    attitude now (3, 3). ``on`` (static): the preset's (gnss, marker, height). ``instant`` may be None only
    without a buffer (D = 0). ``periods`` (static, the loop's (gnss, marker, height) periods in instants, with
    ``due`` their schedule at the horizon): ``est.fixes`` is then the per-sensor rings (``empty_fixes``) instead of
    the (D, 13) ring; the same fixes are fused."""
    D = est.inputs.shape[0]
    if D > 0 and instant is None:
        raise ValueError("advance: a fusion horizon D > 0 needs the control instant (the rings' index)")
    slot = None if D == 0 else jnp.asarray(instant, jnp.int32) % D
    old_imu, inputs = _ring(est.inputs, imu, slot)
    if periods is None or D == 0:
        old_fix, fixes = _ring(est.fixes, fix, slot)
    else:
        old_fix, fixes = _fix_rings(est.fixes, fix, jnp.asarray(instant, jnp.int32), D, periods)
    x, P = fuse(est.x, est.P, old_imu, old_fix, T, params, on, due)
    ok = kalman.healthy(x, P)
    x, P = jnp.where(ok, x, jnp.nan), jnp.where(ok, P, jnp.nan)
    window = est.window if D == 0 else _window_slide(est.window, old_imu, imu, params.accel_phi)
    count = None if periods is None or D == 0 else jnp.minimum(jnp.asarray(instant, jnp.int32), D)
    output = predict_output(x, P, None if D == 0 else window, R_now, T, params, count)
    return EstimatorState(x, P, inputs, fixes, aux, est.mru, output, window)


def unchecked_buffers(est: EstimatorState) -> EstimatorState:
    """``est`` without the leaves the divergence check (``events._is_diverged``) need not read: the rings
    (``inputs``, ``fixes``) and the MRU's link hold sensor rows computed from states the check has already passed
    (the instant's truth is the step's start state, checked at the step before; the MRU's newest reading is of the
    vessel state checked with it), so they are finite whenever those are; a non-finite row would reach ``x`` and
    ``P`` (checked) when fused. Their ``isfinite`` reductions (~830 floats per sample and step) cost ~20 % of the
    filter's program (docs/model/sensing.md, "Cost")."""
    return est._replace(inputs=None, fixes=None, mru=None)


# The ship's motion reference unit (MRU): it samples the deck's motion at every plant step, with white noise of
# the preset's accuracy per channel, and sends it to the drone over a link of ``Settings.mru_delay`` plant steps.
# Its draws come from its own stream of the sample's key (``mru_draw``); the filter above does not fuse it.

def mru_sigma(params: SensingParams, dtype) -> Array:
    """(6,) the MRU's noise standard deviations in ``prediction.CHANNELS``' order: heave m, heave rate m/s, roll
    and pitch rad, roll and pitch rates rad/s."""
    return jnp.stack([params.mru_heave, params.mru_heave_rate, params.mru_angle, params.mru_angle, params.mru_rate,
                      params.mru_rate]).astype(dtype)


def mru_draw(noise_key: tuple[Array, Array], i: Array, dtype, stream: tuple[Array, Array] | None = None) -> Array:
    """(6,) standard normals of the MRU's reading at plant step ``i`` (the reading of the state at ``i dt``):
    ``jax.random.normal(fold_in(fold_in(sense_key(noise_key), MRU_STREAM), i), (6,))``, written out with
    ``rng.threefry2x32`` / ``rng.normals_of`` (structure-of-arrays: ``jax.random`` under ``vmap`` is the slow
    path; the step's key computed ``once``, not again in every normal), so independent of the batch, the chunk
    and the filter's draws. ``stream``: the MRU stream's key words (``stream_keys(noise_key)[1]``) when the caller
    has them (None: hashed here)."""
    if stream is None:
        w1, w2 = (jnp.asarray(w).astype(jnp.uint32) for w in noise_key)
        zero = jnp.zeros_like(w1)
        k1, k2 = rng.threefry2x32(w1, w2, zero, zero + np.uint32(SENSE_STREAM))  # fold_in: sense_key
        k1, k2 = rng.threefry2x32(k1, k2, zero, zero + np.uint32(MRU_STREAM))  # fold_in: the MRU's stream
    else:
        k1, k2 = stream
        zero = jnp.zeros_like(k1)
    k1, k2 = once(rng.threefry2x32(k1, k2, zero, jnp.asarray(i).astype(jnp.uint32)))  # fold_in: the step
    return once(rng.normals_of((k1, k2), 6).astype(dtype))  # = rng.step_normals's six, bit for bit


def mru_reading(settings: Settings, params: Any, vessel: Any, noise_key: tuple[Array, Array], i: Array,
                stream: tuple[Array, Array] | None = None) -> Array:
    """(6,) what the MRU reads at plant step ``i`` from the vessel state ``vessel`` at ``t = i dt``: the true deck
    motion (``prediction.true_deck_motion`` at the helideck ``settings.deck``) plus ``mru_sigma`` times
    ``mru_draw``."""
    truth = true_deck_motion(vessel, settings.deck)
    return truth + mru_sigma(params.sensing, truth.dtype) * mru_draw(noise_key, i, truth.dtype, stream)


def mru_link(settings: Settings, y: Any) -> Array:
    """(D_mru + 1, 6) the link at t = 0: every slot holds the true deck motion of ``y.vessel`` (the readings
    before t = 0 are taken as the deck's state then, noise-free)."""
    reading0 = true_deck_motion(y.vessel, settings.deck)
    return jnp.broadcast_to(reading0, (settings.mru_delay + 1, reading0.shape[0]))


def mru_step(settings: Settings, params: Any, y_next: Any, noise_key: tuple[Array, Array], i: Array,
             keys: Any = None) -> Any:
    """``y_next`` (the state at the end of plant step ``i``, ``t = (i + 1) dt``) with the MRU's reading of its
    vessel entering the link, the oldest leaving: ``mru(y_next)`` is then the reading of ``t - D_mru dt``.
    ``keys``: the sample's ``stream_keys`` (None: hashed from ``noise_key``)."""
    est = y_next.estimator
    reading = mru_reading(settings, params, y_next.vessel, noise_key, i + 1, None if keys is None else keys[1])
    link = jnp.concatenate([est.mru[1:], reading[None]], axis=0)
    return y_next._replace(estimator=est._replace(mru=link))


def mru_motion(y: Any) -> Array | None:
    """(6,) the MRU reading the drone has now (after the link's delay), in ``prediction.CHANNELS``' order, or None
    under ``sensing.preset = "perfect"`` (no MRU: the stages read the true deck state there). The descent
    triggers read the deck through this (``prediction.measured_deck_motion``, ``events.quiescence_ready``)."""
    est = getattr(y, "estimator", None)
    return None if est is None else est.mru[0]


def mru(y: Any) -> MRUReading | None:
    """``mru_motion`` as an ``MRUReading`` of () arrays (None under "perfect")."""
    r = mru_motion(y)
    return None if r is None else MRUReading(*(r[c] for c in range(6)))


def flow(settings: Settings, s: dict) -> dict:
    """Output ``estimate``: the ``registry.Measurements`` the laws read: the measurement itself ("perfect"), or
    with the filter's relative position and velocity and the gyro's body rates (``LoopState.estimator``)."""
    if settings.sensing == "perfect" or s["y"].estimator is None:
        return {"estimate": s["meas"]}
    if settings.attitude == "estimated":
        return _flow_estimated_attitude(settings, s)
    meas, est = s["meas"], s["y"].estimator
    out = est.output
    rel = meas.rel._replace(position=Vec3(out[0], out[1], out[2]), velocity=Vec3(out[3], out[4], out[5]))
    quad = meas.quad._replace(omega=Vec3(est.aux[12], est.aux[13], est.aux[14]))
    return {"estimate": meas._replace(rel=rel, quad=quad)}


# The attitude estimator (``sensing.attitude = "estimated"``; the math in ``sensors/attitude.py``, docs/model/sensing.md
# "Attitude"): it runs at the current control instant (no fusion horizon), before the relative-state filter, which
# then reads its rotation in (E1) in place of the true one; the laws read its Euler angles and the bias-corrected
# gyro. Its draws come from their own stream of the sensors' key (``attitude_draws``).

# the AHRS's error state: True, [dtheta, b_g, b_a] (9; the accelerometer bias's tilt estimated, docs/model/sensing.md
# "Attitude" (A9)-(A11)); False, [dtheta, b_g] (6; the cascade before, b_a in (A4)'s noise), kept for the consistency
# bench's baseline (benchmarks/attitude_consistency.py); read at trace time
AHRS_ACCEL_BIAS = True
ATTITUDE_STREAM = 0x415454  # folded into the sensors' key: the attitude estimator's stream
TILT_PRIOR = 0.01  # rad: the initial roll/pitch error's sigma (a levelled start; a stated choice)
# s: the gravity fix's tilt time constant, 1 / ATT_W_ACC (PX4-Autopilot src/modules/attitude_estimator_q/
# attitude_estimator_q_params.yaml: ATT_W_ACC = 0.2, the complementary filter's accelerometer weight)
ACCEL_TIME_CONSTANT = 1.0 / 0.2
# s: the low-pass of the acceleration-compensated specific force (A8), the presets' GNSS period (PX4's ATT_ACC_COMP
# differences the position estimator's velocity over its update interval)
COMPENSATION_TIME_CONSTANT = 0.2
# s: the gravity fix's period, 100 Hz (PX4 EKF2's prediction period, at which it fuses its gravity observation:
# EKF2_PREDICT_US = 10000 us, src/modules/ekf2/module.yaml); the AHRS propagates at every control instant


def gravity_every(settings: Settings) -> int:
    """Control instants between two gravity fixes (static): ``round(GRAVITY_PERIOD / T)``, at least 1."""
    return max(1, round(GRAVITY_PERIOD / (settings.control_period_steps * settings.dt)))


GRAVITY_PERIOD = 0.01


class AttitudeParams(NamedTuple):
    """``Params.attitude``: heading_noise () the GNSS heading fix's sigma, rad; tilt_prior () the initial roll and
    pitch errors' sigma, rad (the initial heading error's is ``heading_noise``); motion () the gravity fix's
    unmodelled acceleration sigma, m/s^2 (``sensors.attitude.motion_sigma`` at ``ACCEL_TIME_CONSTANT``);
    compensation () the factor ``kappa`` on the relative-state filter's accelerometer bias covariance in the gravity
    fix's noise (A11) (``sensors.attitude.compensation_factor``)."""

    heading_noise: Array
    tilt_prior: Array
    motion: Array
    compensation: Array = 0.0


class AttitudeState(NamedTuple):
    """``EstimatorState.attitude`` (shapes never (3,), which the loop would turn into ``Vec3``).

    x: (16,) ``[q (4) body to inertial, b_g (3) rad/s, v (3) m/s the relative-state filter's output velocity at
    the last instant, r (3) m/s^2 the low-passed acceleration-compensated specific force, inertial (A8), b_a (3)
    m/s^2 the accelerometer bias, body]`` ((13,) without ``b_a`` when ``AHRS_ACCEL_BIAS`` is False).
    P: (9, 9) the error's covariance ``[dtheta rad, db_g rad/s, db_a m/s^2]`` ((6, 6) without ``b_a``).
    out: (6,) ``[phi, theta, psi, std phi, std theta, std psi]`` rad, what the laws read (``psi`` continuous).
    """

    x: Array
    P: Array
    out: Array


def attitude_noise(params: Any, dtype) -> ahrs.AttitudeNoise:
    """The estimator's noise model from ``Params.sensing`` (the IMU's numbers) and ``Params.attitude``."""
    sp, ap = params.sensing, params.attitude
    return ahrs.AttitudeNoise(*(jnp.asarray(v, dtype) for v in (
        sp.gyro_noise, sp.gyro_bias_step, sp.gyro_phi, sp.accel_noise, sp.accel_turn_on, ap.heading_noise,
        params.quad.gravity, ap.motion, sp.accel_bias_step, sp.accel_phi)))


def attitude_draws(noise_key: tuple[Array, Array], i: Array, dtype) -> Array:
    """(1,) standard normal of the heading fix at control instant ``i``: ``jax.random.normal(fold_in(fold_in(
    sense_key, ATTITUDE_STREAM), i), (1,))`` (``rng.threefry2x32`` / ``rng.normals_of``)."""
    key = sense_key(noise_key)
    zero = jnp.zeros((), jnp.uint32)
    k1, k2 = rng.threefry2x32(key[0], key[1], zero, jnp.asarray(ATTITUDE_STREAM, jnp.uint32))
    k1, k2 = rng.threefry2x32(k1, k2, zero, jnp.asarray(i).astype(jnp.uint32))
    return rng.normals_of((k1, k2), 1).astype(dtype)


def attitude_initial(settings: Settings, params: Any, y: Any, noise_key: tuple[Array, Array],
                     est: EstimatorState) -> EstimatorState:
    """``est`` with the attitude estimator's state at t = 0: the truth rotated by an error drawn from the prior
    ``N(0, diag(tilt^2, tilt^2, sigma_heading^2))``, zero bias estimate with ``P_b = sigma_on^2`` (the gyro's
    turn-on bias, whose draw is the sensors' in ``initial``), and (``AHRS_ACCEL_BIAS``) a zero accelerometer bias
    estimate with ``P_a = sigma_a,on^2``, the relative-state filter's prior."""
    dtype = est.x.dtype
    ap, sp = params.attitude, params.sensing
    k = jax.random.fold_in(jax.random.fold_in(sense_key(noise_key), ATTITUDE_STREAM), 0x7FFFFFFF)
    n = jax.random.normal(k, (3,), jnp.float32).astype(dtype)
    sig0 = jnp.stack([ap.tilt_prior, ap.tilt_prior, ap.heading_noise] + [sp.gyro_turn_on] * 3
                     + [sp.accel_turn_on] * (3 if AHRS_ACCEL_BIAS else 0)).astype(dtype)
    eta = as_array(vec3(y.quad.euler)).astype(dtype)
    q = ahrs.quat_mul(ahrs.euler_to_quat(eta), ahrs.quat_exp(sig0[:3] * n))
    P = jnp.diag(sig0**2)
    out = ahrs.euler_estimate(q, P, eta[2])
    r0 = params.quad.gravity * jnp.asarray([0.0, 0.0, 1.0], dtype)  # at rest: the specific force is g e3
    x = jnp.concatenate([q, jnp.zeros((3,), dtype), est.output[3:6], r0] + [jnp.zeros((3,), dtype)] * AHRS_ACCEL_BIAS)
    return est._replace(attitude=AttitudeState(x, P, out))


def _update_estimated_attitude(settings: Settings, params: Any, y: Any, noise_key: tuple[Array, Array],
                               i: Array, keys: Any = None) -> Any:
    """``update`` under ``sensing.attitude = "estimated"``: the sensors read as in ``update`` (the same draws);
    the attitude estimator steps (``sensors.attitude.step``: the previous instant's gyro reading over the period,
    the accelerometer's gravity direction, the GNSS heading at the GNSS stamps, no delay), then the relative-state
    filter runs with its rotation ``R_hat``: the IMU input of (E1) is ``u = R_hat f - g e3 - dV_deck / T`` and the
    output predictor's attitude ``R_hat``. The accelerometer's ``f`` (body) is ``sense``'s, recovered from its
    input ``R f`` (true ``R``). A non-finite attitude estimate turns its output into NaN (``diverged``).

    The gravity fix reads the acceleration-compensated specific force (PX4 ``attitude_estimator_q``'s
    ``ATT_ACC_COMP``: the accelerometer minus the position estimator's velocity derivative), low-passed::

        r_k = R_hat_k f_k - dV_deck,k / T - (v_k - v_{k-1}) / T,   rbar_k = rbar_{k-1} + (T / tau_c)(r_k - rbar_{k-1})
                                                                                                               (A8)

    with ``v`` the relative-state filter's output velocity, ``tau_c = COMPENSATION_TIME_CONSTANT``; instant ``k``
    fuses ``R_hat^T rbar_{k-1}`` as (A3)'s ``f``. With a right attitude ``rbar = g e3`` (the filter's increments are
    (E1)'s); a tilt error shows as the GNSS corrections of ``v`` (the tilt's coupling with the velocity aiding).
    Under ``AHRS_ACCEL_BIAS`` the fix's noise carries the relative-state filter's accelerometer bias covariance
    ``est.P[6:9, 6:9]`` (body frame) times ``AttitudeParams.compensation`` (A11): the fix's tilt information is that
    filter's bias estimate, whose error is nearly constant over the fix's averaging time."""
    est, T, instant, truth, now, imu, fix, aux = _sensed(settings, params, y, noise_key, i, keys)
    dtype = est.x.dtype
    first = instant == 0
    # the attitude estimator at the current instant
    noise = attitude_noise(params, dtype)
    g, e3 = params.quad.gravity, jnp.asarray([0.0, 0.0, 1.0], dtype)
    deck_dv = (aux[3:6] - est.aux[3:6]) / T
    R_true = truth[3]
    f = R_true.T @ (imu[:3] + g * e3 + deck_dv)  # sense's specific force, body frame (E1 read backwards)
    att = est.attitude
    q, b, P = att.x[:4], jnp.concatenate([att.x[4:7], att.x[13:16]]), att.P  # b (3,) or (6,): [b_g, b_a]
    v_prev, rbar = att.x[7:10], att.x[10:13]
    qp, bp, Pp = ahrs.propagate(q, b, P, est.aux[12:15], T, noise)  # over the period before this instant
    q, b, P = jnp.where(first, q, qp), jnp.where(first, b, bp), jnp.where(first, P, Pp)

    def gravity(qbP):  # every gravity_every instants (a real branch: the same for every sample)
        f_comp = ahrs.quat_to_rotation(qbP[0]).T @ rbar  # (A8): the compensated specific force, body frame
        extra = None if qbP[2].shape[0] == ahrs.N_ERROR else params.attitude.compensation * est.P[6:9, 6:9]  # (A11)
        return ahrs.gravity_update(*qbP, f_comp, T, noise, jnp.asarray(True), extra)

    every = gravity_every(settings)
    q, b, P = jax.lax.cond(~first & (instant % every == 0), gravity, lambda qbP: qbP, (q, b, P))

    def heading(qbP):  # at the GNSS stamps only (a real branch: the stamp is the same for every sample)
        psi = jnp.arctan2(R_true[1, 0], R_true[0, 0]) + noise.heading_noise * attitude_draws(noise_key, instant,
                                                                                             dtype)[0]
        return ahrs.heading_update(*qbP, psi, noise, jnp.asarray(True))

    q, b, P = jax.lax.cond(now[0], heading, lambda qbP: qbP, (q, b, P))
    out = ahrs.euler_estimate(q, P, att.out[2])
    ok = jnp.all(jnp.isfinite(q)) & jnp.all(jnp.isfinite(P))
    out = jnp.where(ok, out, jnp.nan)
    R_hat = ahrs.quat_to_rotation(q)
    u = jnp.where(first, 0.0, R_hat @ f - g * e3 - deck_dv)
    imu = jnp.concatenate([u, R_hat.reshape(9), imu[12:13]])
    gnss, height, marker = settings.sensing_periods
    stamp = instant - settings.sensing_horizon
    due = tuple(jnp.asarray(False) if period == 0 else (stamp >= 0) & (stamp % period == 0)
                for period in (gnss, marker, height))
    est = advance(est, imu, fix, aux, R_hat, T, params.sensing, (gnss > 0, marker > 0, height > 0),
                  instant=instant, due=due, periods=(gnss, marker, height))
    v = est.output[3:6]
    r = R_hat @ f - deck_dv - (v - v_prev) / T  # (A8)
    rbar = jnp.where(first, rbar, rbar + (T / COMPENSATION_TIME_CONSTANT) * (r - rbar))
    x = jnp.concatenate([q, b[:3], v, rbar, b[3:]])
    return y._replace(estimator=est._replace(attitude=AttitudeState(x, P, out)))


def _flow_estimated_attitude(settings: Settings, s: dict) -> dict:
    """``flow`` under ``sensing.attitude = "estimated"``: the laws read the attitude estimator's Euler angles and
    the bias-corrected gyro ``omega_meas - b_hat`` as the drone's attitude and body rates, every attitude term of
    ``rel`` (rotation, Euler rates, their matrices, relative Euler angles) recomputed from them
    (``physics.relative.relative_motion``), and the filter's relative position and velocity; the drone's body
    velocity stays the truth's (the filter estimates the relative velocity, which the laws read)."""
    meas, est = s["meas"], s["y"].estimator
    out, a, x = est.output, est.attitude.out, est.attitude.x
    quad = meas.quad._replace(euler=Vec3(a[0], a[1], a[2]),
                              omega=Vec3(est.aux[12] - x[4], est.aux[13] - x[5], est.aux[14] - x[6]))
    rel = relative_motion(quad, meas.vessel, s["v_bar"], s["om_bar"], deck_offset=settings.deck)
    rel = rel._replace(position=Vec3(out[0], out[1], out[2]), velocity=Vec3(out[3], out[4], out[5]))
    return {"estimate": meas._replace(rel=rel, quad=quad)}
