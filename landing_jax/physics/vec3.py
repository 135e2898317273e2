"""Three-vectors and 3 x 3 matrices as tuples of per-sample scalars (structure of arrays).

The closed loop is written for ONE sample and batched with ``jax.vmap``. A (3,) array per sample
becomes a ``(B, 3)`` array under ``vmap``, and every ``jnp.stack`` of components a concatenation whose
XLA CPU loop picks the component element by element: scalar, branchy code. A ``Vec3`` of three ()
scalars becomes three contiguous ``(B,)`` arrays instead, and every fused loop over them is plain
elementwise arithmetic that LLVM vectorises (with ``closed_loop.materialize`` and the polynomials below,
the mission step went from ~0.43 to ~1.2-1.4 M trajectory-steps/s on 2 cores; see docs/performance.md).

``Vec3`` supports ``+ - * /`` and unary minus component-wise with scalars, other ``Vec3`` and (3,)
arrays (parameters such as ``inertia``); ``np.asarray(v)`` gives the (3,) array. ``Mat3`` holds three
row ``Vec3``; ``m @ v`` is the matrix-vector product. Float32 sines, cosines and arcsines use
vectorisable polynomials (:func:`sincos`, :func:`arcsin`), in float32 and in float64.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array


def _components(other: Any) -> tuple[Any, Any, Any]:
    """The three components of a ``Vec3``, a (3,) array, or a scalar broadcast to three."""
    if isinstance(other, Vec3):
        return other
    shape = getattr(other, "shape", ())
    if shape == (3,):
        return other[0], other[1], other[2]
    if shape != ():
        raise TypeError(f"cannot combine a Vec3 with an array of shape {shape}")
    return other, other, other


class Vec3(NamedTuple):
    """A 3-vector of () scalars (``(B,)`` arrays under ``vmap``); frame and units are the caller's."""

    x: Any
    y: Any
    z: Any

    __array_ufunc__ = None  # numpy arrays defer to Vec3's reflected operators

    def __add__(self, other):
        o = _components(other)
        return Vec3(self.x + o[0], self.y + o[1], self.z + o[2])

    def __radd__(self, other):
        o = _components(other)
        return Vec3(o[0] + self.x, o[1] + self.y, o[2] + self.z)

    def __sub__(self, other):
        o = _components(other)
        return Vec3(self.x - o[0], self.y - o[1], self.z - o[2])

    def __rsub__(self, other):
        o = _components(other)
        return Vec3(o[0] - self.x, o[1] - self.y, o[2] - self.z)

    def __mul__(self, other):
        o = _components(other)
        return Vec3(self.x * o[0], self.y * o[1], self.z * o[2])

    def __rmul__(self, other):
        o = _components(other)
        return Vec3(o[0] * self.x, o[1] * self.y, o[2] * self.z)

    def __truediv__(self, other):
        o = _components(other)
        return Vec3(self.x / o[0], self.y / o[1], self.z / o[2])

    def __rtruediv__(self, other):
        o = _components(other)
        return Vec3(o[0] / self.x, o[1] / self.y, o[2] / self.z)

    def __neg__(self):
        return Vec3(-self.x, -self.y, -self.z)

    def __pow__(self, power):
        return Vec3(self.x**power, self.y**power, self.z**power)


class Mat3(NamedTuple):
    """A 3 x 3 matrix as three row ``Vec3``; ``np.asarray(m)`` gives the (3, 3) array; ``m @ v`` and ``m @ n``."""

    r0: Vec3
    r1: Vec3
    r2: Vec3

    __array_ufunc__ = None

    def __matmul__(self, other):
        if isinstance(other, Mat3):  # row i of m @ n is n^T applied to row i of m
            return Mat3(*(rmatvec(other, row) for row in self))
        return matvec(self, other)

    def column(self, j: int) -> Vec3:
        """Column ``j`` as a ``Vec3``."""
        return Vec3(self.r0[j], self.r1[j], self.r2[j])


def vec3(v: Any) -> Vec3:
    """A ``Vec3`` from a ``Vec3``, a (3,) array or a sequence of three scalars."""
    if isinstance(v, Vec3):
        return v
    if getattr(v, "shape", None) == (3,):
        return Vec3(v[0], v[1], v[2])
    x, y, z = v
    return Vec3(x, y, z)


def vectors(tree: Any) -> Any:
    """``tree`` with every (3,) array leaf as a ``Vec3`` (``Vec3`` and ``Mat3`` nodes are kept as they are).

    The models call it on their state arguments, so they accept the closed loop's ``Vec3`` form and the
    (3,) arrays of results and tests alike; on ``Vec3`` input it is free (trace time only).
    """

    def convert(x):
        if isinstance(x, (Vec3, Mat3)):
            return x
        return vec3(x) if jnp.shape(x) == (3,) else x

    return jax.tree_util.tree_map(convert, tree, is_leaf=lambda n: isinstance(n, (Vec3, Mat3)))


def map3(fn: Callable[..., Any], *vectors: Any) -> Vec3:
    """``fn`` applied component by component (scalars and (3,) arrays broadcast as in arithmetic)."""
    parts = [_components(v) for v in vectors]
    return Vec3(*(fn(*(p[k] for p in parts)) for k in range(3)))


def as_array(v: Vec3) -> Array:
    """The (3,) array of a ``Vec3`` (``(..., 3)`` for batched components)."""
    return jnp.stack([jnp.asarray(c) for c in v], axis=-1)


def as_arrays(tree: Any) -> Any:
    """Every ``Mat3`` in ``tree`` as a (..., 3, 3) array and every ``Vec3`` as a (..., 3) array."""

    def convert(node):
        if isinstance(node, Mat3):
            return jnp.stack([as_array(r) for r in node], axis=-2)
        if isinstance(node, Vec3):
            return as_array(node)
        return node

    return jax.tree_util.tree_map(convert, tree, is_leaf=lambda n: isinstance(n, (Vec3, Mat3)))


def dot3(a: Any, b: Any) -> Any:
    """``a . b`` in a fixed summation order."""
    a, b = _components(a), _components(b)
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross3(a: Any, b: Any) -> Vec3:
    """``a x b``."""
    a, b = _components(a), _components(b)
    return Vec3(a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def matvec(m: Mat3, v: Any) -> Vec3:
    """``m @ v``."""
    return Vec3(dot3(m.r0, v), dot3(m.r1, v), dot3(m.r2, v))


def rmatvec(m: Mat3, v: Any) -> Vec3:
    """``m.T @ v``."""
    v = _components(v)
    return m.r0 * v[0] + m.r1 * v[1] + m.r2 * v[2]


def where3(cond: Any, a: Any, b: Any) -> Vec3:
    """``jnp.where(cond, a, b)`` component by component."""
    return map3(lambda p, q: jnp.where(cond, p, q), a, b)


# ---------------------------------------------------------------------------------------------------
# Float32 transcendentals as polynomials: XLA's CPU sin/cos/atan2 are scalar library calls inside a
# fused loop (about 30 % of a step measured with perf); these vectorise. Errors against float64:
# sin/cos <= 1e-7 absolute (|x| <= 40), arcsin <= 2e-7 (tested). Derivatives are the exact formulas.

_TWO_OVER_PI = 0.6366197723675814
# pi/2 split in three float32 parts (Cody-Waite); k * _PIO2_HI is exact for |k| < 2^16.
_PIO2_HI, _PIO2_MID, _PIO2_LO = 1.5703125, 4.837512969970703125e-4, 7.549789948768648e-8
_SIN_POLY = (-1.6666654611e-1, 8.3321608736e-3, -1.9515295891e-4)  # Cephes sinf on [-pi/4, pi/4]
_COS_POLY = (4.166664568298827e-2, -1.388731625493765e-3, 2.443315711809948e-5)  # Cephes cosf
_ASIN_POLY = (1.6666752422e-1, 7.4953002686e-2, 4.5470025998e-2, 2.4181311049e-2, 4.2163199048e-2)  # asinf


def _is_float32(x: Any) -> bool:
    return jnp.result_type(x) == jnp.float32


def _by_quadrant(quadrant: Array, s: Array, c: Array) -> tuple[Array, Array]:
    """``(sin x, cos x)`` from the kernels ``s = sin r``, ``c = cos r`` of the reduced argument
    ``r = x - k pi/2`` and the quadrant ``k mod 4`` (shared by the float32 and float64 kernels)."""
    swap = (quadrant & 1) == 1
    sin_abs, cos_abs = jnp.where(swap, c, s), jnp.where(swap, s, c)
    sin = jnp.where(quadrant >= 2, -sin_abs, sin_abs)
    cos = jnp.where((quadrant == 1) | (quadrant == 2), -cos_abs, cos_abs)
    return sin, cos


@jax.custom_jvp
def _sincos32(x: Array) -> tuple[Array, Array]:
    k = jnp.floor(x * _TWO_OVER_PI + 0.5)  # nearest multiple of pi/2
    r = ((x - k * _PIO2_HI) - k * _PIO2_MID) - k * _PIO2_LO  # |r| <= pi/4
    z = r * r
    s = r + r * z * (_SIN_POLY[0] + z * (_SIN_POLY[1] + z * _SIN_POLY[2]))
    c = 1.0 - 0.5 * z + z * z * (_COS_POLY[0] + z * (_COS_POLY[1] + z * _COS_POLY[2]))
    return _by_quadrant(k.astype(jnp.int32) & 3, s, c)


@_sincos32.defjvp
def _sincos32_jvp(primals, tangents):
    (x,), (dx,) = primals, tangents
    s, c = _sincos32(x)
    return (s, c), (c * dx, -s * dx)


# ---------------------------------------------------------------------------------------------------
# Float64 transcendentals as polynomials, for the same reason (in float64 `perf` put ~25 % of a
# mission step in glibc's scalar `sin`/`cos`/`atan2`; XLA lowers float64 `asin` to `atan2`). The kernels
# are fdlibm's (Sun Microsystems, 1993; the code of FreeBSD's msun `k_sin.c`, `k_cos.c`, `e_rem_pio2.c`'s
# medium case, `e_asin.c`) written branch-free for a fused loop (every branch computed, one selected).
# Errors against numpy's (glibc) functions, in ulp of the result (tests/test_vec3.py): sin/cos <= 1 for
# |x| <= 1e3 rad, <= 2 for |x| <= 1e8 rad (near a multiple of pi/2, < 1e-25 absolute for |x| <= 1.6e5);
# arcsin <= 1 on [-1, 1]. Derivatives are the exact formulas.

FLOAT64_POLY = True  # False: XLA's float64 sin/cos/asin (kept for the back-to-back benchmark only)

# pi/2 in three 33-bit parts (fdlibm's pio2_1, pio2_2, pio2_3): k * part is exact for |k| < 2^20.
_PIO2_1, _PIO2_2, _PIO2_3 = 1.57079632673412561417e+00, 6.07710050630396597660e-11, 2.02226624871116645580e-21
_SIN64 = (-1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04,
          2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10)  # k_sin.c S1-S6
_COS64 = (4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05,
          -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11)  # k_cos.c C1-C6
_ASIN_P64 = (1.66666666666666657415e-01, -3.25565818622400915405e-01, 2.01212532134862925881e-01,
             -4.00555345006794114027e-02, 7.91534994289814532176e-04, 3.47933107596021167570e-05)  # e_asin.c pS
_ASIN_Q64 = (-2.40339491173441421878e+00, 2.02094576023350569471e+00, -6.88283971605453293030e-01,
             7.70381505559019352791e-02)  # e_asin.c qS1-qS4
_PIO2_HI64, _PIO2_LO64, _PIO4_HI64 = 1.57079632679489655800e+00, 6.12323399573676603587e-17, 7.85398163397448278999e-01


def _is_float64(x: Any) -> bool:
    return FLOAT64_POLY and jnp.result_type(x) == jnp.float64


def _horner(z: Array, coeffs: tuple[float, ...]) -> Array:
    """``coeffs[0] + z * (coeffs[1] + z * (...))``."""
    p = coeffs[-1]
    for c in coeffs[-2::-1]:
        p = p * z + c
    return p


@jax.custom_jvp
def _sincos64(x: Array) -> tuple[Array, Array]:
    k = jnp.floor(x * (2.0 / np.pi) + 0.5)  # nearest multiple of pi/2 (e_rem_pio2.c, medium case)
    r = ((x - k * _PIO2_1) - k * _PIO2_2) - k * _PIO2_3  # |r| <= pi/4 (+ round-off)
    z = r * r
    s = r + (r * z) * _horner(z, _SIN64)  # k_sin.c with a zero tail
    hz = 0.5 * z
    w = 1.0 - hz
    c = w + (((1.0 - w) - hz) + (z * z) * _horner(z, _COS64))  # k_cos.c with a zero tail
    return _by_quadrant(k.astype(jnp.int64) & 3, s, c)


@_sincos64.defjvp
def _sincos64_jvp(primals, tangents):
    (x,), (dx,) = primals, tangents
    s, c = _sincos64(x)
    return (s, c), (c * dx, -s * dx)


@jax.custom_jvp
def _arcsin64(x: Array) -> Array:
    a = jnp.abs(x)
    large = a >= 0.5
    t = jnp.where(large, 0.5 * (1.0 - a), a * a)
    ratio = t * _horner(t, _ASIN_P64) / (1.0 + t * _horner(t, _ASIN_Q64))  # R(t) of e_asin.c
    small = a + a * ratio  # |x| < 0.5
    s = jnp.sqrt(t)
    near_one = _PIO2_HI64 - (2.0 * (s + s * ratio) - _PIO2_LO64)  # |x| >= 0.975
    # 0.5 <= |x| < 0.975: s = w + c with w the high 32 bits of s (exact square), as e_asin.c
    w = jax.lax.bitcast_convert_type(
        jax.lax.bitcast_convert_type(s, jnp.uint64) & np.uint64(0xFFFFFFFF00000000), jnp.float64)
    c = (t - w * w) / (s + w)
    p = 2.0 * s * ratio - (_PIO2_LO64 - 2.0 * c)
    q = _PIO4_HI64 - 2.0 * w
    middle = _PIO4_HI64 - (p - q)
    y = jnp.where(large, jnp.where(a >= 0.975, near_one, middle), small)
    return jnp.where(x < 0, -y, y)


@_arcsin64.defjvp
def _arcsin64_jvp(primals, tangents):
    (x,), (dx,) = primals, tangents
    return _arcsin64(x), dx / jnp.sqrt(1.0 - x * x)


def sincos(x: Any) -> tuple[Any, Any]:
    """``(sin x, cos x)``: the one place the models take sines and cosines (x in rad).

    Float32 and float64 use the vectorisable polynomials above (float64: within 1 ulp of glibc's for
    |x| <= 1e3 rad, 2 ulp to 1e8 rad); other dtypes XLA's functions.
    """
    x = jnp.asarray(x)
    if _is_float32(x):
        return _sincos32(x)
    if _is_float64(x):
        return _sincos64(x)
    return jnp.sin(x), jnp.cos(x)


def sin(x: Any) -> Any:
    """``sin x`` through :func:`sincos`."""
    return sincos(x)[0]


def cos(x: Any) -> Any:
    """``cos x`` through :func:`sincos`."""
    return sincos(x)[1]


@jax.custom_jvp
def _arcsin32(x: Array) -> Array:
    a = jnp.abs(x)
    large = a > 0.5
    z = jnp.where(large, 0.5 * (1.0 - a), a * a)
    s = jnp.where(large, jnp.sqrt(z), a)
    p = _ASIN_POLY[4]
    for coeff in _ASIN_POLY[3::-1]:
        p = p * z + coeff
    y = s + s * z * p
    y = jnp.where(large, np.float32(np.pi / 2) - 2.0 * y, y)
    return jnp.where(x < 0, -y, y)


@_arcsin32.defjvp
def _arcsin32_jvp(primals, tangents):
    (x,), (dx,) = primals, tangents
    return _arcsin32(x), dx / jnp.sqrt(1.0 - x * x)


def arcsin(x: Any) -> Any:
    """``arcsin x`` for |x| <= 1 (rad)."""
    x = jnp.asarray(x)
    if _is_float32(x):
        return _arcsin32(x)
    return _arcsin64(x) if _is_float64(x) else jnp.arcsin(x)
