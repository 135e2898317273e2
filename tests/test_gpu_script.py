"""The prepared GPU check (benchmarks/gpu.py, issue 29 goal 6): its plans, its summary, and a dry run on the CPU."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the checkout, for benchmarks/
from benchmarks import gpu  # noqa: E402


def test_plans_are_the_paper_record_at_gpu_batches_and_the_cpu_record_beside_them():
    plan = gpu.gpu_plan(400)
    assert [s["batch"] for s in plan] == list(gpu.GPU_BATCHES)
    assert all(s["impl"] == "jax" and s["dtype"] == "float32" and s["steps"] == 400 for s in plan)
    assert [s["repeats"] for s in plan] == [2, 2, 1]  # one timing of the 4.2e8-step run
    (cpu,) = gpu.cpu_plan(400)
    assert (cpu["batch"], cpu["steps"], cpu["impl"]) == (2048, 400, "jax")


def test_summary_ratio_and_goal():
    rec = lambda rate, kind: dict(traj_steps_per_s=rate, device_kind=kind)  # noqa: E731
    s = gpu.summarize([rec(2e7, "H100"), rec(1.5e8, "H100")], [rec(6e5, "cpu")])
    assert s["gpu_best"]["traj_steps_per_s"] == 1.5e8 and s["meets_goal"] and s["gpu_device"] == "H100"
    assert abs(s["gpu_over_cpu"] - 250.0) < 1e-9
    s = gpu.summarize([rec(5e7, "H100")], [])
    assert not s["meets_goal"] and "gpu_over_cpu" not in s


def test_bad_steps_is_one_line_and_exit_2(capsys):
    assert gpu.main(["--steps", "150", "--dry"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--steps" in err[0]


def test_dry_run_writes_a_cpu_record(tmp_path):
    root = Path(__file__).resolve().parents[1]
    proc = subprocess.run([sys.executable, "benchmarks/gpu.py", "--dry", "--steps", "100", "--out", str(tmp_path)],
                          cwd=root, capture_output=True, text=True, timeout=600,
                          env={**__import__("os").environ, "PYTHONPATH": str(root), "LANDING_JAX_CACHE_DIR": "off"})
    assert proc.returncode == 0, proc.stderr[-2000:]
    result = json.loads((tmp_path / "gpu_bench.json").read_text())
    (r,) = result["records"]
    assert r["platform"] == "cpu" and r["batch"] == 64 and r["steps_taken"] == 100 and r["full_horizon"]
    assert r["traj_steps_per_s"] > 0 and result["cpu_model"] and result["failed"] == []
    assert result["summary"]["cpu"]["batch"] == 64 and result["summary"]["gpu_best"] is None
