"""A Numba implementation of ``landing_jax.closed_loop``: per-sample scalar code, ``prange`` over samples.

The peer a performance-minded user would write instead of the engine (docs/performance.md): the same closed loop as
``numpy_loop.py`` (vessel under waves, wind shaping filters driven by white noise held over each step, the
RPC approach and the RAC descent with the mission's dwell/time trigger, saturation, fixed-step RK4,
touchdown at the interpolated crossing of ``z_touchdown``, divergence checks, samples stopping once
landed, diverged or at their time limit), written as scalar code per sample:

* ``@njit(fastmath=True, parallel=True)`` with a ``prange`` over samples; each sample runs all its steps
  in one thread. 3-vectors are Numba tuples (registers), the only arrays are the sample's five 78-element
  work rows allocated once per sample (state, stage slope, stage state, RK4 sum, next state): no
  temporaries in the inner loop.
* The per-step turbulence noise is drawn INSIDE the loop with the engine's counter-based draw
  (``landing_jax.rng.step_normals``: threefry2x32 on the sample's two key words, ``fold_in`` of the step
  index, six ``random_bits`` counters, uniform on [nextafter(-1, 0), 1), ``sqrt(2) erfinv``), ported here
  word for word (``threefry2x32``, ``step_normals``), so a sample's noise depends on its key and step only,
  never on thread scheduling. ``erfinv`` is XLA's float32 polynomial (Giles 2010) evaluated in float32 with
  the C library's ``log1pf``; XLA uses its own ``log1p``, so a draw can differ from the engine's in the last
  float32 bit (measured by ``benchmarks/test_numba_loop.py``; it moves a landing point by far less than the
  comparison's tolerance).
* Set-up outside the kernel, like ``numpy_loop``: the per-sample random numbers that are drawn once (wave
  phases, dispersed plant, noise keys: the engine's own functions via ``numpy_loop.sample_randoms``) and the
  initial state (``numpy_loop.NumpyLoop.initial``, a vectorised one-off).

Parameters travel as one flat array in the run's dtype (``pack``), so a float32 run computes in float32
(every literal is cast with the dtype's own type). Modes: "mission", "rpc", "rac"; ``noise_substeps`` 1.
"""

from __future__ import annotations

import collections
import math
import time

import numpy as np

from landing_jax import closed_loop as cl
from landing_jax.baselines import numpy_loop as nl
from landing_jax.control.rpc import _CLIP

# ------------------------------------------------------------------------------------------------------
# The flat parameter vector: names in order; ``pack`` fills it from a NumpyLoop (same values as the
# NumPy baseline, which matches the engine to round-off).

PARAM_NAMES = (
    # vessel (eqs. 4-5) with the ratios the NumPy loop forms in every call
    "m22_m11", "d11_m11", "th0_m11", "m11_m22", "d22_m22", "th1_m22", "m11m22_m33", "d33_m33", "th2_m33",
    "wa0", "wa1", "wa2", "wf0", "wf1", "wf2", "da0", "da1", "df0", "df1", "vi0", "vi1", "vi2",
    "rdist0", "rdist1", "rdist2",
    # wind: second-order (x, roll) and third-order (y, z, pitch, yaw) filter coefficients, gains
    "num2_00", "num2_01", "num2_10", "num2_11", "den2_00", "den2_01", "den2_10", "den2_11",
    "num3_00", "num3_01", "num3_02", "num3_10", "num3_11", "num3_12", "num3_20", "num3_21", "num3_22",
    "num3_30", "num3_31", "num3_32",
    "den3_00", "den3_01", "den3_02", "den3_10", "den3_11", "den3_12", "den3_20", "den3_21", "den3_22",
    "den3_30", "den3_31", "den3_32",
    "tg0", "tg1", "tg2", "tg3", "tg4", "tg5", "steady", "ga0", "ga1", "ga2", "gust_freq", "noise_scale",
    "gravity",
    # RPC
    "psp0", "psp1", "psp2", "sin_yaw", "cos_yaw", "yaw_sp", "max_tilt", "k1", "k2", "k3", "k4",
    "kc1", "kc2", "kc3", "kc4", "k_sigma", "k_m", "k_d1", "k_eps", "k_I", "k_d2", "beta_sigma", "beta_eps",
    "beta_m", "beta_I", "beta_d1", "beta_d2", "kappa1", "kappa2", "omega_n", "damping_ratio",
    # RAC
    "k5", "k6", "k7", "k8", "kc5", "kc6", "kc7", "kc8", "k_l", "k_n", "k_d3", "k_a", "k_b", "k_d4",
    "beta_l", "beta_n", "beta_d3", "beta_a", "beta_b", "beta_d4", "kappa3", "kappa4",
    # saturation, switches, mission
    "thrust_min", "thrust_max", "torque_max", "adapt", "z_touchdown", "time_limit", "dwell_tolerance",
    "dwell_time", "trigger_timeout", "trigger_time", "use_dwell", "dt", "w_16", "w_13",
)
IX = {name: i for i, name in enumerate(PARAM_NAMES)}
IXT = collections.namedtuple("ParamIndex", PARAM_NAMES)(*range(len(PARAM_NAMES)))
# per-sample values: the dispersed plant and the wave phases
SAMPLE_NAMES = ("mass", "in0", "in1", "in2", "dr0", "dr1", "dr2", "rdr0", "rdr1", "rdr2", "wp0", "wp1", "wp2")
N_SAMPLE = len(SAMPLE_NAMES)
# outputs per sample (float): touchdown time, position, velocity, euler, vessel euler; descent time and
# position; dwell; end time
OUT_NAMES = ("td_time", "tdp0", "tdp1", "tdp2", "tdv0", "tdv1", "tdv2", "tde0", "tde1", "tde2",
             "tdve0", "tdve1", "tdve2", "descent_time", "dp0", "dp1", "dp2", "dwell", "end_time")
N_OUT = len(OUT_NAMES)


def pack(loop: nl.NumpyLoop) -> np.ndarray:
    """The flat parameter vector (len(PARAM_NAMES),) in the run's dtype."""
    p, dt = loop.p, loop.dtype
    vp, w, g, a, b, m = p.vessel, p.wind, p.rpc, p.rac, p.bounds, p.mission
    m11, m22, m33 = vp.inertia
    d11, d22, d33 = vp.damping
    v = dict(m22_m11=m22 / m11, d11_m11=d11 / m11, th0_m11=vp.thrust[0] / m11, m11_m22=m11 / m22,
             d22_m22=d22 / m22, th1_m22=vp.thrust[1] / m22, m11m22_m33=(m11 - m22) / m33, d33_m33=d33 / m33,
             th2_m33=vp.thrust[2] / m33, steady=w.steady, gust_freq=w.gust_freq, noise_scale=loop.noise_scale,
             gravity=p.quad.gravity, sin_yaw=np.sin(g.yaw_setpoint), cos_yaw=np.cos(g.yaw_setpoint),
             yaw_sp=g.yaw_setpoint, adapt=p.adapt_disturbance, z_touchdown=p.z_touchdown, dt=loop.dt,
             w_16=loop.weights[0], w_13=loop.weights[1])
    for i in range(3):
        v[f"wa{i}"], v[f"wf{i}"], v[f"vi{i}"] = vp.wave_accel[i], vp.wave_freq[i], vp.inertia[i]
        v[f"rdist{i}"], v[f"ga{i}"], v[f"psp{i}"] = vp.rot_dist[i], w.gust_amp[i], g.position_setpoint[i]
    for i in range(2):
        v[f"da{i}"], v[f"df{i}"] = vp.dist_amp[i], vp.dist_freq[i]
    for f in range(2):
        for j in range(2):
            v[f"num2_{f}{j}"], v[f"den2_{f}{j}"] = loop.num2[f, j], loop.den2[f, j]
    for f in range(4):
        for j in range(3):
            v[f"num3_{f}{j}"], v[f"den3_{f}{j}"] = loop.num3[f, j], loop.den3[f, j]
    for c in range(6):
        v[f"tg{c}"] = loop.turb_gain[c, 0]
    for name in ("max_tilt", "k1", "k2", "k3", "k4", "kc1", "kc2", "kc3", "kc4", "k_sigma", "k_m", "k_d1",
                 "k_eps", "k_I", "k_d2", "beta_sigma", "beta_eps", "beta_m", "beta_I", "beta_d1", "beta_d2",
                 "kappa1", "kappa2", "omega_n", "damping_ratio"):
        v[name] = getattr(g, name)
    for name in ("k5", "k6", "k7", "k8", "kc5", "kc6", "kc7", "kc8", "k_l", "k_n", "k_d3", "k_a", "k_b", "k_d4",
                 "beta_l", "beta_n", "beta_d3", "beta_a", "beta_b", "beta_d4", "kappa3", "kappa4"):
        v[name] = getattr(a, name)
    v.update(thrust_min=b.thrust_min, thrust_max=b.thrust_max, torque_max=b.torque_max, time_limit=m.time_limit,
             dwell_tolerance=m.dwell_tolerance, dwell_time=m.dwell_time, trigger_timeout=m.trigger_timeout,
             trigger_time=m.trigger_time, use_dwell=m.use_dwell)
    missing = set(PARAM_NAMES) - set(v)
    assert not missing, missing
    return np.array([dt.type(v[name]) for name in PARAM_NAMES], dt)


def pack_samples(randoms: nl.Randoms, dtype) -> np.ndarray:
    """(B, N_SAMPLE): mass, inertia, drag, rotational drag of the dispersed plant, and the wave phases."""
    r = randoms
    cols = [r.mass[None], r.inertia, r.drag, r.rot_drag, r.wave_phase]
    return np.ascontiguousarray(np.concatenate(cols, axis=0).T.astype(dtype))


# ------------------------------------------------------------------------------------------------------
# The kernels (compiled on first use, one per dtype / mode / turbulence coupling).

_KERNELS: dict = {}
# fastmath=True less "nnan"/"ninf": with those LLVM may assume every value finite and fold away the
# divergence test (isfinite, comparisons with NaN); the rest (reassociation, contraction, reciprocals,
# approximate functions, no signed zeros) is what fastmath=True gives.
FAST = {"nsz", "arcp", "contract", "afn", "reassoc"}
COMPILE_S: dict = {}


def _build(dtype_name: str, mission: bool, drag_coupling: bool, hardware_fma: bool = False):  # noqa: C901
    """v1's kernel and the noise port (one closed loop, written out). ``hardware_fma``: the draw's float32
    multiply-adds as one FMA instruction (LLVM ``contract``; what XLA's CPU code does) instead of v1's float64
    emulation; v2 draws with it."""
    import numba as nb

    F = np.float32 if dtype_name == "float32" else np.float64
    jit = nb.njit(fastmath=FAST, error_model="numpy")
    U = np.uint64
    M32 = U(0xFFFFFFFF)
    ROT = (U(13), U(15), U(26), U(6), U(17), U(29), U(16), U(24))
    PARITY = U(0x1BD11BDA)
    LO = np.nextafter(np.float32(-1.0), np.float32(0.0))
    SPAN = np.float32(1.0) - LO
    ONE_F32, ULP23 = np.float32(1.0), np.float32(2.0**-23)
    SQRT2 = np.float32(np.sqrt(2.0))
    A = tuple(np.float32(c) for c in (2.81022636e-08, 3.43273939e-07, -3.5233877e-06, -4.39150654e-06,
                                      0.00021858087, -0.00125372503, -0.00417768164, 0.246640727, 1.50140941))
    B = tuple(np.float32(c) for c in (-0.000200214257, 0.000100950558, 0.00134934322, -0.00367342844,
                                      0.00573950773, -0.0076224613, 0.00943887047, 1.00167406, 2.83297682))
    F5, F25, F3 = np.float32(5.0), np.float32(2.5), np.float32(3.0)
    INF32 = np.float32(np.inf)
    ZERO, ONE, HALF, TWO = F(0.0), F(1.0), F(0.5), F(2.0)
    CLIP = F(_CLIP)
    TILT, DEPTH = F(cl.DIVERGENCE_TILT_RAD), F(cl.DIVERGENCE_DEPTH_M)
    RUNNING, LANDED, DIVERGED = cl.RUNNING, cl.LANDED, cl.DIVERGED
    P_ = IXT  # a named tuple of ints: Numba freezes it, so every P[P_.name] has a constant index

    # --- the engine's counter-based draw (landing_jax.rng), words held in uint64 and masked to 32 bits
    @nb.njit(fastmath=False)
    def threefry2x32(k1, k2, x1, x2):
        k3 = k1 ^ k2 ^ PARITY
        x1 = (x1 + k1) & M32
        x2 = (x2 + k2) & M32
        for r in range(5):
            base = 4 * (r % 2)
            for j in range(4):
                d = ROT[base + j]
                x1 = (x1 + x2) & M32
                x2 = (((x2 << d) | (x2 >> (U(32) - d))) & M32) ^ x1
            ka = k2 if r % 3 == 0 else (k3 if r % 3 == 1 else k1)  # ks[(r + 1) % 3]
            kb = k3 if r % 3 == 0 else (k1 if r % 3 == 1 else k2)  # ks[(r + 2) % 3]
            x1 = (x1 + ka) & M32
            x2 = (x2 + kb + U(r + 1)) & M32
        return x1, x2

    D = np.float64
    LOG1P_NUM = tuple(np.float32(c) for c in (4.5270000862445199635E-5, 4.9854102823193375972E-1,
                                              6.5787325942061044846E0, 2.9911919328553073277E1,
                                              6.0949667980987787057E1, 5.7112963590585538103E1,
                                              2.0039553499201281259E1))
    LOG1P_DEN = tuple(np.float32(c) for c in (1.0, 1.5062909083469192198E1, 8.3047565967967209469E1,
                                              2.2176239823732856465E2, 3.0909872225312059774E2,
                                              2.1642788614495947685E2, 6.0118660497603843919E1))
    LOG_P = tuple(np.float32(c) for c in (7.0376836292E-2, -1.1514610310E-1, 1.1676998740E-1, -1.2420140846E-1,
                                          1.4249322787E-1, -1.6668057665E-1, 2.0000714765E-1, -2.4999993993E-1,
                                          3.3333331174E-1))
    LOG_Q1, LOG_Q2 = np.float32(-2.12194440e-4), np.float32(0.693359375)
    SQRTHF, SMALL = np.float32(0.707106781186547524), np.float32(0.41421356237309504880)
    MIN_NORM = np.float32(1.17549435e-38)
    HALF32, ZERO32 = np.float32(0.5), np.float32(0.0)

    if hardware_fma:
        @nb.njit(fastmath={"contract"})
        def fma32(a, b, c):
            """a * b + c rounded once to float32: one FMA instruction where the CPU has one (XLA's CPU code)."""
            return a * b + c
    else:
        @nb.njit(fastmath=False)
        def fma32(a, b, c):
            """a * b + c rounded once to float32 (exact product and sum in float64; XLA's CPU code uses FMAs)."""
            return np.float32(D(a) * D(b) + D(c))

    @nb.njit(fastmath=False)
    def log32(x):
        """XLA's CPU float32 log (Cephes' logf as vectorised in XLA): frexp, then a degree-8 polynomial."""
        x = max(x, MIN_NORM)
        mant, expo = math.frexp(D(x))  # exact: the bits' (mantissa | 0x3F000000, exponent - 126)
        e = np.float32(expo)
        x = np.float32(mant)
        tmp = x if x < SQRTHF else ZERO32
        e = e - (ONE_F32 if x < SQRTHF else ZERO32)
        x = (x - ONE_F32) + tmp
        x2 = x * x
        x3 = x2 * x
        y = fma32(fma32(LOG_P[0], x, LOG_P[1]), x, LOG_P[2])
        y1 = fma32(fma32(LOG_P[3], x, LOG_P[4]), x, LOG_P[5])
        y2 = fma32(fma32(LOG_P[6], x, LOG_P[7]), x, LOG_P[8])
        y = fma32(fma32(y, x3, y1), x3, y2) * x3
        y = fma32(e, LOG_Q1, y)
        x = fma32(x2, -HALF32, x)
        return fma32(e, LOG_Q2, x + y)

    @nb.njit(fastmath=False)
    def log1p32(x):
        """XLA's float32 log1p: Cephes' rational function for |x| < sqrt(2) - 1, else log(1 + x)."""
        if abs(x) < SMALL:
            num = ZERO32
            for c in LOG1P_NUM:
                num = fma32(num, x, c)
            den = ZERO32
            for c in LOG1P_DEN:
                den = fma32(den, x, c)
            x2 = x * x
            small = (x * x2) * (num / den)
            return x + fma32(-HALF32, x2, small)
        return log32(ONE_F32 + x)

    @nb.njit(fastmath=False)
    def normal_of_bits(bits):
        m = (bits >> U(9)) & U(0x7FFFFF)
        u = np.float32(m) * ULP23  # exactly bitcast((bits >> 9) | 0x3F800000) - 1
        u = max(LO, u * SPAN + LO)
        w = -log1p32(-u * u)  # erfinv: XLA's float32 polynomial (Giles 2010)
        if w < F5:
            w = w - F25
            p = A[0]
            for i in range(1, 9):
                p = fma32(p, w, A[i])
        else:
            w = np.sqrt(w) - F3
            p = B[0]
            for i in range(1, 9):
                p = fma32(p, w, B[i])
        x = p * u
        if abs(u) == ONE_F32:
            x = u * INF32
        return SQRT2 * x

    @nb.njit(fastmath=False)
    def step_normals(k1, k2, i):
        """The six float32 normals of step i (``rng.step_normals``)."""
        f1, f2 = threefry2x32(k1, k2, U(0), U(i) & M32)
        b0 = threefry2x32(f1, f2, U(0), U(0))
        b1 = threefry2x32(f1, f2, U(0), U(1))
        b2 = threefry2x32(f1, f2, U(0), U(2))
        b3 = threefry2x32(f1, f2, U(0), U(3))
        b4 = threefry2x32(f1, f2, U(0), U(4))
        b5 = threefry2x32(f1, f2, U(0), U(5))
        return (normal_of_bits(b0[0] ^ b0[1]), normal_of_bits(b1[0] ^ b1[1]), normal_of_bits(b2[0] ^ b2[1]),
                normal_of_bits(b3[0] ^ b3[1]), normal_of_bits(b4[0] ^ b4[1]), normal_of_bits(b5[0] ^ b5[1]))

    # --- small vector helpers (tuples: registers, no allocation)
    from landing_jax.baselines.numba_kernel import vector_helpers  # numba_kernel imports nothing of this module

    cross, norm3, bl3, bl1, clip, mv = vector_helpers(jit, ZERO)

    @jit
    def rotation(e0, e1, e2):
        sphi, cphi, sth, cth, spsi, cpsi = np.sin(e0), np.cos(e0), np.sin(e1), np.cos(e1), np.sin(e2), np.cos(e2)
        return (cth * cpsi, sth * cpsi * sphi - spsi * cphi, sth * cpsi * cphi + spsi * sphi,
                cth * spsi, sth * spsi * sphi + cpsi * cphi, sth * spsi * cphi - cpsi * sphi,
                -sth, cth * sphi, cth * cphi)

    @jit
    def v3(y, i):
        return (y[i], y[i + 1], y[i + 2])

    @jit
    def field(t, y, dy, noise, phase, P, smp):
        """dy/dt of the (78,) state y into dy; returns the relative (position, velocity, euler)."""
        q_pos, q_eul, q_vel, q_om = v3(y, 0), v3(y, 3), v3(y, 6), v3(y, 9)
        v_pos, v_eul, v_vel, v_om = v3(y, 12), v3(y, 15), v3(y, 18), v3(y, 21)
        # vessel nominal acceleration
        u, v, r = v_vel[0], v_vel[1], v_om[2]
        wave0 = P[P_.wa0] * np.sin(P[P_.wf0] * t + smp[10])
        wave1 = P[P_.wa1] * np.sin(P[P_.wf1] * t + smp[11])
        wave2 = P[P_.wa2] * np.sin(P[P_.wf2] * t + smp[12])
        v_bar = (P[P_.m22_m11] * v * r - P[P_.d11_m11] * u + P[P_.th0_m11],
                 -P[P_.m11_m22] * u * r - P[P_.d22_m22] * v + P[P_.th1_m22], wave0)
        om_bar = (wave1, wave2, P[P_.m11m22_m33] * u * v - P[P_.d33_m33] * r + P[P_.th2_m33])
        # relative kinematics
        rot1 = rotation(q_eul[0], q_eul[1], q_eul[2])
        rot2 = rotation(v_eul[0], v_eul[1], v_eul[2])
        quad_velocity = mv(rot1, q_vel)
        s1p, c1p, t1t = np.sin(q_eul[0]), np.cos(q_eul[0]), np.tan(q_eul[1])
        sec1 = ONE / np.cos(q_eul[1])
        sphi, cphi, sth, cth = s1p, c1p, np.sin(q_eul[1]), np.cos(q_eul[1])
        s2p, c2p, tth, secth = np.sin(v_eul[0]), np.cos(v_eul[0]), np.tan(v_eul[1]), ONE / np.cos(v_eul[1])
        quad_euler_rate = (q_om[0] + s1p * t1t * q_om[1] + c1p * t1t * q_om[2], c1p * q_om[1] - s1p * q_om[2],
                           s1p * sec1 * q_om[1] + c1p * sec1 * q_om[2])
        rr2 = (ONE, s2p * tth, c2p * tth, ZERO, c2p, -s2p, ZERO, s2p * secth, c2p * secth)
        vessel_euler_rate = mv(rr2, v_om)
        rinv = (ONE, ZERO, -sth, ZERO, cphi, sphi * cth, ZERO, -sphi, cphi * cth)
        dphi, dth = quad_euler_rate[0], quad_euler_rate[1]
        rinv_dot = (ZERO, ZERO, -cth * dth, ZERO, -sphi * dphi, cphi * cth * dphi - sphi * sth * dth,
                    ZERO, -cphi * dphi, -sphi * cth * dphi - cphi * sth * dth)
        cvv = cross(v_om, v_vel)
        vessel_accel = mv(rot2, (cvv[0] + v_bar[0], cvv[1] + v_bar[1], cvv[2] + v_bar[2]))
        vdphi, vdth = vessel_euler_rate[0], vessel_euler_rate[1]
        dtan = vdth * (ONE + tth * tth)
        dsec = secth * tth * vdth
        w1, w2 = v_om[1], v_om[2]
        rdo = ((c2p * vdphi * tth + s2p * dtan) * w1 + (-s2p * vdphi * tth + c2p * dtan) * w2,
               -s2p * vdphi * w1 - c2p * vdphi * w2,
               (c2p * vdphi * secth + s2p * dsec) * w1 + (-s2p * vdphi * secth + c2p * dsec) * w2)
        rob = mv(rr2, om_bar)
        a1 = mv(rinv_dot, vessel_euler_rate)
        a2 = mv(rinv, (rdo[0] + rob[0], rdo[1] + rob[1], rdo[2] + rob[2]))
        vessel_rate_accel = (a1[0] + a2[0], a1[1] + a2[1], a1[2] + a2[2])
        vessel_velocity = mv(rot2, v_vel)
        vel = (quad_velocity[0] - vessel_velocity[0], quad_velocity[1] - vessel_velocity[1],
               quad_velocity[2] - vessel_velocity[2])
        eul = (q_eul[0] - v_eul[0], q_eul[1] - v_eul[1], q_eul[2] - v_eul[2])
        pos = (q_pos[0] - v_pos[0], q_pos[1] - v_pos[1], q_pos[2] - v_pos[2])
        cos_tilt = np.cos(q_eul[0]) * np.cos(q_eul[1])
        w = q_om
        lo_t, hi_t, tq = P[P_.thrust_min], P[P_.thrust_max], P[P_.torque_max]
        adapt = P[P_.adapt]
        if phase == 0:  # RPC, the approach
            for j in range(64, 78):
                dy[j] = ZERO
            k1 = P[P_.k1]
            drag_est, mass_est, fb, awf = v3(y, 40), y[43], y[44], v3(y, 45)
            x1, x2, rd, inertia, tb, awt = v3(y, 48), v3(y, 51), v3(y, 54), v3(y, 57), y[60], v3(y, 61)
            s1 = (vel[0] + k1 * (pos[0] - P[P_.psp0]), vel[1] + k1 * (pos[1] - P[P_.psp1]),
                  vel[2] + k1 * (pos[2] - P[P_.psp2]))
            f1 = (-quad_velocity[0], -quad_velocity[1], -quad_velocity[2])
            phi1 = (k1 * vel[0] - ZERO - vessel_accel[0], k1 * vel[1] - ZERO - vessel_accel[1],
                    k1 * vel[2] - P[P_.gravity] - vessel_accel[2])
            gamma1 = bl3(fb, s1, P[P_.kappa1])
            k2, kc1 = P[P_.k2], P[P_.kc1]
            pi = (-k2 * s1[0] + kc1 * awf[0] - f1[0] * drag_est[0] - phi1[0] * mass_est - gamma1[0],
                  -k2 * s1[1] + kc1 * awf[1] - f1[1] * drag_est[1] - phi1[1] * mass_est - gamma1[1],
                  -k2 * s1[2] + kc1 * awf[2] - f1[2] * drag_est[2] - phi1[2] * mass_est - gamma1[2])
            thrust_cmd = pi[2] / cos_tilt
            # desired attitude
            mag = norm3(pi)
            if not mag > ZERO:
                mag = ONE
            sy, cy, mt = P[P_.sin_yaw], P[P_.cos_yaw], P[P_.max_tilt]
            roll = np.arcsin(clip((pi[0] * sy - pi[1] * cy) / mag, -CLIP, CLIP))
            roll = clip(roll, -mt, mt)
            pitch_arg = (pi[0] * cy + pi[1] * sy) / (mag * np.cos(roll))
            pitch = clip(np.arcsin(clip(pitch_arg, -CLIP, CLIP)), -mt, mt)
            eta_d = (roll, pitch, P[P_.yaw_sp])
            zeta, wn, k3 = P[P_.damping_ratio], P[P_.omega_n], P[P_.k3]
            c2, wn2 = -TWO * zeta * wn, wn * wn
            x2_dot = (c2 * x2[0] - wn2 * (x1[0] - eta_d[0]), c2 * x2[1] - wn2 * (x1[1] - eta_d[1]),
                      c2 * x2[2] - wn2 * (x1[2] - eta_d[2]))
            att_err = (q_eul[0] - eta_d[0], q_eul[1] - eta_d[1], q_eul[2] - eta_d[2])
            are = (quad_euler_rate[0] - x2[0], quad_euler_rate[1] - x2[1], quad_euler_rate[2] - x2[2])
            r2 = mv(rinv, (are[0] + k3 * att_err[0], are[1] + k3 * att_err[1], are[2] + k3 * att_err[2]))
            b1 = mv(rinv, (k3 * are[0] - x2_dot[0], k3 * are[1] - x2_dot[1], k3 * are[2] - x2_dot[2]))
            b2 = mv(rinv_dot, (k3 * att_err[0] - x2[0], k3 * att_err[1] - x2[1], k3 * att_err[2] - x2[2]))
            vv = (b1[0] + b2[0], b1[1] + b2[1], b1[2] + b2[2])
            cwi = cross(w, (w[0] * inertia[0], w[1] * inertia[1], w[2] * inertia[2]))
            cwr = cross(w, r2)
            gamma2 = bl3(tb, r2, P[P_.kappa2])
            k4, kc3 = P[P_.k4], P[P_.kc3]
            torque_cmd = (-k4 * r2[0] + kc3 * awt[0] - (-cwi[0] + vv[0] * inertia[0]) + w[0] * rd[0] - gamma2[0],
                          -k4 * r2[1] + kc3 * awt[1] - (-cwi[1] + vv[1] * inertia[1]) + w[1] * rd[1] - gamma2[1],
                          -k4 * r2[2] + kc3 * awt[2] - (-cwi[2] + vv[2] * inertia[2]) + w[2] * rd[2] - gamma2[2])
            thrust = clip(thrust_cmd, lo_t, hi_t)
            torque = (clip(torque_cmd[0], -tq, tq), clip(torque_cmd[1], -tq, tq), clip(torque_cmd[2], -tq, tq))
            ks, bs, km, bm = P[P_.k_sigma], P[P_.beta_sigma], P[P_.k_m], P[P_.beta_m]
            for j in range(3):
                dy[40 + j] = ks * (f1[j] * s1[j] - bs * drag_est[j])
            dy[43] = km * ((phi1[0] * s1[0] + phi1[1] * s1[1] + phi1[2] * s1[2]) - bm * mass_est)
            dy[44] = adapt * P[P_.k_d1] * (norm3(s1) - P[P_.beta_d1] * fb)
            kc2, dth_ = P[P_.kc2], thrust - thrust_cmd
            dy[45] = -kc2 * awf[0] + rot1[2] * dth_
            dy[46] = -kc2 * awf[1] + rot1[5] * dth_
            dy[47] = -kc2 * awf[2] + rot1[8] * dth_
            ke, be, kI, bI, kc4 = P[P_.k_eps], P[P_.beta_eps], P[P_.k_I], P[P_.beta_I], P[P_.kc4]
            for j in range(3):
                dy[48 + j] = x2[j]
                dy[51 + j] = x2_dot[j]
                dy[54 + j] = ke * (-w[j] * r2[j] - be * rd[j])
                dy[57 + j] = kI * ((w[j] * cwr[j] + vv[j] * r2[j]) - bI * inertia[j])
                dy[61 + j] = -kc4 * awt[j] + (torque[j] - torque_cmd[j])
            dy[60] = adapt * P[P_.k_d2] * (norm3(r2) - P[P_.beta_d2] * tb)
        else:  # RAC, the descent
            for j in range(40, 64):
                dy[j] = ZERO
            drag_est, mass_est, fb, awf = y[64], y[65], y[66], y[67]
            rd, inertia, tb, awt = v3(y, 68), v3(y, 71), y[74], v3(y, 75)
            k5, k7 = P[P_.k5], P[P_.k7]
            s3 = vel[2] + k5 * pos[2]
            f3 = -quad_velocity[2]
            phi3 = k5 * vel[2] - P[P_.gravity] - vessel_accel[2]
            gamma3 = bl1(fb, s3, P[P_.kappa3])
            thrust_cmd = (-P[P_.k6] * s3 + P[P_.kc5] * awf - f3 * drag_est - phi3 * mass_est - gamma3) / cos_tilt
            rate_err = (quad_euler_rate[0] - vessel_euler_rate[0], quad_euler_rate[1] - vessel_euler_rate[1],
                        quad_euler_rate[2] - vessel_euler_rate[2])
            r4 = mv(rinv, (rate_err[0] + k7 * eul[0], rate_err[1] + k7 * eul[1], rate_err[2] + k7 * eul[2]))
            b1 = mv(rinv_dot, (k7 * eul[0], k7 * eul[1], k7 * eul[2]))
            b2 = mv(rinv, (k7 * rate_err[0], k7 * rate_err[1], k7 * rate_err[2]))
            vv = (b1[0] + b2[0] - vessel_rate_accel[0], b1[1] + b2[1] - vessel_rate_accel[1],
                  b1[2] + b2[2] - vessel_rate_accel[2])
            cwi = cross(w, (w[0] * inertia[0], w[1] * inertia[1], w[2] * inertia[2]))
            cwr = cross(w, r4)
            gamma4 = bl3(tb, r4, P[P_.kappa4])
            k8, kc7 = P[P_.k8], P[P_.kc7]
            torque_cmd = (-k8 * r4[0] + kc7 * awt[0] - (-cwi[0] + vv[0] * inertia[0]) + w[0] * rd[0] - gamma4[0],
                          -k8 * r4[1] + kc7 * awt[1] - (-cwi[1] + vv[1] * inertia[1]) + w[1] * rd[1] - gamma4[1],
                          -k8 * r4[2] + kc7 * awt[2] - (-cwi[2] + vv[2] * inertia[2]) + w[2] * rd[2] - gamma4[2])
            thrust = clip(thrust_cmd, lo_t, hi_t)
            torque = (clip(torque_cmd[0], -tq, tq), clip(torque_cmd[1], -tq, tq), clip(torque_cmd[2], -tq, tq))
            dy[64] = P[P_.k_l] * (f3 * s3 - P[P_.beta_l] * drag_est)
            dy[65] = P[P_.k_n] * (phi3 * s3 - P[P_.beta_n] * mass_est)
            dy[66] = adapt * P[P_.k_d3] * (abs(s3) - P[P_.beta_d3] * fb)
            dy[67] = -P[P_.kc6] * awf + (thrust - thrust_cmd)
            ka, ba, kb, bb, kc8 = P[P_.k_a], P[P_.beta_a], P[P_.k_b], P[P_.beta_b], P[P_.kc8]
            for j in range(3):
                dy[68 + j] = ka * (-w[j] * r4[j] - ba * rd[j])
                dy[71 + j] = kb * ((w[j] * cwr[j] + vv[j] * r4[j]) - bb * inertia[j])
                dy[75 + j] = -kc8 * awt[j] + (torque[j] - torque_cmd[j])
            dy[74] = adapt * P[P_.k_d4] * (norm3(r4) - P[P_.beta_d4] * tb)
        # wind: filter outputs, turbulence, gust (MODEL_NOTES 11-12)
        raw_x = P[P_.num2_00] * y[24] + P[P_.num2_01] * y[25]
        raw_roll = P[P_.num2_10] * y[26] + P[P_.num2_11] * y[27]
        raw_y = P[P_.num3_00] * y[28] + P[P_.num3_01] * y[29] + P[P_.num3_02] * y[30]
        raw_z = P[P_.num3_10] * y[31] + P[P_.num3_11] * y[32] + P[P_.num3_12] * y[33]
        raw_pitch = P[P_.num3_20] * y[34] + P[P_.num3_21] * y[35] + P[P_.num3_22] * y[36]
        raw_yaw = P[P_.num3_30] * y[37] + P[P_.num3_31] * y[38] + P[P_.num3_32] * y[39]
        turb = (P[P_.tg0] * raw_x, P[P_.tg1] * raw_y, P[P_.tg2] * raw_z, P[P_.tg3] * raw_roll,
                P[P_.tg4] * raw_pitch, P[P_.tg5] * raw_yaw)
        cg = np.cos(P[P_.gust_freq] * t)
        steady = P[P_.steady]
        gust = (steady + P[P_.ga0] * cg, steady + P[P_.ga1] * cg, steady + P[P_.ga2] * cg)
        mass = smp[0]
        inr = (smp[1], smp[2], smp[3])
        drag = (smp[4], smp[5], smp[6])
        rdrag = (smp[7], smp[8], smp[9])
        if drag_coupling:
            fd = (gust[0] + drag[0] * turb[0], gust[1] + drag[1] * turb[1], gust[2] + drag[2] * turb[2])
            td = (gust[0] + rdrag[0] * turb[3], gust[1] + rdrag[1] * turb[4], gust[2] + rdrag[2] * turb[5])
        else:
            fd = (gust[0] + turb[0], gust[1] + turb[1], gust[2] + turb[2])
            td = (gust[0] + turb[3], gust[1] + turb[4], gust[2] + turb[5])
        # quadrotor, eqs. (1)-(2)
        g = P[P_.gravity]
        cqv = cross(q_om, q_vel)
        iw = (inr[0] * q_om[0], inr[1] * q_om[1], inr[2] * q_om[2])
        ciw = cross(q_om, iw)
        force = (ZERO, ZERO, thrust)
        for j in range(3):
            dy[j] = quad_velocity[j]
            dy[3 + j] = quad_euler_rate[j]
            dy[6 + j] = -cqv[j] + (force[j] - drag[j] * q_vel[j] + fd[j]) / mass - rot1[6 + j] * g
            dy[9 + j] = (torque[j] - rdrag[j] * q_om[j] + td[j] - ciw[j]) / inr[j]
        # vessel, eqs. (4)-(5)
        d_t = P[P_.da0] * np.sin(P[P_.df0] * t) + P[P_.da1] * np.sin(P[P_.df1] * t)
        for j in range(3):
            dy[12 + j] = vessel_velocity[j]
            dy[15 + j] = vessel_euler_rate[j]
        dy[18] = v_bar[0] + d_t / P[P_.vi0]
        dy[19] = v_bar[1] + d_t / P[P_.vi1]
        dy[20] = v_bar[2] + d_t
        dy[21] = om_bar[0] + P[P_.rdist0]
        dy[22] = om_bar[1] + P[P_.rdist1]
        dy[23] = om_bar[2] + P[P_.rdist2] / P[P_.vi2]
        # wind filters, controllable canonical form; noise channels x, roll (2nd order), y, z, pitch, yaw
        dy[24] = y[25]
        dy[25] = noise[0] - (P[P_.den2_00] * y[24] + P[P_.den2_01] * y[25])
        dy[26] = y[27]
        dy[27] = noise[3] - (P[P_.den2_10] * y[26] + P[P_.den2_11] * y[27])
        ch = (1, 2, 4, 5)
        for f in range(4):
            o = 28 + 3 * f
            dy[o] = y[o + 1]
            dy[o + 1] = y[o + 2]
            dy[o + 2] = noise[ch[f]] - (P[P_.den3_00 + 3 * f] * y[o] + P[P_.den3_01 + 3 * f] * y[o + 1]
                                        + P[P_.den3_02 + 3 * f] * y[o + 2])
        return pos, vel, eul

    @jit
    def relative_state(y):
        r1 = rotation(y[3], y[4], y[5])
        r2 = rotation(y[15], y[16], y[17])
        qv = mv(r1, v3(y, 6))
        vv = mv(r2, v3(y, 18))
        return ((y[0] - y[12], y[1] - y[13], y[2] - y[14]), (qv[0] - vv[0], qv[1] - vv[1], qv[2] - vv[2]),
                (y[3] - y[15], y[4] - y[16], y[5] - y[17]))

    N = nl.N_STATE

    @nb.njit(fastmath=FAST, parallel=True, error_model="numpy")
    def run(Y, keys, SMP, P, phase0, n_steps, status, phase, timeout, out):
        """Every sample s of the batch: Y[s] (78,) initial state, in place to the final state."""
        dt = P[P_.dt]
        w6, w3 = P[P_.w_16], P[P_.w_13]
        ns = P[P_.noise_scale]
        limit, level = P[P_.time_limit], P[P_.z_touchdown]
        for s in nb.prange(Y.shape[0]):
            y = np.empty(N, F)
            k = np.empty(N, F)
            yt = np.empty(N, F)
            acc = np.empty(N, F)
            yn = np.empty(N, F)
            for j in range(N):
                y[j] = Y[s, j]
            smp = SMP[s]
            k1w, k2w = U(keys[s, 0]), U(keys[s, 1])
            ph, st, tmo = phase0[s], RUNNING, False
            o = out[s]
            dwell, end_time = o[17], o[18]
            for i in range(n_steps):
                t = F(i) * dt
                if not (st == RUNNING and t + HALF * dt < limit):
                    break
                z = step_normals(k1w, k2w, i)
                noise = (ns * F(z[0]), ns * F(z[1]), ns * F(z[2]), ns * F(z[3]), ns * F(z[4]), ns * F(z[5]))
                # RK4 (the engine's rk4_step): nodes 0, 1/2, 1/2, 1; weights 1/6, 1/3, 1/3, 1/6
                rel0 = field(t, y, k, noise, ph, P, smp)
                for j in range(N):
                    acc[j] = w6 * k[j]
                    yt[j] = y[j] + (HALF * dt) * k[j]
                field(t + HALF * dt, yt, k, noise, ph, P, smp)
                for j in range(N):
                    acc[j] = acc[j] + w3 * k[j]
                    yt[j] = y[j] + (HALF * dt) * k[j]
                field(t + HALF * dt, yt, k, noise, ph, P, smp)
                for j in range(N):
                    acc[j] = acc[j] + w3 * k[j]
                    yt[j] = y[j] + (ONE * dt) * k[j]
                field(t + ONE * dt, yt, k, noise, ph, P, smp)
                finite = True
                for j in range(N):
                    acc[j] = acc[j] + w6 * k[j]
                    yn[j] = y[j] + dt * acc[j]
                    finite = finite and np.isfinite(yn[j])
                # touchdown, divergence, freezing (closed_loop.finish_step)
                pos0, vel0, eul0 = rel0
                pos1, vel1, eul1 = relative_state(yn)
                z0, z1 = pos0[2], pos1[2]
                crossed = (z0 > level) and (z1 <= level)
                frac = clip((z0 - level) / ((z0 - z1) if crossed else ONE), ZERO, ONE)
                crossed = crossed and ph == 1
                if crossed:
                    o[0] = t + frac * dt
                    for j in range(3):
                        o[1 + j] = pos0[j] + frac * (pos1[j] - pos0[j])
                        o[4 + j] = vel0[j] + frac * (vel1[j] - vel0[j])
                        o[7 + j] = eul0[j] + frac * (eul1[j] - eul0[j])
                        o[10 + j] = y[15 + j] + frac * (yn[15 + j] - y[15 + j])
                bad = (not finite) or max(abs(yn[3]), abs(yn[4])) > TILT or (yn[2] - yn[14] < -DEPTH)
                diverged = (not crossed) and bad
                advance = not diverged
                if advance:
                    for j in range(N):
                        y[j] = yn[j]
                if crossed:
                    st = LANDED
                elif diverged:
                    st = DIVERGED
                end_time = o[0] if crossed else t + dt
                if mission:
                    t1 = t + dt
                    e0, e1, e2 = pos1[0] - P[P_.psp0], pos1[1] - P[P_.psp1], pos1[2] - P[P_.psp2]
                    inside = norm3((e0, e1, e2)) < P[P_.dwell_tolerance]
                    if advance:
                        dwell = dwell + dt if inside else ZERO
                    dwelled = (dwell >= P[P_.dwell_time] - HALF * dt) or (
                        t1 >= P[P_.trigger_timeout] - HALF * dt)
                    by_time = t1 >= P[P_.trigger_time] - HALF * dt
                    ready = dwelled if P[P_.use_dwell] > HALF else by_time
                    if advance and ph == 0 and ready:
                        tmo = tmo or (P[P_.use_dwell] > HALF and dwell < P[P_.dwell_time] - HALF * dt)
                        ph = 1
                        o[13] = t1
                        o[14], o[15], o[16] = pos1
            for j in range(N):
                Y[s, j] = y[j]
            status[s], phase[s], timeout[s] = st, ph, tmo
            o[17], o[18] = dwell, end_time

    return run, step_normals


VARIANTS = ("v2", "v1")  # v2: numba_kernel's scalar-locals kernel (the baseline); v1: this module's first kernel


def kernel(dtype_name: str, mode: str, coupling: str, variant: str = "v1"):
    """``(run, step_normals)`` for a dtype, mode, turbulence coupling and kernel variant (compiled on first
    call): ``"v1"`` this module's array kernel, ``"v2"`` ``numba_kernel.build`` (scalar state in locals)."""
    if variant not in VARIANTS:
        raise ValueError(f"numba_loop: unknown kernel variant {variant!r} ({', '.join(VARIANTS)})")
    key = (dtype_name, mode == "mission", coupling == "drag")
    if key not in _KERNELS:
        _KERNELS[key] = _build(*key)
    if variant == "v1":
        return _KERNELS[key]
    if (*key, variant) not in _KERNELS:
        from landing_jax.baselines import numba_kernel

        _, step_normals = _build(*key, hardware_fma=True)
        _KERNELS[(*key, variant)] = (numba_kernel.build(*key, step_normals, IXT, FAST), step_normals)
    return _KERNELS[(*key, variant)]


def check_supported(settings: cl.Settings) -> None:
    if settings.mode not in ("mission", "rpc", "rac"):
        raise ValueError(f"numba_loop: mode {settings.mode!r} is not supported")
    if settings.noise_substeps != 1:
        raise ValueError("numba_loop: noise_substeps must be 1")


def simulate(params: cl.Params, settings: cl.Settings, seed: int, indices, n_steps: int | None = None,
             threads: int | None = None, variant: str = "v2") -> tuple[nl.Carry, dict]:
    """Run samples ``indices`` for up to ``n_steps`` steps (default ``settings.n_steps``); each sample stops
    at its time limit, touchdown or divergence, as in the engine.

    Returns the final carry (``numpy_loop.Carry``, batch axis last) and ``{"run_s", "compile_s", "setup_s",
    "steps"}``: ``run_s`` is the kernel call alone (noise drawn inside it), ``compile_s`` the first call's
    Numba compile (a warm-up call on one sample, timed apart), ``setup_s`` the randoms and initial state.
    """
    import numba as nb

    check_supported(settings)
    n_steps = settings.n_steps if n_steps is None else int(n_steps)
    t0 = time.perf_counter()
    randoms = nl.sample_randoms(params, seed, indices)
    loop = nl.NumpyLoop(params, settings, randoms)
    carry = loop.initial()
    dtype = loop.dtype
    P = pack(loop)
    SMP = pack_samples(randoms, dtype)
    Y = np.ascontiguousarray(carry.y.T)
    keys = np.ascontiguousarray(randoms.noise_keys.astype(np.uint32))
    B = Y.shape[0]
    out = np.full((B, N_OUT), np.nan, dtype)
    out[:, 13] = carry.descent_time
    out[:, 14:17] = carry.descent_position.T
    out[:, 17] = carry.dwell
    out[:, 18] = carry.end_time
    status, phase, timeout = np.zeros(B, np.int32), carry.phase.copy(), np.zeros(B, np.bool_)
    setup_s = time.perf_counter() - t0
    run, _ = kernel(dtype.name, settings.mode, settings.turbulence_coupling, variant)
    key = (dtype.name, settings.mode, settings.turbulence_coupling, variant)
    if key not in COMPILE_S:  # compile on one sample's copy, timed apart
        t0 = time.perf_counter()
        run(Y[:1].copy(), keys[:1], SMP[:1], P, phase[:1].copy(), 1, status[:1].copy(), phase[:1].copy(),
            timeout[:1].copy(), out[:1].copy())
        COMPILE_S[key] = time.perf_counter() - t0
    if threads is not None:
        nb.set_num_threads(int(threads))
    phase0 = phase.copy()
    t0 = time.perf_counter()
    if variant == "v1":
        run(Y, keys, SMP, P, phase0, n_steps, status, phase, timeout, out)
    else:  # dynamic scheduling: chunks of CHUNK samples
        from landing_jax.baselines.numba_kernel import CHUNK

        with nb.parallel_chunksize(CHUNK):
            run(Y, keys, SMP, P, phase0, n_steps, status, phase, timeout, out)
    run_s = time.perf_counter() - t0
    c = carry
    c.y, c.status, c.phase, c.descent_by_timeout = np.ascontiguousarray(Y.T), status, phase, timeout
    c.td_time, c.td_position, c.td_velocity = out[:, 0], out[:, 1:4].T, out[:, 4:7].T
    c.td_euler, c.td_vessel_euler = out[:, 7:10].T, out[:, 10:13].T
    c.descent_time, c.descent_position, c.dwell, c.end_time = out[:, 13], out[:, 14:17].T, out[:, 17], out[:, 18]
    return c, {"run_s": run_s, "compile_s": COMPILE_S[key], "setup_s": setup_s, "steps": n_steps,
               "threads": nb.get_num_threads(), "variant": variant}


def normals(keys: np.ndarray, steps: np.ndarray, variant: str = "v2") -> np.ndarray:
    """The ported draw (``variant``'s) for (n, 2) uint32 keys at (n,) steps: (n, 6) float32 (tests compare it
    with rng)."""
    import numba as nb

    _, step_normals = kernel("float64", "mission", "drag", variant)

    @nb.njit
    def many(keys, steps, out):
        for n in range(keys.shape[0]):
            z = step_normals(np.uint64(keys[n, 0]), np.uint64(keys[n, 1]), steps[n])
            for j in range(6):
                out[n, j] = z[j]

    out = np.empty((keys.shape[0], 6), np.float32)
    many(np.asarray(keys, np.uint32), np.asarray(steps, np.int64), out)
    return out

