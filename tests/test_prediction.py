"""The deck-motion predictor and the look-ahead descent triggers (``mission.descent_trigger = "predicted"`` /
``"oracle"``, landing_jax/prediction.py, docs/model/prediction.md).

The forecast is checked against closed forms (a sinusoid's AR(2) recursion, the sinusoid itself), the spectral
sea's exact component sum (``seas.response``, NumPy float64), and NumPy's least squares on the recorded
history; the trigger never reads the future (a sea changed after t0 leaves every decision before t0 bit for
bit), and the oracle's future is the motion the loop then meets."""

from __future__ import annotations

import functools
import math
import types

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from causality import assert_unchanged_before, sea_change_scan

from landing_jax import closed_loop
from landing_jax import config as cfg
from landing_jax import prediction as pred
from landing_jax.closed_loop.events import oracle_vessel_motion
from landing_jax.closed_loop.rollout import sample_start
from landing_jax.closed_loop.sampling import with_lines
from landing_jax.physics import seas
from landing_jax.physics.vessel import VesselState

_forecast = jax.jit(pred.forecast, static_argnums=(1, 2))  # one compiled program per (shape, order, steps)


def _state(x: np.ndarray, count: int | None = None) -> pred.PredictorState:
    x = np.atleast_2d(x)
    return pred.PredictorState(jnp.asarray(x), jnp.asarray(x.shape[1] if count is None else count, jnp.int32),
                               jnp.zeros((), x.dtype))


def test_ar2_of_a_sinusoid_is_its_recursion():
    # x_n = A sin(w n D + phi): x_n = 2 cos(w D) x_{n-1} - x_{n-2}, no intercept
    d, w = 0.5, 0.63
    x = 0.3 * np.sin(w * d * np.arange(40) + 0.4)
    coef, mean, scale = jax.jit(pred.ar_fit, static_argnums=2)(jnp.asarray(x), jnp.asarray(40, jnp.int32), 2)
    # the fit is of (x - mean)/scale: the intercept absorbs the mean, the lags keep the recursion
    np.testing.assert_allclose(np.asarray(coef[1:]), [2 * np.cos(w * d), -1.0], atol=1e-9)


@pytest.mark.parametrize("order, count", [(2, 60), (8, 60), (8, 24)])
def test_forecast_of_a_sinusoid_is_exact_once_the_window_holds_enough(order, count):
    """A sinusoid plus a constant over 10 s ahead, from a full window or from the 3 p samples the trigger
    waits for (the history's older entries still zero: a growing window)."""
    d, w, steps = 0.5, 0.71, 20
    t = d * np.arange(60 + steps)
    x = 0.8 * np.cos(w * t - 1.1) + 0.25
    hist = np.where(np.arange(60) >= 60 - count, x[:60], 0.0)
    f = np.asarray(_forecast(_state(hist, count), order, steps))[0]
    np.testing.assert_allclose(f, x[60:], atol=1e-8)


def test_forecast_of_two_sinusoids_is_exact():
    d, steps = 0.5, 20
    t = d * np.arange(60 + steps)
    x = 0.5 * np.sin(0.55 * t) + 0.2 * np.cos(1.3 * t + 0.3)
    f = np.asarray(_forecast(_state(x[:60]), 8, steps))[0]
    np.testing.assert_allclose(f, x[60:], atol=1e-7)


def test_householder_qr_and_back_substitution_equal_lapack():
    """``householder_r`` and ``back_substitute`` (the fit's QR and triangular solve in elementwise XLA ops) against
    NumPy's LAPACK QR (geqrf: the same sign convention, R_kk = -sign(a_kk) |a_k:,k|) and solve, float64."""
    rng = np.random.default_rng(7)
    s = rng.standard_normal((61, 10))
    s[:, 3] *= 1e-4  # a weak column, as the stack's ridge rows
    r = np.asarray(jax.jit(pred.householder_r, static_argnums=1)(jnp.asarray(s), 9))
    q, ref = np.linalg.qr(s[:, :9])
    np.testing.assert_allclose(np.triu(r[:9, :9]), ref, rtol=0, atol=1e-13)
    np.testing.assert_allclose(r[9:, :9], 0.0, atol=0)  # zeros below R
    np.testing.assert_allclose(r[:9, 9], q.T @ s[:, 9], rtol=0, atol=1e-13)  # the right-hand side: Q^T b
    np.testing.assert_allclose(np.linalg.norm(r[9:, 9]), np.linalg.norm(s[:, 9] - q @ (q.T @ s[:, 9])), rtol=1e-12)
    x = np.asarray(jax.jit(pred.back_substitute)(jnp.asarray(ref), jnp.asarray(s[:9, 9])))
    np.testing.assert_allclose(x, np.linalg.solve(ref, s[:9, 9]), rtol=1e-11)


def test_forecast_equals_the_lapack_fits_forecast():
    """The loop's fit (``_solve_ridge_qr``: Householder in XLA) forecasts as the LAPACK QR + trsm fit it replaced
    (``_solve_ridge_qr_lapack``), float64, on records of one, two and twenty sinusoids, full and growing windows. The
    coefficients themselves differ by up to 3e-6 on the one-sinusoid record: there the data leave 6 of the 9
    directions to the ridge's rounding-level weight, so round-off moves them along directions the forecast does not
    see."""
    t = 0.5 * np.arange(80)
    rng = np.random.default_rng(3)
    records = [0.8 * np.cos(0.71 * t - 1.1) + 0.25, 0.5 * np.sin(0.55 * t) + 0.2 * np.cos(1.3 * t + 0.3),
               sum(rng.uniform(0.05, 0.3) * np.sin(w * t + rng.uniform(0, 6)) for w in rng.uniform(0.3, 1.5, 20))]

    def forecast(solve, x, count):
        a, b, m, mean, scale = pred._design(x, count, 8)
        return pred.ar_forecast(x, solve(a, b, m), mean, scale, 20)

    ours = jax.jit(functools.partial(forecast, pred._solve_ridge_qr))
    lapack = jax.jit(functools.partial(forecast, pred._solve_ridge_qr_lapack))
    for k, x in enumerate(records):
        for count in (60, 24):
            hist = jnp.asarray(np.where(np.arange(60) >= 60 - count, x[:60], 0.0))
            c = jnp.asarray(count, jnp.int32)
            new, ref = np.asarray(ours(hist, c)), np.asarray(lapack(hist, c))
            np.testing.assert_allclose(new, ref, rtol=0, atol=1e-9, err_msg=f"record {k}, count {count}")
            if k < 2:  # the exact records: both are exact
                np.testing.assert_allclose(new, x[60:], rtol=0, atol=1e-11)


def test_the_forecast_calls_no_lapack_kernel():
    """The trigger's forecast lowers to no custom call: jaxlib's batched LAPACK kernels (geqrf, trsm) wait on their
    own tasks in XLA's intra-op thread pool, whose threads the host devices' programs occupy (the deadlock below)."""
    fc = jax.jit(jax.vmap(lambda h: pred.forecast(pred.PredictorState(h, jnp.asarray(60, jnp.int32),
                                                                      jnp.zeros((), h.dtype)), 8, 12)))
    text = fc.lower(jax.ShapeDtypeStruct((64, 6, 60), jnp.float32)).as_text()
    assert "custom_call" not in text


# Two host devices, each shard a loop whose body forecasts a batch of histories (as the engine's shard_map of
# rollout_batch does) beside an independent op: with the LAPACK fit both devices' programs blocked in geqrf, each
# waiting for tasks queued behind the other on the 2-thread intra-op pool (the bench's predicted-trigger record).
TWO_DEVICE_FORECAST = """
import jax, jax.numpy as jnp, numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec as P
from landing_jax import prediction as pred
mesh = Mesh(np.array(jax.local_devices()), ("s",))
assert len(jax.local_devices()) == 2
def shard(h):
    def body(i, carry):
        h, acc = carry
        f = jax.vmap(lambda x: pred.forecast(pred.PredictorState(x, jnp.asarray(60, jnp.int32), jnp.zeros((), x.dtype)),
                                             8, 12))(h)
        return h * 0.999 + 1e-3 * f[..., :1].mean(), acc + f.sum()
    h2, acc = jax.lax.fori_loop(0, 20, body, (h, jnp.zeros((), h.dtype)))
    return h2 + 0 * jnp.cumsum(jnp.sin(h), axis=-1), acc[None]
fn = jax.jit(jax.shard_map(shard, mesh=mesh, in_specs=P("s"), out_specs=(P("s"), P("s")), check_vma=False))
h = np.sin(0.3 * np.arange(60) + 0.1 * np.arange(64 * 6).reshape(64, 6, 1)).astype(np.float32)
out = jax.block_until_ready(fn(jax.device_put(h, NamedSharding(mesh, P("s")))))
print("finite", bool(np.all(np.isfinite(np.asarray(out[1])))))
"""


def test_the_forecast_runs_on_two_host_devices():
    """Regression (the bench's predicted-trigger record hung on two host devices): the two-device program finishes
    (a subprocess with a timeout; the LAPACK fit deadlocked it at this batch)."""
    import os
    import subprocess
    import sys

    from conftest import ROOT

    env = {k: v for k, v in os.environ.items() if not k.startswith(("JAX_", "XLA_"))}
    env.update(JAX_PLATFORMS="cpu", XLA_FLAGS="--xla_force_host_platform_device_count=2")
    try:
        proc = subprocess.run([sys.executable, "-c", TWO_DEVICE_FORECAST], cwd=ROOT, env=env, capture_output=True,
                              text=True, timeout=300)
    except subprocess.TimeoutExpired:
        pytest.fail("the two-device forecast did not finish in 300 s (a deadlock)")
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "finite True" in proc.stdout


@pytest.fixture(scope="module")
def spectral_series():
    """(40, 4 channels, 80) samples of the spectral sea (sea state 6, 60 deg, 64 components) at 0.5 s from its exact
    component sum (float64): heave, heave rate, roll, pitch."""
    config = cfg.load_config("configs/envelope/spectral_mission.toml", ["vessel.sea_state=6",
                                                                        "vessel.wave_heading_deg=60",
                                                                        'simulation.dtype="float64"'])
    params, settings = closed_loop.build(config)
    params = with_lines(params, settings, jnp.asarray(0, jnp.uint32))
    d, n, steps = 0.5, 60, 20
    t = d * np.arange(n + steps)
    series = []
    for s in range(40):
        comp = seas.components_of(params.lines, seas.draw_phases(jax.random.PRNGKey(100 + s),
                                                                 settings.wave_components, jnp.float64))
        disp, rate = seas.response(comp, t), seas.response(comp, t, 1)
        series.append(np.stack([disp[:, 0], rate[:, 0], disp[:, 1], disp[:, 2]]))  # heave, heave rate, roll, pitch
    return np.asarray(series)  # (S, 4, n + steps)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_spectral_forecast_error_grows_with_horizon_below_the_motions_std(spectral_series, dtype):
    """The default predictor (p 8, 0.5 s, full 30 s window) on the spectral sea, in float64 and in float32 (the
    sweeps' dtype): the relative RMS error grows with the horizon, stays below each channel's std to the claimed
    6 s, and below 10 % of it 1 s ahead."""
    series = spectral_series
    n, steps = 60, 20
    fc = jax.jit(jax.vmap(lambda h: pred.forecast(pred.PredictorState(h, jnp.asarray(n, jnp.int32),
                                                                      jnp.zeros((), h.dtype)), 8, steps)))
    f = np.asarray(fc(jnp.asarray(series[:, :, :n].astype(dtype)))).astype(np.float64)
    err, std = f - series[:, :, n:], series.std(axis=(0, 2))
    rms = np.sqrt((err**2).mean(axis=0)) / std[:, None]  # (4, J): relative RMS error at j = 1 .. J (0.5 s each)
    claimed = 12  # prediction_horizon_s = 6 s
    for c in range(4):
        at = rms[c, [1, 3, 7, 11]]  # 1, 2, 4, 6 s
        assert np.all(np.diff(at) > 0), (c, at)
        assert rms[c, :claimed].max() < 1.0, (c, rms[c])
    assert rms[:, 1].max() < 0.1  # 1 s ahead: within 10 % of the std


N_SAMPLES = 16
T_CHANGE = 11.0  # s: the sea changes from here on in the second run
OVERRIDES = ['simulation.mode="mission"', "simulation.duration_s=15.0", 'mission.descent_trigger="predicted"',
             "mission.dwell_timeout_s=14.0", "mission.prediction_order=4", "mission.prediction_window_s=12.0",
             "mission.prediction_horizon_s=4.0", "mission.prediction_hold_s=1.0", "mission.quiescence_threshold=2.0",
             'vessel.sea_model="spectrum"', "vessel.sea_state=4", "wind.steady=0.0"]


@pytest.fixture(scope="module")
def runs():
    """Per-step (phase, peak, count, descent_by_timeout, vessel state, dwell) of 16 hover-start missions under the
    predicted trigger, for the true sea and for a sea 3x rougher after T_CHANGE (tests/causality.py)."""
    config = cfg.load_config(None, OVERRIDES)
    params, settings = closed_loop.build(config)
    assert settings.predictor.kind == "predicted" and settings.predictor.min_count == 12

    def record(carry, params):
        p = carry.y.predictor
        return (carry.phase, p.peak, p.count, carry.descent_by_timeout, closed_loop.loop_arrays(carry.y.vessel),
                carry.dwell, p.history, carry.descent_rel_position.z)

    run = sea_change_scan(settings, record)
    return params, settings, run(params, np.inf, N_SAMPLES), run(params, T_CHANGE, N_SAMPLES)


def test_predicted_trigger_never_reads_the_future(runs):
    params, settings, same, rough = runs
    n_before = int(round(T_CHANGE / settings.dt)) - 1
    assert_unchanged_before(same, rough, n_before)
    # the change is real: the deck and the forecasts differ afterwards
    assert not np.array_equal(same[1][:, n_before + 30:], rough[1][:, n_before + 30:])


def test_predicted_descent_starts_only_on_a_quiet_forecast(runs):
    """Each descent not by timeout starts at a decimated sample, after the dwell, with a full-enough history and a
    forecast peak below the threshold; that peak is the index of NumPy's least-squares AR forecast of the
    recorded history, and the history is the deck motion of the recorded vessel states."""
    params, settings, same, _ = runs
    phase, peak, count, timeout, vessel, dwell, history, height = same
    spec, mission = settings.predictor, params.mission
    thr = float(mission.quiescence_threshold)
    switch = np.argmax(phase == 1, axis=1)
    started = (phase == 1).any(axis=1)
    assert started.all()
    went = started & ~timeout[:, -1]
    assert went.sum() >= 3 and (~went).sum() >= 1  # the test bites both ways
    checked = 0
    motion_of = jax.jit(jax.vmap(lambda v: pred.measured_deck_motion(v, settings.deck)))
    for s in range(N_SAMPLES):
        k = switch[s]
        if not went[s]:
            assert (k + 1) * settings.dt == pytest.approx(float(mission.trigger_timeout), abs=0.5 * settings.dt)
            continue
        assert (k + 1) % spec.decimation == 0 and count[s, k] >= spec.min_count
        assert peak[s, k] < thr and dwell[s, k] >= float(mission.dwell_time) - 0.5 * settings.dt
        # the history: measured_deck_motion of the recorded vessel states at the decimated instants
        ks = np.arange(k, -1, -spec.decimation)[: count[s, k]][::-1]
        rec = np.asarray(motion_of(VesselState(*(jnp.asarray(v[s, ks]) for v in vessel)))).T
        np.testing.assert_allclose(history[s, k][:, -len(ks):], rec, rtol=1e-5, atol=1e-6)
        # NumPy's least squares (float64, LAPACK gelsd) of (P2) with (P5)'s Tikhonov term (the same weight, in
        # float32's eps), in the scaled difference basis (P4), on it, iterated (P3)
        h = history[s, k][:, -count[s, k]:].astype(np.float64)
        p, steps = spec.order, spec.steps
        fut = []
        for x in h:
            mu, sd = x.mean(), x.std()
            z = (x - mu) / sd
            lag = np.column_stack([z[p - j:len(z) - j] for j in range(1, p + 1)])
            t = np.array([[(-1) ** m * math.comb(k, m) if m <= k else 0 for k in range(p)] for m in range(p)])
            dif = lag @ t
            col = np.sqrt((dif**2).mean(axis=0))
            a = np.column_stack([np.ones(len(z) - p), dif / col])
            m = np.zeros((p + 1, p + 1))
            m[0, 0], m[1:, 1:] = 1.0, t / col[None, :]
            lam = pred.RIDGE_EPS * np.finfo(np.float32).eps * np.sum(a * a) / np.sum(m * m)
            beta = np.linalg.lstsq(np.vstack([a, np.sqrt(lam) * m]), np.concatenate([z[p:], np.zeros(p + 1)]),
                                   rcond=None)[0]
            coef = m @ beta
            lags = list(z[::-1][:p])
            out = []
            for _ in range(steps):
                nxt = coef[0] + np.dot(coef[1:], lags)
                lags = [nxt] + lags[:-1]
                out.append(mu + sd * nxt)
            fut.append(out)
        motion = np.concatenate([h[:, -1:], np.asarray(fut)], axis=1)
        scales = types.SimpleNamespace(**{k: float(getattr(mission, k)) for k in
                                          ("heave_rate_scale", "angle_scale", "rate_scale")})
        idx = np.asarray(pred.motion_index(motion, scales))
        pp = mission.prediction
        span = min(float(pp.horizon), max(float(height[s, k]), 0.0) / float(pp.descent_speed) + float(pp.hold))
        j = np.arange(steps + 1)
        expected = idx[(j - 1) * float(pp.interval) < span - 1e-6].max()
        np.testing.assert_allclose(peak[s, k], expected, rtol=1e-4)  # float32 QR vs float64 SVD
        checked += 1
    assert checked >= 3


def test_oracle_future_is_the_motion_the_loop_meets(runs):
    """``oracle_vessel_motion`` from a recorded state equals the deck motion recorded 0.5 .. 4 s later (its own 0.1 s
    RK4 against the loop's 0.02 s)."""
    params, settings, same, _ = runs
    vessel = same[4]
    spec = settings.predictor
    params_l = with_lines(params, settings, jnp.asarray(0, jnp.uint32))
    oracle = jax.jit(lambda v, t, w: oracle_vessel_motion(params_l, settings, w, v, t, None))
    motion = jax.jit(jax.vmap(lambda v: pred.measured_deck_motion(v, settings.deck)))
    for s in (0, 5):
        ctx, carry0 = sample_start(params_l, settings, jnp.asarray(0, jnp.uint32),
                                                       jnp.asarray(s, jnp.int32))
        k = 99  # the state at t1 = 2 s (no sample lands before 6 s: the history needs 12 samples)
        t1 = jnp.asarray((k + 1) * settings.dt, jnp.float32)
        v1 = closed_loop.to_soa(VesselState(*(jnp.asarray(v[s, k]) for v in vessel)))
        future = np.asarray(oracle(v1, t1, ctx.waves))
        ks = k + spec.decimation * np.arange(1, spec.steps + 1)
        rec = np.asarray(motion(VesselState(*(jnp.asarray(v[s, ks]) for v in vessel)))).T
        scale = np.abs(rec).max(axis=1, keepdims=True)
        np.testing.assert_allclose(future / scale, rec / scale, atol=2e-4)
