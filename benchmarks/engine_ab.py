"""Back-to-back timing of variants of the engine's compiled step (issue 29, goals 2, 4, 5).

``python benchmarks/engine_ab.py [--batch 2048] [--steps 400] [--rounds 5] [--dtype float32]
[--variants noregion,base] [--hover] [--hlo DIR] [--numba] [--numpy 8192]``

One process: every variant of ``landing-jax bench``'s engine record (``mission_w1_ss2``, a fixed horizon of
``steps`` steps, every sample in its approach) is compiled first (AOT, ``engine.executable``), run once (the
warm-up, and a bit-for-bit check of its outcome against the first variant's), then the variants are timed in
``rounds`` alternating rounds (``benchmarks/_ab.py``), the CPU and the load named. ``--numba`` and ``--numpy B``
add the bench's baselines to the rounds (the Numba kernel v2 at the engine's batch and steps, the NumPy loop at
batch ``B`` and ``--numpy-steps``, each timed by its own ``run_s``) and print engine / baseline per variant.

A variant is ``base`` (the engine as it is) or a ``+``-joined list of changes: an XLA compile option of
``OPTIONS`` (added to ``closed_loop.compiler_options()``; ``noregion+nochunk`` is main 2dff37f's float32 program), or
a trace-time switch of ``SWITCHES`` (a module attribute set before the trace). ``--hover``: the scenario from the
hover start (every sample descending under the RAC and landing: the other phase; the batch stops early, so compare
wall times). ``--hlo DIR``: write each variant's optimised HLO there. Per variant it prints the compile time, the
optimised HLO's kernel counts (fusions, copies, whiles, conditionals) and XLA's cost analysis.
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # this checkout's package
os.environ.setdefault("XLA_FLAGS", f"--xla_force_host_platform_device_count={os.cpu_count() or 1}")

# variant parts that add an XLA compile option
OPTIONS = {
    "region": ("xla_cpu_copy_insertion_use_region_analysis", True),
    "noregion": ("xla_cpu_copy_insertion_use_region_analysis", False),  # main 2dff37f's float32 program
    "w512": ("xla_cpu_prefer_vector_width", "512"),
    "w256": ("xla_cpu_prefer_vector_width", "256"),
    "conc": ("xla_cpu_enable_concurrency_optimized_scheduler", True),
    "nofe": ("xla_cpu_use_fusion_emitters", False),
}
# variant parts that set a module attribute at trace time: name -> (module, attribute, value)
SWITCHES: dict[str, tuple[str, str, object]] = {
    "unroll": ("landing_jax.integrate", "RK4_UNROLL", 4),
    "unroll2": ("landing_jax.integrate", "RK4_UNROLL", 2),
    "chunk256": ("landing_jax.montecarlo.engine", "FLOAT32_DEVICE_CHUNK", 256),
    "chunk512": ("landing_jax.montecarlo.engine", "FLOAT32_DEVICE_CHUNK", 512),
    "nochunk": ("landing_jax.montecarlo.engine", "FLOAT32_DEVICE_CHUNK", 0),
}


def kernel_counts(hlo: str) -> dict[str, int]:
    """Top-level instructions of an optimised HLO module by kind (fused computations' bodies excluded)."""
    counts = {"fusion": 0, "copy": 0, "while": 0, "conditional": 0}
    fused = False
    for line in hlo.splitlines():
        if line and not line.startswith(" "):
            fused = line.startswith("%fused") or line.startswith("fused")
            continue
        if fused:
            continue
        m = re.search(r" ([a-z][\w-]*)\((?:%|\))", line)
        if m and m.group(1) in counts:
            counts[m.group(1)] += 1
    return counts


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser()
    ap.add_argument("--batch", type=int, default=2048)
    ap.add_argument("--steps", type=int, default=400)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--dtype", default="float32")
    ap.add_argument("--variants", default="base,region")
    ap.add_argument("--hover", action="store_true")
    ap.add_argument("--preset", default=None, help="bench._model's preset: paper (default), iris, realistic")
    ap.add_argument("--hlo", default=None)
    ap.add_argument("--numba", action="store_true", help="also time the Numba kernel v2 (impl numba)")
    ap.add_argument("--numpy", type=int, default=0, help="also time the NumPy loop at this batch (bench: 8192)")
    ap.add_argument("--numpy-steps", type=int, default=100)
    a = ap.parse_args(argv)

    import importlib

    import jax
    import jax.numpy as jnp
    import numpy as np

    from benchmarks import _ab
    from landing_jax import bench
    from landing_jax.montecarlo import engine

    print(_ab.machine(), flush=True)
    params, settings = bench._model(a.dtype, preset=a.preset)
    fixed = bench._with_time_limit(params, a.steps * settings.dt)
    if a.hover:  # the hover start: every sample descends (RAC) and lands, then the batch stops early
        ic = fixed.initial
        fixed = fixed._replace(initial=ic._replace(hover=jnp.ones_like(ic.hover)),
                               mission=fixed.mission._replace(start_descent=jnp.ones_like(fixed.mission.start_descent)))
    idx = np.arange(a.batch, dtype=np.int32)
    size = engine.padded_size(a.batch)
    base_options = engine.compiler_options
    defaults = {}
    exes = {}
    for v in a.variants.split(","):
        parts = [] if v == "base" else v.split("+")
        extra = dict(OPTIONS[p] for p in parts if p in OPTIONS)
        for mod, attr, _ in SWITCHES.values():  # every switch back to its default, then this variant's
            m = importlib.import_module(mod)
            defaults.setdefault((mod, attr), getattr(m, attr))
            setattr(m, attr, defaults[(mod, attr)])
        for p in parts:
            if p in SWITCHES:
                mod, attr, value = SWITCHES[p]
                setattr(importlib.import_module(mod), attr, value)
            elif p not in OPTIONS:
                raise SystemExit(f"unknown variant part {p!r}")
        engine.compiler_options = lambda platform=None, dtype=None, extra=extra: {**base_options(platform, dtype),
                                                                                  **extra}
        engine._EXECUTABLES.clear()
        engine.compiled_batch.cache_clear()
        jax.clear_caches()
        exe, cs = engine.executable(fixed, settings, size)
        hlo = exe.as_text()
        if a.hlo:
            os.makedirs(a.hlo, exist_ok=True)
            with open(os.path.join(a.hlo, f"{v}_{a.dtype}.hlo"), "w") as fh:
                fh.write(hlo)
        cost = exe.cost_analysis()
        cost = cost[0] if isinstance(cost, list) else cost
        print(f"variant {v}: compile {cs:.1f} s, kernels {kernel_counts(hlo)}, flops {cost.get('flops', 0):.4g}, "
              f"bytes {cost.get('bytes accessed', 0):.4g}", flush=True)
        exes[v] = exe
    split = engine.sample_shardings(size)[1]
    didx = jax.device_put(idx, split)
    seed = jnp.asarray(bench.SEED, jnp.uint32)

    def run(v):
        t0 = time.perf_counter()
        out = jax.device_get(exes[v](fixed, seed, didx))
        return time.perf_counter() - t0, out

    outs = {v: run(v)[1] for v in exes}
    ref = outs[next(iter(outs))]
    for v, o in outs.items():
        same = all(np.array_equal(np.asarray(x), np.asarray(y), equal_nan=True)
                   for x, y in zip(jax.tree_util.tree_leaves(ref), jax.tree_util.tree_leaves(o)))
        d = max(float(np.nanmax(np.abs(np.asarray(x, float) - np.asarray(y, float)), initial=0.0))
                for x, y in zip(jax.tree_util.tree_leaves(ref), jax.tree_util.tree_leaves(o)))
        print(f"{v}: outcome bit for bit with the first variant: {same} (max |diff| {d:.3g})", flush=True)
    status = np.asarray(ref.status)
    print(f"statuses of the first variant: {dict(zip(*np.unique(status, return_counts=True)))}", flush=True)
    programs = {v: (lambda v=v: run(v)[0]) for v in exes}
    work: dict[str, float] = {v: a.batch * a.steps for v in exes}  # hover start: compare wall times only
    if a.numba:
        from landing_jax.baselines import numba_loop as nbl
        _, info = nbl.simulate(params, settings, bench.SEED, idx, n_steps=a.steps, variant="v2")
        print(f"numba v2 compile {info['compile_s']:.1f} s, threads {info['threads']}", flush=True)
        programs["numba"] = lambda: nbl.simulate(params, settings, bench.SEED, idx, n_steps=a.steps,
                                                 variant="v2")[1]["run_s"]
        work["numba"] = a.batch * a.steps
    if a.numpy:
        from landing_jax.baselines import numpy_loop as nl
        block = int(max(1, min(bench.BLOCK, 4_000_000 // (6 * a.numpy))))  # as bench's NumPy record
        programs["numpy"] = lambda: float(nl.simulate(params, settings, bench.SEED, np.arange(a.numpy),
                                                      n_steps=a.numpy_steps, block=block)[1]["run_s"])
        work["numpy"] = a.numpy * a.numpy_steps
    times = _ab.alternate(programs, a.rounds, echo=lambda line: print(line, flush=True))
    rates = _ab.report(times, work, baseline=next(iter(programs)))
    for ref in ("numba", "numpy"):
        if ref in rates:
            for v in exes:
                (vb, vm), (rb, rm) = rates[v], rates[ref]
                print(f"{v} / {ref}: best {vb / rb:.3f}x, median {vm / rm:.3f}x")
    sys.stdout.flush()
    return rates


if __name__ == "__main__":
    main()
