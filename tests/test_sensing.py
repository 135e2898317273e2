"""Sensing and the relative-state Kalman filter (issue 24, docs/model/sensing.md) against independent references:
filterpy's KalmanFilter, the undelayed filter on delayed truth, a Welch PSD, the Gauss-Markov closed form, finite
differences. Float64 (tests/conftest.py enables x64), tiny problems: none compiles a closed loop."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from filterpy.kalman import KalmanFilter
from scipy import signal

from landing_jax import config as cfg
from landing_jax.closed_loop import build, estimation
from landing_jax.sensors import kalman
from landing_jax.sensors.spec import ACCEL_BIAS_CORRELATION_S, IMU


@pytest.fixture(scope="module")
def built():
    """Params and settings of the Iris on vision (marker, GNSS fallback, height; 400 Hz, horizon 44 control
    periods), float64."""
    config = cfg.load_config(overrides=['vehicle.preset="iris"', "simulation.dt_s=0.0025", 'sensing.preset="vision"',
                                        'controller.approach="pid"', 'controller.descent="pid"',
                                        'simulation.dtype="float64"'])
    return build(config)


def _random_system(rng, n=4, m=3):
    F = np.eye(n) + 0.1 * rng.standard_normal((n, n))
    A = rng.standard_normal((n, n))
    Q = 0.01 * A @ A.T + 1e-3 * np.eye(n)
    H = rng.standard_normal((m, n))
    B = rng.standard_normal((m, m))
    R = 0.1 * B @ B.T + 0.05 * np.eye(m)
    return F, Q, H, R


def test_linear_gaussian_filter_equals_filterpy():
    """predict/update (masked rows included) equal filterpy's KalmanFilter on a random linear Gaussian system run
    with only the measured rows, to 1e-10 in float64."""
    rng = np.random.default_rng(3)
    n, m = 4, 3
    F, Q, H, R = _random_system(rng, n, m)
    Bu = 0.1 * rng.standard_normal((40, n))
    zs = rng.standard_normal((40, m))
    masks = rng.random((40, m)) > 0.3
    kf = KalmanFilter(dim_x=n, dim_z=m)
    kf.x, kf.P, kf.F, kf.Q = np.zeros(n), np.eye(n), F, Q
    x, P = jnp.zeros(n), jnp.eye(n)
    step = jax.jit(lambda x, P, bu, z, valid: kalman.update(*kalman.predict(x, P, jnp.asarray(F), jnp.asarray(Q), bu),
                                                            z, jnp.asarray(H), jnp.asarray(R), valid))
    for k in range(40):
        kf.predict(u=None)
        kf.x = kf.x + Bu[k]
        rows = np.flatnonzero(masks[k])
        if rows.size:
            kf.update(zs[k, rows], R=R[np.ix_(rows, rows)], H=H[rows])
        x, P = step(x, P, jnp.asarray(Bu[k]), jnp.asarray(zs[k]), jnp.asarray(masks[k]))
        np.testing.assert_allclose(np.asarray(x), kf.x, rtol=0, atol=1e-10)
        np.testing.assert_allclose(np.asarray(P), kf.P, rtol=0, atol=1e-10)


def test_estimator_step_equals_filterpy_on_its_model(built):
    """One ``estimation.fuse`` (the model (E1) with a rotated attitude, then (E2) with GNSS and height rows) equals
    filterpy with F, B, Q written out from (E1) here."""
    params, settings = built
    sp = params.sensing
    T = settings.control_period_steps * settings.dt
    rng = np.random.default_rng(5)
    R = np.linalg.qr(rng.standard_normal((3, 3)))[0]
    phi, q, qb = float(sp.accel_phi), float(sp.accel_noise) ** 2, float(sp.accel_bias_step) ** 2
    I3, Z3 = np.eye(3), np.zeros((3, 3))
    F = np.block([[I3, T * I3, -T * T / 2 * R], [Z3, I3, -T * R], [Z3, Z3, phi * I3]])
    B = np.vstack([T * T / 2 * I3, T * I3, Z3])
    Q = np.block([[T**3 * q / 4 * I3, T**2 * q / 2 * I3, Z3], [T**2 * q / 2 * I3, T * q * I3, Z3], [Z3, Z3, qb * I3]])
    x0 = rng.standard_normal(9)
    A = rng.standard_normal((9, 9))
    P0 = 0.01 * A @ A.T + 0.01 * np.eye(9)
    u = rng.standard_normal(3)
    z = rng.standard_normal(10)
    flags = np.array([1.0, 0.0, 1.0])  # gnss and height, no marker
    imu = jnp.asarray(np.concatenate([u, R.reshape(9), [1.0]]))
    fix = jnp.asarray(np.concatenate([z, flags]))
    x, P = jax.jit(lambda: estimation.fuse(jnp.asarray(x0), jnp.asarray(P0), imu, fix, jnp.asarray(T), sp))()
    kf = KalmanFilter(dim_x=9, dim_z=7, dim_u=3)
    kf.x, kf.P, kf.F, kf.Q, kf.B = x0.copy(), P0.copy(), F, Q, B
    kf.predict(u=u)
    H = np.zeros((7, 9))
    H[:6, :6] = np.eye(6)
    H[6, 2] = 1.0
    sig_h = float(sp.height_noise) + float(sp.height_per_range) * max(kf.x[2], 0.0)
    Rm = np.diag([float(sp.gnss_position)] * 3 + [float(sp.gnss_velocity)] * 3 + [sig_h]) ** 2
    kf.update(np.concatenate([z[:6], z[9:]]), R=Rm, H=H)
    np.testing.assert_allclose(np.asarray(x), kf.x, rtol=0, atol=1e-10)
    np.testing.assert_allclose(np.asarray(P), kf.P, rtol=0, atol=1e-10)


def _rows(rng, n_steps, R):
    """Synthetic IMU rows (u, R, valid) and measurement rows (gnss every 3rd, marker every 2nd, height always)."""
    imu = np.concatenate([0.3 * rng.standard_normal((n_steps, 3)), np.tile(R.reshape(9), (n_steps, 1)),
                          np.ones((n_steps, 1))], axis=1)
    imu[0, :3], imu[0, 12] = 0.0, 0.0  # no interval before the first instant
    z = rng.standard_normal((n_steps, 10))
    flags = np.stack([np.arange(n_steps) % 3 == 0, np.arange(n_steps) % 2 == 0, np.ones(n_steps, bool)], 1)
    return imu, np.concatenate([z, flags.astype(float)], axis=1)


@jax.jit
def _run(est, imu, fix, R, T, sp):
    def body(est, rows):
        k, i, f = rows
        est = estimation.advance(est, i, f, est.aux, jnp.asarray(R), T, sp, instant=k)
        return est, (est.x, est.P, est.output)
    return jax.lax.scan(body, est, (jnp.arange(imu.shape[0]), jnp.asarray(imu), jnp.asarray(fix)))[1]


def _with_horizon(sp, D):
    """The sensing parameters ``sp`` with the output predictor's per-axis (E1) tables for a horizon of ``D``
    control periods of 2.5 ms (``estimation.axis_tables``)."""
    transition, noise = estimation.axis_tables(0.0025, float(sp.accel_noise), float(sp.accel_bias_step),
                                               float(sp.accel_phi), D)[:2]
    return sp._replace(transition=jnp.asarray(transition), noise=jnp.asarray(noise))


def _state(x0, P0, D):
    return estimation.EstimatorState(jnp.asarray(x0), jnp.asarray(P0), jnp.zeros((D, 13)), jnp.zeros((D, 13)),
                                     jnp.zeros(15), jnp.zeros((1, 6)), jnp.zeros(18), jnp.zeros(25))


def test_delayed_horizon_equals_undelayed_filter_on_delayed_truth(built):
    """With a horizon of D control periods the filter's state at instant k is the undelayed filter's at k - D
    (the same inputs and measurements, D instants later); its output (the estimate now) is that state predicted
    through the last D inputs by filterpy (no update), mean and covariance, attitude held."""
    params, settings = built
    sp = params.sensing
    D = 5
    sp = _with_horizon(sp, D)
    T = jnp.asarray(0.0025)
    rng = np.random.default_rng(7)
    R = np.linalg.qr(rng.standard_normal((3, 3)))[0]
    imu, fix = _rows(rng, 30, R)
    x0, P0 = rng.standard_normal(9), np.diag(rng.uniform(0.1, 1.0, 9))
    x_now, P_now, _ = _run(_state(x0, P0, 0), imu, fix, R, T, sp)
    x_del, P_del, out_del = _run(_state(x0, P0, D), imu, fix, R, T, sp)
    assert np.all(np.isfinite(np.asarray(x_now))) and np.all(np.isfinite(np.asarray(out_del)))
    np.testing.assert_allclose(np.asarray(x_del[D:]), np.asarray(x_now[:-D]), rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.asarray(P_del[D:]), np.asarray(P_now[:-D]), rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.asarray(x_del[:D]), np.broadcast_to(x0, (D, 9)), rtol=0, atol=0)  # not started
    F, G, Q = (np.asarray(a) for a in estimation.step_model(T, jnp.asarray(R), sp))
    for k in (D + 3, 20, 29):
        kf = KalmanFilter(dim_x=9, dim_z=1, dim_u=3)
        kf.x, kf.P, kf.F, kf.Q, kf.B = np.asarray(x_del[k]), np.asarray(P_del[k]), F, Q, G
        for j in range(k - D + 1, k + 1):
            kf.predict(u=imu[j, :3])
        out = np.asarray(out_del[k])
        np.testing.assert_allclose(out[:6], kf.x[:6], rtol=0, atol=1e-12)
        np.testing.assert_allclose(out[9:15], np.sqrt(np.diag(kf.P))[:6], rtol=1e-9)


def _stationary_truth(dtype=jnp.float64):
    z3 = jnp.zeros(3, dtype)
    return (jnp.asarray([0.3, -0.2, 2.0]), z3, z3, jnp.eye(3, dtype=dtype), z3, jnp.zeros(2, dtype))


def test_imu_noise_has_the_configured_density(built):
    """The accelerometer's and gyro's white noise (drawn per instant from the sample's key) has the configured
    one-sided PSD 2 sigma_d^2 (Welch, 8192 samples at 400 Hz, 63 segments: the band mean's standard error is
    ~1 %; tolerance 5 %)."""
    params, settings = built
    key = estimation.sense_key((jnp.uint32(11), jnp.uint32(12)))
    truth = _stationary_truth()

    def one(i):
        normals, u = estimation.draw(key, i, jnp.float64)
        imu, _, aux = estimation.sense(settings, params, truth, jnp.zeros(15), normals, u, i == 0, i)
        return imu[:3], aux[12:15]

    accel, gyro = jax.jit(jax.vmap(one))(jnp.arange(1, 8193))
    fs = 1.0 / (settings.control_period_steps * settings.dt)
    for series, density in ((accel, IMU["imu_accel_noise_density"]), (gyro, IMU["imu_gyro_noise_density"])):
        for axis in range(3):
            _, psd = signal.welch(np.asarray(series[:, axis]), fs=fs, nperseg=256)
            assert abs(psd[1:-1].mean() / (2 * density**2) - 1) < 0.05


def test_accelerometer_bias_random_walk_grows_as_configured(built):
    """From zero, the accelerometer bias after N instants has the Gauss-Markov variance
    sigma_rw^2 tau / 2 (1 - exp(-2 N T / tau)) (continuous closed form; 4000 samples x 3 axes, tolerance 8 % ~ 4.5
    standard errors)."""
    params, settings = built
    truth = _stationary_truth()
    N, M = 400, 4000

    def run(seed):
        key = estimation.sense_key((jnp.uint32(seed), jnp.uint32(1)))

        def body(aux, i):
            normals, u = estimation.draw(key, i, jnp.float64)
            _, _, aux = estimation.sense(settings, params, truth, aux, normals, u, i == 0, i)
            return aux, None
        return jax.lax.scan(body, jnp.zeros(15), jnp.arange(1, N + 1))[0][6:9]

    bias = np.asarray(jax.jit(jax.vmap(run))(jnp.arange(M)))
    T, tau, rw = settings.control_period_steps * settings.dt, ACCEL_BIAS_CORRELATION_S, IMU["imu_accel_random_walk"]
    expected = rw**2 * tau / 2 * (1 - math.exp(-2 * N * T / tau))
    assert abs(np.mean(bias**2) / expected - 1) < 0.08


def test_gradients_through_the_estimator_match_finite_differences(built):
    """d(estimate now)/d(GNSS noise sigma, accelerometer density) through 12 filter steps (buffers, horizon 3,
    output predictor): reverse mode equals central differences (float64, h = 1e-6 relative) to 1e-6."""
    params, settings = built
    sp0 = params.sensing
    D = 3
    sp0 = _with_horizon(sp0, D)
    rng = np.random.default_rng(9)
    R = np.linalg.qr(rng.standard_normal((3, 3)))[0]
    imu, fix = _rows(rng, 12, R)
    x0, P0 = rng.standard_normal(9), np.diag(rng.uniform(0.1, 1.0, 9))

    def loss(theta):
        sp = sp0._replace(gnss_position=theta[0], accel_noise=theta[1])
        _, _, out = _run(_state(x0, P0, D), imu, fix, R, jnp.asarray(0.0025), sp)
        return jnp.sum(out[-1, :6] ** 2) + jnp.sum(out[-1, 9:15])

    theta = jnp.asarray([float(sp0.gnss_position), float(sp0.accel_noise)])
    loss = jax.jit(loss)
    grad = np.asarray(jax.jit(jax.grad(loss))(theta))
    assert np.all(np.isfinite(grad))
    for i in range(2):
        h = 1e-6 * float(theta[i])
        e = jnp.zeros(2).at[i].set(h)
        fd = (float(loss(theta + e)) - float(loss(theta - e))) / (2 * h)
        assert abs(grad[i] - fd) <= 1e-6 * max(1.0, abs(fd))


def test_a_covariance_that_is_not_positive_definite_gives_nan(built):
    """The health check: a covariance with a non-positive diagonal entry (or a NaN estimate) turns the estimate
    into NaN,
    which the loop's divergence check reads as ``diverged``."""
    params, _ = built
    P = jnp.diag(jnp.asarray([1.0] * 8 + [-1e-3]))
    est = _state(np.zeros(9), P, 0)
    imu = jnp.zeros(13)
    fix = jnp.concatenate([jnp.zeros(10), jnp.zeros(3)])
    out = jax.jit(estimation.advance)(est, imu, fix, est.aux, jnp.eye(3), jnp.asarray(0.0025),
                                      params.sensing)
    assert bool(jnp.all(jnp.isnan(out.x))) and bool(jnp.all(jnp.isnan(out.output)))
    assert bool(kalman.healthy(jnp.zeros(9), jnp.eye(9)))
    assert not bool(kalman.positive_definite(jnp.asarray([[1.0, 2.0], [2.0, 1.0]])))  # diagonal > 0, not PD


def test_filter_nees_stays_inside_its_chi_square_band_on_the_iris():
    """Over 16 seeds of the Iris on RTK (400 Hz, hover at 0.5 m above a sea-state-2 deck, PX4's default PID gains
    on the Iris model, float32 as the sweeps run), the filter's normalised estimation error squared at its fusion
    horizon, averaged over the seeds, lies inside its chi-square 95 % band chi2(9 M) / M at >= 90 % of the stamps
    (95 % expected for a consistent filter). The truth is the simulated state at the horizon's stamp."""
    from scipy import stats

    from landing_jax.closed_loop import rollout

    config = cfg.load_config(overrides=['vehicle.preset="iris"', "simulation.dt_s=0.0025", 'sensing.preset="rtk"',
                                        'controller.approach="pid"', 'controller.descent="pid"',
                                        'simulation.mode="rpc"',
                                        "controller.pid.mass_kg=1.5",
                                        "controller.pid.inertia_kg_m2=[0.029125, 0.029125, 0.055225]",
                                        "simulation.duration_s=0.6"])
    params, settings = build(config)
    M, D = 16, settings.sensing_horizon
    out, (y, d) = jax.jit(jax.vmap(lambda i: rollout(params, settings, jnp.asarray(0), i, record=True)))(jnp.arange(M))
    assert np.all(np.asarray(out.status) == 0)  # every sample still flying (none diverged)
    x, P = np.asarray(y.estimator.x, np.float64), np.asarray(y.estimator.P, np.float64)
    aux, rp, rv = np.asarray(y.estimator.aux), np.asarray(d.rel_position), np.asarray(d.rel_velocity)
    n = x.shape[1]
    lo, hi = stats.chi2.ppf([0.025, 0.975], 9 * M) / M
    inside = []
    for k in range(D + 20, n - 1):  # row k + 1 holds instant k's filter, at stamp k - D; bias b_j in row j + 1
        j = k - D
        e = x[:, k + 1] - np.concatenate([rp[:, j], rv[:, j], aux[:, j + 1, 6:9]], axis=1)
        nees = np.einsum("mi,mi->m", e, np.linalg.solve(P[:, k + 1], e[..., None])[..., 0]).mean()
        inside.append(lo <= nees <= hi)
    assert np.mean(inside) >= 0.9, np.mean(inside)


def test_sensor_draws_depend_on_the_sample_and_instant_only():
    """The sensors' random numbers of (sample, instant) are the same drawn alone or inside any batch (they come
    from the sample's own noise key, ``closed_loop.sample_keys``), and differ between samples and instants."""
    from landing_jax import rng
    from landing_jax.closed_loop import sample_keys

    def draws(index, i):
        _, noise_key, _ = sample_keys(jnp.asarray(0), index)
        return estimation.draw(estimation.sense_key(rng.split_key(noise_key)), i, jnp.float32)[0]

    one = jax.jit(draws)(jnp.asarray(5), jnp.asarray(7))
    batch = jax.jit(jax.vmap(draws, in_axes=(0, None)))(jnp.arange(3, 9), jnp.asarray(7))
    np.testing.assert_array_equal(np.asarray(batch[2]), np.asarray(one))
    assert not np.allclose(np.asarray(batch[0]), np.asarray(batch[1]))
    assert not np.allclose(np.asarray(jax.jit(draws)(jnp.asarray(5), jnp.asarray(8))), np.asarray(one))


def test_simulate_records_the_estimate_and_draws_its_error(tmp_path):
    """``simulate`` on the Iris with GNSS writes the ``estimate_*`` keys (and their standard deviations), the MRU
    and the estimation-error figure; the estimate's error at the recorded instants is finite and its standard
    deviations positive; under "perfect" none of those keys exists."""
    from landing_jax.simulate import simulate

    overrides = ['vehicle.preset="iris"', "simulation.dt_s=0.0025", 'controller.approach="pid"',
                 'controller.descent="pid"', "controller.pid.mass_kg=1.5",
                 "controller.pid.inertia_kg_m2=[0.029125, 0.029125, 0.055225]", "simulation.duration_s=0.3"]
    summary = simulate(cfg.load_config(overrides=[*overrides, 'sensing.preset="gnss"']), tmp_path / "gnss")
    assert "estimation_error.png" in summary["figures"]
    traj = np.load(tmp_path / "gnss" / "trajectory.npz")
    for key in ("estimate_relative_position_m", "estimate_relative_velocity_mps", "estimate_accel_bias_m_per_s2",
                "estimate_relative_position_std_m", "estimate_relative_velocity_std_mps", "mru_heave_rate_mps"):
        assert key in traj.files and traj[key].shape[0] == traj["t"].shape[0]
    from landing_jax.plotting.estimation import estimation_error

    _, ep, ev, std = estimation_error(traj)
    assert np.all(np.isfinite(ep)) and np.all(np.isfinite(ev)) and np.all(std > 0)
    simulate(cfg.load_config(overrides=overrides), tmp_path / "perfect", plots=False)
    assert not any(k.startswith("estimate_") for k in np.load(tmp_path / "perfect" / "trajectory.npz").files)


def test_sensor_draws_equal_jax_random_bitwise():
    """``estimation.sense_key`` and ``draw`` (structure-of-arrays threefry on the key's words) give exactly
    ``jax.random.fold_in`` / ``normal`` / ``uniform`` of the same keys, batched and alone."""
    def reference(words, i):
        key = jax.random.fold_in(jnp.stack(words).astype(jnp.uint32), estimation.SENSE_STREAM)
        k = jax.random.fold_in(key, i)
        return (key, jax.random.normal(k, (estimation.N_NORMALS,), jnp.float32),
                jax.random.uniform(jax.random.fold_in(k, 1), (), jnp.float32))

    def ours(words, i):
        key = estimation.sense_key(words)
        return (key, *estimation.draw(key, i, jnp.float32))

    w = (jnp.asarray([1, 123456789, 0xFFFFFFFF, 7], jnp.uint32), jnp.asarray([2, 987654321, 5, 0], jnp.uint32))
    i = jnp.asarray([0, 77, 40000, 3])
    for a, b in zip(jax.jit(jax.vmap(reference))(w, i), jax.jit(jax.vmap(ours))(w, i)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    # the loop's gated draw (each sensor's normals inside a cond on its schedule): the same numbers when due, 0 not
    key = estimation.sense_key((jnp.uint32(3), jnp.uint32(4)))
    full, on, off = jax.jit(lambda k: (estimation.draw(k, jnp.asarray(9), jnp.float32),
                                       *(estimation.draw(k, jnp.asarray(9), jnp.float32, (jnp.asarray(flag),) * 3)
                                         for flag in (True, False))))(key)
    np.testing.assert_array_equal(np.asarray(on[0]), np.asarray(full[0]))
    assert float(on[1]) == float(full[1]) and float(off[1]) == 0.0
    np.testing.assert_array_equal(np.asarray(off[0])[12:22], 0.0)
    np.testing.assert_array_equal(np.asarray(off[0])[:12], np.asarray(full[0])[:12])
    np.testing.assert_array_equal(np.asarray(off[0])[22:], np.asarray(full[0])[22:])
    # the MRU's six normals of plant step i: its own stream of the sensors' key
    mru = jax.jit(jax.vmap(lambda a, b, i: estimation.mru_draw((a, b), i, jnp.float32)))(*w, i)
    ref = jax.jit(jax.vmap(lambda a, b, i: jax.random.normal(jax.random.fold_in(jax.random.fold_in(
        reference((a, b), i)[0], estimation.MRU_STREAM), i), (6,), jnp.float32)))(*w, i)
    np.testing.assert_array_equal(np.asarray(mru), np.asarray(ref))


def test_presets_that_differ_only_in_numbers_share_one_program():
    """"rtk" and "gnss" (the same sensors and schedule, other noise values) give equal ``Settings`` (the program:
    ``Settings.sensing`` is "filter") and the same parameter structure, so the engine's executable key
    (``montecarlo.engine.executable``: settings, batch, tree, leaf shapes and dtypes) is one; "vision" (a marker
    on its own schedule) and "perfect" are other programs; the numbers differ in ``Params.sensing``."""
    base = ['vehicle.preset="iris"', "simulation.dt_s=0.0025", 'controller.approach="pid"', 'controller.descent="pid"']

    def key(preset, *extra):
        params, settings = build(cfg.load_config(overrides=[*base, f'sensing.preset="{preset}"', *extra]))
        leaves, treedef = jax.tree_util.tree_flatten(params)
        return (settings, treedef, tuple((x.shape, str(x.dtype)) for x in leaves)), params

    (rtk, p_rtk), (gnss, p_gnss) = key("rtk"), key("gnss")
    assert rtk == gnss and hash(rtk[0]) == hash(gnss[0]) and rtk[0].sensing == "filter"
    assert float(p_rtk.sensing.gnss_position) == np.float32(0.02) and float(p_gnss.sensing.gnss_position) == 0.5
    assert key("gnss", "sensing.gnss_velocity_noise_mps=0.2")[0] == gnss  # an override of a number: the same too
    assert key("vision")[0][0] != gnss[0] and key("perfect")[0][0] != gnss[0]


def test_the_loops_per_sensor_fix_rings_and_schedule_equal_the_dense_ring(built):
    """The loop's path (``advance`` with ``periods`` and ``due``: each sensor's fixes in its own ring, its update
    rows inside a cond on its stamp) gives the filter of the (D, 13) ring with the rows masked by their flags
    (D = 5; GNSS every 3rd instant, marker every 2nd, height always, as ``_rows``)."""
    params, _ = built
    sp = params.sensing
    D, periods = 5, (3, 2, 1)
    sp = _with_horizon(sp, D)
    rng = np.random.default_rng(11)
    R = np.linalg.qr(rng.standard_normal((3, 3)))[0]
    imu, fix = _rows(rng, 24, R)
    x0, P0 = rng.standard_normal(9), np.diag(rng.uniform(0.1, 1.0, 9))
    dense = _run(_state(x0, P0, D), imu, fix, R, jnp.asarray(0.0025), sp)

    @jax.jit
    def sparse(est):
        def body(est, rows):
            k, i, f = rows
            due = tuple((k - D >= 0) & ((k - D) % p == 0) for p in periods)
            est = estimation.advance(est, i, f, est.aux, jnp.asarray(R), jnp.asarray(0.0025), sp,
                                     instant=k, due=due, periods=periods)
            return est, (est.x, est.P, est.output)
        return jax.lax.scan(body, est, (jnp.arange(24), jnp.asarray(imu), jnp.asarray(fix)))[1]

    est = _state(x0, P0, D)._replace(fixes=estimation.empty_fixes(periods, D, jnp.float64))
    assert [r.shape[0] for r in est.fixes] == [2, 3, 6]
    for a, b in zip(sparse(est), dense):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=0, atol=1e-12)
