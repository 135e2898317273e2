"""Causal deck-motion prediction for the look-ahead descent triggers (``mission.descent_trigger = "predicted"``,
and the oracle's grid, ``"oracle"``); docs/model/prediction.md.

The model: one autoregressive model with an intercept per measured channel (heave, heave rate, roll, pitch, roll
rate, pitch rate), fitted by least squares (the covariance method) on a sliding window of the decimated history,
refitted at every decimated sample, and iterated ahead for the forecast:

    x_n = c + sum_{k=1..p} a_k x_{n-k} + e_n                                                          (P1)
    min_{c,a} sum_n (x_n - c - sum_k a_k x_{n-k})^2   over the window's rows (least-norm solution)       (P2)
    x^_{n+j} = c + sum_k a_k x^_{n+j-k},  x^_m = x_m for m <= n                                        (P3)
    D^0 x_n = x_n,  D^k x_n = D^{k-1} x_n - D^{k-1} x_{n-1}   (the regressors (P2) is solved in)         (P4)

Why an AR model and not a Kalman filter on a sea model (Triantafyllou, Bodson and Athans 1983): the Kalman
predictor needs the sea's spectrum and the hull's transfer functions (a low-order model of both, identified
beforehand); an AR model identifies the motion's own spectrum from the record alone, which is what a ship's
motion reference unit offers, and the least-squares fit is one small linear solve per channel. A sum of m
sinusoids (with a constant) obeys (P1) exactly for p >= 2 m, so the forecast of a regular sea is exact once the
window holds enough rows (tests/test_prediction.py). (P2) is solved in the basis of the backward differences
(P4), each column scaled to unit RMS (the same fit, better conditioned: in float32 the lag basis of a smooth
record loses half the forecast's accuracy 2 s ahead), with a Tikhonov term at the float's rounding level on the
lag coefficients of (P1) (P5, ``_solve_ridge_qr``: one Householder QR of the stacked system), which selects the
least-squares solution of least coefficient norm where the data do not determine it (docs/model/prediction.md).

Everything here is pure JAX on arrays: no wave component, forcing or time enters; the history is what the
deck's sensors recorded up to now (``measured_deck_motion``, the single place that reads the deck motion: the
ship's MRU reading when the loop has one, else the true deck state).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import jax.scipy.linalg
from jax import Array

from landing_jax.physics.rotations import matvec, rotation, vectors
from landing_jax.quiescence import energy_index

CHANNELS = ("heave_m", "heave_rate_mps", "roll_rad", "pitch_rad", "roll_rate_radps", "pitch_rate_radps")
RIDGE_EPS = 1.0  # (P5)'s Tikhonov weight, in units of eps(dtype) |a|_F^2 / |M|_F^2
RCOND_EPS = 10.0  # the reference fit's truncation (``ar_fit_svd``): singular values below sqrt(RCOND_EPS * eps)


@dataclasses.dataclass(frozen=True)
class PredictorSpec:
    """Static shape of the look-ahead trigger (compile-time constants, ``Settings.predictor``).

    kind: "predicted" (the AR forecast) or "oracle" (the true future vessel motion, integrated ahead).
    decimation: plant steps per decimated sample (``prediction_interval_s / dt``).
    window: samples in the history ring buffer (``prediction_window_s / interval``).
    order: p of (P1).   steps: J, forecast samples ahead (``ceil(prediction_horizon_s / interval)``).
    oracle_substeps: RK4 steps of the oracle's vessel per decimated interval.
    """

    kind: str
    decimation: int
    window: int
    order: int
    steps: int
    oracle_substeps: int = 5

    @property
    def min_count(self) -> int:
        """Samples the history must hold before the forecast is used: 3 p (2 p rows of (P2) for p + 1 unknowns)."""
        return 3 * self.order


class PredictorState(NamedTuple):
    """``LoopState.predictor``: the decimated history and the last decision's forecast.

    history: (C, N) the last N samples of ``measured_deck_motion`` (C = 6 channels, oldest first; the
        first N - count are zeros).
    count: () int32 samples recorded (capped at N).
    peak: () the largest index of the last decision's forecast over the span it checked (diagnostic; 0 before).
    """

    history: Array
    count: Array
    peak: Array


def measured_deck_motion(vessel: Any, deck_offset: tuple[float, float, float] | None = None,
                         mru: Array | None = None) -> Array:
    """(6,) the deck motion the drone has now, in ``CHANNELS``' order: the ship's motion reference unit's reading
    ``mru`` (6,) when the loop has one (``sensing.preset`` other than "perfect": ``estimation.mru_motion(y)``,
    noisy and delayed by its link), else the true motion of ``vessel`` (``true_deck_motion``). The look-ahead
    trigger reads the deck motion only through this function."""
    return true_deck_motion(vessel, deck_offset) if mru is None else mru


def true_deck_motion(vessel: Any, deck_offset: tuple[float, float, float] | None = None) -> Array:
    """(6,) the true deck motion of ``vessel`` now at the helideck: ``[heave m, heave rate m/s, roll rad, pitch rad,
    roll rate rad/s, pitch rate rad/s]`` (``CHANNELS``). Heave and its rate: the deck point's inertial vertical
    position and velocity (``relative.deck_point``; the reference point when ``deck_offset`` is None); roll/pitch:
    ``eta_2``'s; rates: ``Omega_2``'s p, q (body frame), as ``quiescence.deck_energy_index`` reads them."""
    v = vectors(vessel)
    if deck_offset is None:
        heave, heave_rate = v.position.z, matvec(rotation(v.euler), v.velocity).z
    else:
        from landing_jax.physics.relative import deck_point

        p, vel = deck_point(v, deck_offset)
        heave, heave_rate = p.z, vel.z
    return jnp.stack([heave, heave_rate, v.euler.x, v.euler.y, v.omega.x, v.omega.y])


def init_state(spec: PredictorSpec, dtype: Any) -> PredictorState:
    """The empty history."""
    return PredictorState(jnp.zeros((len(CHANNELS), spec.window), dtype), jnp.zeros((), jnp.int32),
                          jnp.zeros((), dtype))


def push(state: PredictorState, sample: Array) -> PredictorState:
    """``state`` with ``sample`` (C,) appended (the oldest dropped)."""
    history = jnp.concatenate([state.history[:, 1:], sample[:, None]], axis=1)
    return state._replace(history=history, count=jnp.minimum(state.count + 1, state.history.shape[1]))


def ar_fit(x: Array, count: Array, order: int) -> tuple[Array, Array, Array]:
    """(P2) on the valid tail of ``x`` (N,) (its last ``count`` entries): ``(coef (p+1,) = [c, a_1..a_p], mean,
    scale)`` of the model of ``(x - mean) / scale`` (the window's mean and RMS deviation, for conditioning), by
    ``_solve_ridge_qr``."""
    a, b, m, mean, scale = _design(x, count, order)
    return _solve_ridge_qr(a, b, m), mean, scale


def ar_fit_lapack(x: Array, count: Array, order: int) -> tuple[Array, Array, Array]:
    """``ar_fit`` with its QR and triangular solve by LAPACK (``_solve_ridge_qr_lapack``), as the loop solved it
    before the two-host-device deadlock (docs/performance.md); the reference of benchmarks/predictor_fit.py. Not
    for a program that runs on several host devices."""
    a, b, m, mean, scale = _design(x, count, order)
    return _solve_ridge_qr_lapack(a, b, m), mean, scale


def ar_fit_svd(x: Array, count: Array, order: int) -> tuple[Array, Array, Array]:
    """``ar_fit`` as it was solved before (the reference of benchmarks/predictor_fit.py): the truncated SVD of the
    regressor matrix (``_solve_svd``); 3-4x the cost, and in float32 less accurate beyond 2 s
    (docs/model/prediction.md)."""
    a, b, m, mean, scale = _design(x, count, order)
    return _solve_svd(a, b, m), mean, scale


def _design(x: Array, count: Array, order: int) -> tuple[Array, Array, Array, Array, Array]:
    """(P2)'s rows in the scaled difference basis (P4): ``(a (N - p, p + 1), b (N - p,), M (p + 1, p + 1), mean,
    scale)``; rows whose lags are not all recorded are zero; ``M`` maps the basis's solution to (P1)'s
    ``[c, a_1 .. a_p]``."""
    n = x.shape[0]
    count = jnp.asarray(count, jnp.int32)
    idx = jnp.arange(n, dtype=jnp.int32)
    valid = idx >= n - count
    w = valid.astype(x.dtype)
    m = jnp.maximum(jnp.sum(w), 1.0)
    mean = jnp.sum(w * x) / m
    scale = jnp.sqrt(jnp.sum(w * (x - mean) ** 2) / m)
    scale = jnp.where(scale > 0, scale, 1.0)
    z = jnp.where(valid, (x - mean) / scale, 0.0)
    # rows n = p .. N-1: target z_n, regressors [1, z_{n-1}, ..., z_{n-p}]; a row counts if z_{n-p} is valid
    rows = jnp.arange(order, n, dtype=jnp.int32)
    lags = jnp.stack([z[rows - k] for k in range(1, order + 1)], axis=1)  # (rows, p): z_{n-1} .. z_{n-p}
    rw = (rows - order >= n - count).astype(x.dtype)
    target = z[rows]
    # (P2) in the basis of the backward differences [D^0 .. D^{p-1}] z_{n-1} (P4), each column scaled to unit RMS:
    # the same least-squares fit, but the lags of a smooth record are nearly collinear (float32 loses the
    # forecast in them) while its differences are not
    diff = difference_basis(order, x.dtype)  # (p, p)
    d = lags @ diff
    col = jnp.sqrt(jnp.sum(rw[:, None] * d * d, axis=0) / jnp.maximum(jnp.sum(rw), 1.0))
    col = jnp.where(col > 0, col, 1.0)
    a = jnp.concatenate([jnp.ones((n - order, 1), x.dtype), d / col], axis=1) * rw[:, None]
    mm = jnp.zeros((order + 1, order + 1), x.dtype).at[0, 0].set(1.0).at[1:, 1:].set(diff / col[None, :])
    return a, target * rw, mm, mean, scale


def _solve_ridge_qr(a: Array, b: Array, m: Array) -> Array:
    """(P2) with a Tikhonov term on (P1)'s coefficients ``M beta`` at the float's rounding level (P5), solved by
    one QR of the stacked system (no squared condition number; ``M`` is invertible, so the stack has full rank and
    the triangular solve is defined for any record):

        min_beta |a beta - b|^2 + lam |M beta|^2,   lam = RIDGE_EPS * eps * |a|_F^2 / |M|_F^2               (P5)

    As ``lam -> 0`` this tends to the least-squares solution of least coefficient norm (the minimum-norm linear
    predictor of Kumaresan and Tufts 1982, whose extraneous roots lie inside the unit circle: the iterated
    forecast (P3) of a degenerate record, a pure sinusoid with p = 8, stays bounded); at ``lam`` of order eps it
    keeps the weakly excited directions a truncation would drop (in float32 those carry the forecast beyond 2 s).
    The QR is ``householder_r`` and the triangular solve ``back_substitute``: elementwise XLA operations, no LAPACK
    call (jaxlib's batched geqrf / trsm kernels block a thread of the intra-op pool while they wait for their
    own tasks on it, which deadlocked the two host devices' programs; docs/performance.md).
    ``a`` (rows, p + 1), ``b`` (rows,), ``m`` (p + 1, p + 1). Returns ``[c, a_1 .. a_p]`` (p + 1,)."""
    r = householder_r(_stacked_ridge(a, b, m), a.shape[1])  # (rows + p + 1, p + 2): [R, Q^T rhs] on top
    p1 = a.shape[1]
    return m @ back_substitute(r[:p1, :p1], r[:p1, p1])


def _solve_ridge_qr_lapack(a: Array, b: Array, m: Array) -> Array:
    """``_solve_ridge_qr`` by LAPACK (``jnp.linalg.qr``, geqrf, and ``solve_triangular``, trsm): the fit as it was
    solved before the deadlock fix, the reference of tests/test_prediction.py (one device, outside the loop)."""
    p1 = a.shape[1]
    r = jnp.linalg.qr(_stacked_ridge(a, b, m), mode="r")  # (p + 2, p + 2): [R, Q^T rhs]
    beta = jax.scipy.linalg.solve_triangular(r[:p1, :p1], r[:p1, p1], lower=False)
    return m @ beta


def _stacked_ridge(a: Array, b: Array, m: Array) -> Array:
    """(rows + p + 1, p + 2) the stacked system of (P5): ``[a b; sqrt(lam) M 0]``."""
    eps = jnp.finfo(a.dtype).eps
    lam = RIDGE_EPS * eps * jnp.sum(a * a) / jnp.sum(m * m)
    p1 = a.shape[1]
    top = jnp.concatenate([a, b[:, None]], axis=1)
    bottom = jnp.concatenate([jnp.sqrt(lam) * m, jnp.zeros((p1, 1), a.dtype)], axis=1)
    return jnp.concatenate([top, bottom], axis=0)


def householder_r(s: Array, columns: int) -> Array:
    """``Q^T s`` of ``s`` (rows, n) after the Householder reflections of its first ``columns`` columns
    (Golub and Van Loan, Matrix Computations, 4th ed., alg. 5.1.1 and 5.2.1): the top ``columns`` rows hold R's
    upper triangle (LAPACK's sign convention, ``R_kk = -sign(s_kk) |s_k:,k|``), zeros below it, and the
    transformed remaining columns (a right-hand side: ``Q^T b``).

    Written as masked elementwise operations and reductions over the rows (a static loop of ``columns``
    reflections), so under ``vmap`` it vectorises over the batch and lowers to no custom call.
    A zero column is left as it is (``tau = 0``)."""
    rows = jnp.arange(s.shape[0])
    for k in range(columns):
        x = jnp.where(rows >= k, s[:, k], 0.0)
        norm = jnp.sqrt(jnp.sum(x * x))
        alpha = jnp.where(s[k, k] >= 0, -norm, norm)  # the new diagonal: no cancellation in v_k = x_k - alpha
        v = x - jnp.where(rows == k, alpha, 0.0)
        vv = 2.0 * norm * (norm + jnp.abs(s[k, k]))  # v^T v
        tau = jnp.where(vv > 0, 2.0 / jnp.where(vv > 0, vv, 1.0), 0.0)
        s = s - (tau * v)[:, None] * (v @ s)[None, :]  # (I - tau v v^T) s
        s = s.at[:, k].set(jnp.where(rows == k, alpha, jnp.where(rows > k, 0.0, s[:, k])))  # R_kk, zeros below
    return s


def back_substitute(r: Array, y: Array) -> Array:
    """(n,) ``x`` with ``R x = y`` for the upper triangle of ``r`` (n, n) and ``y`` (n,), by back substitution (a
    static loop of n rows: no custom call). Entries below the diagonal must be finite (they multiply zeros)."""
    n = r.shape[0]
    x = jnp.zeros_like(y)
    for i in reversed(range(n)):
        x = x.at[i].set((y[i] - jnp.dot(r[i], x)) / r[i, i])  # x_j = 0 for j <= i yet: r_ij, j < i, count 0
    return x


def _solve_svd(a: Array, b: Array, m: Array) -> Array:
    """(P2) by the truncated SVD of ``a`` (singular values below ``sqrt(RCOND_EPS * eps)`` of the largest dropped:
    the directions the data barely excite, exactly none for a sum of m < p / 2 sinusoids), then the least-norm
    coefficients along the dropped directions by a second least squares."""
    u, sv, vt = jnp.linalg.svd(a, full_matrices=False)
    keep = sv > jnp.sqrt(RCOND_EPS * jnp.finfo(a.dtype).eps) * sv[0]
    beta = vt.T @ jnp.where(keep, (u.T @ b) / jnp.where(keep, sv, 1.0), 0.0)
    null = vt.T * (~keep)[None, :].astype(a.dtype)
    g = jnp.linalg.lstsq(m @ null, -(m @ beta))[0]
    return m @ (beta + null @ g)


def difference_basis(order: int, dtype: Any) -> Array:
    """(p, p) ``T`` with ``[D^0 .. D^{p-1}] z_{n-1} = [z_{n-1} .. z_{n-p}] T``: ``T[m, k] = (-1)^m C(k, m)`` (P4)."""
    t = [[(-1) ** m * math.comb(k, m) if m <= k else 0 for k in range(order)] for m in range(order)]
    return jnp.asarray(t, dtype)


def ar_forecast(x: Array, coef: Array, mean: Array, scale: Array, steps: int) -> Array:
    """(P3): the next ``steps`` values (steps,) after the end of ``x`` (N,) under ``ar_fit``'s model."""
    order = coef.shape[0] - 1
    lags = (x[::-1][:order] - mean) / scale  # z_n, z_{n-1}, ..., z_{n-p+1}

    def one(lags, _):
        nxt = coef[0] + jnp.dot(coef[1:], lags)
        return jnp.concatenate([nxt[None], lags[:-1]]), nxt

    _, out = jax.lax.scan(one, lags, None, length=steps)
    return mean + scale * out


def forecast(state: PredictorState, order: int, steps: int) -> Array:
    """(C, steps) forecast of every channel at the next ``steps`` decimated samples after the last recorded one."""

    def channel(x):
        coef, mean, scale = ar_fit(x, state.count, order)
        return ar_forecast(x, coef, mean, scale, steps)

    return jax.vmap(channel)(state.history)


def motion_index(motion: Array, mission: Any) -> Array:
    """The deck energy index (``quiescence.energy_index``) of motions (6, ...) in ``CHANNELS``' order."""
    return energy_index(motion[1], motion[2], motion[3], motion[4], motion[5], mission.heave_rate_scale,
                        mission.angle_scale, mission.rate_scale)


def span_mask(spec: PredictorSpec, interval: Array, span: Array) -> Array:
    """(J + 1,) bool: the grid instants ``j interval`` (j = 0 .. J, j = 0 now) a decision checks, those up to the
    first at or after ``span`` (s)."""
    j = jnp.arange(spec.steps + 1, dtype=interval.dtype)
    return (j - 1.0) * interval < span - 1e-6 * interval


def peak_index(indices: Array, mask: Array) -> Array:
    """() the largest of ``indices`` (J + 1,) where ``mask``."""
    return jnp.max(jnp.where(mask, indices, -jnp.inf))
