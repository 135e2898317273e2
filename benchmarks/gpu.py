"""Issue 29 goal 6: the prepared GPU check, one script, the CPU figure beside the GPU's.

On a machine with a GPU and JAX's CUDA plugin (the project's ``[cuda]`` extra, or an image that ships JAX with
it, such as the workplace's device machines)::

    PYTHONPATH=. python3 benchmarks/gpu.py --out "$OUT"

It runs the bench's paper record (``landing_jax.bench``: the engine's production path, float32, the Fig. 8
scenario ``mission_w1_ss2`` at a fixed horizon of ``--steps`` steps so every sample integrates every step) at
GPU-sized batches on the GPU, and the batch-2048 record on the same machine's CPU (``JAX_PLATFORMS=cpu``, one XLA
host device per core, at most 8), each in a fresh subprocess; compile time and run time apart. It writes
``gpu_bench.json`` (every record, the GPU's name, the CPU model and flags, the best GPU rate against the CPU's and
against the goal, 1e8 trajectory-steps/s on one H100) and prints one line per record.

``--dry`` swaps in a tiny plan on the CPU alone (the test of the script itself: tests/test_bench.py).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

GOAL_TRAJ_STEPS_PER_S = 1e8  # issue 29 goal 6, the paper configuration on one H100
GPU_BATCHES = (16384, 131072, 1048576)
CPU_BATCH = 2048


def gpu_plan(steps: int, batches: tuple[int, ...] = GPU_BATCHES) -> list[dict]:
    """The GPU records: the paper's float32 engine record at each of ``batches`` x ``steps`` (one timing each
    after the compile; ``repeats`` 2 where a run is short)."""
    return [dict(impl="jax", dtype="float32", batch=b, steps=steps, series="gpu", repeats=2 if b * steps <= 1e8 else 1,
                 mission=False) for b in batches]


def cpu_plan(steps: int, batch: int = CPU_BATCH) -> list[dict]:
    """The CPU record beside them: the bench's batch-2048 float32 paper record."""
    return [dict(impl="jax", dtype="float32", batch=batch, steps=steps, series="gpu_cpu", repeats=2, mission=False)]


def summarize(gpu: list[dict], cpu: list[dict]) -> dict:
    """The best GPU and CPU records (trajectory-steps/s), their ratio and the goal."""
    best = max(gpu, key=lambda r: r["traj_steps_per_s"]) if gpu else None
    base = max(cpu, key=lambda r: r["traj_steps_per_s"]) if cpu else None
    out = dict(goal_traj_steps_per_s=GOAL_TRAJ_STEPS_PER_S, gpu_best=best, cpu=base)
    if best is not None:
        out["meets_goal"] = best["traj_steps_per_s"] >= GOAL_TRAJ_STEPS_PER_S
        out["gpu_device"] = best.get("device_kind")
    if best is not None and base is not None:
        out["gpu_over_cpu"] = best["traj_steps_per_s"] / base["traj_steps_per_s"]
    return out


def _line(r: dict) -> str:
    return (f"{r.get('platform')} {r.get('device_kind')} x{r.get('device_count')}: batch {r['batch']} x {r['steps']}: "
            f"{r['traj_steps_per_s']:.3g} traj-steps/s, compile {r['compile_s']:.1f} s, run {r['run_s']:.2f} s")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results/gpu", help="output folder (gpu_bench.json)")
    parser.add_argument("--steps", type=int, default=400, help="fixed horizon, plant steps (a multiple of 100)")
    parser.add_argument("--dry", action="store_true", help="a tiny plan on the CPU alone (tests)")
    args = parser.parse_args(argv)
    if args.steps <= 0 or args.steps % 100:
        print(f"gpu.py: --steps must be a positive multiple of 100, got {args.steps}", file=sys.stderr)
        return 2
    from landing_jax import bench

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    records: dict[str, list[dict]] = {"gpu": [], "cpu": []}
    failed: list[str] = []
    plans = ({"cpu": cpu_plan(args.steps, 64)} if args.dry else
             {"gpu": gpu_plan(args.steps), "cpu": cpu_plan(args.steps)})
    saved = {k: os.environ.get(k) for k in ("JAX_PLATFORMS", "XLA_FLAGS")}
    for where, specs in plans.items():
        if where == "cpu":  # the same machine's CPU, one host device per core (as `landing-jax` runs it)
            os.environ["JAX_PLATFORMS"] = "cpu"
            flags = saved["XLA_FLAGS"] or ""
            if "xla_force_host_platform_device_count" not in flags:
                cores = min(os.cpu_count() or 1, 8)
                os.environ["XLA_FLAGS"] = f"{flags} --xla_force_host_platform_device_count={cores}"
        for spec in specs:
            try:
                rec = bench.measure(spec, timeout=900)
            except bench.BenchError as err:
                failed.append(str(err))
                print(f"FAILED: {err}", flush=True)
                continue
            if where == "gpu" and rec.get("platform") != "gpu":
                failed.append(f"batch {spec['batch']}: ran on {rec.get('platform')}, not a GPU (is JAX's CUDA plugin "
                              "installed? pip install 'landing-jax[cuda]')")
                print(f"FAILED: {failed[-1]}", flush=True)
                continue
            records[where].append(rec)
            print(_line(rec), flush=True)
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    summary = summarize(records["gpu"], records["cpu"])
    result = dict(records=records["gpu"] + records["cpu"], summary=summary, failed=failed, **bench.cpu_identity())
    (out / "gpu_bench.json").write_text(json.dumps(result, indent=2))
    if "gpu_over_cpu" in summary:
        print(f"best GPU {summary['gpu_best']['traj_steps_per_s']:.3g} traj-steps/s = {summary['gpu_over_cpu']:.1f}x "
              f"the CPU's ({result['cpu_model']}); goal {GOAL_TRAJ_STEPS_PER_S:.0e}: "
              f"{'met' if summary['meets_goal'] else 'not met'}")
    print(f"wrote {out / 'gpu_bench.json'}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
