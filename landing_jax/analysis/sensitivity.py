"""Gain sensitivities of Monte-Carlo landing metrics through ``jax.grad`` / ``jax.jacfwd``.

A metric ``J(p)`` is a mean over a fixed batch of samples (common random numbers: the same seeds for
every evaluation) of a landing quantity at the interpolated touchdown, as a function of selected
controller gains or physical parameters ``p``. Reverse mode differentiates through the whole scan with
block checkpointing (``closed_loop.rollout_checkpointed``); forward mode (``jax.jacfwd``) is cheaper for
a few parameters. ``ridders_differences`` gives the finite-difference check (Ridders' extrapolation of
central differences; ``finite_differences`` is the plain fixed-step one).

Where gradients are unreliable: the closed loop is piecewise smooth. Saturation (9), the boundary
layers (14), (26), (39), (45), the touchdown step index and the RPC-to-RAC switch are kinks; the
gradient is that of the branch the nominal trajectory takes, so it is exact for perturbations that
do not move any sample across a kink and can disagree with a finite difference whose step does. A
sample that has not landed makes the metric NaN; such gradients are reported as non-finite, never
zeroed.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
from collections.abc import Callable, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from landing_jax.closed_loop import LANDED, Outcome, Params, Settings, compiler_options, rollout, rollout_checkpointed
from landing_jax.config import ConfigError
from landing_jax.control.rac import RACGains
from landing_jax.control.rpc import RPCGains

_RPC_KEYS = {"position_setpoint": None, "yaw_setpoint": "yaw_setpoint_rad", "max_tilt": "max_tilt_rad"}

# config key -> path of the array leaf in Params (a scalar key; "wind.sigma" broadcasts to all channels)
PARAMETER_PATHS: dict[str, tuple[str, ...]] = {
    **{f"controller.rpc.{_RPC_KEYS.get(f, f)}": ("rpc", f) for f in RPCGains._fields if f != "position_setpoint"},
    **{f"controller.rac.{f}": ("rac", f) for f in RACGains._fields},
    "quadrotor.mass_kg": ("quad", "mass"),
    "quadrotor.gravity_m_per_s2": ("quad", "gravity"),
    "wind.sigma": ("wind", "sigma"),
    "wind.steady": ("wind", "steady"),
    "wind.airspeed_mps": ("wind", "airspeed"),
    "wind.noise_intensity": ("wind", "noise_intensity"),
    "wind.gust_frequency_radps": ("wind", "gust_freq"),
    "saturation.thrust_min_N": ("bounds", "thrust_min"),
    "saturation.thrust_max_N": ("bounds", "thrust_max"),
    "saturation.torque_max_N_m": ("bounds", "torque_max"),
    "touchdown.z_touchdown_m": ("z_touchdown",),
    "initial.hover_height_m": ("initial", "hover_height"),
    "controller.estimates.mass_kg": ("estimates", "mass"),
    "controller.estimates.force_bound": ("estimates", "force_bound"),
    "controller.estimates.torque_bound": ("estimates", "torque_bound"),
}


def _baseline_paths() -> dict[str, tuple[str, ...]]:
    """The scalar gains of the built-in baselines (``Params.controllers[name]``, present when selected)."""
    from landing_jax.control.geometric import GeometricGains
    from landing_jax.control.pid import PIDGains

    return {f"controller.{name}.{f}": ("controllers", name, f)
            for name, gains in (("pid", PIDGains), ("geometric", GeometricGains)) for f in gains._fields
            if f != "inertia_kg_m2"}


PARAMETER_PATHS.update(_baseline_paths())


# Multiplicative scales of vector leaves (the value is the factor, 1.0 nominal): the normalised sensitivity
# of a scale, (s / J) dJ/ds at s = 1, is the sum of its components' normalised sensitivities.
SCALE_PATHS: dict[str, tuple[str, ...]] = {
    "quadrotor.inertia_scale": ("quad", "inertia"),  # I_1 = diag(I_x, I_y, I_z), Table 1
    "quadrotor.drag_scale": ("quad", "drag"),  # K_t, Table 1
    "quadrotor.rot_drag_scale": ("quad", "rot_drag"),  # K_r, Table 1
    "vessel.wave_scale": ("vessel", "wave_accel"),  # zeta_1..3 of eq. (5): deck heave, roll, pitch amplitude
    # the spectral sea's component amplitude sqrt(2 m0 / K) (physics/seas.py): the significant wave height
    # Hs at a fixed spectral shape, so the deck motion of every line (vessel.sea_model = "spectrum" only)
    "vessel.sea_scale": ("sea", "amplitude"),
}
PARAMETER_PATHS.update(SCALE_PATHS)
# paper names (k5, kc3, k_sigma, beta_d4, kappa1, omega_n, ...) -> config key
PAPER_NAMES: dict[str, str] = {
    key.rsplit(".", 1)[1]: key for key in PARAMETER_PATHS if key.startswith("controller.r")
    and not key.endswith(("_rad",))
}
RAC_GAINS = ("k5", "k6", "k7", "k8", "kc5", "kc6", "kc7", "kc8", "k_l", "k_n", "k_d3", "k_a", "k_b", "k_d4",
             "beta_l", "beta_n", "beta_d3", "beta_a", "beta_b", "beta_d4", "kappa3", "kappa4")

METRICS = ("mean_sq_radius", "mean_radius", "mean_touchdown_speed", "fraction_within", "landing_cost")


def resolve(name: str) -> str:
    """A parameter's config key from a paper name (``k6``) or a config key; ``ConfigError`` if unknown."""
    if name in PAPER_NAMES:
        return PAPER_NAMES[name]
    if name in PARAMETER_PATHS:
        return name
    close = difflib.get_close_matches(name, [*PAPER_NAMES, *PARAMETER_PATHS], n=1)
    hint = f" (did you mean '{close[0]}'?)" if close else ""
    raise ConfigError(f"unknown parameter '{name}'{hint}; use a paper name (k1..k8, kc1..kc8, k_sigma, ...) "
                      "or a scalar config key")


def check_available(keys: Sequence[str], configs: Sequence[dict]) -> None:
    """``ConfigError`` before anything is built when a key's leaf is absent from a config's model: the
    spectral sea's scale under Table 2's sea (baseline gains are checked when their leaf is read)."""
    if "vessel.sea_scale" in keys and any(c["vessel"]["sea_model"] != "spectrum" for c in configs):
        raise ConfigError('parameter \'vessel.sea_scale\' needs vessel.sea_model = "spectrum"')


def short_name(key: str) -> str:
    """The paper name of a controller key, else the key itself."""
    leaf = key.rsplit(".", 1)[1]
    return leaf if PAPER_NAMES.get(leaf) == key else key


def _child(node: Any, part: str, key: str) -> Any:
    """``node.part`` (``node[part]`` in ``Params.controllers``); a controller that is not selected has none."""
    if node is None:  # Params.sea is None under Table 2's sea
        raise ConfigError(f"parameter '{key}' needs vessel.sea_model = \"spectrum\"")
    if isinstance(node, dict):
        if part not in node:
            raise ConfigError(f"parameter '{key}' is a gain of controller '{part}', which is not selected "
                              "(controller.approach / controller.descent)")
        return node[part]
    return getattr(node, part)


def _with_child(node: Any, part: str, value: Any) -> Any:
    return {**node, part: value} if isinstance(node, dict) else node._replace(**{part: value})


def get_values(params: Params, keys: Sequence[str]) -> jnp.ndarray:
    """Current values of ``keys`` as a (P,) array (channel 0 for ``wind.sigma``; 1.0 for a scale)."""
    vals = []
    for key in keys:
        if key in SCALE_PATHS:
            leaf = params
            for part in PARAMETER_PATHS[key]:  # the leaf must exist (sea_scale: a spectral sea)
                leaf = _child(leaf, part, key)
            vals.append(jnp.ones((), params.quad.mass.dtype))
            continue
        leaf: Any = params
        for part in PARAMETER_PATHS[key]:
            leaf = _child(leaf, part, key)
        vals.append(jnp.reshape(leaf, (-1,))[0])
    return jnp.stack(vals)


def with_values(params: Params, keys: Sequence[str], values: jnp.ndarray) -> Params:
    """``params`` with each key's leaf replaced by ``values[i]`` (broadcast to the leaf's shape), or, for a
    scale key (``SCALE_PATHS``), multiplied by it."""
    for i, key in enumerate(keys):
        path = PARAMETER_PATHS[key]
        scale = key in SCALE_PATHS

        def replace(node, parts, value, key=key, scale=scale):
            old = _child(node, parts[0], key)
            if len(parts) == 1:
                new = old * value.astype(old.dtype) if scale else jnp.broadcast_to(value, old.shape).astype(old.dtype)
                return _with_child(node, parts[0], new)
            return _with_child(node, parts[0], replace(old, parts[1:], value))

        params = replace(params, path, values[i])
    return params


@dataclasses.dataclass(frozen=True)
class MetricSpec:
    """A landing metric; ``radius`` (m) and ``width`` (m) shape ``fraction_within``'s sigmoid;
    ``speed_ref`` (m/s) and ``speed_weight`` weigh the touchdown speed in ``landing_cost``, and
    ``attitude_ref`` (rad) and ``attitude_weight`` the relative attitude at touchdown (off by default:
    weight 0 leaves ``landing_cost`` exactly as without the term)."""

    name: str = "mean_sq_radius"
    radius: float = 0.2
    width: float = 0.02
    speed_ref: float = 0.5
    speed_weight: float = 1.0
    attitude_ref: float = float(np.radians(10.0))
    attitude_weight: float = 0.0

    def __post_init__(self):
        if self.name not in METRICS:
            raise ConfigError(f"unknown metric '{self.name}'; known: {', '.join(METRICS)}")


def metric_value(outcome: Outcome, spec: MetricSpec) -> jnp.ndarray:
    """The metric of a batched ``Outcome`` (leading sample axis); NaN if any sample did not land.

    ``mean_sq_radius`` = mean(x^2 + y^2) (m^2); ``mean_radius`` (m); ``mean_touchdown_speed`` (m/s,
    vertical, relative to the deck); ``fraction_within`` = mean(sigmoid((R - r) / width)), a smooth
    surrogate of the share landing inside R; ``landing_cost`` = mean(r^2) / R^2 + w mean(v^2) / v_ref^2
    (+ w_a mean(phi^2 + theta^2 + psi^2) / a_ref^2 when ``attitude_weight`` w_a > 0: the roll, pitch and
    yaw of the quadrotor relative to the deck at touchdown, rad, yaw wrapped to (-pi, pi]).
    """
    td = outcome.touchdown
    landed = outcome.status == LANDED
    nan = jnp.asarray(jnp.nan, td.rel_position.dtype)
    x = jnp.where(landed, td.rel_position[:, 0], nan)
    y = jnp.where(landed, td.rel_position[:, 1], nan)
    r2 = x * x + y * y
    speed = -td.rel_velocity[:, 2]
    if spec.name == "mean_sq_radius":
        return jnp.mean(r2)
    if spec.name == "mean_radius":
        return jnp.mean(jnp.sqrt(r2))
    if spec.name == "mean_touchdown_speed":
        return jnp.mean(jnp.where(landed, speed, nan))
    if spec.name == "fraction_within":
        return jnp.mean(jax.nn.sigmoid((spec.radius - jnp.sqrt(r2)) / spec.width))
    cost = jnp.mean(r2) / spec.radius**2 + spec.speed_weight * jnp.mean(
        jnp.where(landed, speed, nan) ** 2) / spec.speed_ref**2
    if spec.attitude_weight > 0:  # static: the default cost's program is unchanged
        eul = td.rel_euler
        yaw = jnp.arctan2(jnp.sin(eul[:, 2]), jnp.cos(eul[:, 2]))
        att2 = jnp.where(landed, eul[:, 0] ** 2 + eul[:, 1] ** 2 + yaw**2, nan)
        cost = cost + spec.attitude_weight * jnp.mean(att2) / spec.attitude_ref**2
    return cost


def _sample_rollout(settings: Settings, seed: int, checkpointed: bool, block: int) -> Callable:
    """``run(params, index) -> Outcome`` of one sample: block-checkpointed for reverse mode, or plain."""
    seed_arr = jnp.asarray(seed, jnp.uint32)

    def run(p, i):
        if checkpointed:
            return rollout_checkpointed(p, settings, seed_arr, i, block)
        return rollout(p, settings, seed_arr, i)[0]

    return run


def objective(params: Params, settings: Settings, keys: Sequence[str], spec: MetricSpec, seed: int,
              indices: np.ndarray, checkpointed: bool = True, block: int = 50) -> Callable:
    """``J(values (P,)) -> ()``: the metric over the batch ``indices`` with the keys set to ``values``."""
    idx = jnp.asarray(indices, jnp.int32)
    run = _sample_rollout(settings, seed, checkpointed, block)

    def J(values):
        p = with_values(params, keys, values)
        return metric_value(jax.vmap(lambda i: run(p, i))(idx), spec)

    return J


def batch_metrics(settings: Settings, keys: Sequence[str], specs: Sequence[MetricSpec], seed: int,
                  indices: np.ndarray, checkpointed: bool = True, block: int = 50) -> Callable:
    """``f(params, values (P,)) -> (M,)``: the metrics ``specs`` over the batch ``indices``.

    Unlike ``objective`` the parameters are an argument, so one compiled function serves every scenario
    whose ``settings`` agree (the studies); the same rollouts and ``metric_value`` as ``objective``.
    """
    idx = jnp.asarray(indices, jnp.int32)
    run = _sample_rollout(settings, seed, checkpointed, block)

    def f(params, values):
        p = with_values(params, keys, values)
        out = jax.vmap(lambda i: run(p, i))(idx)
        return jnp.stack([metric_value(out, spec) for spec in specs])

    return f


def jacobian_fn(settings: Settings, keys: Sequence[str], specs: Sequence[MetricSpec], seed: int,
                indices: np.ndarray, block: int = 50) -> Callable:
    """A jitted ``(params, values (P,)) -> (metrics (M,), jacobian (M, P))`` in reverse mode.

    One checkpointed forward pass and M backward passes (``jax.vjp`` with the M unit cotangents).
    """
    return _programs("reverse", settings, tuple(keys), tuple(specs), int(seed), _index_key(indices), block)


def forward_jacobian_fn(settings: Settings, keys: Sequence[str], specs: Sequence[MetricSpec], seed: int,
                        indices: np.ndarray) -> Callable:
    """A jitted ``(params, values (P,)) -> (metrics (M,), jacobian (M, P))`` in forward mode (``jax.jacfwd``
    of the plain rollout: cheaper than ``jacobian_fn`` for a few parameters)."""
    return _programs("forward", settings, tuple(keys), tuple(specs), int(seed), _index_key(indices), 50)


def metrics_fn(settings: Settings, keys: Sequence[str], specs: Sequence[MetricSpec], seed: int,
               indices: np.ndarray) -> Callable:
    """The jitted ``batch_metrics`` of the plain rollout, ``(params, values (P,)) -> (M,)`` (the forward pass
    of the finite-difference checks)."""
    return _programs("metrics", settings, tuple(keys), tuple(specs), int(seed), _index_key(indices), 50)


def _index_key(indices: np.ndarray) -> tuple[int, ...]:
    return tuple(int(i) for i in np.asarray(indices).ravel())


@functools.lru_cache(maxsize=16)
def _programs(kind: str, settings: Settings, keys: tuple[str, ...], specs: tuple[MetricSpec, ...], seed: int,
              indices: tuple[int, ...], block: int) -> Callable:
    """One jitted function per (kind, settings, keys, metrics, seed, samples, block), kept for the process: a
    study's scenarios, a ``sensitivity`` run and a study in the same process share the traced and compiled
    programs (the parameters are an argument)."""
    idx = np.asarray(indices, dtype=np.int64)
    if kind == "metrics":
        return jax.jit(batch_metrics(settings, keys, specs, seed, idx, checkpointed=False),
                       compiler_options=compiler_options())
    f = batch_metrics(settings, keys, specs, seed, idx, checkpointed=kind == "reverse", block=block)
    if kind == "forward":

        def value_and_jacobian(params, values):
            return f(params, values), jax.jacfwd(lambda v: f(params, v))(values)

    else:

        def value_and_jacobian(params, values):
            value, pullback = jax.vjp(lambda v: f(params, v), values)
            (jac,) = jax.vmap(pullback)(jnp.eye(len(specs), dtype=value.dtype))
            return value, jac

    return jax.jit(value_and_jacobian, compiler_options=compiler_options())


def gradient_fn(J_reverse: Callable, J_forward: Callable, n_params: int, mode: str = "auto"):
    """A jitted ``values -> (J, dJ/dvalues)``: reverse mode, or ``jacfwd`` for few parameters."""
    if mode == "auto":
        mode = "forward" if n_params <= 2 else "reverse"
    if mode == "reverse":
        return jax.jit(jax.value_and_grad(J_reverse), compiler_options=compiler_options()), mode
    if mode == "forward":
        return jax.jit(lambda v: (J_forward(v), jax.jacfwd(J_forward)(v)), compiler_options=compiler_options()), mode
    raise ConfigError(f"unknown gradient mode '{mode}' (auto, forward, reverse)")


def finite_differences(J: Callable, values: np.ndarray, rel_step: float) -> np.ndarray:
    """Central differences ``(J(p + h e_i) - J(p - h e_i)) / 2h``, ``h = rel_step max(|p_i|, 1e-3)``."""
    values = np.asarray(values)
    grads = np.zeros_like(values, dtype=float)
    for i in range(len(values)):
        h = rel_step * max(abs(float(values[i])), 1e-3)
        up, down = values.copy(), values.copy()
        up[i] += h
        down[i] -= h
        grads[i] = (float(J(jnp.asarray(up))) - float(J(jnp.asarray(down)))) / (2 * h)
    return grads


@dataclasses.dataclass(frozen=True)
class RiddersSpec:
    """Ridders' extrapolation of central differences (Press et al., Numerical Recipes 3rd ed., section 5.7,
    ``dfridr``): ``rows`` central differences at the steps ``h_i = initial_rel_step max(|p|, 1e-3) / shrink^i``.

    Fixed before any result was seen, for a piecewise-smooth Monte-Carlo metric: its kinks (saturation,
    boundary layers, touchdown) lie at unknown, sample-dependent distances from the nominal point, and
    only steps below the nearest kink see the local branch whose derivative the gradient is. So the
    tableau starts at a small step (1e-4 relative in float64, where a smooth metric's truncation error is
    already small), halves it 11 times down to 4.9e-8 (float64 round-off of the metric, ~1e-14 J / h,
    still ~1e-6 of it), and keeps the whole tableau (no early exit: on such a metric the entries first
    cross kinks and only then converge), returning the entry with the smallest error estimate.
    """

    initial_rel_step: float
    shrink: float = 2.0
    rows: int = 12


RIDDERS = {"float64": RiddersSpec(1e-4, 2.0, 12), "float32": RiddersSpec(1e-1, 2.0, 6)}


def ridders(f: Callable[[float], Any], x: float, h: float, shrink: float = 2.0, rows: int = 12
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Derivative of ``f`` at ``x`` by Ridders' extrapolation of central differences (Numerical Recipes
    3rd ed., section 5.7, ``dfridr``).

    Row ``i`` of the tableau is the central difference ``(f(x + h_i) - f(x - h_i)) / 2 h_i`` at
    ``h_i = h / shrink^i``; column ``j`` is its ``j``-th Richardson extrapolation (the error of a central
    difference is a series in ``h^2``, so ``A[j, i] = (c^2j A[j-1, i] - A[j-1, i-1]) / (c^2j - 1)``, ``c =
    shrink``). The error estimate of an entry is the larger of its distances to the two lower-order entries
    it came from; the result is the entry with the smallest estimate over the whole tableau.

    Args:
        f: ``x -> value``, a scalar or an (M,) array (the M metrics of one evaluation: each gets its own
            tableau entry).
        x: the point; ``h``: the first (largest) step; ``rows``: the number of steps (2 ``rows``
            evaluations of ``f``).

    Returns:
        ``(derivative, error, step, order)``, each of ``f``'s shape: the chosen entry, its error estimate,
        the smallest step ``h_i`` it used and its extrapolation order ``j``.
    """
    if rows < 2 or shrink <= 1.0 or not h > 0:
        raise ValueError("ridders needs rows >= 2, shrink > 1 and h > 0")
    table: list[list[np.ndarray]] = []  # table[i][j] = A[j, i]
    best = err = step = order = None
    for i in range(rows):
        hi = h / shrink**i
        up, down = x + hi, x - hi
        row = [(np.asarray(f(up), float) - np.asarray(f(down), float)) / (up - down)]
        fac = shrink**2
        for j in range(1, i + 1):
            row.append((row[j - 1] * fac - table[i - 1][j - 1]) / (fac - 1.0))
            fac *= shrink**2
            errt = np.maximum(np.abs(row[j] - row[j - 1]), np.abs(row[j] - table[i - 1][j - 1]))
            if best is None:
                best, err = row[j].copy(), errt
                step, order = np.full(errt.shape, hi), np.full(errt.shape, j)
            else:
                better = errt < err  # a NaN estimate never wins
                best, err = np.where(better, row[j], best), np.where(better, errt, err)
                step, order = np.where(better, hi, step), np.where(better, j, order)
        table.append(row)
    return best, err, step, order


def ridders_differences(J: Callable, values: np.ndarray, spec: RiddersSpec
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Ridders' derivative of the scalar ``J(values (P,))`` in each parameter: (P,) derivatives, error
    estimates, steps and orders (``ridders``; first step ``spec.initial_rel_step max(|p_i|, 1e-3)``)."""
    values = np.asarray(values, float)
    out = []
    for i in range(len(values)):

        def along(v, i=i):
            point = values.copy()
            point[i] = v
            return float(J(point))

        h = spec.initial_rel_step * max(abs(float(values[i])), 1e-3)
        out.append(ridders(along, float(values[i]), h, spec.shrink, spec.rows))
    return tuple(np.asarray([o[k] for o in out], float) for k in range(4))


SIGNIFICANCE_FLOOR = 1e-4


def relative_errors(grad: np.ndarray, fd: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Per-parameter disagreement of gradient and finite difference, on the normalised scale.

    ``|p (g - fd)| / max(|p fd|, 1e-4 max_k |p_k fd_k|)``: relative to the parameter's own sensitivity,
    or to 1e-4 of the largest one for parameters that hardly matter (there the finite difference is
    mostly round-off, ``eps J / h``, and a relative error would measure only that).
    """
    grad, fd, p = (np.asarray(a, float) for a in (grad, fd, values))
    scaled_fd = np.abs(p * fd)
    floor = max(SIGNIFICANCE_FLOOR * float(np.max(scaled_fd)), 1e-300)
    return np.abs(p * (grad - fd)) / np.maximum(scaled_fd, floor)


CHECK_TOLERANCE = {"float64": 1e-4, "float32": 5e-2}


def run_sensitivity(scenario, names: Sequence[str], spec: MetricSpec, samples: int, check: bool = False,
                    mode: str = "auto", block: int = 50) -> dict[str, Any]:
    """Derivatives of ``spec`` over ``samples`` samples of ``scenario`` with respect to ``names``.

    Returns the ``sensitivity.json`` content: metric, value, gradient, normalised sensitivities
    ``(p / J) dJ/dp``, timings (compile and run of the forward pass and of the gradient apart) and,
    with ``check``, Ridders' finite differences (``ridders_differences``: value, error estimate, step and
    order per parameter) and ``max_relative_error``.
    """
    import time

    from landing_jax.montecarlo.engine import scenario_model
    from landing_jax.provenance import run_metadata

    keys = [resolve(n) for n in names]
    if len(set(keys)) != len(keys):
        raise ConfigError("a parameter is listed twice in --params")
    config = scenario.config
    check_available(keys, [config])
    params, settings = scenario_model(scenario, mode=config["simulation"]["mode"])
    seed = config["simulation"]["seed"]
    indices = np.arange(samples)
    values = get_values(params, keys)
    timing: dict[str, float] = {}

    # The parameters are an argument of the programs, as in the studies (``studies.run_sensitivity_study``):
    # the same compiled forward pass and jacobian serve every scenario whose settings agree.
    t0 = time.perf_counter()
    forward_exec = metrics_fn(settings, keys, [spec], seed, indices).lower(params, values).compile()
    timing["forward_compile_s"] = time.perf_counter() - t0

    def forward(v):
        return forward_exec(params, jnp.asarray(v, values.dtype))[0]

    t0 = time.perf_counter()
    value = float(forward(values))
    timing["forward_run_s"] = time.perf_counter() - t0

    used_mode = ("forward" if len(keys) <= 2 else "reverse") if mode == "auto" else mode
    if used_mode == "reverse":
        grad_fn = jacobian_fn(settings, keys, [spec], seed, indices, block=block)
    elif used_mode == "forward":
        grad_fn = forward_jacobian_fn(settings, keys, [spec], seed, indices)
    else:
        raise ConfigError(f"unknown gradient mode '{mode}' (auto, forward, reverse)")
    t0 = time.perf_counter()
    grad_exec = grad_fn.lower(params, values).compile()
    timing["gradient_compile_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    _, jac = grad_exec(params, values)
    grad = np.asarray(jax.block_until_ready(jac), float)[0]
    timing["gradient_run_s"] = time.perf_counter() - t0
    timing["gradient_over_forward"] = timing["gradient_run_s"] / max(timing["forward_run_s"], 1e-12)

    labels = [short_name(k) for k in keys]
    vals = np.asarray(values, float)
    result: dict[str, Any] = {
        "scenario": scenario.name, "metric": spec.name, "value": value, "samples": samples, "mode": used_mode,
        "parameters": dict(zip(labels, keys)),
        "parameter_values": dict(zip(labels, vals.tolist())),
        "gradient": dict(zip(labels, grad.tolist())),
        "normalised": dict(zip(labels, (vals * grad / value).tolist() if value else [None] * len(keys))),
        "non_finite": [lab for lab, g in zip(labels, grad) if not np.isfinite(g)],
        "timing": timing,
    }
    if not np.isfinite(value):
        result["non_finite"] = labels
    if check:
        dtype = config["simulation"]["dtype"]
        ridders_spec = RIDDERS[dtype]
        t0 = time.perf_counter()
        fd, fd_err, fd_step, fd_order = ridders_differences(forward, vals, ridders_spec)
        timing["check_run_s"] = time.perf_counter() - t0
        errors = relative_errors(grad, fd, vals)
        result["finite_difference"] = dict(zip(labels, fd.tolist()))
        result["fd_error_estimate"] = dict(zip(labels, fd_err.tolist()))
        result["fd_step"] = dict(zip(labels, fd_step.tolist()))
        result["fd_order"] = dict(zip(labels, fd_order.astype(int).tolist()))
        result["relative_error"] = dict(zip(labels, errors.tolist()))
        result["max_relative_error"] = float(np.max(errors))
        result["check_tolerance"] = CHECK_TOLERANCE[dtype]
        result["fd_method"] = {"method": "ridders", **dataclasses.asdict(ridders_spec)}
    result.update(run_metadata(config))
    return result


def scenario_groups(scenarios) -> dict[Any, list[tuple[Any, Any]]]:
    """Scenarios grouped by their static ``Settings`` (own mode and horizon): ``settings -> [(scenario, params)]``."""
    from landing_jax.montecarlo.engine import scenario_model

    groups: dict[Any, list] = {}
    for scenario in scenarios:
        params, settings = scenario_model(scenario, mode=scenario.config["simulation"]["mode"])
        groups.setdefault(settings, []).append((scenario, params))
    return groups
