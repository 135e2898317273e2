"""Gradient-based gain tuning on training seeds, evaluated on held-out seeds.

The tuned gains ``p`` are optimised in log space (so they stay positive) with an optax optimiser, and
after every step projected back inside the stability conditions of Theorems 1 and 2: each condition
``2 a > b`` (or ``2 a > b + 1``) is enforced as ``a >= margin * b / 2`` (``margin * (b + 1) / 2``) by
raising ``a``.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

# re-exported: the tuner's projection (``tune``, ``controller_projection``), read here by callers and tests
from landing_jax.control.stability import MARGIN as MARGIN
from landing_jax.control.stability import STABILITY_CONDITIONS as STABILITY_CONDITIONS
from landing_jax.control.stability import project as project
from landing_jax.control.stability import satisfies_conditions as satisfies_conditions


def controller_projection(keys: Sequence[str], labels: Sequence[str], config: dict):
    """The projection of tuned gains, per controller: Theorems 1 and 2 (``project``) for the paper's
    gains; a baseline's gains ``controller.<name>.<gain>`` by its registered ``Controller.project``
    (with the rest of its table fixed at ``config``'s values). ``values`` map labels to gains."""
    from landing_jax.control import registry

    groups: dict[str, list[tuple[str, str]]] = {}
    for key, label in zip(keys, labels):
        parts = key.split(".")
        if len(parts) == 3 and parts[0] == "controller" and parts[1] not in ("rpc", "rac", "estimates"):
            groups.setdefault(parts[1], []).append((parts[2], label))

    def apply(values: dict[str, float]) -> dict[str, float]:
        out = project(values)
        for name, members in groups.items():
            table = {k: v for k, v in config["controller"][name].items() if not isinstance(v, list)}
            sub = registry.get(name).project({**table, **{g: out[label] for g, label in members}})
            out.update({label: float(sub[g]) for g, label in members})
        return out

    return apply


MAX_HALVINGS = 6


def tune(value_and_grad, names: Sequence[str], start: np.ndarray, fixed: dict[str, float], steps: int,
         learning_rate: float = 0.05, max_halvings: int = MAX_HALVINGS,
         projection=None) -> dict[str, Any]:
    """Minimise ``J`` from ``start`` by Adam in log space with projection, robust to non-finite points.

    Every step proposes the Adam update from the last good (finite) iterate. When the objective or the
    gradient at the proposal is non-finite (a sample stopped landing, diverged, a kink's branch blew up),
    the step is halved back towards the last good iterate, up to ``max_halvings`` times. If no halving is
    finite the iterate sits at the edge of the non-finite region: the full step is retried with one gain
    held (the one with the largest update first); a gain held so stays held while its update keeps the
    sign that ran into the edge (an active set), so the other gains go on improving along the edge. If
    nothing is finite the run stays at the last good iterate and restarts the optimiser's moments. Each
    rejected proposal is recorded. The run always takes all ``steps`` steps, and ``best`` is the iterate
    with the lowest objective, the start included, so the returned gains are never worse on the training
    objective than the start. ``projection`` maps gains to gains inside the controllers' stability
    conditions (default ``project``: Theorems 1-2; ``controller_projection`` adds the baselines').

    Args:
        value_and_grad: ``values (P,) -> (J, dJ/dvalues)`` (jitted), or ``(J, grad, parts)`` with a dict
            of per-scenario objectives recorded in the history.
        names: (P,) paper names of the tuned gains, in the order of ``values``.
        start: (P,) initial gains.
        fixed: the other gains of the conditions (paper name -> value), for the projection.
        steps: optimiser steps.
        projection: ``{label: gain} -> {label: gain}`` after each step (``controller_projection``).

    Returns:
        ``history`` (one entry per step, the start as step 0: {step, objective, gains, halvings (the
        accepted one; ``max_halvings + 1`` for a step with a held gain), rejected: [{halving, objective,
        finite_gradient, frozen}], stayed, frozen (gains held at the edge)}), ``best`` ({objective, gains, step}),
        ``halvings`` (total), ``stayed`` (steps that found no finite point) and ``stopped`` (None unless the
        start itself is non-finite: then nothing can be tuned).
    """
    import optax

    projection = project if projection is None else projection
    optimiser = optax.adam(learning_rate)

    def evaluate(log_values):
        values = np.exp(np.asarray(log_values))
        out = value_and_grad(jnp.asarray(values))
        objective, grad = float(out[0]), np.asarray(out[1], float)
        parts = {k: float(v) for k, v in out[2].items()} if len(out) > 2 else None
        ok = bool(np.isfinite(objective) and np.all(np.isfinite(grad)))
        return values, objective, grad, parts, ok

    def record(step, values, objective, parts, halvings=0, rejected=(), stayed=False):
        entry = {"step": step, "objective": objective, "gains": dict(zip(names, values.tolist())),
                 "halvings": halvings, "rejected": list(rejected), "stayed": stayed}
        if parts is not None:
            entry["parts"] = parts
        history.append(entry)

    history: list[dict[str, Any]] = []
    log_good = jnp.log(jnp.asarray(start, float))
    values, objective, grad, parts, ok = evaluate(log_good)
    record(0, values, objective, parts)
    if not ok:
        return {"history": history, "best": None, "halvings": 0, "stayed": 0,
                "stopped": "non-finite objective or gradient at the start: nothing to tune from"}
    best = {"objective": objective, "gains": dict(zip(names, values.tolist())), "step": 0}
    good_grad, good_values, good_objective, good_parts = grad, values, objective, parts
    state = optimiser.init(log_good)
    total_halvings, stayed_steps = 0, 0
    frozen: dict[int, float] = {}  # coordinate -> sign of the update that ran into a non-finite region
    for step in range(1, steps + 1):
        grad_log = jnp.asarray(good_grad * good_values)  # dJ/dlog p = p dJ/dp
        with jax.numpy_dtype_promotion("standard"):  # optax mixes Python and int32 step counts
            updates, new_state = optimiser.update(grad_log, state, log_good)
        updates = np.asarray(updates, float)
        frozen = {i: sign for i, sign in frozen.items() if np.sign(updates[i]) == sign}  # released on reversal
        rejected, accepted = [], None

        def attempt(direction, halving, freeze=None, log_good=log_good, rejected=rejected):
            candidate = np.asarray(log_good) + direction * 0.5**halving
            projected = projection({**fixed, **dict(zip(names, np.exp(candidate).tolist()))})
            candidate = jnp.log(jnp.asarray([projected[n] for n in names], float))
            out = evaluate(candidate)
            if out[4]:
                return candidate, out
            entry = {"halving": halving, "objective": out[1], "finite_gradient": bool(np.all(np.isfinite(out[2])))}
            if freeze is not None:
                entry["frozen"] = names[freeze]
            rejected.append(entry)
            return None

        direction = updates.copy()
        direction[list(frozen)] = 0.0
        for halving in range(max_halvings + 1):  # step halving back towards the last good iterate
            found = attempt(direction, halving)
            if found:
                accepted = (*found, halving)
                break
        if accepted is None:  # at the edge of a non-finite region: move the other gains, freezing one
            for i in np.argsort(-np.abs(direction)):
                if direction[i] == 0.0:
                    break
                trial = direction.copy()
                trial[i] = 0.0
                if not np.any(trial):  # holding the only moving gain is no step at all
                    break
                found = attempt(trial, 0, freeze=int(i))
                if found:
                    frozen[int(i)] = float(np.sign(direction[i]))
                    accepted = (*found, max_halvings + 1)
                    break
        total_halvings += len(rejected)
        if accepted is None:  # no finite point along the step: stay, restart the moments
            stayed_steps += 1
            state = optimiser.init(log_good)
            record(step, good_values, good_objective, good_parts, len(rejected), rejected, stayed=True)
            continue
        candidate, (values, objective, grad, parts, _), halvings = accepted
        log_good, state = candidate, new_state
        good_grad, good_values, good_objective, good_parts = grad, values, objective, parts
        record(step, values, objective, parts, halvings, rejected)
        history[-1]["frozen"] = [names[i] for i in frozen]
        if objective < best["objective"]:
            best = {"objective": objective, "gains": dict(zip(names, values.tolist())), "step": step}
    return {"history": history, "best": best, "halvings": total_halvings, "stayed": stayed_steps, "stopped": None}


def weighted_objective(parts: Sequence[tuple[str, Any, float]]):
    """``values -> (J, dJ/dvalues, {name: J_s})`` with ``J = sum_s w_s J_s / sum_s w_s``.

    ``parts``: (scenario name, ``values -> (J_s, grad_s)``, weight w_s > 0). A non-finite part makes
    ``J`` non-finite (the tuner then halves its step).
    """
    total = sum(w for _, _, w in parts)

    def value_and_grad(values):
        J, grad, each = 0.0, 0.0, {}
        for name, fn, weight in parts:
            j, g = fn(values)
            each[name] = float(j)
            J = J + weight * float(j) / total
            grad = grad + weight * np.asarray(g, float) / total
        return J, grad, each

    return value_and_grad


HELD_OUT_OFFSET = 1_000_000  # the tuner's held-out samples use global indices from here
TRAIN_OFFSET = 2_000_000  # training samples: disjoint from the held-out ones and from a sweep's 0..N-1


def _group_gradients(scenarios, keys, spec, seed: int, indices: np.ndarray, mode: str = "auto"):
    """Per scenario ``(name, values -> (J, dJ/dvalues), params, settings)``; scenarios whose static
    settings agree share one compiled gradient (parameters are an argument)."""
    from landing_jax.analysis import sensitivity as sens
    from landing_jax.closed_loop import compiler_options

    out, used = [], mode
    for settings, members in sens.scenario_groups(scenarios).items():
        used = ("forward" if len(keys) <= 2 else "reverse") if mode == "auto" else mode
        fn = _gradient(sens.batch_metrics(settings, keys, [spec], seed, indices, checkpointed=used == "reverse"),
                       used, compiler_options())
        for scenario, params in members:
            out.append((scenario.name, functools.partial(fn, params), params, settings))
    return out, used


def _gradient(f, mode: str, options):
    """A jitted ``(params, values) -> (J, dJ/dvalues)`` of the first metric of ``f(params, values) -> (M,)``."""
    if mode == "reverse":
        return jax.jit(jax.value_and_grad(lambda p, v: f(p, v)[0], argnums=1), compiler_options=options)
    if mode == "forward":
        return jax.jit(lambda p, v: (f(p, v)[0], jax.jacfwd(lambda w: f(p, w)[0])(v)), compiler_options=options)
    from landing_jax.config import ConfigError

    raise ConfigError(f"unknown gradient mode '{mode}' (auto, forward, reverse)")


def run_tuning(scenarios, names: Sequence[str], spec, train_samples: int, test_samples: int, steps: int,
               learning_rate: float = 0.05, weights: dict[str, float] | None = None,
               train_offset: int = TRAIN_OFFSET, log=lambda message: None) -> dict[str, Any]:
    """Tune ``names`` on ``train_samples`` training samples of one or several scenarios.

    The objective is ``sum_s w_s J_s / sum_s w_s`` over the scenarios (``weights``: name -> w_s, default
    1 each), each ``J_s`` the metric ``spec`` over the same training samples (global indices
    ``train_offset + 0..train_samples-1``: common random numbers, disjoint from a sweep's samples and from
    the held-out ones). One gain set is tuned for all scenarios, so they must agree on every tuned gain
    and on the gains of the stability conditions. With ``test_samples``, landing statistics of each
    scenario on held-out samples (indices from ``HELD_OUT_OFFSET``) before and after.

    Returns the ``tuning.json`` content, including ``tuned_config`` (the first scenario's config with the
    best gains; ``tuned_gains`` maps config keys to the tuned values, for a tuned study).
    """
    import copy
    import time

    from landing_jax.analysis import sensitivity as sens
    from landing_jax.analysis.statistics import landing_statistics
    from landing_jax.config import ConfigError, get
    from landing_jax.montecarlo import engine

    if not isinstance(scenarios, (list, tuple)):
        scenarios = [scenarios]
    keys = [sens.resolve(n) for n in names]
    labels = [sens.short_name(k) for k in keys]
    if len(set(keys)) != len(keys):
        raise ConfigError("a parameter is listed twice in --params")
    if not all(k.startswith("controller.") for k in keys):
        raise ConfigError("tune only tunes controller gains (k1..k8, kc1..kc8, k_sigma, ...)")
    weights = dict(weights or {})
    unknown = sorted(set(weights) - {s.name for s in scenarios})
    if unknown:
        raise ConfigError(f"weight for unknown or unselected scenario '{unknown[0]}'")
    for name, w in weights.items():
        if not (w > 0 and np.isfinite(w)):
            raise ConfigError(f"weight of scenario '{name}' must be a positive number; got {w}")
    condition_keys = {n: sens.PAPER_NAMES[n] for lhs, rhs, _ in STABILITY_CONDITIONS for n in (lhs, rhs)}
    first = scenarios[0].config
    for key in {*keys, *condition_keys.values()}:
        for s in scenarios[1:]:
            if get(s.config, key) != get(first, key):
                raise ConfigError(f"scenarios '{scenarios[0].name}' and '{s.name}' disagree on '{key}': one gain set "
                                  "is tuned for all of them")
    seeds = {s.config["simulation"]["seed"] for s in scenarios}
    seed = seeds.pop()
    train = train_offset + np.arange(train_samples)
    t0 = time.perf_counter()
    parts, mode = _group_gradients(scenarios, keys, spec, seed, train)
    start = np.asarray(sens.get_values(parts[0][2], keys), float)
    fixed = {n: float(get(first, k)) for n, k in condition_keys.items()}
    projection = controller_projection(keys, labels, first)
    start_values = projection({**fixed, **dict(zip(labels, start.tolist()))})
    start = np.asarray([start_values[n] for n in labels])
    # compile (first call of each group) apart from the run
    compile_s = {}
    seen = set()
    for name, fn, _, settings in parts:
        if settings in seen:
            continue
        seen.add(settings)
        t1 = time.perf_counter()
        jax.block_until_ready(fn(jnp.asarray(start)))
        compile_s[name] = time.perf_counter() - t1
        log(f"compiled the gradient of group '{settings.mode}' ({settings.n_steps} steps) in {compile_s[name]:.1f} s "
            "(first call: compile and one run)")
    objective_fn = weighted_objective([(name, fn, weights.get(name, 1.0)) for name, fn, _, _ in parts])
    calls = {"n": 0}

    def counted(values):
        calls["n"] += 1
        out = objective_fn(values)
        if calls["n"] % 5 == 1:
            log(f"  evaluation {calls['n']}: objective {out[0]:.5g}")
        return out

    t1 = time.perf_counter()
    result = tune(counted, labels, start, fixed, steps, learning_rate, projection=projection)
    tune_s = time.perf_counter() - t1
    best = result["best"]["gains"] if result["best"] else dict(zip(labels, start.tolist()))

    held: dict[str, Any] = {}
    if test_samples:
        idx = HELD_OUT_OFFSET + np.arange(test_samples)
        for name, _, params, settings in parts:
            scenario = next(s for s in scenarios if s.name == name)
            stats_pair = {}
            for label, gains in (("before", dict(zip(labels, start.tolist()))), ("after", best)):
                p = sens.with_values(params, keys, jnp.asarray([gains[n] for n in labels]))
                out = engine.run_batch(p, settings, seed, idx)
                cols = engine.outcome_columns(out, name, idx, np.asarray(
                    scenario.config["controller"]["rpc"]["position_setpoint_m"]))
                stats = landing_statistics(cols["status"], cols["x"], cols["y"], cols["touchdown_time"],
                                           cols["touchdown_speed"])
                stats["objective"] = float(sens.metric_value(out, spec))
                stats_pair[label] = stats
            held[name] = stats_pair

    tuned = copy.deepcopy(first)
    for key, name in zip(keys, labels):
        section, leaf = key.rsplit(".", 1)
        node = tuned
        for part in section.split("."):
            node = node[part]
        node[leaf] = float(best[name])
    result.update({
        "scenarios": [s.name for s in scenarios], "weights": {s.name: weights.get(s.name, 1.0) for s in scenarios},
        "metric": spec.name, "metric_spec": {"radius_m": spec.radius, "speed_ref_mps": spec.speed_ref,
                                             "speed_weight": spec.speed_weight,
                                             "attitude_ref_rad": spec.attitude_ref,
                                             "attitude_weight": spec.attitude_weight},
        "mode": mode, "parameters": dict(zip(labels, keys)), "learning_rate": learning_rate,
        "initial": dict(zip(labels, start.tolist())), "tuned": best,
        "tuned_gains": {k: float(best[n]) for k, n in zip(keys, labels)},
        "train_samples": train_samples, "train_indices_from": train_offset, "test_samples": test_samples,
        "held_out": held,
        "all_iterates_stable": all(satisfies_conditions({**fixed, **h["gains"]}) for h in result["history"]),
        "timing": {"compile_and_first_run_s": compile_s, "tune_s": tune_s, "evaluations": calls["n"],
                   "total_s": time.perf_counter() - t0},
        "tuned_config": tuned,
    })
    if len(scenarios) == 1:  # the single-scenario layout of earlier versions
        result["scenario"] = scenarios[0].name
        if held:
            result["held_out_before"] = held[scenarios[0].name]["before"]
            result["held_out_after"] = held[scenarios[0].name]["after"]
    return result


def tuned_study_text(study_path, gains: dict[str, float], header: str) -> str:
    """A study file: ``study_path``'s study (None: the built-in paper study) with ``gains`` (config key ->
    value) set in its base tables, so that every scenario runs them. Comments of the source are not kept."""
    from landing_jax.config import read_toml, to_toml
    from landing_jax.montecarlo.study import default_study_text, tomllib

    raw = tomllib.loads(default_study_text()) if study_path is None else read_toml(study_path)
    scenarios = raw.pop("scenarios", None)
    for key, value in gains.items():
        node = raw
        *sections, leaf = key.split(".")
        for part in sections:
            node = node.setdefault(part, {})
        node[leaf] = value
    if scenarios:
        raw["scenarios"] = [{"name": e["name"], "overrides": _flat(e.get("overrides", {}))} for e in scenarios]
    return to_toml(raw, header=header)


def _flat(tree: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in tree.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out
