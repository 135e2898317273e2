"""Reverse-mode gradient of a full-mission landing metric: time and peak memory against the forward pass.

Each measurement runs in a fresh subprocess so its peak RSS (``ru_maxrss``) is its own. Usage::

    python benchmarks/bench_gradient.py [--samples 1024] [--block 50] [--out benchmarks/results]

Target (issue 4): 1024 samples, the whole mission (RPC approach, dwell trigger, RAC descent), all 22 RAC
gains, reverse mode with block checkpointing, under 4 GB peak RSS on a 2-core CPU.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

CHILD = r"""
import json, resource, sys, time
import jax, jax.numpy as jnp, numpy as np
from landing_jax.analysis import sensitivity as sens
from landing_jax.montecarlo import engine
from landing_jax.montecarlo.study import load_study

what, samples, block = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
study = load_study(None)
scenario = next(s for s in study.scenarios if s.name == "mission_w1_ss2")
params, settings = engine.scenario_model(scenario, mode="mission")
keys = [sens.resolve(n) for n in sens.RAC_GAINS]
spec = sens.MetricSpec("mean_sq_radius")
idx = np.arange(samples)
values = sens.get_values(params, keys)
if what == "forward":
    fn = jax.jit(sens.objective(params, settings, keys, spec, 0, idx, checkpointed=False))
else:
    fn = jax.jit(jax.value_and_grad(sens.objective(params, settings, keys, spec, 0, idx, checkpointed=True,
                                                   block=block)))
t0 = time.perf_counter(); compiled = fn.lower(values).compile(); compile_s = time.perf_counter() - t0
t0 = time.perf_counter(); out = jax.block_until_ready(compiled(values)); run_s = time.perf_counter() - t0
value = float(out if what == "forward" else out[0])
grad = None if what == "forward" else np.asarray(out[1]).tolist()
print(json.dumps({"what": what, "samples": samples, "block": block, "compile_s": compile_s, "run_s": run_s,
                  "value": value, "finite": bool(np.isfinite(value) and (grad is None or np.all(np.isfinite(grad)))),
                  "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "n_steps": settings.n_steps, "device": jax.devices()[0].device_kind}))
"""


def measure(what: str, samples: int, block: int) -> dict:
    proc = subprocess.run([sys.executable, "-c", CHILD, what, str(samples), str(block)], capture_output=True,
                          text=True, check=True)
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--samples", type=int, default=1024)
    parser.add_argument("--block", type=int, default=50)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results"))
    args = parser.parse_args()
    forward = measure("forward", args.samples, args.block)
    gradient = measure("gradient", args.samples, args.block)
    record = {"forward": forward, "gradient": gradient,
              "gradient_over_forward_run": gradient["run_s"] / forward["run_s"],
              "gradient_peak_rss_under_4gb": gradient["peak_rss_mb"] < 4096}
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "gradient.json").write_text(json.dumps(record, indent=2))
    print(json.dumps(record, indent=2))


if __name__ == "__main__":
    main()
