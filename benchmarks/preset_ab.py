"""Back-to-back timing of the Iris preset against the paper's (issue 23): the cost of the realistic airframe.

``python benchmarks/preset_ab.py [--batch 2048] [--steps 400] [--rounds 5]``

One process: both programs of ``landing-jax bench``'s records are compiled first (AOT, ``engine.executable``:
``mission_w1_ss2``, float32, fixed horizon of ``steps`` plant steps, the paper's at 20 ms, the Iris's at 2.5 ms with
``bench.IRIS_OVERRIDES``), then ``rounds`` rounds of alternating timings (``engine.run_batch``), so the ratio
compares timings taken seconds apart under the same load (on a shared machine the subprocess records of
``landing-jax bench`` can be minutes and a load change apart). Prints each timing, best and median
trajectory-steps/s (plant steps) and simulated seconds per wall second, their ratios, and the load average.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # this checkout's package
os.environ.setdefault("XLA_FLAGS", f"--xla_force_host_platform_device_count={os.cpu_count() or 1}")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--batch", type=int, default=2048)
    ap.add_argument("--steps", type=int, default=400)
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args(argv)

    import numpy as np

    from landing_jax import bench
    from landing_jax.closed_loop import RUNNING
    from landing_jax.montecarlo import engine

    print(f"cpu {bench._cpu_name()} x {os.cpu_count()}, load {os.getloadavg()}", flush=True)
    idx = np.arange(args.batch, dtype=np.int32)
    programs = {}
    for preset in ("paper", "iris"):
        params, settings = bench._model("float32", preset=preset)
        fixed = bench._with_time_limit(params, args.steps * settings.dt)
        _, compile_s = engine.executable(fixed, settings, engine.padded_size(args.batch))
        out = engine.run_batch(fixed, settings, bench.SEED, idx)  # warm-up, and the full-horizon check
        full = bool(np.all(np.asarray(out.status) == RUNNING))
        programs[preset] = (fixed, settings)
        print(f"{preset}: dt {1e3 * settings.dt:g} ms, compile {compile_s:.1f} s, full horizon {full}", flush=True)
    times = {p: [] for p in programs}
    for k in range(args.rounds):
        for preset, (fixed, settings) in programs.items():
            t0 = time.perf_counter()
            engine.run_batch(fixed, settings, bench.SEED, idx)
            times[preset].append(time.perf_counter() - t0)
        print(f"round {k + 1}: " + ", ".join(f"{p} {times[p][-1]:.3f} s" for p in times), flush=True)
    rate = {}
    for preset, (_, settings) in programs.items():
        best, med = min(times[preset]), statistics.median(times[preset])
        rate[preset] = (args.batch * args.steps / best, args.batch * args.steps / med, settings.dt)
        print(f"{preset}: best {rate[preset][0]:.4g}, median {rate[preset][1]:.4g} traj-steps/s; simulated s per "
              f"wall s best {rate[preset][0] * settings.dt:.4g}, median {rate[preset][1] * settings.dt:.4g}")
    (pb, pm, pdt), (ib, im, idt) = rate["paper"], rate["iris"]
    print(f"cost per plant step, iris / paper: best {pb / ib:.3f}x, median {pm / im:.3f}x; simulated time per wall s, "
          f"iris / paper: best {ib * idt / (pb * pdt):.4f}x, median {im * idt / (pm * pdt):.4f}x; "
          f"load {os.getloadavg()}")


if __name__ == "__main__":
    main()
