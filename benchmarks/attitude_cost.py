"""Back-to-back cost of the attitude estimator on the Iris (issue 24, ``sensing.attitude``): wall time per simulated
second of the Iris on "perfect", on a sensor preset with the true attitude and with the estimated one, the same
run (benchmarks/sensing_cost.py's setting: hover, PX4's default PID gains on the Iris model, float32, 400 Hz,
``rollout_batch`` jitted once per program, then ``rounds`` rounds of alternating timings).

``python benchmarks/attitude_cost.py [--batch 256] [--seconds 1.0] [--rounds 3] [--preset rtk]``
"""

from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # this checkout's package
from benchmarks._ab import alternate, machine, report  # noqa: E402


def main(argv=None) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--batch", type=int, default=256)
    ap.add_argument("--seconds", type=float, default=1.0)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--preset", default="rtk")
    args = ap.parse_args(argv)

    import jax
    import jax.numpy as jnp
    import numpy as np

    from landing_jax import config as cfg
    from landing_jax.closed_loop import RUNNING, build, rollout_batch

    print(machine(), flush=True)
    idx = jnp.arange(args.batch, dtype=jnp.int32)
    programs = {}
    variants = {"perfect": ['sensing.preset="perfect"'], "true": [f'sensing.preset="{args.preset}"'],
                "estimated": [f'sensing.preset="{args.preset}"', 'sensing.attitude="estimated"']}
    for name, extra in variants.items():
        config = cfg.load_config(overrides=[
            'vehicle.preset="iris"', "simulation.dt_s=0.0025", 'simulation.mode="rpc"', 'controller.approach="pid"',
            'controller.descent="pid"', "controller.pid.mass_kg=1.5",
            "controller.pid.inertia_kg_m2=[0.029125, 0.029125, 0.055225]", f"simulation.duration_s={args.seconds}",
            *extra])
        params, settings = build(config)
        fn = jax.jit(lambda p, s=settings: rollout_batch(p, s, jnp.asarray(0), idx))
        t0 = time.perf_counter()
        out = jax.block_until_ready(fn(params))
        full = bool(np.all(np.asarray(out.status) == RUNNING))
        programs[name] = (fn, params)
        print(f"{name}: compile + first run {time.perf_counter() - t0:.1f} s, full horizon {full}", flush=True)
    times = alternate({p: (lambda fn=fn, params=params: jax.block_until_ready(fn(params)))
                       for p, (fn, params) in programs.items()}, args.rounds)
    sim = args.batch * args.seconds
    rate = report(times, sim, unit="simulated s per wall s", baseline="perfect")
    (b_t, m_t), (b_e, m_e) = rate["true"], rate["estimated"]
    print(f"attitude estimator's added wall time per simulated second ({args.preset}, estimated vs true, Iris): best "
          f"{100 * (b_t / b_e - 1):.1f} %, median {100 * (m_t / m_e - 1):.1f} %")


if __name__ == "__main__":
    main()
