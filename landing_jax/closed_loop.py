"""The closed loop: plant, vessel, wind filters and controllers as one augmented state.

``vector_field(settings)`` returns ``f(t, y, args) -> (dy, diagnostics)`` (diffrax's signature plus
an auxiliary output). ``rollout`` advances one sample with fixed-step RK4 under ``lax.scan``,
switches from RPC to RAC in mission mode, detects touchdown by the interpolated crossing of
``z_touchdown`` (MODEL_NOTES 23) and freezes a sample once it has landed or diverged. Everything here
acts on ONE sample (batching by the caller with ``jax.vmap``) except ``rollout_batch``, the engine's
loop, which vmaps the per-sample step itself so that it can pick the controllers for the whole batch.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from landing_jax import config as cfg
from landing_jax import rng, validity
from landing_jax.control import registry
from landing_jax.control.common import SaturationBounds, safe_norm
from landing_jax.control.rac import RACGains
from landing_jax.control.rpc import RPCGains
from landing_jax.integrate import rk4_step
from landing_jax.physics import seas, wind
from landing_jax.physics.quadrotor import QuadParams, QuadState, quad_derivative
from landing_jax.physics.rao import default_rao, load_rao
from landing_jax.physics.relative import deck_point, relative_motion
from landing_jax.physics.rotations import (
    Vec3,
    as_arrays,
    cross3,
    euler_trig,
    matvec,
    rmatvec,
    rotation,
    vec3,
    vectors,
    where3,
)
from landing_jax.physics.vessel import (
    VesselParams,
    VesselState,
    nominal_acceleration,
    sea_state_motion,
    vessel_derivative,
    wave_acceleration_amplitude,
    zero_mean_offsets,
)
from landing_jax.quiescence import deck_energy_index

RUNNING, LANDED, DIVERGED = 0, 1, 2
STATUS_NAMES = {RUNNING: "no_touchdown", LANDED: "landed", DIVERGED: "diverged"}
DIVERGENCE_TILT_RAD = 1.5  # |roll| or |pitch| beyond this (near the R_r singularity at pi/2) is divergence
DIVERGENCE_DEPTH_M = 5.0  # relative altitude below -this is divergence
RANDOM_DTYPE = jnp.float32  # random numbers are drawn in this dtype whatever the run's dtype


@dataclasses.dataclass(frozen=True)
class Settings:
    """Static settings: they change shapes or code paths, so they are compile-time constants."""

    mode: str  # "rpc", "rac" or "mission"
    dt: float  # s
    n_steps: int
    turbulence_coupling: str
    zero_mean_rates: bool
    centre_wave_displacement: bool
    record_every: int
    dtype: str
    # White noise of step i is the mean of this many draws on a grid dt / noise_substeps (the same
    # Brownian path at every step that divides it): 1 in production, > 1 for step-size studies.
    noise_substeps: int = 1
    # The registered controllers of the two phases (``controller.approach``, ``controller.descent``).
    approach: str = "rpc"
    descent: str = "rac"
    # "table2" (eq. (5), Table 2) or "spectrum" (physics/seas.py); components K of the spectral sea.
    sea_model: str = "table2"
    wave_components: int = 0
    # Helideck position r_d in the vessel body frame, m (docs/model/deck.md); (0, 0, 0) keeps the reference point's
    # code path exactly (bit for bit).
    deck_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def deck(self) -> tuple[float, float, float] | None:
        """The deck offset, or None at the reference point."""
        return None if all(c == 0.0 for c in self.deck_offset) else tuple(float(c) for c in self.deck_offset)
    # mission.descent_trigger = "quiescence" in mode "mission": the deck energy index is computed each step
    # (a static flag, so the time and dwell triggers' programs are those without it, bit for bit).
    quiescence: bool = False


class InitialConditions(NamedTuple):
    """Initial conditions (Section 5.1 for "explicit"); (3,) vectors and () flags/heights.

    hover: () 1.0 starts in a level hover ``hover_height`` above the deck (MODEL_NOTES 21), 0.0 uses
    the explicit quadrotor state. vessel_steady_speed: () 1.0 starts a hover start's vessel at its
    steady surge and sway ``T_x/d_11``, ``T_y/d_22``.
    """

    quad_position: Array
    quad_velocity: Array
    quad_euler: Array
    quad_omega: Array
    vessel_position: Array
    vessel_euler: Array
    vessel_velocity: Array
    vessel_omega: Array
    hover_height: Array
    hover: Array
    vessel_steady_speed: Array


class MissionParams(NamedTuple):
    """Phase logic and time limit (all () arrays, s or m).

    start_descent: 1.0 starts in the descent phase (RAC from t = 0).
    use_dwell: 0.0 descends at ``trigger_time``; 1.0 when ``|xi - xi_d| < dwell_tolerance`` has held for
    ``dwell_time``, or at ``trigger_timeout`` anyway.
    time_limit: the sample stops (``no_touchdown``) at this time.
    """

    start_descent: Array
    trigger_time: Array
    use_dwell: Array
    dwell_tolerance: Array
    dwell_time: Array
    trigger_timeout: Array
    time_limit: Array
    quiescence_threshold: Array  # () dimensionless: the deck energy index must stay below this ...
    quiescence_time: Array  # () s ... for this long ("quiescence" trigger, ``quiescence.deck_energy_index``)
    heave_rate_scale: Array  # () m/s: scales of the index's heave-velocity,
    angle_scale: Array  # () rad: roll/pitch angle
    rate_scale: Array  # () rad/s: and roll/pitch body-rate terms


class Dispersion(NamedTuple):
    """Half-widths of the uniform dispersion of the true plant around its nominal values, () each."""

    mass: Array
    inertia: Array
    drag: Array
    rot_drag: Array


class InitialEstimates(NamedTuple):
    """Controllers' initial estimates (Section 5.1)."""

    drag: Array  # (3,) N s/m
    mass: Array  # () kg
    rot_drag: Array  # (3,) N m s/rad
    inertia: Array  # (3,) kg m^2
    force_bound: Array  # () N
    torque_bound: Array  # () N m


class Params(NamedTuple):
    """Every numeric parameter of a run as array leaves (gradients flow through all of them)."""

    quad: QuadParams
    vessel: VesselParams
    wind: wind.WindParams
    rpc: RPCGains
    rac: RACGains
    bounds: SaturationBounds
    estimates: InitialEstimates
    initial: InitialConditions
    adapt_disturbance: Array  # () 1.0 full method, 0.0 WDAE
    z_touchdown: Array  # () m
    mission: MissionParams
    dispersion: Dispersion
    # Gains of the selected controllers other than the paper's (whose gains are ``rpc`` and ``rac``):
    # ``{name: gains NamedTuple}``; empty for the paper's method. See ``controller_gains``.
    controllers: dict
    sea: seas.SeaParams | None = None  # the spectral sea (``Settings.sea_model = "spectrum"``), else None
    lines: seas.Lines | None = None  # its spectral lines, drawn from the master seed (``with_lines``)


class LoopState(NamedTuple):
    """The augmented closed-loop state integrated by RK4.

    Inside the loop every vector is a ``Vec3`` of () scalars and the wind filters are tuples (see
    ``physics/vec3.py``: one contiguous array per component under ``vmap``); results (``Outcome.final``,
    recorded histories) hold (3,) arrays (``loop_arrays``).
    """

    quad: QuadState
    vessel: VesselState
    wind: wind.WindState
    approach: Any  # the approach controller's state (``RPCState`` for the paper's method)
    descent: Any  # the descent controller's state (``RACState`` for the paper's method)


class Diagnostics(NamedTuple):
    """Quantities reported at each step (inertial frame unless stated; SI units; (3,) arrays in results)."""

    rel_position: Array  # (3,) m
    rel_velocity: Array  # (3,) m/s
    rel_euler: Array  # (3,) rad
    desired_euler: Array  # (3,) rad
    thrust_cmd: Array  # () N
    thrust: Array  # () N
    torque_cmd: Array  # (3,) N m
    torque: Array  # (3,) N m
    wind_force: Array  # (3,) N, body frame
    wind_torque: Array  # (3,) N m, body frame
    mass_est: Array  # () kg
    drag_est: Array  # (3,) N s/m (RAC estimates only its z entry; x, y are NaN then; NaN: no estimates)
    rot_drag_est: Array  # (3,) N m s/rad
    inertia_est: Array  # (3,) kg m^2
    force_bound: Array  # () N
    torque_bound: Array  # () N m


class Touchdown(NamedTuple):
    """State at the interpolated touchdown instant (NaN until touchdown)."""

    time: Array  # () s
    rel_position: Array  # (3,) m
    rel_velocity: Array  # (3,) m/s
    rel_euler: Array  # (3,) rad
    vessel_euler: Array  # (3,) rad


class Outcome(NamedTuple):
    """Result of one rollout."""

    final: LoopState
    status: Array  # () int32: RUNNING (no touchdown by the time limit), LANDED or DIVERGED
    phase: Array  # () int32: 0 approach, 1 descent
    touchdown: Touchdown
    descent_time: Array  # () s, when the descent began
    descent_rel_position: Array  # (3,) m, relative position when the descent began (hover error)
    descent_by_timeout: Array  # () bool, the dwell trigger timed out
    wave_phase: Array  # (3,) rad
    end_time: Array  # () s, time of the last step taken (touchdown, divergence or time limit)


def _arr(x: Any, dtype) -> Array:
    return jnp.asarray(np.asarray(x, dtype=np.float64), dtype=dtype)


def build(config: cfg.Config) -> tuple[Params, Settings]:
    """Turn a validated configuration into array parameters and static settings."""
    dtype_name = config["simulation"]["dtype"]
    if dtype_name == "float64" and not jax.config.jax_enable_x64:
        jax.config.update("jax_enable_x64", True)
    dtype = jnp.dtype(dtype_name)
    a = lambda x: _arr(x, dtype)  # noqa: E731
    sim, opt, quad, ves, wnd = (config[k] for k in ("simulation", "options", "quadrotor", "vessel", "wind"))
    # Table 2's sinusoids (under "spectrum" they are unused: the components replace them)
    amplitude, frequency, _ = sea_state_motion(ves["sea_state"] if ves["sea_state"] >= 1 else 1)
    zeta = wave_acceleration_amplitude(amplitude, frequency, opt["wave_amplitude"])
    ini, est = config["initial"], config["controller"]["estimates"]
    mis, dis = config["mission"], config["dispersion"]
    rpc_cfg, rac_cfg = config["controller"]["rpc"], config["controller"]["rac"]
    params = Params(
        quad=QuadParams(a(quad["mass_kg"]), a(quad["inertia_kg_m2"]), a(quad["drag_N_s_per_m"]),
                        a(quad["rot_drag_N_m_s_per_rad"]), a(quad["gravity_m_per_s2"])),
        vessel=VesselParams(a(ves["inertia"]), a(ves["damping"]), a(ves["thrust"]), a(zeta), a(frequency),
                            a(ves["disturbance_amplitude"]), a(ves["disturbance_frequency_radps"]),
                            a(ves["rotational_disturbance"])),
        wind=wind.WindParams(a([wnd["sigma"]] * 6), a(wnd["length_scale_m"]), a(wnd["airspeed_mps"]),
                             a(wnd["noise_intensity"]), a(wnd["steady"]), a(wnd["gust_amplitude"]),
                             a(wnd["gust_frequency_radps"])),
        rpc=RPCGains(**{f: a(rpc_cfg[k]) for f, k in zip(RPCGains._fields, _rpc_keys())}),
        rac=RACGains(**{f: a(rac_cfg[f]) for f in RACGains._fields}),
        bounds=SaturationBounds(a(config["saturation"]["thrust_min_N"]), a(config["saturation"]["thrust_max_N"]),
                                a(config["saturation"]["torque_max_N_m"])),
        estimates=InitialEstimates(a(est["drag_N_s_per_m"]), a(est["mass_kg"]), a(est["rot_drag_N_m_s_per_rad"]),
                                   a(est["inertia_kg_m2"]), a(est["force_bound"]), a(est["torque_bound"])),
        initial=InitialConditions(
            a(ini["quad_position_m"]), a(ini["quad_velocity_body_mps"]), a(ini["quad_euler_rad"]),
            a(ini["quad_omega_body_radps"]), a(ini["vessel_position_m"]), a(ini["vessel_euler_rad"]),
            a(ini["vessel_velocity_body_mps"]), a(ini["vessel_omega_body_radps"]), a(ini["hover_height_m"]),
            a(1.0 if ini["start"] == "hover" else 0.0), a(1.0 if ini["vessel_steady_speed"] else 0.0)),
        adapt_disturbance=a(1.0 if opt["disturbance_adaptation"] else 0.0),
        z_touchdown=a(config["touchdown"]["z_touchdown_m"]),
        mission=MissionParams(
            start_descent=a(1.0 if sim["mode"] == "rac" else 0.0),
            trigger_time=a(np.inf if sim["mode"] == "rpc" else mis["descent_trigger_time_s"]),
            use_dwell=a(1.0 if mis["descent_trigger"] == "dwell" and sim["mode"] == "mission" else 0.0),
            dwell_tolerance=a(mis["dwell_tolerance_m"]), dwell_time=a(mis["dwell_time_s"]),
            trigger_timeout=a(np.inf if sim["mode"] == "rpc" else mis["dwell_timeout_s"]),
            time_limit=a(sim["duration_s"]),
            quiescence_threshold=a(mis["quiescence_threshold"]), quiescence_time=a(mis["quiescence_time_s"]),
            heave_rate_scale=a(mis["quiescence_heave_rate_mps"]), angle_scale=a(mis["quiescence_angle_rad"]),
            rate_scale=a(mis["quiescence_rate_radps"]),
        ),
        dispersion=Dispersion(a(dis["mass_fraction"]), a(dis["inertia_fraction"]), a(dis["drag_fraction"]),
                              a(dis["rot_drag_fraction"])),
        controllers=_controller_gains_of(config, a),
        sea=sea_parameters(config, dtype) if ves["sea_model"] == "spectrum" else None,
    )
    n_steps = validity.n_steps(config)
    settings = Settings(
        mode=sim["mode"], dt=float(sim["dt_s"]), n_steps=n_steps, turbulence_coupling=opt["turbulence_coupling"],
        zero_mean_rates=bool(opt["zero_mean_rates"]), centre_wave_displacement=bool(opt["centre_wave_displacement"]),
        record_every=int(sim["record_every"]), dtype=dtype_name,
        approach=config["controller"]["approach"], descent=config["controller"]["descent"],
        sea_model=ves["sea_model"],
        wave_components=int(ves["wave_components"]) if ves["sea_model"] == "spectrum" else 0,
        deck_offset=tuple(float(c) for c in ves["deck_offset_m"]),
        quiescence=sim["mode"] == "mission" and mis["descent_trigger"] == "quiescence",
    )
    return params, settings


PAPER_CONTROLLERS = ("rpc", "rac")  # their gains are ``Params.rpc`` and ``Params.rac``


def _controller_gains_of(config: cfg.Config, a) -> dict:
    """``Params.controllers``: the gains of the selected non-paper controllers from their tables."""
    out = {}
    for name in (config["controller"]["approach"], config["controller"]["descent"]):
        if name not in PAPER_CONTROLLERS and name not in out:
            table = config["controller"].get(name)
            if not isinstance(table, dict):
                raise cfg.ConfigError(f"controller '{name}' has no gain table [controller.{name}]")
            out[name] = registry.gains_from_table(registry.get(name), table, a)
    return out


def controller_gains(params: Params, name: str) -> Any:
    """The gains of controller ``name`` in ``params`` (``params.rpc``/``params.rac`` for the paper's)."""
    if name == "rpc":
        return params.rpc
    if name == "rac":
        return params.rac
    return params.controllers[name]


def rao_table(config: cfg.Config):
    """The RAO table of a config: ``vessel.rao_file`` or the default vessel's."""
    path = config["vessel"]["rao_file"]
    return load_rao(path) if path else default_rao()


def sea_description(config: cfg.Config) -> dict[str, Any]:
    """The sea model actually used (``summary.json``): model, sea state, Hs, Tp, gamma, heading, ..."""
    ves = config["vessel"]
    out: dict[str, Any] = {"sea_model": ves["sea_model"], "sea_state": ves["sea_state"],
                           "deck_offset_m": list(ves["deck_offset_m"])}
    if ves["sea_model"] == "spectrum":
        hs, tp = seas.sea_state_parameters(ves["sea_state"], ves["significant_wave_height_m"], ves["peak_period_s"])
        out.update(significant_wave_height_m=hs, peak_period_s=tp, jonswap_gamma=ves["jonswap_gamma"],
                   wave_heading_deg=ves["wave_heading_deg"], spreading_s=ves["spreading_s"],
                   wave_components=ves["wave_components"], forward_speed_mps=ves["forward_speed_mps"],
                   rao=rao_table(config).name, rao_file=ves["rao_file"],
                   table_source="Lee, Bales & Voelker (1981), DTNSRDC/SPD-0919-01 (STANAG 4194), "
                                "open-ocean North Atlantic" if ves["significant_wave_height_m"] <= 0
                   or ves["peak_period_s"] <= 0 else "explicit")
    return out


def sea_parameters(config: cfg.Config, dtype) -> seas.SeaParams:
    """``SeaParams`` of a config's spectral sea (sea-state table unless Hs / Tp are given)."""
    ves = config["vessel"]
    hs, tp = seas.sea_state_parameters(ves["sea_state"], ves["significant_wave_height_m"], ves["peak_period_s"])
    return seas.sea_params(hs, tp, ves["jonswap_gamma"], ves["wave_heading_deg"], ves["spreading_s"],
                           int(ves["wave_components"]), ves["forward_speed_mps"], rao_table(config), dtype)


def _rpc_keys() -> tuple[str, ...]:
    return ("position_setpoint_m", "yaw_setpoint_rad", "max_tilt_rad") + RPCGains._fields[3:]


def sample_keys(seed: int | Array, index: int | Array) -> tuple[Array, Array]:
    """Keys of one sample, derived from the master seed and the sample's global index only.

    Returns ``(wave_key, noise_key, dispersion_key)``; the noise of step i uses ``fold_in(noise_key, i)``.
    """
    key = jax.random.fold_in(jax.random.PRNGKey(seed), index)
    wave_key, noise_key, dispersion_key = jax.random.split(key, 3)
    return wave_key, noise_key, dispersion_key


def disperse(quad: QuadParams, dispersion: Dispersion, key: Array) -> QuadParams:
    """True plant parameters of one sample: ``p (1 + f u)``, ``u ~ U[-1, 1]`` per entry."""
    u = jax.random.uniform(key, (10,), RANDOM_DTYPE, -1.0, 1.0).astype(quad.mass.dtype)
    return quad._replace(
        mass=quad.mass * (1 + dispersion.mass * u[0]),
        inertia=quad.inertia * (1 + dispersion.inertia * u[1:4]),
        drag=quad.drag * (1 + dispersion.drag * u[4:7]),
        rot_drag=quad.rot_drag * (1 + dispersion.rot_drag * u[7:10]),
    )


def draw_wave_phase(wave_key: Array, dtype) -> Array:
    """Random initial wave phases ``rho_i ~ U[0, 2 pi)``, (3,) rad (MODEL_NOTES 2).

    Random numbers are always drawn in float32 and then cast, so float32 and float64 runs of the same
    seed see the same samples.
    """
    return jax.random.uniform(wave_key, (3,), dtype=RANDOM_DTYPE, minval=0.0, maxval=2.0 * np.pi).astype(dtype)


def measurements(params: Params, y: LoopState, rel: Any) -> registry.Measurements:
    """What the control laws read (``registry.Measurements``) from the state ``y`` and its relative motion."""
    return registry.Measurements(rel=rel, quad=y.quad, vessel=y.vessel, gravity=params.quad.gravity,
                                 adapt_disturbance=params.adapt_disturbance,
                                 setpoint=vec3(params.rpc.position_setpoint), yaw_setpoint=params.rpc.yaw_setpoint)


def to_soa(tree: Any) -> Any:
    """Every (3,) leaf of ``tree`` as a ``Vec3`` (the closed loop's form); wind states become tuples."""
    tree = jax.tree_util.tree_map(lambda x: wind.from_arrays(x) if isinstance(x, wind.WindState) else x, tree,
                                  is_leaf=lambda n: isinstance(n, wind.WindState))
    return vectors(tree)


def loop_arrays(tree: Any) -> Any:
    """``tree`` (a ``LoopState``, ``Outcome``, ``Diagnostics`` ...) with (3,) arrays and array wind states."""

    def convert(x):
        return wind.as_arrays(x) if isinstance(x, wind.WindState) else x

    tree = jax.tree_util.tree_map(convert, tree, is_leaf=lambda n: isinstance(n, wind.WindState))
    return as_arrays(tree)


def initial_state(params: Params, settings: Settings, wave_phase: Array,
                  components: seas.Components | None = None) -> LoopState:
    """Initial augmented state (``Vec3`` form) for one sample with wave phases ``wave_phase`` (3,) rad
    (Table 2) or, under the spectral sea, its wave ``components``."""
    ic, vp = params.initial, params.vessel
    hover = ic.hover > 0.5
    vessel_pos, vessel_euler = ic.vessel_position, ic.vessel_euler
    vessel_vel, vessel_omega = ic.vessel_velocity, ic.vessel_omega
    steady = hover & (ic.vessel_steady_speed > 0.5)
    vessel_vel = vessel_vel.at[:2].set(jnp.where(steady, vp.thrust[:2] / vp.damping[:2], vessel_vel[:2]))
    if settings.zero_mean_rates:  # MODEL_NOTES 4
        if components is None:
            rate_off, disp_off = zero_mean_offsets(vp, wave_phase)
        else:  # the component sum's own displacement and rate at t = 0 (eq. (S4)), plus d_t3's offset
            disp_off, rate_off = seas.motion_offsets(components)
            rate_off = rate_off.at[0].add(-jnp.sum(vp.dist_amp / vp.dist_freq))
        vessel_vel = vessel_vel.at[2].add(rate_off[0])
        vessel_omega = vessel_omega.at[:2].add(rate_off[1:])
        if settings.centre_wave_displacement:
            vessel_pos = vessel_pos.at[2].add(disp_off[0])
            vessel_euler = vessel_euler.at[:2].add(disp_off[1:])
    vessel = VesselState(vessel_pos, vessel_euler, vessel_vel, vessel_omega)
    # MODEL_NOTES 21: a level hover above the deck, moving with it.
    zero = jnp.zeros_like(ic.hover_height)
    hover_euler = jnp.stack([zero, zero, vessel_euler[2]])
    deck_pos, deck_vel_body = vessel_pos, vessel_vel
    if settings.deck is not None:  # above the deck point, moving with it: R_t2 (V_2 + Omega_2 x r_d)
        r = Vec3(*settings.deck)
        deck_pos = vessel_pos + jnp.asarray(matvec(rotation(vessel_euler), r))
        deck_vel_body = vessel_vel + jnp.asarray(cross3(vec3(vessel_omega), r))
    hover_quad = QuadState(
        position=deck_pos + jnp.stack([zero, zero, ic.hover_height]),
        euler=hover_euler,
        velocity=jnp.asarray(rmatvec(rotation(hover_euler), matvec(rotation(vessel_euler), deck_vel_body))),
        omega=jnp.zeros_like(vessel_omega),
    )
    explicit_quad = QuadState(ic.quad_position, ic.quad_euler, ic.quad_velocity, ic.quad_omega)
    quad = jax.tree_util.tree_map(lambda h, e: jnp.where(hover, h, e), hover_quad, explicit_quad)
    y = to_soa(LoopState(quad, vessel, wind.zero_state(ic.hover_height.dtype), None, None))
    # Each controller starts from the measurements at t = 0 (the RPC's command filter (23) on the initial
    # attitude command, so that it has no start-up transient).
    t0 = jnp.zeros_like(ic.hover_height)
    if components is None:
        wave0 = wave_phase
    else:  # the forcing at t = 0 (a "step" of zero length from the initial wave state to itself)
        lines = seas.Lines(components.frequency, components.encounter, components.direction, components.amplitude,
                           components.coef_re, components.coef_im, -(components.encounter**2) * components.coef_re,
                           -(components.encounter**2) * components.coef_im)
        wave0 = seas.step_forcing(lines, seas.phasor(components.phase), t0, jnp.asarray(settings.dt, t0.dtype))
    v_bar, om_bar = nominal_acceleration(t0, y.vessel, vp, wave0)
    rel = relative_motion(y.quad, y.vessel, v_bar, om_bar, deck_offset=settings.deck)
    meas = measurements(params, y, rel)
    states = {}
    for slot, phase in (("approach", "approach"), ("descent", "descent")):
        name = getattr(settings, slot)
        states[slot] = to_soa(registry.get(name).init_state(controller_gains(params, name), params.estimates, meas,
                                                            params.bounds, phase))
    return y._replace(**states)


def _zeros_like(tree: Any) -> Any:
    return jax.tree_util.tree_map(jnp.zeros_like, tree)


def vector_field(settings: Settings, law: str | None = None):
    """Build ``f(t, y, args) -> (dy, Diagnostics)`` with ``args = (params, noise, wave, phase)``
    (``noise``: the six () white-noise inputs of the step, ``step_noise`` times ``sqrt(S / dt)``;
    ``wave``: Table 2's phases (3,) rad, or the step's ``seas.SpectralForcing`` under the spectral sea).

    ``y`` and ``dy`` are in the ``Vec3`` form (``to_soa``); so are the diagnostics. ``law`` ("rpc",
    "rac" or "mission"; default ``settings.mode``) picks the controllers evaluated: "rpc" the approach
    controller (``settings.approach``, the RPC by default), "rac" the descent controller
    (``settings.descent``, the RAC by default); "mission" evaluates both and selects by ``phase``, and
    gives a sample of phase 0 (1) the slope "rpc" ("rac") gives it. The laws are the registered
    controllers' (``control/registry.py``), evaluated on ``measurements(params, y, rel)``.
    Under a single law ``y`` may leave the idle controller's state out (``None``); ``dy`` then does too.
    """
    mode, coupling = law or settings.mode, settings.turbulence_coupling
    approach, descent = registry.get(settings.approach), registry.get(settings.descent)

    def f(t: Array, y: LoopState, args: tuple) -> tuple[LoopState, Diagnostics]:
        params, noise, wave_phase, phase = args
        y = to_soa(y)
        false = runtime_false(params)
        # computed once per stage, then read by every consumer (see materialize)
        trig = materialize((euler_trig(y.quad.euler), euler_trig(y.vessel.euler)), false)
        v_bar, om_bar = nominal_acceleration(t, y.vessel, params.vessel, wave_phase)
        rel = relative_motion(y.quad, y.vessel, v_bar, om_bar, trig=trig, deck_offset=settings.deck)
        v_bar, om_bar, rel = materialize((v_bar, om_bar, rel), false)
        force_dist, torque_dist = wind.disturbance(
            t, y.wind, params.wind, params.quad.drag, params.quad.rot_drag, coupling
        )
        meas = measurements(params, y, rel)
        # "rpc" ("rac") is the approach (descent) law: controller.approach (controller.descent)
        if mode in ("rpc", "mission"):
            out_p, rpc_dot = approach.law(y.approach, meas, controller_gains(params, settings.approach),
                                          params.bounds, "approach")
        if mode in ("rac", "mission"):
            out_r, rac_dot = descent.law(y.descent, meas, controller_gains(params, settings.descent),
                                         params.bounds, "descent")
        if mode == "rpc":  # the idle descent state is held (left out of y when it is None)
            out, rac_dot, descending = out_p, _zeros_like(y.descent), False
        elif mode == "rac":
            out, rpc_dot, descending = out_r, _zeros_like(y.approach), True
        else:
            descending = phase == 1
            out = jax.tree_util.tree_map(lambda r, p: jnp.where(descending, r, p), out_r, out_p)
            # selected, not scaled by 0/1: a non-finite slope of the idle law must not leak in
            rpc_dot = jax.tree_util.tree_map(lambda x: jnp.where(descending, 0.0, x).astype(x.dtype), rpc_dot)
            rac_dot = jax.tree_util.tree_map(lambda x: jnp.where(descending, x, 0.0).astype(x.dtype), rac_dot)
        dy = LoopState(
            quad=quad_derivative(y.quad, params.quad, out.thrust, out.torque, force_dist, torque_dist,
                                 trig=rel.quad_trig),
            vessel=vessel_derivative(t, y.vessel, params.vessel, wave_phase, nominal=(v_bar, om_bar),
                                     trig=rel.vessel_trig),
            wind=wind.wind_derivative(y.wind, params.wind, noise),
            approach=rpc_dot,
            descent=rac_dot,
        )
        estimates = _estimates(approach, y.approach, descent, y.descent, descending, params.quad.gravity)
        diag = Diagnostics(
            rel_position=rel.position,
            rel_velocity=rel.velocity,
            rel_euler=rel.euler,
            desired_euler=out.desired_euler,
            thrust_cmd=out.thrust_cmd,
            thrust=out.thrust,
            torque_cmd=out.torque_cmd,
            torque=out.torque,
            wind_force=force_dist,
            wind_torque=torque_dist,
            **estimates,
        )
        # each slope is read by two RK4 updates (the next stage's input and the weighted sum)
        return materialize(dy, false), diag

    return f


def _estimates(approach, approach_state, descent, descent_state, descending: Array | bool,
               like: Array) -> dict[str, Any]:
    """The active controller's estimates for ``Diagnostics`` (either state may be None: not integrated;
    a controller without estimates gives NaN)."""
    def of(controller, state):
        if state is None:
            return None
        est = controller.estimates(state)
        return registry.nan_estimates(like) if est is None else est

    rpc, rac = of(approach, approach_state), of(descent, descent_state)
    if rac is None or rpc is None:
        return rpc if rac is None else rac
    return jax.tree_util.tree_map(lambda r, p: jnp.where(descending, r, p), rac, rpc)


def relative_state(y: LoopState, deck_offset: tuple[float, float, float] | None = None) -> tuple[Vec3, Vec3, Vec3]:
    """Relative position m, inertial relative velocity m/s and relative attitude rad (``Vec3`` each), of the
    quadrotor against the vessel's reference point or, with ``deck_offset`` (body frame, m), the deck point."""
    q, v = vectors((y.quad, y.vessel))
    if deck_offset is not None:
        deck_pos, deck_vel = deck_point(v, deck_offset)
        return q.position - deck_pos, matvec(rotation(q.euler), q.velocity) - deck_vel, q.euler - v.euler
    vel = matvec(rotation(q.euler), q.velocity) - matvec(rotation(v.euler), v.velocity)
    return q.position - v.position, vel, q.euler - v.euler


def step_noise(noise_key: Array | tuple[Array, Array], i: Array, substeps: int = 1) -> tuple[Array, ...]:
    """Unit-variance white-noise sample of step ``i``: six () float32 scalars, MODEL_NOTES 9.

    ``noise_key``: the sample's raw (2,) key or its two words (``rng.split_key``). The draw is
    ``jax.random.normal(fold_in(noise_key, i), (6,))`` (``rng.step_normals``, written for the batched
    layout). With ``substeps`` k > 1 it is ``sqrt(k)`` times the mean of the k draws of the sub-steps
    ``i k .. i k + k - 1``: a run at ``dt`` with k sub-steps and a run at ``dt / k`` then integrate the
    same Brownian path, so their difference is discretisation error only.
    """
    key = noise_key if isinstance(noise_key, tuple) else rng.split_key(noise_key)
    if substeps == 1:
        return rng.step_normals(key, i)
    draws = [rng.step_normals(key, i * substeps + j) for j in range(substeps)]
    root = jnp.sqrt(jnp.asarray(substeps, RANDOM_DTYPE))
    return tuple(root * jnp.mean(jnp.stack([d[c] for d in draws])) for c in range(6))


def crossing(z0: Array, z1: Array, level: Array) -> tuple[Array, Array]:
    """Whether a step from altitude ``z0`` to ``z1`` crosses down through ``level``, and where.

    Returns ``(crossed, frac)`` with the crossing at ``t + frac dt`` by linear interpolation inside the
    step (MODEL_NOTES 23); ``frac`` is in [0, 1].
    """
    crossed = (z0 > level) & (z1 <= level)
    frac = jnp.clip((z0 - level) / jnp.where(crossed, z0 - z1, 1.0), 0.0, 1.0)
    return crossed, frac


def runtime_false(params: Params) -> Array:
    """A () ``False`` that XLA cannot constant-fold (a float parameter compared with itself)."""
    return params.mission.time_limit != params.mission.time_limit


def materialize(tree: Any, false: Array) -> Any:
    """``tree`` unchanged, each leaf passed through a two-element reduction with a runtime zero.

    XLA CPU duplicates cheap elementwise producers into every consumer fusion: a value used by the
    ~80 leaf updates of the ``Vec3`` state (such as the sample's advance/landed decision) would be
    recomputed ~80 times. A reduction is never duplicated, so the value is computed once and
    read from memory (the step's decision, the attitude sines and cosines, the relative motion and the stage
    slopes: 0.5 -> 1.2-1.4 M trajectory-steps/s on 2 cores, compile 22 -> 11 s; docs/performance.md). ``x + 0`` is
    ``x`` for every finite, infinite and NaN value (``-0.0`` becomes ``+0.0``).
    """

    def one(x):
        zero = jnp.broadcast_to(false, jnp.shape(x))
        if x.dtype == jnp.bool_:
            return jnp.any(jnp.stack([x, zero]), axis=0)
        return jnp.sum(jnp.stack([x, zero.astype(x.dtype)]), axis=0)

    return jax.tree_util.tree_map(one, tree)


# XLA:CPU hands reductions over large enough arrays to YNNPACK (``__ynn_fusion``): from 2048 samples
# per device, every two-element ``materialize`` reduction became a YNNPACK call, ~230 per step, and
# ``ynn::sum_k1_fp32`` took 60% of the run time (0.62 M instead of 1.95 M trajectory-steps/s at
# batch 4096 on 2 host devices; docs/performance.md). The option keeps them XLA loops; results are
# bit for bit those of the YNNPACK program (``x + 0`` is exact either way).
_XLA_CPU_OPTIONS = {"xla_cpu_experimental_ynn_fusion_type": ""}
# Float64 programs also ask LLVM for 512-bit vectors (8 lanes instead of 4 on AVX-512; a CPU without
# AVX-512 ignores it): 1.18x on the float64 mission step back to back; and copy insertion with region
# analysis (fewer copies of the while/cond carries): 1.07x more, results unchanged
# (docs/performance.md). Float32 programs keep the defaults, so their results stay those recorded (bit for bit).
_XLA_CPU_FLOAT64_OPTIONS = {"xla_cpu_prefer_vector_width": "512", "xla_cpu_copy_insertion_use_region_analysis": True}


@functools.lru_cache(maxsize=8)
def compiler_options(platform: str | None = None, dtype: str | None = None) -> dict[str, str | bool]:
    """XLA compiler options for every program that runs the closed loop (``jax.jit(..., compiler_options=)``).

    On the CPU backend: YNNPACK fusion off (see ``_XLA_CPU_OPTIONS``), and with ``dtype="float64"`` (the
    run's ``Settings.dtype``) 512-bit vectors and region-analysis copy insertion (``_XLA_CPU_FLOAT64_OPTIONS``).
    Elsewhere ``{}``; an option this jaxlib does not know is left out.
    """
    platform = platform or jax.default_backend()
    if platform != "cpu":
        return {}
    wanted = dict(_XLA_CPU_OPTIONS)
    if dtype == "float64":
        wanted.update(_XLA_CPU_FLOAT64_OPTIONS)
    options = {}
    for name, value in wanted.items():
        try:  # a jaxlib without the option refuses it: "No such compile option"
            jax.jit(lambda x: x + 1).lower(jnp.zeros((), jnp.float32)).compile(compiler_options={name: value})
        except (jax.errors.JaxRuntimeError, ValueError):
            continue
        options[name] = value
    return options


def _is_diverged(y: LoopState) -> Array:
    finite = jnp.all(jnp.stack([jnp.all(jnp.isfinite(x)) for x in jax.tree_util.tree_leaves(y)]))
    tilt = jnp.maximum(jnp.abs(y.quad.euler[0]), jnp.abs(y.quad.euler[1]))
    depth = y.quad.position[2] - y.vessel.position[2]
    return ~finite | (tilt > DIVERGENCE_TILT_RAD) | (depth < -DIVERGENCE_DEPTH_M)


class StepCarry(NamedTuple):
    """The scan carry of one sample (``Vec3`` form; ``outcome_of`` gives arrays)."""

    y: LoopState
    phase: Array  # () int32
    status: Array  # () int32
    touchdown: Touchdown
    descent_time: Array  # () s
    descent_rel_position: Array  # (3,) m
    descent_by_timeout: Array  # () bool
    dwell: Array  # () s inside the dwell tolerance
    quiet: Array  # () s the deck energy index has stayed below its threshold ("quiescence" trigger)
    end_time: Array  # () s
    wave_phase: Array  # (3,) rad


class SampleContext(NamedTuple):
    """What is drawn once per sample and fixed along its flight (batched under ``vmap``, while the
    shared ``Params`` stay unbatched)."""

    quad: QuadParams  # the dispersed true plant, ``Vec3`` form
    noise_key: tuple[Array, Array]  # the two uint32 words of the noise key (``rng.split_key``)
    waves: Array | None = None  # the spectral sea: the sample's phasors [cos eps, sin eps] (2K,)

    def params(self, params: Params) -> Params:
        """The sample's parameters: ``params`` with its dispersed plant."""
        return params._replace(quad=self.quad)


def sample_start(params: Params, settings: Settings, seed: Array, index: Array) -> tuple[SampleContext, StepCarry]:
    """The context and initial scan carry of sample ``index`` of master seed ``seed``."""
    dtype = params.quad.mass.dtype
    wave_key, noise_key, dispersion_key = sample_keys(seed, index)
    quad = disperse(params.quad, params.dispersion, dispersion_key)
    comp = wave_ctx = None
    if settings.sea_model == "spectrum":
        params = with_lines(params, settings, seed)
        comp = seas.components_of(params.lines, seas.draw_phases(jax.random.fold_in(wave_key, 1),
                                                                 settings.wave_components, dtype))
        wave_ctx = seas.phasor(comp.phase)
    ctx = SampleContext(quad._replace(inertia=vec3(quad.inertia), drag=vec3(quad.drag),
                                      rot_drag=vec3(quad.rot_drag)), rng.split_key(noise_key), wave_ctx)
    params = ctx.params(params)
    wave_phase = draw_wave_phase(wave_key, dtype)
    y0 = initial_state(params, settings, wave_phase, comp)
    mission = params.mission
    if settings.mode == "mission":
        phase0 = (mission.start_descent > 0.5).astype(jnp.int32)
    else:
        phase0 = jnp.asarray(1 if settings.mode == "rac" else 0, jnp.int32)
    nan = jnp.full((), jnp.nan, dtype)
    nan3 = Vec3(nan, nan, nan)
    rel0, _, _ = relative_state(y0, settings.deck)
    td0 = Touchdown(nan, nan3, nan3, nan3, nan3)
    zero = jnp.zeros((), dtype)
    carry0 = StepCarry(
        y=y0, phase=phase0, status=jnp.asarray(RUNNING, jnp.int32), touchdown=td0,
        descent_time=jnp.where(phase0 == 1, zero, nan), descent_rel_position=where3(phase0 == 1, rel0, nan3),
        descent_by_timeout=jnp.asarray(False), dwell=zero, quiet=zero, end_time=zero, wave_phase=vec3(wave_phase),
    )
    return ctx, carry0


def lines_key(seed: int | Array) -> Array:
    """The key of the spectral lines of master seed ``seed`` (a split, never a sample's ``fold_in``)."""
    return jax.random.fold_in(jax.random.split(jax.random.PRNGKey(seed))[1], 0x5EA5)


def with_lines(params: Params, settings: Settings, seed: int | Array) -> Params:
    """``params`` with the spectral sea's lines of master seed ``seed`` (unchanged under Table 2 or when set).

    The lines (frequencies, directions, responses) are shared by every sample of the seed; each sample
    draws its phases from its own wave key. Call outside ``vmap`` so they are computed once per batch.
    """
    if settings.sea_model != "spectrum" or params.lines is not None:
        return params
    return params._replace(lines=seas.draw_lines(params.sea, lines_key(seed), settings.wave_components))


def sample_components(params: Params, settings: Settings, seed: Array, index: Array) -> seas.Components:
    """The wave components of sample ``index`` (the spectral sea's draw in ``sample_start``)."""
    wave_key, _, _ = sample_keys(seed, index)
    lines = with_lines(params, settings, seed).lines
    return seas.components_of(lines, seas.draw_phases(jax.random.fold_in(wave_key, 1), settings.wave_components,
                                                      params.quad.mass.dtype))


def step_is_active(params: Params, settings: Settings, carry: StepCarry, i: Array) -> Array:
    """() bool: step ``i`` advances the sample (still running and before its time limit)."""
    dtype = params.quad.mass.dtype
    dt = jnp.asarray(settings.dt, dtype)
    t = i.astype(dtype) * dt
    return (carry.status == RUNNING) & (t + 0.5 * dt < params.mission.time_limit)


def integrate_step(params: Params, settings: Settings, ctx: SampleContext, carry: StepCarry, i: Array,
                   law: str | None = None, record: bool = False) -> tuple[LoopState, Any]:
    """One RK4 step of the closed loop from ``carry.y`` at ``t = i dt``: ``(y_next, diagnostics or None)``.

    Under the spectral sea ``params`` must hold its lines (``with_lines``).

    ``law`` as in ``vector_field``: under "rpc" ("rac") a phase-0 (phase-1) sample takes the step that
    "mission", which evaluates both controllers, gives it (the same arithmetic; another compiled program
    can round differently, by float32 round-off).
    """
    params = ctx.params(params)
    dtype = params.quad.mass.dtype
    dt = jnp.asarray(settings.dt, dtype)
    t = i.astype(dtype) * dt
    noise_scale = jnp.sqrt(params.wind.noise_intensity / dt)  # MODEL_NOTES 9
    noise = tuple(noise_scale * n.astype(dtype) for n in step_noise(ctx.noise_key, i, settings.noise_substeps))
    law = law or settings.mode
    # A single law leaves the idle controller's state out of the RK4 step: it is held exactly as the
    # zero slope of "mission" holds it (y + 0 = y), and costs nothing.
    idle = {"rpc": "descent", "rac": "approach"}.get(law)
    y = carry.y if idle is None else carry.y._replace(**{idle: None})
    wave = carry.wave_phase if ctx.waves is None else seas.step_forcing(params.lines, ctx.waves, t, dt)
    y_next, diag = rk4_step(vector_field(settings, law), t, y, dt, (params, noise, wave, carry.phase),
                            aux=record)
    if idle is not None:
        y_next = y_next._replace(**{idle: getattr(carry.y, idle)})
    return y_next, diag


def finish_step(params: Params, settings: Settings, carry: StepCarry, i: Array, y_next: LoopState,
                diag: Any, record: bool = False, approach_only: bool = False) -> tuple[StepCarry, Any]:
    """Touchdown, divergence, freezing and the mission's phase switch after step ``i``; ``(carry, out)``.

    A sample that is not active at step ``i`` (``step_is_active``) comes out unchanged.
    ``approach_only``: the caller knows every active sample is in phase 0, so none can touch down
    (only phase 1 lands); the touchdown test and its interpolation are left out, which changes nothing.
    """
    mission = params.mission
    dtype = params.quad.mass.dtype
    dt = jnp.asarray(settings.dt, dtype)
    y, phase, status = carry.y, carry.phase, carry.status
    t = i.astype(dtype) * dt
    active = step_is_active(params, settings, carry, i)
    pos1, vel1, eul1 = relative_state(y_next, settings.deck)
    if approach_only:
        crossed, td = jnp.zeros_like(active), carry.touchdown
        td_now = carry.touchdown  # never selected below (crossed is all False)
    else:
        pos0, vel0, eul0 = ((diag.rel_position, diag.rel_velocity, diag.rel_euler) if record
                            else relative_state(y, settings.deck))
        crossed, frac = crossing(pos0[2], pos1[2], params.z_touchdown)
        crossed = active & (phase == 1) & crossed
        lerp = lambda a, b: a + frac * (b - a)  # noqa: E731
        td_now = Touchdown(t + frac * dt, lerp(pos0, pos1), lerp(vel0, vel1), lerp(eul0, eul1),
                           lerp(y.vessel.euler, y_next.vessel.euler))
        td = jax.tree_util.tree_map(lambda new, old: jnp.where(crossed, new, old), td_now, carry.touchdown)
    diverged = active & ~crossed & _is_diverged(y_next)
    advance = active & ~diverged
    # computed once per step, not once per state leaf (see materialize)
    if approach_only:  # crossed and frac are constants
        diverged, advance, active = materialize((diverged, advance, active), runtime_false(params))
    else:
        crossed, frac, diverged, advance, active = materialize((crossed, frac, diverged, advance, active),
                                                               runtime_false(params))
    y_new = jax.tree_util.tree_map(lambda n, o: jnp.where(advance, n, o), y_next, y)
    status = jnp.where(crossed, LANDED, jnp.where(diverged, DIVERGED, status)).astype(jnp.int32)
    end_time = jnp.where(active, jnp.where(crossed, td_now.time, t + dt), carry.end_time)
    carry = carry._replace(y=y_new, status=status, touchdown=td, end_time=end_time)
    if settings.mode == "mission":
        t1 = t + dt
        inside = safe_norm(pos1 - params.rpc.position_setpoint) < mission.dwell_tolerance
        dwell = jnp.where(inside & advance, carry.dwell + dt, jnp.where(advance, 0.0, carry.dwell))
        dwelled = (dwell >= mission.dwell_time - 0.5 * dt) | (t1 >= mission.trigger_timeout - 0.5 * dt)
        by_time = t1 >= mission.trigger_time - 0.5 * dt
        ready = jnp.where(mission.use_dwell > 0.5, dwelled, by_time)
        if settings.quiescence:
            ready, quiet, quiesced = quiescence_ready(mission, y_next.vessel, dwell, carry.quiet, advance, t1, dt,
                                                      settings.deck)
            carry = carry._replace(quiet=quiet)
        switch = advance & (phase == 0) & ready
        if settings.quiescence:
            timed_out = switch & ~quiesced
        else:
            timed_out = switch & (mission.use_dwell > 0.5) & (dwell < mission.dwell_time - 0.5 * dt)
        carry = carry._replace(
            phase=jnp.where(switch, 1, phase).astype(jnp.int32),
            descent_time=jnp.where(switch, t1, carry.descent_time),
            descent_rel_position=where3(switch, pos1, carry.descent_rel_position),
            descent_by_timeout=carry.descent_by_timeout | timed_out,
            dwell=dwell,
        )
    out = loop_arrays((y, diag)) if record else None
    return carry, out


def quiescence_ready(mission: MissionParams, vessel: VesselState, dwell: Array, quiet: Array, advance: Array,
                     t1: Array, dt: Array, deck_offset: tuple[float, float, float] | None = None
                     ) -> tuple[Array, Array, Array]:
    """The "quiescence" trigger after a step ending at ``t1``: ``(ready, quiet, quiesced)``.

    ``quiet`` (s) counts how long the deck energy index of ``vessel`` (the state at ``t1``, nothing
    later; heave at the helideck ``deck_offset``, ``Settings.deck``) has stayed below
    ``mission.quiescence_threshold``; ``quiesced``: the hover error has dwelled (``dwell``) AND the deck
    has been quiet for ``mission.quiescence_time`` AND is below the threshold now; ``ready``: quiesced or
    the timeout ``mission.trigger_timeout`` reached.
    """
    below = deck_energy_index(vessel, mission, deck_offset) < mission.quiescence_threshold
    quiet = jnp.where(below & advance, quiet + dt, jnp.where(advance, 0.0, quiet))
    quiesced = ((dwell >= mission.dwell_time - 0.5 * dt) & (quiet >= mission.quiescence_time - 0.5 * dt) & below)
    return quiesced | (t1 >= mission.trigger_timeout - 0.5 * dt), quiet, quiesced


def make_stepper(params: Params, settings: Settings, seed: Array, index: Array, record: bool = False):
    """The initial scan carry of one sample and its step function ``step(carry, i) -> (carry, out)``.

    ``rollout`` scans ``step`` over ``i = 0 .. n_steps - 1``; tests call it step by step. A sample stops
    advancing once it has landed, diverged or reached ``params.mission.time_limit``.
    """
    params = with_lines(params, settings, seed)
    ctx, carry0 = sample_start(params, settings, seed, index)

    def step(carry: StepCarry, i):
        y_next, diag = integrate_step(params, settings, ctx, carry, i, record=record)
        return finish_step(params, settings, carry, i, y_next, diag, record)

    return carry0, step


def outcome_of(carry: StepCarry) -> Outcome:
    """The ``Outcome`` held in a scan carry, with (3,) arrays."""
    return loop_arrays(Outcome(carry.y, carry.status, carry.phase, carry.touchdown, carry.descent_time,
                               carry.descent_rel_position, carry.descent_by_timeout, carry.wave_phase,
                               carry.end_time))


def rollout(params: Params, settings: Settings, seed: Array, index: Array, record: bool = False):
    """Simulate one sample; returns ``Outcome`` and, with ``record``, per-step ``(LoopState, Diagnostics)``.

    Args:
        seed: () master seed.   index: () the sample's global index.
        record: keep the time history (every ``settings.record_every``-th step).
    """
    carry0, step = make_stepper(params, settings, seed, index, record)
    carry, history = jax.lax.scan(step, carry0, jnp.arange(settings.n_steps, dtype=jnp.int32))
    if record and settings.record_every > 1:
        history = jax.tree_util.tree_map(lambda x: x[:: settings.record_every], history)
    return outcome_of(carry), history


def rollout_outcome(params: Params, settings: Settings, seed: Array, index: Array, block: int = 100) -> Outcome:
    """Like ``rollout`` without history, but stops once the sample is done: ``rollout_batch`` of one sample.

    Steps run in blocks of ``block``; the loop ends when the sample has landed, diverged or reached its
    time limit (under ``vmap``: when every sample of the batch is, finished samples frozen). Not
    reverse-differentiable: use ``rollout``.
    """
    out = rollout_batch(params, settings, seed, jnp.reshape(index, (1,)), block)
    return jax.tree_util.tree_map(lambda x: x[0], out)


def rollout_batch(params: Params, settings: Settings, seed: Array, indices: Array, block: int = 100) -> Outcome:
    """``vmap(rollout_outcome)`` over ``indices`` (B,), with the controllers chosen for the whole batch.

    Each step integrates the batch with a law only if some active sample needs it (``lax.cond``): RPC
    alone while every running sample is approaching, RAC alone once all descend, both (each over the
    whole batch, then selected per sample by its phase) only while phases are mixed, and nothing once
    every sample is done. A sample's step is always its own law's code, whatever its batch-mates, so
    its result does not depend on them, bit for bit (tests); it agrees with ``rollout``'s (both laws
    evaluated, selected per sample, another program) to float32 rounding.
    """
    params = with_lines(params, settings, seed)  # the spectral sea's lines: once per batch, not per sample
    ctx, carry0 = jax.vmap(lambda i: sample_start(params, settings, seed, i))(indices)
    n_blocks = -(-settings.n_steps // block)
    per_sample = functools.partial(jax.vmap, in_axes=(0, None, 0))

    def integrate(law):
        def run(carry, i):
            return per_sample(lambda s, i, c: integrate_step(params, settings, c, s, i, law)[0])(carry, i, ctx)
        return run

    def finish(approach_only):
        def run(carry, i, y_next):
            return per_sample(lambda s, i, y: finish_step(params, settings, s, i, y, None,
                                                          approach_only=approach_only)[0])(carry, i, y_next)
        return run

    def hold(carry, i):
        return carry.y

    def advance(carry, i, active):
        if settings.mode != "mission":
            return finish(settings.mode == "rpc")(carry, i, integrate(settings.mode)(carry, i))
        need_rpc, need_rac = jnp.any(active & (carry.phase == 0)), jnp.any(active & (carry.phase == 1))
        y_rpc = jax.lax.cond(need_rpc, integrate("rpc"), hold, carry, i)
        y_rac = jax.lax.cond(need_rac, integrate("rac"), hold, carry, i)
        y_next = jax.vmap(lambda d, r, p: jax.tree_util.tree_map(lambda u, v: jnp.where(d, u, v), r, p))(
            carry.phase == 1, y_rac, y_rpc)
        return jax.lax.cond(need_rac, finish(False), finish(True), carry, i, y_next)

    def step(carry, i):
        active = jax.vmap(lambda s: step_is_active(params, settings, s, i))(carry)
        return jax.lax.cond(jnp.any(active), advance, lambda carry, i, active: carry, carry, i, active), None

    def running(state):
        b, carry = state
        first = (b * block).astype(jnp.int32)
        active = jax.vmap(lambda s: step_is_active(params, settings, s, first))(carry)
        return (b < n_blocks) & jnp.any(active)

    def body(state):
        b, carry = state
        carry, _ = jax.lax.scan(step, carry, b * block + jnp.arange(block, dtype=jnp.int32))
        return b + 1, carry

    _, carry = jax.lax.while_loop(running, body, (jnp.asarray(0, jnp.int32), carry0))
    return jax.vmap(outcome_of)(carry)


def rollout_checkpointed(params: Params, settings: Settings, seed: Array, index: Array, block: int = 50) -> Outcome:
    """``rollout`` for reverse-mode gradients with bounded memory (no history).

    Steps are grouped in blocks of ``block``; each block is a ``jax.checkpoint``-ed scan of
    ``jax.checkpoint``-ed steps, so the backward pass stores one carry per block plus, transiently,
    one per step of the block being recomputed: memory ~ ``(n_steps / block + block)`` carries per
    sample instead of ``n_steps`` times every intermediate. Steps past ``params.mission.time_limit``
    (padding to a whole number of blocks) leave the state unchanged.
    """
    carry0, step = make_stepper(params, settings, seed, index)
    n_blocks = -(-settings.n_steps // block)
    inner = jax.checkpoint(lambda c, i: (step(c, i)[0], None))

    @jax.checkpoint
    def run_block(carry, b):
        steps = b * block + jnp.arange(block, dtype=jnp.int32)
        carry, _ = jax.lax.scan(inner, carry, steps)
        return carry, None

    carry, _ = jax.lax.scan(run_block, carry0, jnp.arange(n_blocks, dtype=jnp.int32))
    return outcome_of(carry)
