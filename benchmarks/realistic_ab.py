"""Where the realistic configuration's time goes (issue 29, goal 3): the paper's configuration, then one stage
added at a time up to ``landing-jax bench``'s ``realistic`` record, timed in alternating rounds in one process.

``python benchmarks/realistic_ab.py [--batch 2048] [--steps 200] [--rounds 5] [--sensing rtk] [--gear-always]``
``[--only paper,+latency,+contact]``

Programs (``mission_w1_ss2``, float32, fixed horizon of ``steps`` plant steps, ``engine.executable`` then
``engine.run_batch``, as the bench's records):

* ``paper``: Table 1's vehicle, laws continuous inside RK4, 20 ms steps (1500 per 30-s mission);
* ``iris``: ``bench.IRIS_OVERRIDES``: PX4's Iris, rotors with motor lag behind PX4's mixer, the laws discrete at
  400 Hz with zero-order hold, 2.5 ms steps (12000 per mission);
* ``+latency``: ``control.latency_s = bench.REALISTIC_LATENCY_S`` (the delay line);
* ``+contact``: ``touchdown.model = "contact"`` (the ``realistic`` record: ``bench.REALISTIC_OVERRIDES``);
* ``+<sensing>`` (with ``--sensing``): the [sensing] preset's filter on top;
* ``+contact, gear always`` (with ``--gear-always``): ``+contact`` traced with ``contact.GEAR_LEVER = False``, the
  gear and the full contact outcomes at every step (the program before the gear's lever, docs/model/contact.md
  "When the gear is evaluated"), timed in the same rounds; its stage is measured against ``+latency``.

Prints per program the cost of a plant step, missions/s (``batch * steps / run_s / mission_steps``) and their
ratios to the paper's and to the program before (the stage's own cost), with the CPU and the load average.
"""

from __future__ import annotations

import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # this checkout's package
os.environ.setdefault("XLA_FLAGS", f"--xla_force_host_platform_device_count={os.cpu_count() or 1}")


def stages(sensing: str | None = None) -> dict[str, list[str]]:
    """Program name -> the overrides on top of the scenario, each adding one stage to the one before."""
    from landing_jax import bench

    iris = list(bench.IRIS_OVERRIDES)
    latency = [*iris, f"control.latency_s={bench.REALISTIC_LATENCY_S}"]
    contact = [*latency, 'touchdown.model="contact"']
    assert tuple(contact) == bench.REALISTIC_OVERRIDES  # the bench's realistic record
    out = {"paper": [], "iris": iris, "+latency": latency, "+contact": contact}
    if sensing:
        out[f"+{sensing}"] = [*contact, f'sensing.preset="{sensing}"']
    return out


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser()
    ap.add_argument("--batch", type=int, default=2048)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--sensing", default=None, help='a [sensing] preset to add last, e.g. "rtk"')
    ap.add_argument("--gear-always", action="store_true",
                    help="also time +contact with the gear evaluated at every step (contact.GEAR_LEVER off)")
    ap.add_argument("--only", default=None,
                    help='comma-separated programs to time (default all), e.g. "paper,+latency,+contact"')
    args = ap.parse_args(argv)

    import jax
    import jax.numpy as jnp
    import numpy as np

    from benchmarks import _ab
    from landing_jax import bench
    from landing_jax.closed_loop import RUNNING
    from landing_jax.closed_loop import contact as contact_stage
    from landing_jax.montecarlo import engine
    from landing_jax.montecarlo.study import load_study

    print(_ab.machine(), flush=True)
    idx = np.arange(args.batch, dtype=np.int32)
    programs, mission_steps = {}, {}
    plan = stages(args.sensing)
    if args.gear_always:  # compiled first, alone in the engine's caches (its settings are +contact's)
        plan = {"+contact, gear always": plan["+contact"], **plan}
    if args.only:
        keep = {n.strip() for n in args.only.split(",")} | {"paper", "+contact, gear always"}
        plan = {n: sets for n, sets in plan.items() if n in keep}
    for name, sets in plan.items():
        study = load_study(None, ['simulation.dtype="float32"', *sets])
        scenario = next(s for s in study.scenarios if s.name == bench.SCENARIO)
        params, settings = engine.scenario_model(scenario, mode="mission")
        fixed = bench._with_time_limit(params, args.steps * settings.dt)
        always = name == "+contact, gear always"
        contact_stage.GEAR_LEVER = not always
        size = engine.padded_size(args.batch)
        fn, compile_s = engine.executable(fixed, settings, size)
        contact_stage.GEAR_LEVER = True
        if always:  # kept here, out of the caches (the lever's program has the same key)
            engine._EXECUTABLES.clear()
            engine.compiled_batch.cache_clear()
            padded = jax.device_put(engine.padded(idx, size), engine.sample_shardings(size)[1])
            seed = jnp.asarray(bench.SEED, jnp.uint32)
            run = lambda fn=fn, fixed=fixed, padded=padded, seed=seed: jax.device_get(fn(fixed, seed, padded))  # noqa: E731
        else:
            run = lambda fixed=fixed, settings=settings: engine.run_batch(fixed, settings, bench.SEED, idx)  # noqa: E731
        out = run()  # warm-up, and the full-horizon check
        full = bool(np.all(np.asarray(out.status)[: args.batch] == RUNNING))
        programs[name] = run
        mission_steps[name] = settings.n_steps
        print(f"{name}: dt {1e3 * settings.dt:g} ms, {settings.n_steps} steps per mission, compile {compile_s:.1f} s, "
              f"full horizon {full}", flush=True)
    times = _ab.alternate(programs, args.rounds, echo=lambda line: print(line, flush=True))
    steps = _ab.report(times, args.batch * args.steps, baseline="paper")
    missions = _ab.rates(times, {n: args.batch * args.steps / mission_steps[n] for n in programs})
    names = [n for n in plan if n != "+contact, gear always"]
    previous = {names[k]: names[k - 1] for k in range(2, len(names))}
    if args.gear_always and "+latency" in plan:
        previous["+contact, gear always"] = "+latency"
    for name in plan:
        (mb, mm), (pb, pm) = missions[name], missions["paper"]
        line = (f"{name}: {mm:.4g} missions/s (median; best {mb:.4g}), {mm / pm:.3f}x the paper's (best "
                f"{mb / pb:.3f}x); plant step {steps['paper'][1] / steps[name][1]:.3f}x the paper's")
        if name in previous:
            before = previous[name]
            line += f"; this stage: {100 * (steps[before][1] / steps[name][1] - 1):+.1f} % per plant step"
        print(line)
    return dict(steps=steps, missions=missions)


if __name__ == "__main__":
    main()
