"""Turbulence shaping filters (MODEL_NOTES 7-9): stability and stationary RMS over many seeds."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from landing_jax.integrate import rk4_step
from landing_jax.physics import wind

RMS = np.array([0.696, 0.981, 0.981, 0.696, 0.981, 0.981])  # per sigma sqrt(S), MODEL_NOTES 8


def _params(sigma=2.0, noise=1.0, airspeed=10.0):
    return wind.WindParams(
        sigma=jnp.full(6, sigma), length_scale=jnp.array([23.0, 3.0, 23.0, 23.0, 3.0, 23.0]),
        airspeed=jnp.array(airspeed), noise_intensity=jnp.array(noise), steady=jnp.array(0.5),
        gust_amp=jnp.array([-0.04, 0.05, -0.03]), gust_freq=jnp.array(0.5))


def test_filters_are_stable_and_literal_tj_is_not():
    params = _params()
    den2, _, den3, _ = (np.asarray(a) for a in wind.filter_coefficients(params))
    for row in [*den2, *den3]:
        poles = np.roots(np.r_[1.0, row[::-1]])
        assert poles.real.max() < 0
    # As printed (no s term in the denominator) T_j is unstable for L = 23 m, V = 10 m/s (MODEL_NOTES 7).
    q = 10.0 / 23.0
    literal = np.roots([1.0, 12.836 * q, 0.0, 6.498 * q**3])
    assert literal.real.max() > 0
    np.testing.assert_allclose(sorted(literal.imag)[-1], 0.309, atol=2e-3)


def test_lyapunov_rms_matches_model_notes():
    pytest.importorskip("scipy")
    params = _params(sigma=3.0, noise=2.0)
    expected = RMS * 3.0 * np.sqrt(2.0)
    np.testing.assert_allclose(wind.stationary_rms(params), expected, rtol=2e-3)


def _simulated_rms(dt, n_seeds=256, t_burn=30.0, t_end=90.0, sigma=2.0, noise=1.0):
    params = _params(sigma=sigma, noise=noise)
    n_steps = int(round(t_end / dt))
    n_burn = int(round(t_burn / dt))
    f = lambda t, y, w: (wind.wind_derivative(y, params, w), None)  # noqa: E731
    dt_arr = jnp.array(dt)
    scale = jnp.sqrt(params.noise_intensity / dt_arr)

    def one(key):
        def step(carry, i):
            y, acc = carry
            w = scale * jax.random.normal(jax.random.fold_in(key, i), (6,), jnp.float64)
            y, _ = rk4_step(f, i.astype(jnp.float64) * dt_arr, y, dt_arr, w)
            out = wind.turbulence(y, params)
            acc = acc + jnp.where(i >= n_burn, out**2, 0.0)
            return (y, acc), None

        (y, acc), _ = jax.lax.scan(step, (wind.zero_state(jnp.float64), jnp.zeros(6)), jnp.arange(n_steps))
        return acc / (n_steps - n_burn)

    keys = jax.random.split(jax.random.PRNGKey(42), n_seeds)
    mean_sq = jax.jit(jax.vmap(one))(keys)
    return np.sqrt(np.asarray(mean_sq).mean(0)) / (sigma * np.sqrt(noise))


@pytest.fixture(scope="module")
def rms_by_step():
    return {dt: _simulated_rms(dt) for dt in (0.01, 0.005)}


def test_simulated_rms_matches_theory(rms_by_step):
    np.testing.assert_allclose(rms_by_step[0.005], RMS, rtol=0.04)


def test_rms_does_not_change_when_step_is_halved(rms_by_step):
    np.testing.assert_allclose(rms_by_step[0.01], rms_by_step[0.005], rtol=0.03)


def test_drag_coupling_scales_turbulence_by_friction():
    params = _params()
    state = wind.WindState(second=jnp.ones((2, 2)), third=jnp.ones((4, 3)))
    turb = np.asarray(wind.turbulence(state, params))
    kt, kr = jnp.full(3, 0.01), jnp.full(3, 0.001)
    f_drag, m_drag = wind.disturbance(jnp.array(0.0), state, params, kt, kr, "drag")
    f_force, m_force = wind.disturbance(jnp.array(0.0), state, params, kt, kr, "force")
    gust = np.array([0.46, 0.55, 0.47])  # 0.5 + a cos(0)
    np.testing.assert_allclose(np.asarray(f_drag), gust + 0.01 * turb[:3], rtol=1e-12)
    np.testing.assert_allclose(np.asarray(m_drag), gust + 0.001 * turb[3:], rtol=1e-12)
    np.testing.assert_allclose(np.asarray(f_force), gust + turb[:3], rtol=1e-12)
    np.testing.assert_allclose(np.asarray(m_force), gust + turb[3:], rtol=1e-12)
