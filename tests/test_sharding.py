"""The sample axis sharded over two forced host devices gives the same landings as one device, bit for bit."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.slow  # subprocess runs: CI's second step (-m slow), not the default run

ROOT = Path(__file__).resolve().parents[1]

CHILD = """
import sys, jax, numpy as np
from landing_jax.montecarlo import engine
from landing_jax.montecarlo.study import load_study
study = load_study(None, ["simulation.duration_s=1.0"])
params, settings = engine.scenario_model(study.scenarios[2], mode="rac")  # w1_ss6, hover start
out = engine.run_batch(params, settings, 11, np.arange(50))
assert len(jax.local_devices()) == int(sys.argv[2]), jax.local_devices()
assert len(engine.sample_devices(engine.padded_size(50))) == int(sys.argv[2])
np.savez(sys.argv[1], x=out.touchdown.rel_position, t=out.touchdown.time, s=out.status,
         final=out.final.quad.position, wind=out.final.wind.third)
"""


def _run(tmp_path: Path, devices: int) -> dict:
    env = dict(os.environ)
    env["XLA_FLAGS"] = f"--xla_force_host_platform_device_count={devices}"
    env["JAX_PLATFORMS"] = "cpu"
    path = tmp_path / f"out{devices}.npz"
    subprocess.run([sys.executable, "-c", CHILD, str(path), str(devices)], check=True, cwd=ROOT, env=env,
                   capture_output=True, text=True, timeout=300)
    with np.load(path) as npz:
        return dict(npz)


def test_two_devices_equal_one_device_bitwise(tmp_path):
    one, two = _run(tmp_path, 1), _run(tmp_path, 2)
    for key in one:
        assert np.array_equal(one[key], two[key], equal_nan=True), key
    assert np.all(one["s"] == 1) and len(set(np.round(one["x"][:, 0], 9))) == 50
