"""The structure-of-arrays vectors and the float32 / float64 polynomial transcendentals (physics/vec3.py)."""

import jax
import jax.numpy as jnp
import numpy as np

from landing_jax.closed_loop import build, make_stepper, materialize
from landing_jax.config import load_config
from landing_jax.physics import vec3 as v3


def test_float32_sincos_and_arcsin_match_float64_references():
    x = np.concatenate([np.linspace(-40.0, 40.0, 400_001), np.random.default_rng(0).uniform(-4, 4, 100_000)])
    x32 = x.astype(np.float32)
    s, c = jax.jit(v3.sincos)(jnp.asarray(x32))
    exact = x32.astype(np.float64)  # the float32 input, evaluated exactly
    assert np.max(np.abs(np.asarray(s, np.float64) - np.sin(exact))) < 1.2e-7
    assert np.max(np.abs(np.asarray(c, np.float64) - np.cos(exact))) < 1.2e-7
    u = np.linspace(-1.0, 1.0, 200_001).astype(np.float32)
    a = np.asarray(jax.jit(v3.arcsin)(jnp.asarray(u)), np.float64)
    assert np.max(np.abs(a - np.arcsin(u.astype(np.float64)))) < 2.5e-7
    assert np.asarray(v3.arcsin(jnp.float32(-1.0))) == np.float32(-np.pi / 2)


def test_polynomial_derivatives_are_the_exact_formulas():
    x = jnp.linspace(-7.0, 7.0, 101, dtype=jnp.float32)
    ds = jax.vmap(jax.grad(v3.sin))(x)
    dc = jax.vmap(jax.grad(v3.cos))(x)
    np.testing.assert_allclose(ds, np.cos(np.asarray(x, np.float64)), atol=2e-7)
    np.testing.assert_allclose(dc, -np.sin(np.asarray(x, np.float64)), atol=2e-7)
    u = jnp.linspace(-0.95, 0.95, 51, dtype=jnp.float32)
    np.testing.assert_allclose(jax.vmap(jax.grad(v3.arcsin))(u), 1 / np.sqrt(1 - np.asarray(u, np.float64) ** 2),
                               rtol=1e-6)


def _ulps(got, want):
    """|got - want| in units of the last place of ``want`` (of 2^-53 at least, for results near 0)."""
    got, want = np.asarray(got, np.float64), np.asarray(want, np.float64)
    return np.abs(got - want) / np.spacing(np.maximum(np.abs(want), 2.0**-53))


def test_float64_sincos_and_arcsin_polynomials_match_numpy_to_the_last_bits():
    """The float64 kernels (fdlibm's, branch-free) against numpy's (glibc) sin/cos/arcsin: <= 1 ulp up to
    1e3 rad, <= 2 ulp up to 1e8 rad; near multiples of pi/2 the three-part reduction errs by < 1e-25 absolute."""
    rng = np.random.default_rng(1)
    f = jax.jit(v3.sincos)
    for hi, bound in ((1e3, 1.0), (1e8, 2.0)):
        x = rng.uniform(-hi, hi, 200_000)
        x[:5] = [0.0, -0.0, np.pi / 4, -3 * np.pi / 4, 1e-300]
        s, c = f(jnp.asarray(x, jnp.float64))
        assert s.dtype == jnp.float64
        assert _ulps(s, np.sin(x)).max() <= bound and _ulps(c, np.cos(x)).max() <= bound, hi
    k = np.arange(-100_000, 100_000) * (np.pi / 2)
    s, c = f(jnp.asarray(k))
    assert np.abs(np.asarray(s) - np.sin(k)).max() < 1e-25 and np.abs(np.asarray(c) - np.cos(k)).max() < 1e-25
    s, c = f(jnp.asarray([np.nan, np.inf, -np.inf]))
    assert np.isnan(np.asarray(s)).all() and np.isnan(np.asarray(c)).all()
    u = np.concatenate([np.linspace(-1.0, 1.0, 200_001), rng.uniform(-1, 1, 100_000),
                        [0.5, np.nextafter(0.5, 0), 0.975, np.nextafter(0.975, 0), 1e-300]])
    a = jax.jit(v3.arcsin)(jnp.asarray(u))
    assert _ulps(a, np.arcsin(u)).max() <= 1.0
    assert float(v3.arcsin(jnp.float64(-1.0))) == -np.pi / 2
    x = jnp.linspace(-7.0, 7.0, 101, dtype=jnp.float64)
    np.testing.assert_allclose(jax.vmap(jax.grad(v3.sin))(x), np.cos(np.asarray(x)), rtol=0, atol=4e-16)
    u = jnp.linspace(-0.95, 0.95, 51, dtype=jnp.float64)
    np.testing.assert_allclose(jax.vmap(jax.grad(v3.arcsin))(u), 1 / np.sqrt(1 - np.asarray(u) ** 2), rtol=1e-15)


def test_float64_polynomials_vectorise_and_replace_the_library_calls():
    """No sine/cosine/atan2 (XLA's float64 asin) instruction is left in a compiled float64 sincos/arcsin."""
    x = jnp.zeros((64,), jnp.float64)
    hlo = jax.jit(lambda x: (v3.sincos(x), v3.arcsin(x))).lower(x).compile().as_text()
    assert not any(f" {op}(" in hlo for op in ("sine", "cosine", "atan2")), hlo


def test_vec3_arithmetic_matches_numpy_with_arrays_and_scalars():
    a, b = np.array([1.0, -2.0, 3.5]), np.array([0.5, 4.0, -1.0])
    va, vb = v3.vec3(jnp.asarray(a)), v3.vec3(jnp.asarray(b))
    cases = {
        "add": (va + vb, a + b), "radd_array": (jnp.asarray(a) + vb, a + b), "sub": (va - b, a - b),
        "rsub": (2.0 - va, 2.0 - a), "mul": (va * vb, a * b), "rmul_numpy": (a * vb, a * b),
        "div": (va / 2.0, a / 2.0), "rdiv": (1.0 / va, 1.0 / a), "neg": (-va, -a), "pow": (va**2, a**2),
        "cross": (v3.cross3(va, b), np.cross(a, b)), "where": (v3.where3(True, va, vb), a),
    }
    for name, (got, want) in cases.items():
        assert isinstance(got, v3.Vec3), name
        np.testing.assert_allclose(np.asarray(got), want, rtol=1e-15, err_msg=name)
    assert float(v3.dot3(va, vb)) == float(a @ b)
    m = np.arange(9.0).reshape(3, 3)
    mat = v3.Mat3(*(v3.vec3(jnp.asarray(r)) for r in m))
    np.testing.assert_allclose(np.asarray(mat @ b), m @ b)
    n = np.array([[0.5, -1.0, 2.0], [3.0, 0.25, -4.0], [1.5, 2.5, -0.5]])
    np.testing.assert_allclose(np.asarray(mat @ v3.Mat3(*(v3.vec3(jnp.asarray(r)) for r in n))), m @ n)
    np.testing.assert_allclose(np.asarray(v3.rmatvec(mat, b)), m.T @ b)
    np.testing.assert_allclose(np.asarray(mat.column(1)), m[:, 1])
    np.testing.assert_allclose(np.asarray(v3.as_arrays({"m": mat, "v": va})["m"]), m)


def test_closed_loop_state_is_scalars_per_sample_and_results_are_arrays():
    """Every leaf the RK4 loop carries is a () scalar (one (B,) array under vmap); outcomes hold (3,) arrays."""
    params, settings = build(load_config(None, ["simulation.mode=mission", "simulation.duration_s=0.1"]))
    carry, _ = make_stepper(params, settings, 0, 1)
    shapes = {jnp.shape(x) for x in jax.tree_util.tree_leaves(carry)}
    assert shapes == {()}
    from landing_jax.closed_loop import outcome_of

    out = outcome_of(carry)
    assert out.final.quad.position.shape == (3,) and out.final.wind.third.shape == (4, 3)
    assert out.touchdown.rel_position.shape == (3,)


def test_materialize_is_the_identity_bit_for_bit():
    params, _ = build(load_config(None, []))
    false = params.mission.time_limit != params.mission.time_limit
    x = jnp.asarray([1.5, -2.25e-30, np.inf, -np.inf, np.nan, 3.0e38, 0.0], jnp.float32)
    y = jax.jit(lambda x, f: materialize(x, f))(x, false)
    assert np.array_equal(np.asarray(y), np.asarray(x), equal_nan=True)
    flags = jnp.asarray([True, False])
    assert np.array_equal(np.asarray(materialize(flags, false)), [True, False])
