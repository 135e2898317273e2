"""The bench's own [sensing] pair (issue 24), A/B in one process: ``landing-jax bench --quick``'s two
``series="sensing"`` specs (``bench.plan(quick=True)``: the Iris record's model, "perfect" and "gnss", float32,
batch 2048 x 400 steps, mission mode) built as ``bench._measure_jax`` builds them (``engine.executable``,
``engine.run_batch``: the engine's production path, the sample axis over ``--devices`` host devices as the CLI
sets them, default 2 on this 2-core machine), then timed in alternating rounds (wall and process CPU time).

``python benchmarks/sensing_pair.py [--devices 2] [--rounds 3] [--modes mission] [--batch 2048] [--steps 400]``

``--modes mission,rpc`` adds each preset's program in the given modes (the bench's is "mission"; the hover
script ``sensing_cost.py``'s "rpc"), to see what the mode costs. ``--variants current,block_draws``: the filter's
programs also traced with earlier forms of its code (``benchmarks/_sensing_variants.py``), the before/after of
one run.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # this checkout's package


def main(argv=None) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--devices", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--modes", default="mission")
    ap.add_argument("--batch", type=int, default=0)
    ap.add_argument("--steps", type=int, default=0)
    ap.add_argument("--presets", default="perfect,gnss")
    ap.add_argument("--variants", default="current")
    args = ap.parse_args(argv)
    flags = os.environ.get("XLA_FLAGS", "")
    if args.devices > 1 and "xla_force_host_platform_device_count" not in flags:
        os.environ["XLA_FLAGS"] = f"{flags} --xla_force_host_platform_device_count={args.devices}".strip()

    import dataclasses

    import jax
    import jax.numpy as jnp
    import numpy as np

    from benchmarks._ab import alternate, machine
    from benchmarks._sensing_variants import patched
    from landing_jax import bench
    from landing_jax.closed_loop import RUNNING
    from landing_jax.montecarlo import engine

    specs = {s["sensing"]: s for s in bench.plan(quick=True) if s["series"] == "sensing"}
    print(machine(), f"devices {len(jax.local_devices())}", flush=True)
    programs, cpu, work, outs = {}, {}, {}, {}

    def run(name):  # engine.run_batch's call on the kept executable
        fn, fixed, idx = programs[name]
        padded = engine.padded(idx)
        split = engine.sample_shardings(len(padded))[1]
        out = fn(fixed, jnp.asarray(bench.SEED, jnp.uint32), jax.device_put(padded, split))
        return jax.tree_util.tree_map(lambda x: np.asarray(x)[:len(idx)], jax.device_get(out))

    for preset in args.presets.split(","):
        spec = specs.get(preset, specs["gnss"])
        batch, steps = args.batch or spec["batch"], args.steps or spec["steps"]
        params, settings = bench._model(spec["dtype"], sensing=preset)
        fixed = bench._with_time_limit(params, steps * settings.dt)
        idx = np.arange(batch, dtype=np.int32)
        for mode in args.modes.split(","):
            s = dataclasses.replace(settings, mode=mode)
            for variant in (["current"] if preset == "perfect" else args.variants.split(",")):
                t0 = time.perf_counter()
                with patched(variant):
                    fn, compile_s = engine.executable(fixed, s, engine.padded_size(batch))
                engine._EXECUTABLES.clear()  # the next variant's settings are the same key: trace it again
                engine.compiled_batch.cache_clear()
                name = f"{preset}/{mode}" + ("" if variant == "current" else f"/{variant}")
                programs[name] = (fn, fixed, idx)
                out = run(name)
                full = bool(np.all(np.asarray(out.status) == RUNNING))
                cpu[name], work[name] = [], batch * steps * settings.dt
                outs[name] = out
                same = ""
                if variant != "current":
                    ref = outs[f"{preset}/{mode}"]
                    equal = all(np.array_equal(np.asarray(a), np.asarray(b), equal_nan=True)
                                for a, b in zip(jax.tree_util.tree_leaves(out), jax.tree_util.tree_leaves(ref)))
                    same = f", outcome bit for bit {equal}"
                print(f"{name}: batch {batch} x {steps}, chunk {engine.device_chunk(s)}, compile {compile_s:.1f} s, "
                      f"first run {time.perf_counter() - t0 - compile_s:.2f} s, full horizon {full}{same}", flush=True)

    def timed(name):
        c0 = time.process_time()
        run(name)
        cpu[name].append(time.process_time() - c0)

    times = alternate({n: (lambda n=n: timed(n)) for n in programs}, args.rounds)
    for n, t in times.items():
        print(f"{n}: wall best {min(t):.3f} median {statistics.median(t):.3f} s; CPU best {min(cpu[n]):.3f} "
              f"median {statistics.median(cpu[n]):.3f} s")
    for mode in args.modes.split(","):
        base = f"perfect/{mode}"
        for n in times:
            if n.split("/")[1] == mode and n != base and base in times:
                tb, tf = times[base], times[n]
                print(f"{n} vs {base}: added wall best {100 * (min(tf) / min(tb) - 1):.0f} %, median "
                      f"{100 * (statistics.median(tf) / statistics.median(tb) - 1):.0f} %; added CPU best "
                      f"{100 * (min(cpu[n]) / min(cpu[base]) - 1):.0f} %, median "
                      f"{100 * (statistics.median(cpu[n]) / statistics.median(cpu[base]) - 1):.0f} %")
    print(machine(), flush=True)


if __name__ == "__main__":
    main()
