"""The Numba baseline's kernel as a careful engineer writes it (issue 29, goal 1): scalar state in locals.

The same closed loop as ``numba_loop``'s first kernel (``numba_loop._build``, kept as variant ``"v1"`` for the
before/after in one run), rewritten where a profile of it pointed:

* **State in locals, not arrays.** v1 held the sample's 78 states in five heap rows (state, slope, stage
  state, RK4 sum, next state) and wrote every stage slope into one of them; LLVM cannot prove that those rows,
  the parameter array and the output row do not alias, so every parameter and state was reloaded after every
  store. Here the state is three Numba tuples (LLVM aggregates, promoted to registers and stack slots by SROA):
  ``c`` the 40 plant states (quadrotor 0-11, vessel 12-23, wind filters 24-39), ``g`` the active controller's
  states (RPC's 24 in the approach, RAC's 14 in the descent, the other one held untouched, as the engine's
  zero slope does). Nothing is stored in the step (the slopes are returned tuples), so the parameter array's
  loads (``P[P_.name]``) are free to be hoisted (a tuple of the ~140 parameters cannot enter a ``prange`` region,
  and passed by value it was copied at every call: measured 0.6x). The per-sample plant (mass, inertia, drag,
  wave phases, the reciprocals of mass and inertia) is a tuple built once per sample. No allocation anywhere in
  the sample's loop.
* **RK4 on the active states only**: 40 + 24 (approach) or 40 + 14 (descent) instead of 78, the inactive
  controller's zero slopes never formed.
* **Each angle's sine and cosine once per stage** (``sincos6``: the 6 Euler angles of quadrotor and vessel),
  ``tan = sin / cos`` and ``sec = 1 / cos``; the state's at the end of a step is reused by the next step's
  first stage (and by the touchdown test). The time-only terms (three wave sines, the gust cosine, the
  vessel's disturbance) once per distinct stage time (3 per step, not 4).
* The noise drawn in the loop with the engine's counter-based draw (``numba_loop``'s port of
  ``rng.step_normals``: threefry2x32 keyed by the sample's two key words, which ``rng.sample_keys`` derives
  from the master seed and the sample's global index, and the step index), so results do not depend on the
  batch or on thread scheduling.
* ``fastmath`` (``numba_loop.FAST``: all of fastmath=True but ``nnan``/``ninf``, so the divergence test
  survives), ``prange`` over samples with a dynamic chunk (``CHUNK`` samples, ``numba.parallel_chunksize``) so
  a thread that the OS deschedules on a shared machine does not hold up the batch's end.

The reciprocals and ``sin / cos`` round differently from the engine's ``x / m`` and ``tan``: the landing points
move by ~1e-7 m in float32 and ~1e-15 m in float64 (``benchmarks/test_numba_loop.py`` checks them against the
engine at the same tolerances as v1).

The straight-line helpers over 40-, 24- and 14-tuples (``axpy``, the RK4 sum, the finiteness test, loading and
storing a row) are generated from one template each (``_tuple_helpers``): Numba cannot build a tuple in a loop.
"""

from __future__ import annotations

import numpy as np

from landing_jax import closed_loop as cl
from landing_jax.control.rpc import _CLIP

N_PLANT, N_RPC, N_RAC = 40, 24, 14
RPC0, RAC0 = 40, 64  # first rows of the controllers' states in the flat (78,) state
CHUNK = 16  # samples per prange chunk (dynamic scheduling)


def _tuple_helpers(n: int, jit, F) -> dict:
    """axpy_n(y, a, k) = y + a k; rk4_n(y, dt, w6, w3, k1, k2, k3, k4) = y + dt (w6 k1 + w3 k2 + w3 k3 + w6 k4)
    (v1's summation order); bad_n(y): the sum of y_j - y_j (NaN iff some y_j is not finite; fastmath keeps it, as
    ``nnan`` is off); load_n(row, off) and store_n(row, off, y)."""
    r = range(n)
    src = "\n".join([
        f"def axpy_{n}(y, a, k):\n    return ({', '.join(f'y[{j}] + a * k[{j}]' for j in r)},)",
        f"def rk4_{n}(y, dt, w6, w3, k1, k2, k3, k4):\n    return ("
        + ", ".join(f"y[{j}] + dt * (w6 * k1[{j}] + w3 * k2[{j}] + w3 * k3[{j}] + w6 * k4[{j}])" for j in r) + ",)",
        f"def bad_{n}(y):\n    return {' + '.join(f'(y[{j}] - y[{j}])' for j in r)}",
        f"def load_{n}(row, off):\n    return ({', '.join(f'row[off + {j}]' for j in r)},)",
        f"def store_{n}(row, off, y):\n" + "\n".join(f"    row[off + {j}] = y[{j}]" for j in r),
    ])
    ns: dict = {}
    exec(compile(src, f"<numba_kernel tuple helpers {n}>", "exec"), ns)  # noqa: S102 (generated straight-line code)
    return {name: jit(fn) for name, fn in ns.items() if callable(fn)}


def vector_helpers(jit, zero):
    """The 3-vector helpers of both kernels (v1's ``_build`` and v2's ``numba_kernel.build``), on tuples (registers,
    no allocation), compiled with the kernel's own ``jit``: ``cross(a, b)``, ``norm3(a)`` (0 at the origin),
    ``bl3``/``bl1`` (the saturated sliding surface's bounded term: ``b s / |s|`` outside ``|s| > kappa / b``, else
    ``b^2 s / kappa``), ``clip(x, lo, hi)`` and ``mv(m, v)`` (a row-major 3 x 3 tuple times a 3-tuple)."""
    @jit
    def cross(a, b):
        return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])

    @jit
    def norm3(a):
        sq = a[0] * a[0] + a[1] * a[1] + a[2] * a[2]
        return np.sqrt(sq) if sq > zero else zero

    @jit
    def bl3(bound, s, kappa):
        n = norm3(s)
        if bound * n > kappa:
            return (bound * s[0] / n, bound * s[1] / n, bound * s[2] / n)
        b2 = bound * bound
        return (b2 * s[0] / kappa, b2 * s[1] / kappa, b2 * s[2] / kappa)

    @jit
    def bl1(bound, s, kappa):
        n = abs(s)
        if bound * n > kappa:
            return bound * s / n
        return bound * bound * s / kappa

    @jit
    def clip(x, lo, hi):
        return min(max(x, lo), hi)

    @jit
    def mv(m, v):
        return (m[0] * v[0] + m[1] * v[1] + m[2] * v[2], m[3] * v[0] + m[4] * v[1] + m[5] * v[2],
                m[6] * v[0] + m[7] * v[1] + m[8] * v[2])

    return cross, norm3, bl3, bl1, clip, mv


def build(dtype_name: str, mission: bool, drag_coupling: bool, step_normals, P_, FAST):  # noqa: C901, N803
    """The kernel ``run(Y, keys, SMP, P, phase0, n_steps, status, phase, timeout, out)`` (``numba_loop``'s v1
    signature: ``P`` the flat parameter array of the run's dtype, ``P_`` its index by name); ``step_normals`` the
    draw, ``FAST`` the fastmath flags (``numba_loop``'s)."""
    import numba as nb

    F = np.float32 if dtype_name == "float32" else np.float64
    jit = nb.njit(fastmath=FAST, error_model="numpy", forceinline=True)  # LLVM alwaysinline: one body per step
    U = np.uint64
    ZERO, ONE, HALF, TWO = F(0.0), F(1.0), F(0.5), F(2.0)
    CLIP = F(_CLIP)
    TILT, DEPTH = F(cl.DIVERGENCE_TILT_RAD), F(cl.DIVERGENCE_DEPTH_M)
    RUNNING, LANDED, DIVERGED = cl.RUNNING, cl.LANDED, cl.DIVERGED
    h = {}
    for n in (N_PLANT, N_RPC, N_RAC):
        h.update(_tuple_helpers(n, jit, F))
    axpy40, axpy24, axpy14 = h["axpy_40"], h["axpy_24"], h["axpy_14"]
    rk40, rk24, rk14 = h["rk4_40"], h["rk4_24"], h["rk4_14"]
    bad40, bad24, bad14 = h["bad_40"], h["bad_24"], h["bad_14"]
    load40, load24, load14 = h["load_40"], h["load_24"], h["load_14"]
    store40, store24, store14 = h["store_40"], h["store_24"], h["store_14"]

    cross, norm3, bl3, bl1, clip, mv = vector_helpers(jit, ZERO)

    @jit
    def add3(a, b):
        return (a[0] + b[0], a[1] + b[1], a[2] + b[2])

    @jit
    def sub3(a, b):
        return (a[0] - b[0], a[1] - b[1], a[2] - b[2])

    @jit
    def sincos6(c):
        """sin and cos of the quadrotor's (rows 3-5) and the vessel's (rows 15-17) Euler angles."""
        return (np.sin(c[3]), np.cos(c[3]), np.sin(c[4]), np.cos(c[4]), np.sin(c[5]), np.cos(c[5]),
                np.sin(c[15]), np.cos(c[15]), np.sin(c[16]), np.cos(c[16]), np.sin(c[17]), np.cos(c[17]))

    @jit
    def rotation(sphi, cphi, sth, cth, spsi, cpsi):
        return (cth * cpsi, sth * cpsi * sphi - spsi * cphi, sth * cpsi * cphi + spsi * sphi,
                cth * spsi, sth * spsi * sphi + cpsi * cphi, sth * spsi * cphi - cpsi * sphi,
                -sth, cth * sphi, cth * cphi)

    @jit
    def time_terms(t, P, smp):
        """The terms that depend on time only: the three wave sines, the gust's cosine, the disturbance d(t)."""
        return (P[P_.wa0] * np.sin(P[P_.wf0] * t + smp[10]), P[P_.wa1] * np.sin(P[P_.wf1] * t + smp[11]),
                P[P_.wa2] * np.sin(P[P_.wf2] * t + smp[12]), np.cos(P[P_.gust_freq] * t),
                P[P_.da0] * np.sin(P[P_.df0] * t) + P[P_.da1] * np.sin(P[P_.df1] * t))

    @jit
    def kinematics(c, sc, tt, P):
        """The relative motion (eqs. 4-5 and the Euler-rate maps) of plant state c with its angles' sines and
        cosines sc and time terms tt."""
        q_vel, q_om = (c[6], c[7], c[8]), (c[9], c[10], c[11])
        v_vel, v_om = (c[18], c[19], c[20]), (c[21], c[22], c[23])
        sq0, cq0, sq1, cq1, sq2, cq2, sv0, cv0, sv1, cv1, sv2, cv2 = sc
        u, v, r = v_vel[0], v_vel[1], v_om[2]
        v_bar = (P[P_.m22_m11] * v * r - P[P_.d11_m11] * u + P[P_.th0_m11],
                 -P[P_.m11_m22] * u * r - P[P_.d22_m22] * v + P[P_.th1_m22], tt[0])
        om_bar = (tt[1], tt[2], P[P_.m11m22_m33] * u * v - P[P_.d33_m33] * r + P[P_.th2_m33])
        rot1 = rotation(sq0, cq0, sq1, cq1, sq2, cq2)
        rot2 = rotation(sv0, cv0, sv1, cv1, sv2, cv2)
        quad_velocity = mv(rot1, q_vel)
        sec1 = ONE / cq1
        t1t = sq1 * sec1
        quad_euler_rate = (q_om[0] + sq0 * t1t * q_om[1] + cq0 * t1t * q_om[2], cq0 * q_om[1] - sq0 * q_om[2],
                           sq0 * sec1 * q_om[1] + cq0 * sec1 * q_om[2])
        secth = ONE / cv1
        tth = sv1 * secth
        rr2 = (ONE, sv0 * tth, cv0 * tth, ZERO, cv0, -sv0, ZERO, sv0 * secth, cv0 * secth)
        vessel_euler_rate = mv(rr2, v_om)
        rinv = (ONE, ZERO, -sq1, ZERO, cq0, sq0 * cq1, ZERO, -sq0, cq0 * cq1)
        dphi, dth = quad_euler_rate[0], quad_euler_rate[1]
        rinv_dot = (ZERO, ZERO, -cq1 * dth, ZERO, -sq0 * dphi, cq0 * cq1 * dphi - sq0 * sq1 * dth,
                    ZERO, -cq0 * dphi, -sq0 * cq1 * dphi - cq0 * sq1 * dth)
        vessel_accel = mv(rot2, add3(cross(v_om, v_vel), v_bar))
        vdphi, vdth = vessel_euler_rate[0], vessel_euler_rate[1]
        dtan = vdth * (ONE + tth * tth)
        dsec = secth * tth * vdth
        w1, w2 = v_om[1], v_om[2]
        rdo = ((cv0 * vdphi * tth + sv0 * dtan) * w1 + (-sv0 * vdphi * tth + cv0 * dtan) * w2,
               -sv0 * vdphi * w1 - cv0 * vdphi * w2,
               (cv0 * vdphi * secth + sv0 * dsec) * w1 + (-sv0 * vdphi * secth + cv0 * dsec) * w2)
        vessel_rate_accel = add3(mv(rinv_dot, vessel_euler_rate), mv(rinv, add3(rdo, mv(rr2, om_bar))))
        vessel_velocity = mv(rot2, v_vel)
        vel = sub3(quad_velocity, vessel_velocity)
        eul = (c[3] - c[15], c[4] - c[16], c[5] - c[17])
        pos = (c[0] - c[12], c[1] - c[13], c[2] - c[14])
        return (rot1, quad_velocity, quad_euler_rate, vessel_euler_rate, rinv, rinv_dot, vessel_accel,
                vessel_rate_accel, vessel_velocity, vel, eul, pos, cq0 * cq1, v_bar, om_bar)

    @jit
    def plant(c, thrust, torque, noise, tt, P, smp, kin):
        """The 40 plant slopes: quadrotor (eqs. 1-2), vessel (eqs. 4-5), wind filters (MODEL_NOTES 11-12)."""
        rot1, quad_velocity, quad_euler_rate, vessel_euler_rate = kin[0], kin[1], kin[2], kin[3]
        vessel_velocity, v_bar, om_bar = kin[8], kin[13], kin[14]
        raw_x = P[P_.num2_00] * c[24] + P[P_.num2_01] * c[25]
        raw_roll = P[P_.num2_10] * c[26] + P[P_.num2_11] * c[27]
        raw_y = P[P_.num3_00] * c[28] + P[P_.num3_01] * c[29] + P[P_.num3_02] * c[30]
        raw_z = P[P_.num3_10] * c[31] + P[P_.num3_11] * c[32] + P[P_.num3_12] * c[33]
        raw_pitch = P[P_.num3_20] * c[34] + P[P_.num3_21] * c[35] + P[P_.num3_22] * c[36]
        raw_yaw = P[P_.num3_30] * c[37] + P[P_.num3_31] * c[38] + P[P_.num3_32] * c[39]
        steady, cg = P[P_.steady], tt[3]
        gust = (steady + P[P_.ga0] * cg, steady + P[P_.ga1] * cg, steady + P[P_.ga2] * cg)
        t0, t1, t2 = P[P_.tg0] * raw_x, P[P_.tg1] * raw_y, P[P_.tg2] * raw_z
        t3, t4, t5 = P[P_.tg3] * raw_roll, P[P_.tg4] * raw_pitch, P[P_.tg5] * raw_yaw
        if drag_coupling:
            fd = (gust[0] + smp[4] * t0, gust[1] + smp[5] * t1, gust[2] + smp[6] * t2)
            td = (gust[0] + smp[7] * t3, gust[1] + smp[8] * t4, gust[2] + smp[9] * t5)
        else:
            fd = (gust[0] + t0, gust[1] + t1, gust[2] + t2)
            td = (gust[0] + t3, gust[1] + t4, gust[2] + t5)
        q_vel, q_om = (c[6], c[7], c[8]), (c[9], c[10], c[11])
        g, im = P[P_.gravity], smp[13]
        cqv = cross(q_om, q_vel)
        ciw = cross(q_om, (smp[1] * q_om[0], smp[2] * q_om[1], smp[3] * q_om[2]))
        d_t = tt[4]
        return (quad_velocity[0], quad_velocity[1], quad_velocity[2],
                quad_euler_rate[0], quad_euler_rate[1], quad_euler_rate[2],
                -cqv[0] + (ZERO - smp[4] * q_vel[0] + fd[0]) * im - rot1[6] * g,
                -cqv[1] + (ZERO - smp[5] * q_vel[1] + fd[1]) * im - rot1[7] * g,
                -cqv[2] + (thrust - smp[6] * q_vel[2] + fd[2]) * im - rot1[8] * g,
                (torque[0] - smp[7] * q_om[0] + td[0] - ciw[0]) * smp[14],
                (torque[1] - smp[8] * q_om[1] + td[1] - ciw[1]) * smp[15],
                (torque[2] - smp[9] * q_om[2] + td[2] - ciw[2]) * smp[16],
                vessel_velocity[0], vessel_velocity[1], vessel_velocity[2],
                vessel_euler_rate[0], vessel_euler_rate[1], vessel_euler_rate[2],
                v_bar[0] + d_t / P[P_.vi0], v_bar[1] + d_t / P[P_.vi1], v_bar[2] + d_t,
                om_bar[0] + P[P_.rdist0], om_bar[1] + P[P_.rdist1], om_bar[2] + P[P_.rdist2] / P[P_.vi2],
                c[25], noise[0] - (P[P_.den2_00] * c[24] + P[P_.den2_01] * c[25]),
                c[27], noise[3] - (P[P_.den2_10] * c[26] + P[P_.den2_11] * c[27]),
                c[29], c[30], noise[1] - (P[P_.den3_00] * c[28] + P[P_.den3_01] * c[29] + P[P_.den3_02] * c[30]),
                c[32], c[33], noise[2] - (P[P_.den3_10] * c[31] + P[P_.den3_11] * c[32] + P[P_.den3_12] * c[33]),
                c[35], c[36], noise[4] - (P[P_.den3_20] * c[34] + P[P_.den3_21] * c[35] + P[P_.den3_22] * c[36]),
                c[38], c[39], noise[5] - (P[P_.den3_30] * c[37] + P[P_.den3_31] * c[38] + P[P_.den3_32] * c[39]))

    @jit
    def attitude_law(w, r, vv, inertia, rd, awt, tb, gain, kc, kappa):
        """The attitude torque command (RPC's eq. with k4/kc3 or RAC's with k8/kc7) and w x r."""
        cwi = cross(w, (w[0] * inertia[0], w[1] * inertia[1], w[2] * inertia[2]))
        gam = bl3(tb, r, kappa)
        return (-gain * r[0] + kc * awt[0] - (-cwi[0] + vv[0] * inertia[0]) + w[0] * rd[0] - gam[0],
                -gain * r[1] + kc * awt[1] - (-cwi[1] + vv[1] * inertia[1]) + w[1] * rd[1] - gam[1],
                -gain * r[2] + kc * awt[2] - (-cwi[2] + vv[2] * inertia[2]) + w[2] * rd[2] - gam[2])

    @jit
    def field_rpc(c, g, noise, sc, tt, P, smp):
        """RPC approach: (40 plant slopes, 24 RPC slopes, (pos, vel, eul) relative)."""
        kin = kinematics(c, sc, tt, P)
        rot1, quad_velocity, quad_euler_rate, _, rinv, rinv_dot, vessel_accel, _, _, vel, _, pos, cos_tilt = kin[:13]
        q_eul, w = (c[3], c[4], c[5]), (c[9], c[10], c[11])
        drag_est, mass_est, fb, awf = (g[0], g[1], g[2]), g[3], g[4], (g[5], g[6], g[7])
        x1, x2, rd, inertia = (g[8], g[9], g[10]), (g[11], g[12], g[13]), (g[14], g[15], g[16]), (g[17], g[18], g[19])
        tb, awt = g[20], (g[21], g[22], g[23])
        k1 = P[P_.k1]
        s1 = (vel[0] + k1 * (pos[0] - P[P_.psp0]), vel[1] + k1 * (pos[1] - P[P_.psp1]),
              vel[2] + k1 * (pos[2] - P[P_.psp2]))
        f1 = (-quad_velocity[0], -quad_velocity[1], -quad_velocity[2])
        phi1 = (k1 * vel[0] - vessel_accel[0], k1 * vel[1] - vessel_accel[1],
                k1 * vel[2] - P[P_.gravity] - vessel_accel[2])
        gamma1 = bl3(fb, s1, P[P_.kappa1])
        k2, kc1 = P[P_.k2], P[P_.kc1]
        pi = (-k2 * s1[0] + kc1 * awf[0] - f1[0] * drag_est[0] - phi1[0] * mass_est - gamma1[0],
              -k2 * s1[1] + kc1 * awf[1] - f1[1] * drag_est[1] - phi1[1] * mass_est - gamma1[1],
              -k2 * s1[2] + kc1 * awf[2] - f1[2] * drag_est[2] - phi1[2] * mass_est - gamma1[2])
        thrust_cmd = pi[2] / cos_tilt
        mag = norm3(pi)
        if not mag > ZERO:
            mag = ONE
        sy, cy, mt = P[P_.sin_yaw], P[P_.cos_yaw], P[P_.max_tilt]
        roll = clip(np.arcsin(clip((pi[0] * sy - pi[1] * cy) / mag, -CLIP, CLIP)), -mt, mt)
        pitch = clip(np.arcsin(clip((pi[0] * cy + pi[1] * sy) / (mag * np.cos(roll)), -CLIP, CLIP)), -mt, mt)
        eta_d = (roll, pitch, P[P_.yaw_sp])
        zeta, wn, k3 = P[P_.damping_ratio], P[P_.omega_n], P[P_.k3]
        c2, wn2 = -TWO * zeta * wn, wn * wn
        x2_dot = (c2 * x2[0] - wn2 * (x1[0] - eta_d[0]), c2 * x2[1] - wn2 * (x1[1] - eta_d[1]),
                  c2 * x2[2] - wn2 * (x1[2] - eta_d[2]))
        att_err = sub3(q_eul, eta_d)
        are = sub3(quad_euler_rate, x2)
        r2 = mv(rinv, (are[0] + k3 * att_err[0], are[1] + k3 * att_err[1], are[2] + k3 * att_err[2]))
        vv = add3(mv(rinv, (k3 * are[0] - x2_dot[0], k3 * are[1] - x2_dot[1], k3 * are[2] - x2_dot[2])),
                  mv(rinv_dot, (k3 * att_err[0] - x2[0], k3 * att_err[1] - x2[1], k3 * att_err[2] - x2[2])))
        torque_cmd = attitude_law(w, r2, vv, inertia, rd, awt, tb, P[P_.k4], P[P_.kc3], P[P_.kappa2])
        cwr = cross(w, r2)
        lo_t, hi_t, tq = P[P_.thrust_min], P[P_.thrust_max], P[P_.torque_max]
        thrust = clip(thrust_cmd, lo_t, hi_t)
        torque = (clip(torque_cmd[0], -tq, tq), clip(torque_cmd[1], -tq, tq), clip(torque_cmd[2], -tq, tq))
        ks, bs, ke, be = P[P_.k_sigma], P[P_.beta_sigma], P[P_.k_eps], P[P_.beta_eps]
        kI, bI, kc2, kc4 = P[P_.k_I], P[P_.beta_I], P[P_.kc2], P[P_.kc4]
        dth = thrust - thrust_cmd
        adapt = P[P_.adapt]
        dg = (ks * (f1[0] * s1[0] - bs * drag_est[0]), ks * (f1[1] * s1[1] - bs * drag_est[1]),
              ks * (f1[2] * s1[2] - bs * drag_est[2]),
              P[P_.k_m] * ((phi1[0] * s1[0] + phi1[1] * s1[1] + phi1[2] * s1[2]) - P[P_.beta_m] * mass_est),
              adapt * P[P_.k_d1] * (norm3(s1) - P[P_.beta_d1] * fb),
              -kc2 * awf[0] + rot1[2] * dth, -kc2 * awf[1] + rot1[5] * dth, -kc2 * awf[2] + rot1[8] * dth,
              x2[0], x2[1], x2[2], x2_dot[0], x2_dot[1], x2_dot[2],
              ke * (-w[0] * r2[0] - be * rd[0]), ke * (-w[1] * r2[1] - be * rd[1]), ke * (-w[2] * r2[2] - be * rd[2]),
              kI * ((w[0] * cwr[0] + vv[0] * r2[0]) - bI * inertia[0]),
              kI * ((w[1] * cwr[1] + vv[1] * r2[1]) - bI * inertia[1]),
              kI * ((w[2] * cwr[2] + vv[2] * r2[2]) - bI * inertia[2]),
              adapt * P[P_.k_d2] * (norm3(r2) - P[P_.beta_d2] * tb),
              -kc4 * awt[0] + (torque[0] - torque_cmd[0]), -kc4 * awt[1] + (torque[1] - torque_cmd[1]),
              -kc4 * awt[2] + (torque[2] - torque_cmd[2]))
        return plant(c, thrust, torque, noise, tt, P, smp, kin), dg, (pos, vel, kin[10])

    @jit
    def field_rac(c, g, noise, sc, tt, P, smp):
        """RAC descent: (40 plant slopes, 14 RAC slopes, (pos, vel, eul) relative)."""
        kin = kinematics(c, sc, tt, P)
        quad_velocity, quad_euler_rate, vessel_euler_rate, rinv, rinv_dot = kin[1], kin[2], kin[3], kin[4], kin[5]
        vessel_accel, vessel_rate_accel, vel, eul, pos, cos_tilt = kin[6], kin[7], kin[9], kin[10], kin[11], kin[12]
        w = (c[9], c[10], c[11])
        drag_est, mass_est, fb, awf = g[0], g[1], g[2], g[3]
        rd, inertia, tb, awt = (g[4], g[5], g[6]), (g[7], g[8], g[9]), g[10], (g[11], g[12], g[13])
        k5, k7 = P[P_.k5], P[P_.k7]
        s3 = vel[2] + k5 * pos[2]
        f3 = -quad_velocity[2]
        phi3 = k5 * vel[2] - P[P_.gravity] - vessel_accel[2]
        gamma3 = bl1(fb, s3, P[P_.kappa3])
        thrust_cmd = (-P[P_.k6] * s3 + P[P_.kc5] * awf - f3 * drag_est - phi3 * mass_est - gamma3) / cos_tilt
        rate_err = sub3(quad_euler_rate, vessel_euler_rate)
        r4 = mv(rinv, (rate_err[0] + k7 * eul[0], rate_err[1] + k7 * eul[1], rate_err[2] + k7 * eul[2]))
        vv = sub3(add3(mv(rinv_dot, (k7 * eul[0], k7 * eul[1], k7 * eul[2])),
                       mv(rinv, (k7 * rate_err[0], k7 * rate_err[1], k7 * rate_err[2]))), vessel_rate_accel)
        torque_cmd = attitude_law(w, r4, vv, inertia, rd, awt, tb, P[P_.k8], P[P_.kc7], P[P_.kappa4])
        cwr = cross(w, r4)
        lo_t, hi_t, tq = P[P_.thrust_min], P[P_.thrust_max], P[P_.torque_max]
        thrust = clip(thrust_cmd, lo_t, hi_t)
        torque = (clip(torque_cmd[0], -tq, tq), clip(torque_cmd[1], -tq, tq), clip(torque_cmd[2], -tq, tq))
        ka, ba, kb, bb, kc8 = P[P_.k_a], P[P_.beta_a], P[P_.k_b], P[P_.beta_b], P[P_.kc8]
        dg = (P[P_.k_l] * (f3 * s3 - P[P_.beta_l] * drag_est), P[P_.k_n] * (phi3 * s3 - P[P_.beta_n] * mass_est),
              P[P_.adapt] * P[P_.k_d3] * (abs(s3) - P[P_.beta_d3] * fb), -P[P_.kc6] * awf + (thrust - thrust_cmd),
              ka * (-w[0] * r4[0] - ba * rd[0]), ka * (-w[1] * r4[1] - ba * rd[1]), ka * (-w[2] * r4[2] - ba * rd[2]),
              kb * ((w[0] * cwr[0] + vv[0] * r4[0]) - bb * inertia[0]),
              kb * ((w[1] * cwr[1] + vv[1] * r4[1]) - bb * inertia[1]),
              kb * ((w[2] * cwr[2] + vv[2] * r4[2]) - bb * inertia[2]),
              P[P_.adapt] * P[P_.k_d4] * (norm3(r4) - P[P_.beta_d4] * tb),
              -kc8 * awt[0] + (torque[0] - torque_cmd[0]), -kc8 * awt[1] + (torque[1] - torque_cmd[1]),
              -kc8 * awt[2] + (torque[2] - torque_cmd[2]))
        return plant(c, thrust, torque, noise, tt, P, smp, kin), dg, (pos, vel, eul)

    @jit
    def step_rpc(c, g, noise, sc, tt0, tth, tt1, dt, w6, w3, P, smp):
        """One RK4 step (the engine's rk4_step: nodes 0, 1/2, 1/2, 1) of the approach."""
        hh = HALF * dt
        k1c, k1g, rel0 = field_rpc(c, g, noise, sc, tt0, P, smp)
        c2, g2 = axpy40(c, hh, k1c), axpy24(g, hh, k1g)
        k2c, k2g, _ = field_rpc(c2, g2, noise, sincos6(c2), tth, P, smp)
        c3, g3 = axpy40(c, hh, k2c), axpy24(g, hh, k2g)
        k3c, k3g, _ = field_rpc(c3, g3, noise, sincos6(c3), tth, P, smp)
        c4, g4 = axpy40(c, dt, k3c), axpy24(g, dt, k3g)
        k4c, k4g, _ = field_rpc(c4, g4, noise, sincos6(c4), tt1, P, smp)
        cn, gn = rk40(c, dt, w6, w3, k1c, k2c, k3c, k4c), rk24(g, dt, w6, w3, k1g, k2g, k3g, k4g)
        return cn, gn, rel0, bad40(cn) + bad24(gn)

    @jit
    def step_rac(c, g, noise, sc, tt0, tth, tt1, dt, w6, w3, P, smp):
        """One RK4 step of the descent."""
        hh = HALF * dt
        k1c, k1g, rel0 = field_rac(c, g, noise, sc, tt0, P, smp)
        c2, g2 = axpy40(c, hh, k1c), axpy14(g, hh, k1g)
        k2c, k2g, _ = field_rac(c2, g2, noise, sincos6(c2), tth, P, smp)
        c3, g3 = axpy40(c, hh, k2c), axpy14(g, hh, k2g)
        k3c, k3g, _ = field_rac(c3, g3, noise, sincos6(c3), tth, P, smp)
        c4, g4 = axpy40(c, dt, k3c), axpy14(g, dt, k3g)
        k4c, k4g, _ = field_rac(c4, g4, noise, sincos6(c4), tt1, P, smp)
        cn, gn = rk40(c, dt, w6, w3, k1c, k2c, k3c, k4c), rk14(g, dt, w6, w3, k1g, k2g, k3g, k4g)
        return cn, gn, rel0, bad40(cn) + bad14(gn)

    @jit
    def relative(c, sc):
        """Relative position, velocity and Euler angles of plant state c (for the touchdown test)."""
        r1 = rotation(sc[0], sc[1], sc[2], sc[3], sc[4], sc[5])
        r2 = rotation(sc[6], sc[7], sc[8], sc[9], sc[10], sc[11])
        qv = mv(r1, (c[6], c[7], c[8]))
        vv = mv(r2, (c[18], c[19], c[20]))
        return ((c[0] - c[12], c[1] - c[13], c[2] - c[14]), sub3(qv, vv), (c[3] - c[15], c[4] - c[16], c[5] - c[17]))

    @jit
    def one(s, Y, keys, SMP, PA, phase0, n_steps, status, phase, timeout, out):
        """Sample s: Y[s] (78,) initial state, in place to the final state."""
        P = PA  # read-only in the hot path: no stores there (the slopes are tuples), so loads hoist freely
        dt = P[P_.dt]
        w6, w3 = P[P_.w_16], P[P_.w_13]
        ns = P[P_.noise_scale]
        limit, level = P[P_.time_limit], P[P_.z_touchdown]
        row = Y[s]
        c = load40(row, 0)
        rpc = load24(row, RPC0)
        rac = load14(row, RAC0)
        q = SMP[s]
        smp = (q[0], q[1], q[2], q[3], q[4], q[5], q[6], q[7], q[8], q[9], q[10], q[11], q[12],
               ONE / q[0], ONE / q[1], ONE / q[2], ONE / q[3])
        k1w, k2w = U(keys[s, 0]), U(keys[s, 1])
        ph, st, tmo = phase0[s], RUNNING, False
        o = out[s]
        dwell, end_time = o[17], o[18]
        sc = sincos6(c)
        tt1 = time_terms(ZERO, P, smp)
        for i in range(n_steps):
            t = F(i) * dt
            if not (st == RUNNING and t + HALF * dt < limit):
                break
            z = step_normals(k1w, k2w, i)
            noise = (ns * F(z[0]), ns * F(z[1]), ns * F(z[2]), ns * F(z[3]), ns * F(z[4]), ns * F(z[5]))
            tt0 = tt1
            tth = time_terms(t + HALF * dt, P, smp)
            tt1 = time_terms(t + ONE * dt, P, smp)
            if ph == 0:
                cn, rpc_n, rel0, nonfinite = step_rpc(c, rpc, noise, sc, tt0, tth, tt1, dt, w6, w3, P, smp)
                rac_n = rac
            else:
                cn, rac_n, rel0, nonfinite = step_rac(c, rac, noise, sc, tt0, tth, tt1, dt, w6, w3, P, smp)
                rpc_n = rpc
            scn = sincos6(cn)
            pos0, vel0, eul0 = rel0
            pos1, vel1, eul1 = relative(cn, scn)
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
                o[10], o[11], o[12] = (c[15] + frac * (cn[15] - c[15]), c[16] + frac * (cn[16] - c[16]),
                                       c[17] + frac * (cn[17] - c[17]))
            bad = (not nonfinite == ZERO) or max(abs(cn[3]), abs(cn[4])) > TILT or (cn[2] - cn[14] < -DEPTH)
            diverged = (not crossed) and bad
            advance = not diverged
            if advance:
                c, rpc, rac, sc = cn, rpc_n, rac_n, scn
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
        store40(row, 0, c)
        store24(row, RPC0, rpc)
        store14(row, RAC0, rac)
        status[s], phase[s], timeout[s] = st, ph, tmo
        o[17], o[18] = dwell, end_time

    @nb.njit(fastmath=FAST, parallel=True, error_model="numpy")
    def run(Y, keys, SMP, PA, phase0, n_steps, status, phase, timeout, out):
        """Every sample of the batch, ``prange`` (a tuple this long cannot enter a parallel region: each
        sample unpacks the parameter array ``PA`` itself)."""
        for s in nb.prange(Y.shape[0]):
            one(s, Y, keys, SMP, PA, phase0, n_steps, status, phase, timeout, out)

    return run
