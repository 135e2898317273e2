"""RK4 order of accuracy against a closed-form solution (float64)."""

import jax
import jax.numpy as jnp
import numpy as np

from landing_jax.integrate import integrate, rk4_step


def _field(t, y, args):
    # y' = A y + [0, cos t]: a damped oscillator forced in time, exact solution known.
    a = jnp.array([[0.0, 1.0], [-4.0, -0.4]])
    return a @ y + jnp.stack([jnp.zeros_like(t), jnp.cos(t)]), None


def _exact(t):
    # Particular + homogeneous solution of the system in _field with y(0) = [1, 0], via scipy expm.
    import scipy.integrate

    sol = scipy.integrate.solve_ivp(lambda s, y: np.array([[0, 1], [-4, -0.4]]) @ y + [0, np.cos(s)],
                                    (0, t), [1.0, 0.0], rtol=1e-13, atol=1e-14, method="DOP853")
    return sol.y[:, -1]


def test_rk4_is_fourth_order():
    t_end = 2.0
    exact = _exact(t_end)
    steps = np.array([20, 40, 80, 160])
    errors = []
    for n in steps:
        dt = t_end / n
        y = integrate(_field, jnp.array(0.0), jnp.array([1.0, 0.0]), jnp.array(dt), int(n), None)
        errors.append(np.linalg.norm(np.asarray(y) - exact))
    slope = np.polyfit(np.log(t_end / steps), np.log(errors), 1)[0]
    assert 3.85 < slope < 4.15, (slope, errors)


def test_rk4_step_exact_for_cubic_polynomial():
    # RK4 integrates y' = 3 t^2 (quadrature of a cubic by Simpson's rule) exactly.
    f = lambda t, y, args: (3.0 * t**2, None)  # noqa: E731
    y1, _ = rk4_step(f, jnp.array(0.5), jnp.array(0.0), jnp.array(0.3), None)
    assert abs(float(y1) - (0.8**3 - 0.5**3)) < 1e-14


def test_scan_matches_python_loop():
    y_scan = integrate(_field, jnp.array(0.0), jnp.array([1.0, 0.0]), jnp.array(0.01), 50, None)
    y = jnp.array([1.0, 0.0])
    step = jax.jit(lambda t, y: rk4_step(_field, t, y, jnp.array(0.01), None)[0])
    for i in range(50):
        y = step(jnp.array(i, jnp.float64) * 0.01, y)
    np.testing.assert_allclose(np.asarray(y_scan), np.asarray(y), rtol=1e-13, atol=1e-15)
