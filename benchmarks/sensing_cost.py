"""Back-to-back cost of the [sensing] filter on the Iris (issue 24): wall time per simulated second of the Iris
on a sensor preset against the Iris on "perfect", the same run.

``python benchmarks/sensing_cost.py [--batch 256] [--seconds 1.0] [--rounds 5] [--preset gnss]
[--variants current,block_draws]``

Hover (``simulation.mode = "rpc"``, PX4's default PID gains on the Iris model, so no sample lands or stops early:
every program integrates the full horizon), float32, 400 Hz, ``rollout_batch`` compiled once per program with the
engine's XLA options (``closed_loop.compiler_options``, as ``landing-jax bench`` and the sweep compile it), then
``rounds`` rounds of alternating timings. Prints simulated seconds (all samples) per wall second of each and the
filter's added wall time per simulated second, ``perfect / preset - 1``; and the same from the process's CPU time
(``time.process_time``: the program runs on about one core, and on a shared machine the CPU time moves less with
the load than the wall time). ``--variants``: the filter's program also traced with earlier forms of its code
(``benchmarks/_sensing_variants.py``), the before/after of one run.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # this checkout's package
from benchmarks._ab import alternate, machine, report  # noqa: E402


def main(argv=None) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--batch", type=int, default=256)
    ap.add_argument("--seconds", type=float, default=1.0)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--preset", default="gnss")
    ap.add_argument("--variants", default="current")
    args = ap.parse_args(argv)

    import jax
    import jax.numpy as jnp
    import numpy as np

    from benchmarks._sensing_variants import patched
    from landing_jax import config as cfg
    from landing_jax.closed_loop import RUNNING, build, compiler_options, rollout_batch

    print(machine(), flush=True)
    idx = jnp.arange(args.batch, dtype=jnp.int32)
    programs, outs = {}, {}
    for preset in ("perfect", args.preset):
        config = cfg.load_config(overrides=[
            'vehicle.preset="iris"', "simulation.dt_s=0.0025", 'simulation.mode="rpc"', 'controller.approach="pid"',
            'controller.descent="pid"', "controller.pid.mass_kg=1.5",
            "controller.pid.inertia_kg_m2=[0.029125, 0.029125, 0.055225]", f"simulation.duration_s={args.seconds}",
            f'sensing.preset="{preset}"'])
        params, settings = build(config)
        for variant in (["current"] if preset == "perfect" else args.variants.split(",")):
            name = preset if variant == "current" else f"{preset}/{variant}"
            t0 = time.perf_counter()
            with patched(variant):
                fn = jax.jit(lambda p, s=settings: rollout_batch(p, s, jnp.asarray(0), idx)).lower(params).compile(
                    compiler_options=compiler_options())
            out = jax.block_until_ready(fn(params))
            full = bool(np.all(np.asarray(out.status) == RUNNING))
            same = ""
            if variant != "current":
                equal = all(np.array_equal(np.asarray(a), np.asarray(b), equal_nan=True) for a, b in
                            zip(jax.tree_util.tree_leaves(out), jax.tree_util.tree_leaves(outs[preset])))
                same = f", outcome bit for bit {equal}"
            outs[name] = out
            programs[name] = (fn, params)
            print(f"{name}: compile + first run {time.perf_counter() - t0:.1f} s, full horizon {full}{same}",
                  flush=True)
    cpu = {p: [] for p in programs}

    def timed(p, fn, params):
        c0 = time.process_time()
        jax.block_until_ready(fn(params))
        cpu[p].append(time.process_time() - c0)

    times = alternate({p: (lambda p=p, fn=fn, params=params: timed(p, fn, params))
                       for p, (fn, params) in programs.items()}, args.rounds)
    sim = args.batch * args.seconds
    rate = report(times, sim, unit="simulated s per wall s", baseline="perfect")
    for p, t in cpu.items():
        print(f"{p}: CPU s best {min(t):.3f}, median {statistics.median(t):.3f}")
    b_p, m_p = rate["perfect"]
    c_p = cpu["perfect"]
    for name in programs:
        if name == "perfect":
            continue
        (b_f, m_f), c_f = rate[name], cpu[name]
        print(f"filter's added wall time per simulated second ({name} vs perfect, Iris): best "
              f"{100 * (b_p / b_f - 1):.1f} %, median {100 * (m_p / m_f - 1):.1f} %; added CPU time: best "
              f"{100 * (min(c_f) / min(c_p) - 1):.1f} %, median "
              f"{100 * (statistics.median(c_f) / statistics.median(c_p) - 1):.1f} %")
    print(machine(), flush=True)

if __name__ == "__main__":
    main()
