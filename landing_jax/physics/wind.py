"""Wind disturbance of Section 5: steady wind, gusts and von Karman turbulence shaping filters.

Channels are ordered ``[x, y, z, roll, pitch, yaw]`` (MODEL_NOTES 10): ``x`` and ``roll`` use the
second-order filter ``T_x``; ``y``, ``z``, ``pitch`` and ``yaw`` the third-order filter ``T_j`` with
the corrected denominator ``s^3 + 12.836 q s^2 + 19.466 q^2 s + 6.498 q^3`` (MODEL_NOTES 7). Each
filter is realised in controllable canonical form and driven by white noise held constant over an
RK4 step with variance ``S/dt`` (MODEL_NOTES 9).
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np
from jax import Array

from landing_jax.physics.rotations import cos

SECOND_ORDER_CHANNELS = (0, 3)  # x, roll
THIRD_ORDER_CHANNELS = (1, 2, 4, 5)  # y, z, pitch, yaw
CHANNEL_ORDER = np.array([0, 2, 3, 1, 4, 5])  # position of channel c in concat(second, third) outputs

# Polynomial coefficients in powers of q: numerator b_k q^(n-1-k)... listed low order first.
TX_NUM = (5.033, 1.258)  # 1.258 s + 5.033 q
TX_DEN = (5.033, 6.829)  # s^2 + 6.829 q s + 5.033 q^2
TJ_NUM = (6.498, 17.855, 2.208)  # 2.208 s^2 + 17.855 q s + 6.498 q^2
TJ_DEN = (6.498, 19.466, 12.836)  # s^3 + 12.836 q s^2 + 19.466 q^2 s + 6.498 q^3

# Stationary output RMS per unit sigma sqrt(S), independent of q (MODEL_NOTES 8).
RMS_PER_SIGMA = {"second_order": 0.696, "third_order": 0.981}


class WindState(NamedTuple):
    """Shaping-filter states. second: (2, 2) for channels x, roll; third: (4, 3) for y, z, pitch, yaw."""

    second: Array
    third: Array


class WindParams(NamedTuple):
    """Wind parameters (Section 5, MODEL_NOTES 10-11).

    sigma: (6,) turbulence intensity per channel.   length_scale: (6,) ``L_i``, m.
    airspeed: () ``V_wind``, m/s.   noise_intensity: () ``S``.
    steady: () steady wind, N (forces) and N m (torques).
    gust_amp: (3,) gust amplitudes of ``W = steady + a cos(w t)``.   gust_freq: () ``w``, rad/s.
    """

    sigma: Array
    length_scale: Array
    airspeed: Array
    noise_intensity: Array
    steady: Array
    gust_amp: Array
    gust_freq: Array


def _rowsum(x: Array) -> Array:
    """Sum over axis 1 (the filter-order axis; a batch axis may follow) in a fixed order."""
    total = x[:, 0]
    for k in range(1, x.shape[1]):
        total = total + x[:, k]
    return total


def _companion(state: Array, coeffs: Array, u: Array) -> Array:
    """Controllable canonical form ``x' = A x + B u`` for one channel; ``coeffs`` low order first."""
    last = u - _rowsum(coeffs * state)
    return jnp.concatenate([state[:, 1:], last[:, None]], axis=1)


def _coefficients(q: Array, poly: tuple[float, ...], lead: int) -> Array:
    """Coefficients ``c_k q^(lead - k)`` for k = 0..n-1 along axis 1; q (m,) -> (m, n), (m, 1) -> (m, n, 1)."""
    return jnp.stack([poly[k] * q ** (lead - k) for k in range(len(poly))], axis=1)


def filter_coefficients(params: WindParams) -> tuple[Array, Array, Array, Array]:
    """Denominator and numerator coefficients of both filter orders, ``q = V_wind / L``."""
    q = params.airspeed / params.length_scale
    q2, q3 = q[jnp.array(SECOND_ORDER_CHANNELS)], q[jnp.array(THIRD_ORDER_CHANNELS)]
    den2, num2 = _coefficients(q2, TX_DEN, 2), _coefficients(q2, TX_NUM, 1)
    den3, num3 = _coefficients(q3, TJ_DEN, 3), _coefficients(q3, TJ_NUM, 2)
    return den2, num2, den3, num3


def wind_derivative(state: WindState, params: WindParams, noise: Array) -> WindState:
    """Filter state derivative; ``noise`` (6,) is the held white-noise sample of this step."""
    den2, _, den3, _ = filter_coefficients(params)
    return WindState(
        second=_companion(state.second, den2, noise[jnp.array(SECOND_ORDER_CHANNELS)]),
        third=_companion(state.third, den3, noise[jnp.array(THIRD_ORDER_CHANNELS)]),
    )


def turbulence(state: WindState, params: WindParams) -> Array:
    """Filter outputs ``sigma sqrt(q) N(s)/D(s) w`` for the six channels, (6,)."""
    _, num2, _, num3 = filter_coefficients(params)
    q = params.airspeed / params.length_scale
    raw = jnp.concatenate([_rowsum(num2 * state.second), _rowsum(num3 * state.third)])
    return params.sigma * jnp.sqrt(q) * raw[jnp.asarray(CHANNEL_ORDER)]


def steady_gust(t: Array, params: WindParams) -> Array:
    """Steady wind plus gust ``[W_x, W_y, W_z]`` (= ``[W_phi, W_theta, W_psi]``) at time t, (3,)."""
    return params.steady + params.gust_amp * cos(params.gust_freq * t)


def disturbance(
    t: Array, state: WindState, params: WindParams, drag: Array, rot_drag: Array, coupling: str
) -> tuple[Array, Array]:
    """Body-frame disturbance force ``d_f`` (3,) N and torque ``d_m`` (3,) N m (MODEL_NOTES 11-12).

    ``coupling="drag"``: the filter output is a gust velocity (m/s, rad/s) acting through the
    friction ``K_t``, ``K_r``; ``coupling="force"``: the output is used as N and N m.
    """
    gust = steady_gust(t, params)
    turb = turbulence(state, params)
    if coupling == "drag":
        return gust + drag * turb[:3], gust + rot_drag * turb[3:]
    if coupling == "force":
        return gust + turb[:3], gust + turb[3:]
    raise ValueError(f"unknown turbulence coupling {coupling!r}")


def zero_state(dtype=jnp.float32) -> WindState:
    """Filters at rest."""
    return WindState(second=jnp.zeros((2, 2), dtype), third=jnp.zeros((4, 3), dtype))


def stationary_rms(params: WindParams) -> np.ndarray:
    """Exact stationary output RMS of each channel from the Lyapunov equation, (6,) (NumPy, float64)."""
    import scipy.linalg  # local: only needed for analysis

    den2, num2, den3, num3 = (np.asarray(a, dtype=float) for a in filter_coefficients(params))
    q = np.asarray(params.airspeed, float) / np.asarray(params.length_scale, float)
    s_int = float(params.noise_intensity)
    out = []
    for den, num in ((den2, num2), (den3, num3)):
        for a_row, c_row in zip(den, num):
            n = len(a_row)
            a = np.eye(n, k=1)
            a[-1] = -a_row
            b = np.zeros((n, 1))
            b[-1, 0] = 1.0
            p = scipy.linalg.solve_continuous_lyapunov(a, -s_int * b @ b.T)
            out.append(float(np.sqrt(c_row @ p @ c_row)))
    raw = np.array(out)[CHANNEL_ORDER]
    return np.asarray(params.sigma, float) * np.sqrt(q) * raw
