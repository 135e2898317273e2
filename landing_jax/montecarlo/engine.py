"""The batched engine: ``jit(rollout_batch)`` over sample indices, one compile per settings group.

All scenarios of a study that share the static settings (step, dtype, options) run through ONE
compiled function: start mode, trigger, time limit, sea state, wind and WDAE are array parameters.
Batches are padded to a multiple of ``LANE_PAD`` samples per device, which keeps every sample on the
same vectorised code path, so a sample's result is bitwise independent of the batch and chunk size.
The sample axis is sharded over all local devices (``jax.sharding`` and ``jax.shard_map``: one
compiled program, each device running ``rollout_batch`` on its shard, choosing its own controllers and
stopping on its own); on a CPU, ``XLA_FLAGS=--xla_force_host_platform_device_count=N`` makes N host
devices, one per core.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from landing_jax import cache
from landing_jax.analysis import criteria as criteria_mod
from landing_jax.analysis.criteria import LandingCriteria
from landing_jax.closed_loop import (
    LANDED,
    STATUS_NAMES,
    Outcome,
    Params,
    Settings,
    build,
    compiler_options,
    rollout_batch,
)
from landing_jax.montecarlo.study import Scenario

LANE_PAD = 32
# Float64 shards larger than this many samples per device (and a multiple of it) run as consecutive chunks
# of it (compiled_batch), each a cache-sized working set. Measured back to back at 8192 samples on 2 devices
# (docs/performance.md, float64 work): chunks of 128 / 256 / 1024 ran at 0.89 / 1 / 0.95 in one run; no chunks
# at 0.74x of chunks of 1024 in another.
FLOAT64_DEVICE_CHUNK = 256
# The same for float32 shards: chunks of 512 samples per device. Measured back to back at batch 2048 on 2 devices
# (1024 per device, the bench's record; issue 29, docs/performance.md): 1.26x best / 1.36x median (7 rounds, each
# faster), 256 no better than 512. A shard of 512 or fewer (the default sweep's chunks of 1000 samples: 512 per
# device) keeps its program unchanged. Only for the continuous loop (not ``Settings.discrete`` or ``contact``): the
# bench's realistic record (discrete controller, contact) chunked moved landings by up to 1.8 mm and ran 0.93x.
# Read when a program is traced.
FLOAT32_DEVICE_CHUNK = 512

COLUMNS = (
    "scenario", "sample", "status", "x", "y", "radius", "x_deck", "y_deck", "touchdown_time",
    "touchdown_speed", "rel_roll", "rel_pitch", "rel_yaw", "hover_error_x", "hover_error_y", "hover_error_z",
    "hover_error", "descent_time", "descent_by_timeout", "end_time", "wave_phase_heave", "wave_phase_roll",
    "wave_phase_pitch", "deck_inclination", "rel_tilt", "safe", "fail_reason",
)


def table_columns(columns) -> tuple[str, ...]:
    """The columns of a landings table with ``columns`` (a chunk's dict): ``COLUMNS``, then under touchdown contact
    ``analysis.criteria.CONTACT_COLUMNS`` (the crossing's table is ``COLUMNS`` exactly)."""
    extra = tuple(c for c in criteria_mod.CONTACT_COLUMNS if c in columns)
    return COLUMNS + extra


def scenario_model(scenario: Scenario, n_steps: int | None = None, mode: str = "mission") -> tuple[Params, Settings]:
    """Parameters and settings of a scenario for the batched engine.

    ``mode="mission"`` is the general code path (any start, phase switch by parameters); a group of
    scenarios that all hover-start (or all approach only) can use ``"rac"`` (``"rpc"``), which compiles
    and runs faster. ``n_steps`` (default: the scenario's own) is the static horizon of the compiled
    function; each sample still stops at its scenario's ``duration_s`` (``params.mission.time_limit``).
    """
    params, settings = build(scenario.config)
    settings = dataclasses.replace(settings, mode=mode, record_every=1,
                                   n_steps=settings.n_steps if n_steps is None else n_steps)
    return params, settings


def group_key(settings: Settings) -> Settings:
    """Scenarios whose settings agree up to the horizon and mode share one compiled function."""
    return dataclasses.replace(settings, n_steps=0, mode="")


def static_settings(config: dict) -> Settings:
    """The ``Settings`` of ``build(config)``, found by tracing only: no array is made, nothing compiles."""
    box: dict[str, Settings] = {}

    def trace():
        params, box["settings"] = build(config)
        return params

    jax.eval_shape(trace)
    return box["settings"]


def group_settings(scenarios: tuple[Scenario, ...]) -> dict[str, Settings]:
    """Per scenario, the engine settings of its group: scenarios whose settings agree up to mode and
    horizon share one (mode ``"mission"`` when their modes differ, the longest horizon). Compiles nothing."""
    own = {s.name: static_settings(s.config) for s in scenarios}
    groups: dict[Settings, list[Scenario]] = {}
    for s in scenarios:
        groups.setdefault(group_key(own[s.name]), []).append(s)
    out = {}
    for members in groups.values():
        modes = {own[s.name].mode for s in members}
        mode = modes.pop() if len(modes) == 1 else "mission"
        horizon = max(own[s.name].n_steps for s in members)
        for s in members:
            out[s.name] = dataclasses.replace(own[s.name], mode=mode, record_every=1, n_steps=horizon)
    return out


# A mission program that runs at least this many missions (its scenarios' samples) takes the approach loop
# (``Settings.approach_loop``, ``rollout.approach_loop``): bit for bit the same outcome, ~0.9x the run time for
# ~1.1-1.25x the compile time (docs/performance.md, goal 5; AMD EPYC, loaded), so it pays from roughly 50 000
# missions on; the default sweep (8 scenarios x 1000) stays on the general loop, the spectral envelope (315 cells
# x 1000) takes it.
APPROACH_LOOP_MISSIONS = 100_000


def group_models(scenarios: tuple[Scenario, ...], samples: int = 0) -> dict[str, tuple[Params, Settings]]:
    """Engine models of all scenarios, one shared settings (mode, horizon) per group; ``samples`` (per scenario)
    chooses the approach loop for a mission program of at least ``APPROACH_LOOP_MISSIONS`` missions."""
    models = {}
    for name, settings in group_settings(scenarios).items():
        scenario = next(s for s in scenarios if s.name == name)
        models[name] = scenario_model(scenario, settings.n_steps, settings.mode)
    missions: dict[Settings, int] = {}
    for _, settings in models.values():
        missions[settings] = missions.get(settings, 0) + samples
    for name, (params, settings) in models.items():
        if settings.mode == "mission" and missions[settings] >= APPROACH_LOOP_MISSIONS:
            models[name] = (params, dataclasses.replace(settings, approach_loop=True))
    return models


def device_chunk(settings: Settings) -> int:
    """Samples per chunk of a device's shard (``compiled_batch``; 0: never chunked): ``FLOAT64_DEVICE_CHUNK``
    (``FLOAT32_DEVICE_CHUNK``) for a float64 (float32) program. Read when a program is traced."""
    if settings.dtype == "float64":
        return FLOAT64_DEVICE_CHUNK
    # the continuous loop only: the discrete/contact program's landings moved with chunks (issue 29)
    return 0 if settings.discrete or settings.contact else FLOAT32_DEVICE_CHUNK


@functools.lru_cache(maxsize=16)
def compiled_batch(settings: Settings, devices: tuple = ()):
    """``jit`` of ``f(params, seed, indices (B,)) -> Outcome`` batched over samples.

    With ``devices``, each device runs ``rollout_batch`` on its own shard of the samples
    (``jax.shard_map``): its controller choice and early stop are its own, with no communication. A
    float64 (float32) shard of more than ``FLOAT64_DEVICE_CHUNK`` (``FLOAT32_DEVICE_CHUNK``) samples, a multiple
    of it, runs as consecutive chunks of that size (``lax.map``): the same landings, bit for bit, from a
    cache-sized working set.
    """
    def run(params, seed, indices):
        n = indices.shape[0]
        chunk = device_chunk(settings)
        if not chunk or n <= chunk or n % chunk:
            return rollout_batch(params, settings, seed, indices)
        # a large shard: its chunks one after another (lax.map), each a cache-sized batch; a
        # sample's result does not depend on its batch-mates (rollout_batch), so the landings are the same
        out = jax.lax.map(lambda idx: rollout_batch(params, settings, seed, idx), indices.reshape(n // chunk, chunk))
        return jax.tree_util.tree_map(lambda x: x.reshape((n,) + x.shape[2:]), out)

    if len(devices) > 1:
        mesh = Mesh(np.array(devices), ("samples",))
        run = jax.shard_map(run, mesh=mesh, in_specs=(PartitionSpec(), PartitionSpec(), PartitionSpec("samples")),
                            out_specs=PartitionSpec("samples"), check_vma=False)
    return jax.jit(run)


_EXECUTABLES: dict[tuple, Any] = {}
EXECUTABLE_COUNTS = {"loaded": 0}  # executables this process loaded whole from the store (not traced)


def executable(params: Params, settings: Settings, batch: int) -> tuple[Any, float]:
    """The ahead-of-time compiled batch function for ``settings`` and a padded batch of ``batch``.

    Compiled once per (settings, batch, parameter shapes) and kept for the process; returns the
    executable and the seconds spent compiling (or loading) it now (0.0 when it was kept). Where the
    command's cache is on (``cache.enable``) it is also stored whole, and a later process loads it without
    tracing (``cache.load_executable``; keyed on this package's source, the JAX/XLA versions and flags).
    """
    leaves, treedef = jax.tree_util.tree_flatten(params)
    devices = sample_devices(batch)
    key = (settings, batch, treedef, tuple((x.shape, str(x.dtype)) for x in leaves), tuple(devices))
    if key in _EXECUTABLES:
        return _EXECUTABLES[key], 0.0
    t0 = time.perf_counter()
    options = compiler_options(devices[0].platform, settings.dtype)
    stored = cache.executable_key((key[:4], [(d.platform, d.device_kind, d.id) for d in devices], options))
    storable = cache.store_enabled() and _own_code(settings)
    compiled = cache.load_executable(stored, devices) if storable else None  # None unless the store holds it
    if compiled is None:
        replicated, split = sample_shardings(batch)
        abstract = jax.tree_util.tree_map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=replicated),
                                          params)
        fn = jax.jit(compiled_batch(settings, tuple(devices)), out_shardings=split)

        def build():
            return fn.lower(abstract, jax.ShapeDtypeStruct((), jnp.uint32, sharding=replicated),
                            jax.ShapeDtypeStruct((batch,), jnp.int32, sharding=split)).compile(
                                compiler_options=options)

        if storable:
            compiled, fresh = cache.compile_fresh(build)
            if fresh:
                cache.save_executable(stored, compiled)
        else:
            compiled = build()
    else:
        EXECUTABLE_COUNTS["loaded"] += 1
    _EXECUTABLES[key] = compiled
    return compiled, time.perf_counter() - t0


def _own_code(settings: Settings) -> bool:
    """Whether every function the program traces is this package's (whose source digest keys the executable
    store): not for a controller registered from outside it."""
    from landing_jax.control import registry

    for name in (settings.approach, settings.descent):
        controller = registry.get(name)
        functions = (controller.gains_type, controller.init_state, controller.law, controller.fastest_mode,
                     controller.estimates, controller.project)
        if not all(getattr(f, "__module__", "").startswith("landing_jax.") for f in functions):
            return False
    return True


def sample_devices(batch: int | None = None) -> list:
    """The local devices the sample axis is sharded over (all of them; one if ``batch`` does not split)."""
    devices = jax.local_devices()
    if batch is not None and batch % (LANE_PAD * len(devices)):
        return devices[:1]
    return devices


def sample_shardings(batch: int) -> tuple[NamedSharding, NamedSharding]:
    """(replicated, split along the sample axis) shardings over ``sample_devices(batch)``."""
    mesh = Mesh(np.array(sample_devices(batch)), ("samples",))
    return NamedSharding(mesh, PartitionSpec()), NamedSharding(mesh, PartitionSpec("samples"))


def padded_size(n: int) -> int:
    """``n`` rounded up to a multiple of ``LANE_PAD`` per local device.

    Each device's shard is then a multiple of ``LANE_PAD`` too, so every sample runs the same
    vectorised code whatever the batch size or the number of devices (bitwise-identical results).
    """
    quantum = LANE_PAD * len(jax.local_devices())
    return -(-n // quantum) * quantum


def padded(indices: np.ndarray, size: int | None = None) -> np.ndarray:
    """Pad an index batch to ``size`` (default ``padded_size(len)``) by repeating its last index."""
    n = len(indices)
    size = padded_size(n) if size is None else size
    return np.concatenate([indices, np.full(size - n, indices[-1], indices.dtype)])


def run_batch(params: Params, settings: Settings, seed: int, indices: np.ndarray, size: int | None = None) -> Outcome:
    """Outcomes (NumPy) of the samples ``indices`` (global indices within the scenario).

    The batch is padded to ``size`` samples (default: the next multiple of ``LANE_PAD``).
    """
    idx = padded(np.asarray(indices, np.int32), size)
    fn, _ = executable(params, settings, len(idx))
    out = fn(params, jnp.asarray(seed, jnp.uint32), jax.device_put(idx, sample_shardings(len(idx))[1]))
    n = len(indices)
    return jax.tree_util.tree_map(lambda x: np.asarray(x)[:n], jax.device_get(out))


def deck_frame(position: np.ndarray, vessel_euler: np.ndarray) -> np.ndarray:
    """(N, 3) m: ``R_t2(eta_2)^T xi``, the relative position ``xi`` (N, 3) m (inertial axes, deck point
    origin) in the deck's axes, for vessel Euler angles ``eta_2`` (N, 3) rad; ``R_t`` of eq. (1).

    NumPy in float64 (the landings table's post-processing, like ``analysis.criteria``): one vectorised
    pass per chunk, where the same rotation through ``physics.rotations.rotation`` ran as op-by-op JAX
    dispatches (~30 ms per chunk, more than a short chunk's compiled run). The two agree to round-off
    (``tests/test_montecarlo.py``); a float32 sweep's ``x_deck`` / ``y_deck`` are this rounded to float32.
    """
    xi = np.asarray(position, np.float64)
    e = np.asarray(vessel_euler, np.float64)
    sphi, cphi = np.sin(e[:, 0]), np.cos(e[:, 0])
    sth, cth = np.sin(e[:, 1]), np.cos(e[:, 1])
    spsi, cpsi = np.sin(e[:, 2]), np.cos(e[:, 2])
    # Columns of R_t (eq. 1) are the deck axes in inertial coordinates; R^T xi projects xi on each.
    x = cth * cpsi * xi[:, 0] + cth * spsi * xi[:, 1] - sth * xi[:, 2]
    y = ((sth * cpsi * sphi - spsi * cphi) * xi[:, 0] + (sth * spsi * sphi + cpsi * cphi) * xi[:, 1]
         + cth * sphi * xi[:, 2])
    z = ((sth * cpsi * cphi + spsi * sphi) * xi[:, 0] + (sth * spsi * cphi - cpsi * sphi) * xi[:, 1]
         + cth * cphi * xi[:, 2])
    return np.stack([x, y, z], axis=-1)


_STATUS_OBJECTS = np.array([STATUS_NAMES[code] for code in range(len(STATUS_NAMES))], dtype=object)  # by code


def outcome_columns(outcome: Outcome, scenario: str, indices: np.ndarray,
                    setpoint: np.ndarray, criteria: LandingCriteria | None = None) -> dict[str, np.ndarray]:
    """Per-sample result columns (``COLUMNS``) of a batch.

    ``setpoint`` (3,) m is the RPC hover point ``xi_d``: the hover error is the relative position at
    the start of the descent minus it. ``criteria``: the safe-landing limits (default: the built-in
    ``[landing_criteria]``) that give ``safe`` and ``fail_reason`` (``analysis.criteria.judge``);
    ``deck_inclination`` and ``rel_tilt`` (rad) are those of ``analysis.criteria`` at touchdown.
    """
    td = outcome.touchdown
    landed = outcome.status == LANDED
    pos = np.where(landed[:, None], td.rel_position, np.nan)
    deck = deck_frame(np.nan_to_num(pos), np.where(landed[:, None], td.vessel_euler, 0.0)).astype(pos.dtype)
    deck[~landed] = np.nan
    hover = outcome.descent_rel_position - np.asarray(setpoint)
    columns = {
        "scenario": np.full(len(indices), scenario, dtype=object),
        "sample": np.asarray(indices, np.int64),
        "status": _STATUS_OBJECTS[np.asarray(outcome.status, np.intp)],
        "x": pos[:, 0], "y": pos[:, 1], "radius": np.hypot(pos[:, 0], pos[:, 1]),
        "x_deck": deck[:, 0], "y_deck": deck[:, 1],
        "touchdown_time": np.where(landed, td.time, np.nan),
        "touchdown_speed": np.where(landed, -td.rel_velocity[:, 2], np.nan),
        "rel_roll": np.where(landed, td.rel_euler[:, 0], np.nan),
        "rel_pitch": np.where(landed, td.rel_euler[:, 1], np.nan),
        "rel_yaw": np.where(landed, td.rel_euler[:, 2], np.nan),
        "hover_error_x": hover[:, 0], "hover_error_y": hover[:, 1], "hover_error_z": hover[:, 2],
        "hover_error": np.linalg.norm(hover, axis=-1),
        "descent_time": outcome.descent_time,
        "descent_by_timeout": np.asarray(outcome.descent_by_timeout, bool),
        "end_time": outcome.end_time,
        "wave_phase_heave": outcome.wave_phase[:, 0], "wave_phase_roll": outcome.wave_phase[:, 1],
        "wave_phase_pitch": outcome.wave_phase[:, 2],
    }
    vessel_euler = np.where(landed[:, None], td.vessel_euler, np.nan)
    columns["deck_inclination"] = criteria_mod.deck_inclination(vessel_euler)
    columns["rel_tilt"] = criteria_mod.relative_tilt(np.where(landed[:, None], td.rel_euler, np.nan) + vessel_euler,
                                                     vessel_euler)
    if outcome.contact is not None:  # touchdown contact: the on-deck outcomes (docs/model/contact.md)
        columns.update(contact_columns(outcome, landed))
    if criteria is None:
        from landing_jax.config import default_config

        criteria = criteria_mod.LandingCriteria.from_config(default_config())
    columns.update(criteria_mod.safety_columns(columns, criteria))
    return columns


def contact_columns(outcome: Outcome, landed: np.ndarray) -> dict[str, np.ndarray]:
    """``analysis.criteria.CONTACT_COLUMNS`` of a batch under touchdown contact (NaN / false where not landed):
    first-contact time (s) and closing speed along the deck normal (m/s), the bounce height (m; 0 without a
    lift-off) and whether every foot lifted off, the slide distance (m) and whether a foot left the pad, the largest
    drone-deck tilt after first contact (deg), tip-over and secured."""
    c = outcome.contact
    num = lambda x: np.where(landed, np.asarray(x, np.float64), np.nan)  # noqa: E731
    flag = lambda x: landed & np.asarray(x, bool)  # noqa: E731
    return {"first_contact_time": num(c.first_time), "first_contact_speed": num(c.first_speed),
            "bounce_height_m": num(np.maximum(np.asarray(c.bounce, np.float64), 0.0)), "lift_off": flag(c.lifted),
            "slide_distance_m": num(c.slide), "foot_off_pad": flag(c.off_pad),
            "max_tilt_after_contact_deg": num(np.degrees(np.asarray(c.max_tilt, np.float64))),
            "tip_over": flag(c.tipped), "secured": flag(c.secured)}
