"""The attitude estimator's consistency under manoeuvres (issue 24, ``sensing.attitude = "estimated"``,
docs/model/sensing.md "Attitude"): the Iris on RTK (PID, 400 Hz) started 1 m off its set point, which it flies
to in ~2 s tilting to ~0.17 rad, over ``--seeds`` seeds; per instant the attitude error ``dtheta = Log(R_hat^T R)``
(body frame, rad), its NEES ``dtheta^T P_theta^-1 dtheta`` averaged over the seeds against the chi-square 95 % band
``chi2(3 M) / M``, the fraction of the (seed, instant) pairs with roll / pitch / yaw inside 3 sigma, and the gyro
bias error. ``--variants`` runs the cascade of before (``"six"``: the 6-state AHRS, attitude and gyro bias) and the
fix (``"nine"``: the accelerometer bias in the AHRS's error state) in the same process, one program each.

``python benchmarks/attitude_consistency.py [--seeds 32] [--seconds 3.0] [--offset 1.0] [--dtype float32]
[--variants six,nine]``
"""

from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # this checkout's package

GNSS_DELAY_S = 0.110  # s: the presets' GNSS delay (EKF2_GPS_DELAY), which the simulated heading fix does not have
SETTLE_S = 0.1  # s: the first instants (the prior's transient) left out of the fractions

IRIS_RTK = ['vehicle.preset="iris"', "simulation.dt_s=0.0025", 'sensing.preset="rtk"', 'controller.approach="pid"',
            'controller.descent="pid"', 'simulation.mode="rpc"', "controller.pid.mass_kg=1.5",
            "controller.pid.inertia_kg_m2=[0.029125, 0.029125, 0.055225]", 'sensing.attitude="estimated"']


def manoeuvre_overrides(seconds: float, offset: float, dtype: str) -> list[str]:
    """The Iris on RTK from a level start at rest ``offset`` m off its set point along x (the inertial x: pitch
    moves, roll through the coupling), 1 m above the deck point, ``seconds`` s."""
    return [*IRIS_RTK, f"simulation.duration_s={seconds}", f'simulation.dtype="{dtype}"', 'initial.start="explicit"',
            f"initial.quad_position_m=[{1.0 + offset}, 1.0, 1.0]", "initial.quad_velocity_body_mps=[0, 0, 0]",
            "initial.quad_omega_body_radps=[0, 0, 0]"]


def rotation_zyx(eta):
    """(..., 3, 3) ``Rz(psi) Ry(theta) Rx(phi)`` of ZYX Euler angles (..., 3) rad (numpy)."""
    import numpy as np

    f, t, p = eta[..., 0], eta[..., 1], eta[..., 2]
    cf, sf, ct, st, cp, sp = np.cos(f), np.sin(f), np.cos(t), np.sin(t), np.cos(p), np.sin(p)
    return np.stack([np.stack([cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf], -1),
                     np.stack([sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf], -1),
                     np.stack([-st, ct * sf, ct * cf], -1)], -2)


def quat_rotation(q):
    """(..., 3, 3) ``R(q)`` of unit quaternions (..., 4) ``[w, x, y, z]`` (numpy)."""
    import numpy as np

    w, x, y, z = (q[..., i] for i in range(4))
    return np.stack([np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
                     np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
                     np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1)], -2)


def consistency(est_att, truth_euler, aux, dt: float) -> dict:
    """The figures of one run from the recorded ``AttitudeState`` (row ``k + 1``: the estimate made at instant
    ``k``), the truth's Euler angles (row ``k``: the state at instant ``k``) and the sensors' aux (row ``k + 1``:
    the true biases of instant ``k``); numpy, float64."""
    import numpy as np
    from scipy import stats

    x, P, out = (np.asarray(a, np.float64)[:, 1:] for a in (est_att.x, est_att.P, est_att.out))
    eta = np.asarray(truth_euler, np.float64)[:, :-1]
    aux = np.asarray(aux, np.float64)[:, 1:]
    M, n = x.shape[:2]
    R_hat, R = quat_rotation(x[..., :4] / np.linalg.norm(x[..., :4], axis=-1, keepdims=True)), rotation_zyx(eta)
    E = np.einsum("mtji,mtjk->mtik", R_hat, R)  # R_hat^T R = Exp(dtheta)
    dtheta = 0.5 * np.stack([E[..., 2, 1] - E[..., 1, 2], E[..., 0, 2] - E[..., 2, 0], E[..., 1, 0] - E[..., 0, 1]], -1)
    Ptt = P[..., :3, :3]
    nees = np.einsum("mti,mti->mt", dtheta, np.linalg.solve(Ptt, dtheta[..., None])[..., 0])
    k0 = int(round(SETTLE_S / dt))
    lo, hi = stats.chi2.ppf([0.025, 0.975], 3 * M) / M
    mean = nees.mean(axis=0)[k0:]
    err = out[..., :3] - eta
    err[..., 2] = (err[..., 2] + np.pi) % (2 * np.pi) - np.pi
    inside3 = (np.abs(err) <= 3 * out[..., 3:6])[:, k0:].mean(axis=(0, 1))
    bg_err = aux[..., 9:12] - x[..., 4:7]
    sig_bg = np.sqrt(np.diagonal(P, axis1=-2, axis2=-1)[..., 3:6])
    res = {"M": M, "band": (lo, hi), "nees_inside": float(((mean >= lo) & (mean <= hi)).mean()),
           "nees_median": float(np.median(mean)), "nees_max": float(mean.max()), "inside3": inside3,
           "rms": np.sqrt((err[:, k0:] ** 2).mean(axis=(0, 1))), "tilt_max": float(np.abs(eta[..., :2]).max()),
           "bg_err_max": float(np.abs(bg_err).max()), "bg_true_max": float(np.abs(aux[..., 9:12]).max()),
           "bg_inside3": float((np.abs(bg_err) <= 3 * sig_bg)[:, k0:].mean()),
           "bg_err_end_rms": np.sqrt((bg_err[:, -1] ** 2).mean(axis=0)),
           "nees_profile": {t: float(nees.mean(axis=0)[int(round(t / dt)) - 1]) for t in (0.25, 0.5, 1, 1.5, 2, 2.5, 3)
                            if int(round(t / dt)) <= n},
           "sigma_rms": np.sqrt((out[:, k0:, 3:6] ** 2).mean(axis=(0, 1))),
           "yaw_rate_max": float(np.abs(np.diff(np.unwrap(eta[..., 2], axis=1), axis=1)).max() / dt),
           "yaw_rate_p99": float(np.percentile(np.abs(np.diff(np.unwrap(eta[..., 2], axis=1), axis=1)), 99) / dt),
           "yaw_rate_argmax_s": float(np.argmax(np.abs(np.diff(np.unwrap(eta[..., 2], axis=1), axis=1)).max(0)) * dt)}
    if P.shape[-1] == 9:  # the accelerometer bias in the error state: its error against the sensors' true bias
        ba_err = aux[..., 6:9] - x[..., 13:16]
        sig_ba = np.sqrt(np.diagonal(P, axis1=-2, axis2=-1)[..., 6:9])
        res["ba_inside3"] = float((np.abs(ba_err) <= 3 * sig_ba)[:, k0:].mean())
        res["ba_err_rms_start_end"] = (np.sqrt((ba_err[:, k0] ** 2).mean(axis=0)),
                                       np.sqrt((ba_err[:, -1] ** 2).mean(axis=0)))
        full = np.concatenate([dtheta, bg_err, ba_err], -1)
        nees9 = np.einsum("mti,mti->mt", full, np.linalg.solve(P, full[..., None])[..., 0]).mean(axis=0)[k0:]
        lo9, hi9 = stats.chi2.ppf([0.025, 0.975], 9 * M) / M
        res["nees9_inside"] = float(((nees9 >= lo9) & (nees9 <= hi9)).mean())
    return res


def run(variant: str, seeds: int, seconds: float, offset: float, dtype: str, compensations=(None,)):
    """``[(compensation, figures, compile + run seconds, status)]`` of one variant (``estimation.AHRS_ACCEL_BIAS``
    at trace time), one program, run at each ``compensations`` (``AttitudeParams.compensation``; None: the
    configuration's)."""
    import jax
    import jax.numpy as jnp
    import numpy as np

    from landing_jax import config as cfg
    from landing_jax.closed_loop import build, estimation, rollout

    estimation.AHRS_ACCEL_BIAS = variant == "nine"
    params, settings = build(cfg.load_config(overrides=manoeuvre_overrides(seconds, offset, dtype)))
    fn = jax.jit(jax.vmap(lambda p, i: rollout(p, settings, jnp.asarray(0), i, record=True), in_axes=(None, 0)))
    results = []
    for c in compensations:
        p = params if c is None else params._replace(attitude=params.attitude._replace(
            compensation=jnp.asarray(c, params.attitude.motion.dtype)))
        t0 = time.perf_counter()
        out, (y, _) = fn(p, jnp.arange(seeds))
        jax.block_until_ready(y.estimator.attitude.x)
        wall = time.perf_counter() - t0
        est = y.estimator
        c = (float(params.attitude.compensation) if c is None else c) if variant == "nine" else "-"
        results.append((c, consistency(est.attitude, y.quad.euler, est.aux, settings.dt), wall,
                        np.asarray(out.status)))
    return results


def main(argv=None) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=32)
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--offset", type=float, default=1.0)
    ap.add_argument("--dtype", default="float32")
    ap.add_argument("--variants", default="six,nine")
    ap.add_argument("--compensation", default="", help="comma-separated (A11) factors for the nine variant")
    args = ap.parse_args(argv)
    import numpy as np

    from benchmarks._ab import machine

    print(machine(), flush=True)
    np.set_printoptions(precision=3, suppress=True)
    comps = tuple(float(c) for c in args.compensation.split(",")) if args.compensation else (None,)
    for variant in args.variants.split(","):
        for comp, res, wall, status in run(variant, args.seeds, args.seconds, args.offset, args.dtype,
                                             comps if variant == "nine" else (None,)):
            print(f"\n== {variant} (compensation {comp}): {res['M']} seeds x {args.seconds} s, offset {args.offset} m, "
                  f"{args.dtype}; compile + run {wall:.0f} s; status {np.bincount(status, minlength=1).tolist()}; "
                  f"max |roll|,|pitch| {res['tilt_max']:.3f} rad", flush=True)
            lo, hi = res["band"]
            print(f"attitude NEES (mean over seeds) inside [{lo:.2f}, {hi:.2f}] at {100 * res['nees_inside']:.1f} % of "
                  f"instants; median {res['nees_median']:.2f}, max {res['nees_max']:.1f}")
            profile = ", ".join(f"{t} s {v:.2f}" for t, v in res["nees_profile"].items())
            print(f"mean NEES at {profile}; "
                  f"RMS sigma {res['sigma_rms']} rad")
            print(f"inside 3 sigma (roll, pitch, yaw): {100 * res['inside3']} %;  RMS error {res['rms']} rad")
            print(f"gyro bias: max |error| {res['bg_err_max']:.4f} rad/s (max |true| {res['bg_true_max']:.4f}); inside "
                  f"3 sigma {100 * res['bg_inside3']:.1f} %; RMS error at the end {res['bg_err_end_rms']}")
            rmax, r99 = res["yaw_rate_max"], res["yaw_rate_p99"]
            print(f"heading: the truth's |yaw rate| max {rmax:.3f} rad/s (at {res['yaw_rate_argmax_s']:.3f} s), 99th "
                  f"percentile {r99:.3f} rad/s; x the GNSS delay {GNSS_DELAY_S} s = {rmax * GNSS_DELAY_S:.4f}, "
                  f"{r99 * GNSS_DELAY_S:.4f} rad (the heading fix's sigma 0.0175)")
            if "ba_inside3" in res:
                s, e = res["ba_err_rms_start_end"]
                print(f"accel bias: inside 3 sigma {100 * res['ba_inside3']:.1f} %; RMS error at {SETTLE_S} s {s}, "
                      f"at the end {e} m/s^2; 9-state NEES inside its band at {100 * res['nees9_inside']:.1f} %")


if __name__ == "__main__":
    main()
