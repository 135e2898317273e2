"""Back-to-back cost of the look-ahead trigger's AR fit (issue 27): the bench's "trigger" model (the sweep's mission
scenario on the spectral sea, 64 components, float32) under the quiescence trigger, the predicted trigger with
today's fit (``prediction.ar_fit``: one Householder QR of the stacked Tikhonov system in XLA ops), the same fit by
LAPACK (``prediction.ar_fit_lapack``: geqrf and trsm, the loop's until the two-host-device deadlock) and the predicted
trigger with the first fit (``prediction.ar_fit_svd``: the truncated SVD), one process (one device), the same batch
and steps.

``python benchmarks/predictor_fit.py [--batch 256] [--steps 800] [--rounds 5]``
``python benchmarks/predictor_fit.py --accuracy``: the two fits' relative RMS forecast error on the spectral sea
(sea state 6, 60 deg, 40 samples, full 30 s window, the exact component sum) at 1, 2, 4, 6 s, float64 and float32
(docs/model/prediction.md's table).

Each program is ``rollout_batch`` jitted once (the time limit set to ``steps`` plant steps), then ``rounds`` rounds
of alternating timings. Prints the run time of each, best and median, the predicted programs' ratio to the
quiescence one and the predictor's added cost per sample-step.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # this checkout's package
from benchmarks._ab import alternate, machine  # noqa: E402


def main(argv=None) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--batch", type=int, default=256)
    ap.add_argument("--steps", type=int, default=800)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--accuracy", action="store_true")
    args = ap.parse_args(argv)
    if args.accuracy:
        return accuracy()

    import jax
    import jax.numpy as jnp

    from landing_jax import bench
    from landing_jax import prediction as pred
    from landing_jax.closed_loop import rollout_batch

    print(machine(), flush=True)
    idx = jnp.arange(args.batch, dtype=jnp.int32)
    programs = {}
    fit = pred.ar_fit
    for name, trigger, fitter in (("quiescence", "quiescence", fit), ("predicted_qr", "predicted", fit),
                                  ("predicted_qr_lapack", "predicted", pred.ar_fit_lapack),
                                  ("predicted_svd", "predicted", pred.ar_fit_svd)):
        params, settings = bench._model("float32", "spectrum", 64, None, trigger)
        params = bench._with_time_limit(params, args.steps * settings.dt)
        fn = jax.jit(lambda p, s=settings: rollout_batch(p, s, jnp.asarray(0), idx))
        pred.ar_fit = fitter  # read by prediction.forecast when the program is traced (the first call)
        try:
            t0 = time.perf_counter()
            jax.block_until_ready(fn(params))
        finally:
            pred.ar_fit = fit
        programs[name] = (fn, params)
        print(f"{name}: compile + first run {time.perf_counter() - t0:.1f} s", flush=True)
    times = alternate({name: (lambda fn=fn, params=params: jax.block_until_ready(fn(params)))
                       for name, (fn, params) in programs.items()}, args.rounds)
    best = {p: min(t) for p, t in times.items()}
    med = {p: statistics.median(t) for p, t in times.items()}
    per = args.batch * args.steps
    for p in programs:
        extra = ""
        if p != "quiescence":
            extra = (f", {best[p] / best['quiescence']:.2f}x quiescence (median {med[p] / med['quiescence']:.2f}x), "
                     f"+{1e9 * (best[p] - best['quiescence']) / per:.0f} ns per sample-step")
        print(f"{p}: best {best[p]:.3f} s, median {med[p]:.3f} s{extra}")
    print(f"batch {args.batch} x {args.steps} steps; load {os.getloadavg()}")


def accuracy() -> None:
    import jax

    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    import numpy as np

    from landing_jax import closed_loop
    from landing_jax import config as cfg
    from landing_jax import prediction as pred
    from landing_jax.closed_loop.sampling import with_lines
    from landing_jax.physics import seas

    config = cfg.load_config("configs/envelope/spectral_mission.toml",
                             ["vessel.sea_state=6", "vessel.wave_heading_deg=60", 'simulation.dtype="float64"'])
    params, settings = closed_loop.build(config)
    params = with_lines(params, settings, jnp.asarray(0, jnp.uint32))
    n, steps = 60, 20
    t = 0.5 * np.arange(n + steps)
    series = []
    for s in range(40):  # the samples of tests/test_prediction.py's spectral test
        comp = seas.components_of(params.lines, seas.draw_phases(jax.random.PRNGKey(100 + s),
                                                                 settings.wave_components, jnp.float64))
        disp, rate = seas.response(comp, t), seas.response(comp, t, 1)
        series.append(np.stack([disp[:, 0], rate[:, 0], disp[:, 1], disp[:, 2]]))
    series = np.asarray(series)
    std = series.std(axis=(0, 2))
    for name, fitter in (("svd", pred.ar_fit_svd), ("qr_lapack", pred.ar_fit_lapack), ("qr", pred.ar_fit)):
        for dtype in (np.float64, np.float32):
            def channel(x, fitter=fitter):
                coef, mean, scale = fitter(x, jnp.asarray(n, jnp.int32), 8)
                return pred.ar_forecast(x, coef, mean, scale, steps)
            f = np.asarray(jax.jit(jax.vmap(jax.vmap(channel)))(jnp.asarray(series[:, :, :n].astype(dtype))))
            rms = np.sqrt(((f - series[:, :, n:]) ** 2).mean(axis=0)) / std[:, None]
            cells = ", ".join(f"{c} " + "/".join(f"{v:.3g}" for v in rms[i, [1, 3, 7, 11]])
                              for i, c in enumerate(("heave", "heave rate", "roll", "pitch")))
            print(f"{name} {dtype.__name__}: {cells}")


if __name__ == "__main__":
    main()
