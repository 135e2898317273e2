"""Paired timing of the mission's approach loop (``Settings.approach_loop``) on the envelope's slice.

``python benchmarks/envelope_ab.py``: the 14 cells of docs/performance.md's goal-5 slice (sea state 4, steady wind
0 and 1, headings 0-180 step 30, the time trigger, 1000 missions per cell) in one process: the program without the
approach loop (main af27524's) and with it compiled first (``engine.executable``), then per cell both run back to
back, the order alternating, their outcomes compared bit for bit. Prints per cell the two run times and their
ratio, then the totals, the missions per second and the load.
"""

from __future__ import annotations

import dataclasses
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # this checkout's package

from landing_jax.cli import use_host_devices  # noqa: E402

use_host_devices()  # before JAX starts its backend: one host device per core, as the CLI

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from landing_jax.montecarlo import engine  # noqa: E402
from landing_jax.montecarlo import envelope as env  # noqa: E402

AXES = ("vessel.sea_state=4", "wind.steady=0,1", "vessel.wave_heading_deg=0:180:30")
CONFIG = "configs/envelope/spectral_mission.toml"


def main() -> None:
    axes = [env.parse_axis(a) for a in AXES]
    config = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), CONFIG)
    study = env.build_study(config, ['mission.descent_trigger="time"'], axes, None, None)
    models = engine.group_models(study.scenarios)
    names = [s.name for s in study.scenarios]
    params0, settings = models[names[0]]
    batch = engine.padded_size(study.chunk_size)
    fns = {}
    for loop in (False, True):
        t0 = time.perf_counter()
        fns[loop], _ = engine.executable(params0, dataclasses.replace(settings, approach_loop=loop), batch)
        print(f"compile approach loop {loop}: {time.perf_counter() - t0:.1f} s, load {os.getloadavg()[0]:.1f}",
              flush=True)
    idx = jax.device_put(engine.padded(np.arange(study.samples, dtype=np.int32), batch),
                         engine.sample_shardings(batch)[1])
    seed = jnp.asarray(study.seed, jnp.uint32)
    times: dict[bool, list[float]] = {False: [], True: []}
    for k, name in enumerate(names):
        params, outs = models[name][0], {}
        for loop in ((False, True) if k % 2 == 0 else (True, False)):
            t0 = time.perf_counter()
            outs[loop] = jax.device_get(fns[loop](params, seed, idx))
            times[loop].append(time.perf_counter() - t0)
        same = all(np.array_equal(np.atleast_1d(a).view(np.uint8), np.atleast_1d(b).view(np.uint8))
                   for a, b in zip(jax.tree_util.tree_leaves(outs[False]), jax.tree_util.tree_leaves(outs[True])))
        print(f"{name}: without {times[False][-1]:.2f} s, with {times[True][-1]:.2f} s, ratio "
              f"{times[True][-1] / times[False][-1]:.3f}, bit for bit {same}, load {os.getloadavg()[0]:.1f}",
              flush=True)
    a, b = np.array(times[False]), np.array(times[True])
    n = len(names) * study.samples
    print(f"total without {a.sum():.1f} s, with {b.sum():.1f} s, ratio {b.sum() / a.sum():.3f}; per-cell ratio "
          f"median {np.median(b / a):.3f} (min {np.min(b / a):.3f}, max {np.max(b / a):.3f}); missions/s "
          f"{n / a.sum():.0f} / {n / b.sum():.0f}")


if __name__ == "__main__":
    main()
