"""Compilation helpers shared by every program that runs the loop: ``materialize`` and the XLA options.
"""

from __future__ import annotations

import functools
from typing import Any

import jax
import jax.numpy as jnp
from jax import Array

from landing_jax.closed_loop.state import Params


def runtime_false(params: Params) -> Array:
    """A () ``False`` that XLA cannot constant-fold (a float parameter compared with itself)."""
    return params.mission.time_limit != params.mission.time_limit

def materialize(tree: Any, false: Array) -> Any:
    """``tree`` unchanged, each leaf passed through a two-element reduction with a runtime zero.

    XLA CPU duplicates cheap elementwise producers into every consumer fusion: a value used by the
    ~80 leaf updates of the ``Vec3`` state (such as the sample's advance/landed decision) would be
    recomputed ~80 times. A reduction is never duplicated, so the value is computed once and
    read from memory (the step's decision, the attitude sines and cosines, the relative motion and the stage
    slopes: 0.5 -> 1.2-1.4 M trajectory-steps/s on 2 cores, compile 22 -> 11 s; docs/performance.md). ``x + 0`` is
    ``x`` for every finite, infinite and NaN value (``-0.0`` becomes ``+0.0``).
    """

    def one(x):
        zero = jnp.broadcast_to(false, jnp.shape(x))
        if x.dtype == jnp.bool_:
            return jnp.any(jnp.stack([x, zero]), axis=0)
        return jnp.sum(jnp.stack([x, zero.astype(x.dtype)]), axis=0)

    return jax.tree_util.tree_map(one, tree)

# XLA:CPU hands reductions over large enough arrays to YNNPACK (``__ynn_fusion``): from 2048 samples
# per device, every two-element ``materialize`` reduction became a YNNPACK call, ~230 per step, and
# ``ynn::sum_k1_fp32`` took 60% of the run time (0.62 M instead of 1.95 M trajectory-steps/s at
# batch 4096 on 2 host devices; docs/performance.md). The option keeps them XLA loops; results are
# bit for bit those of the YNNPACK program (``x + 0`` is exact either way).
#
# Copy insertion with region analysis (every dtype): fewer copies of the while/cond carries (the RK4 stage
# scan's slopes, the step's selected state), 744 -> 543 copies in the float32 mission program: 1.32x (best) /
# 1.39x (median) on the float32 mission step back to back, 1.07x on float64; results bit for bit (a copy is
# data movement only; docs/performance.md, issue 29).
_XLA_CPU_OPTIONS = {"xla_cpu_experimental_ynn_fusion_type": "", "xla_cpu_copy_insertion_use_region_analysis": True}

# Float64 programs also ask LLVM for 512-bit vectors (8 lanes instead of 4 on AVX-512; a CPU without
# AVX-512 ignores it): 1.18x on the float64 mission step back to back (docs/performance.md). Float32
# programs keep LLVM's default width, so their results stay those recorded (bit for bit).
_XLA_CPU_FLOAT64_OPTIONS = {"xla_cpu_prefer_vector_width": "512"}

@functools.lru_cache(maxsize=8)
def compiler_options(platform: str | None = None, dtype: str | None = None) -> dict[str, str | bool]:
    """XLA compiler options for every program that runs the closed loop (``jax.jit(..., compiler_options=)``).

    On the CPU backend: YNNPACK fusion off and region-analysis copy insertion (see ``_XLA_CPU_OPTIONS``), and
    with ``dtype="float64"`` (the run's ``Settings.dtype``) 512-bit vectors (``_XLA_CPU_FLOAT64_OPTIONS``).
    Elsewhere ``{}``; an option this jaxlib does not know is left out.
    """
    platform = platform or jax.default_backend()
    if platform != "cpu":
        return {}
    wanted = dict(_XLA_CPU_OPTIONS)
    if dtype == "float64":
        wanted.update(_XLA_CPU_FLOAT64_OPTIONS)
    options = {}
    for name, value in wanted.items():
        try:  # a jaxlib without the option refuses it: "No such compile option"
            jax.jit(lambda x: x + 1).lower(jnp.zeros((), jnp.float32)).compile(compiler_options={name: value})
        except (jax.errors.JaxRuntimeError, ValueError):
            continue
        options[name] = value
    return options
