"""Finite differences of the sensitivity study's metrics at a sequence of steps, for one scenario.

Where a finite-difference check at a fixed step disagrees with the gradient (the 1e-5 relative step that
`landing-jax sensitivity-study` used before its check became Ridders' extrapolation, `sensitivity.ridders`),
this shows whether the gradient is wrong (the differences converge elsewhere as the step shrinks) or the
step is too coarse for the metric (they converge to the gradient). Usage, from the repository root:

    python benchmarks/fd_step_study.py [SCENARIO] [SAMPLES]   # default w2_ss2 32

Prints central, forward and backward differences of [mean_sq_radius, mean_touchdown_speed, landing_cost]
with respect to the true mass and k5 at relative steps 1e-3 .. 1e-7 (float64, Fig. 8 study, seed 0).
"""

import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from landing_jax.analysis import sensitivity as sens
from landing_jax.analysis.studies import scenario_groups
from landing_jax.closed_loop import compiler_options
from landing_jax.montecarlo.study import load_study


def main(name: str = "w2_ss2", samples: int = 32) -> None:
    study = load_study(None, ['simulation.dtype="float64"'])
    (settings, members), = scenario_groups([s for s in study.scenarios if s.name == name]).items()
    keys = ["quadrotor.mass_kg", "controller.rac.k5"]
    specs = [sens.MetricSpec(m) for m in ("mean_sq_radius", "mean_touchdown_speed", "landing_cost")]
    f = jax.jit(sens.batch_metrics(settings, keys, specs, study.seed, np.arange(samples), checkpointed=False),
                compiler_options=compiler_options())
    params = members[0][1]
    v0 = np.asarray(sens.get_values(params, keys), float)
    t = time.time()
    J0 = np.asarray(f(params, jnp.asarray(v0)))
    print("compile+run", time.time() - t, J0, flush=True)
    for i, k in enumerate(keys):
        for rel in (1e-3, 1e-4, 1e-5, 1e-6, 1e-7):
            h = rel * v0[i]
            up, dn = v0.copy(), v0.copy()
            up[i] += h
            dn[i] -= h
            Ju, Jd = np.asarray(f(params, jnp.asarray(up))), np.asarray(f(params, jnp.asarray(dn)))
            print(k, rel, "central", (Ju - Jd) / (2 * h), "fwd", (Ju - J0) / h, "bwd", (J0 - Jd) / h, flush=True)


if __name__ == "__main__":
    main(*(sys.argv[1:2] or ["w2_ss2"]), *([int(sys.argv[2])] if len(sys.argv) > 2 else []))
