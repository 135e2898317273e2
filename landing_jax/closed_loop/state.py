"""The closed loop's types: static settings, parameters, the integrated state, the scan carry and results.

Every stage of the loop (``landing_jax/closed_loop/``) reads these; nothing here computes.
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from landing_jax.airframe.mixer import Mixer
from landing_jax.airframe.motors import MotorParams
from landing_jax.control.common import SaturationBounds
from landing_jax.control.rac import RACGains
from landing_jax.control.rpc import RPCGains
from landing_jax.physics import seas, wind
from landing_jax.physics.quadrotor import QuadParams, QuadState
from landing_jax.physics.rotations import (
    as_arrays,
    vectors,
)
from landing_jax.physics.vessel import (
    VesselParams,
    VesselState,
)
from landing_jax.prediction import PredictorSpec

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
    # The airframe (``vehicle.preset``, landing_jax/airframe/): "ideal" (the paper's instant actuators inside eq.
    # (9)'s box) or "rotors" (mixer, then each rotor's first-order lag; ``Params.airframe``).
    actuators: str = "ideal"
    # The control loop in discrete time (``control.rate_hz``, ``control.latency_s``): plant steps per control
    # period (0: the laws evaluated continuously inside every RK4 stage, the paper's) and of the delay line.
    control_period_steps: int = 0
    delay_steps: int = 0
    # mission.descent_trigger = "predicted" | "oracle" in mode "mission": the look-ahead trigger's static shape
    # (``prediction.PredictorSpec``); None otherwise (no predictor state, the other triggers' programs unchanged).
    predictor: PredictorSpec | None = None

    # Wind over deck (``wind.model``, physics/wind_over_deck.py): "paper" (Section 5's forces) or "airspeed" (the
    # air's velocity at the drone and its drag; ``Params.air``, ``LoopState.wind`` an ``AirState``); the airwake
    # ("none" or "table") under "airspeed".
    wind_model: str = "paper"
    airwake: str = "none"

    # Touchdown contact (``touchdown.model = "contact"``, docs/model/contact.md): the landing gear's spring-damper
    # and friction forces against the deck plane, the thrust policy after first contact, the hold; False: the
    # crossing of ``z_touchdown`` (the paper's, bit for bit).
    contact: bool = False
    # RK4 substeps of dt / contact_substeps for the steps near or in contact (``touchdown.substeps``, 0 resolved by
    # ``validity.contact_substeps``; 1 = none: the whole flight at dt), docs/model/contact.md "Substeps".
    contact_substeps: int = 1

    # ``[sensing]`` (landing_jax/sensors/, closed_loop/estimation.py): "perfect" (the laws read the true state, the
    # paper's) or "filter" (any other preset: the IMU and relative-state filter run at the control instants; the
    # preset's name is not here, its numbers are in ``Params.sensing``, so presets with the same schedule, e.g.
    # "rtk" and "gnss", share one compiled program); the sensors' periods (gnss, height, marker) and the fusion
    # horizon in control periods, the MRU link's delay.
    sensing: str = "perfect"
    sensing_periods: tuple[int, int, int] = (0, 0, 0)
    # (gnss, height, marker) delays in control periods; the filter runs at their largest over the sensors that are
    # on (the fusion horizon): a shorter delay changes nothing (its fix waits at the horizon, as in PX4's EKF2)
    sensing_delays: tuple[int, int, int] = (0, 0, 0)
    sensing_horizon: int = 0
    mru_delay: int = 0
    # ``sensing.attitude`` (sensors/attitude.py): "true" (the laws and the filter read the true attitude, a perfect
    # AHRS) or "estimated" (the attitude estimator's, ``EstimatorState.attitude``); "estimated" needs sensing "filter"
    attitude: str = "true"
    # A mission program's approach as its own loop (``rollout.approach_loop``: RPC-only steps while no active sample
    # descends): the same outcome bit for bit, ~0.9x the run time, ~1.1-1.25x the compile time (issue 29 goal 5), so
    # the sweep driver turns it on only for a program that runs many missions (``driver.APPROACH_LOOP_MISSIONS``).
    approach_loop: bool = False

    @property
    def discrete(self) -> bool:
        """The controllers run at a rate, their output held in between (``control_period_steps > 0``)."""
        return self.control_period_steps > 0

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
    # the look-ahead triggers ("predicted", "oracle"; ``PredictionParams``), else None
    prediction: PredictionParams | None = None


class PredictionParams(NamedTuple):
    """The look-ahead descent triggers' numbers (() arrays; docs/model/prediction.md).

    interval: s between decimated samples.   horizon: s, the longest span a decision checks.
    descent_speed: m/s, the descent's mean speed: the descent from height h takes ``h / descent_speed``.
    hold: s the deck must stay quiet after the predicted touchdown. A decision checks the span
    ``min(horizon, h / descent_speed + hold)``.
    """

    interval: Array
    horizon: Array
    descent_speed: Array
    hold: Array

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

class Airframe(NamedTuple):
    """A rotor vehicle's actuators (``Settings.actuators = "rotors"``): the mixer (the allocation matrix (4, n)
    from rotor thrusts N to ``[F_total N, tau_x, tau_y, tau_z N m]`` and its pseudo-inverse, the thrust limits)
    and the motors (speed limits rad/s, spin-up and spin-down time constants s, ``k_f``), landing_jax/airframe/."""

    mixer: Mixer
    motors: MotorParams


class ContactParams(NamedTuple):
    """Touchdown contact (``Settings.contact``, ``[touchdown]``, docs/model/contact.md); () arrays unless stated.

    gear: the feet and the deck surface (``physics.contact.GearParams``).
    ramp_time: s, the thrust (and torques) ramp to idle after first contact (0: a motor cut).
    idle_thrust: N, the collective thrust at idle (0 for the paper's ideal actuators, ``sum k_f w_idle^2`` with rotors).
    securing_force: N, the securing device's pull toward the deck along ``-n`` (0: none) ...
    securing_delay: s, ... from this long after first contact.
    hold: s, the simulation continues this long after first contact.
    secure_speed: m/s and secure_time: s: secured when every foot is down and the centre of mass's speed relative to
        the deck stays below ``secure_speed`` for ``secure_time``.
    tip_angle: rad, the static tip-over angle ``atan(d / h)`` of the gear (``physics.contact.static_tip_angle``).
    pad_radius: m, the pad (``landing_criteria.pad_radius_m``): a foot beyond it is off the pad.
    """

    gear: Any
    ramp_time: Array
    idle_thrust: Array
    securing_force: Array
    securing_delay: Array
    hold: Array
    secure_speed: Array
    secure_time: Array
    tip_angle: Array
    pad_radius: Array


class ContactTrack(NamedTuple):
    """A sample's contact record in the scan carry (``Settings.contact``); () each.

    first_time: s, the first contact (interpolated; +inf before it).   first_speed: m/s, the closing speed of the
    centre of mass along the deck normal there.   clearance: m, the lowest foot's clearance at the last step.
    origin_x, origin_y: m, the centre of mass's deck-frame position at first contact.   bounce: m, the largest
    lowest-foot clearance since first contact (a lift-off's height; 0 if none).   lifted: every foot left the deck
    after first contact.   slide: m, the largest deck-frame displacement from the first-contact position.
    off_pad: a foot left the pad.   max_tilt: rad, the largest drone-deck tilt since first contact.   tipped: the
    tilt passed the static tip-over angle.   quiet: s, how long the secured condition has held.   secured: it held
    for ``secure_time``.
    """

    first_time: Array
    first_speed: Array
    clearance: Array
    origin_x: Array
    origin_y: Array
    bounce: Array
    lifted: Array
    slide: Array
    off_pad: Array
    max_tilt: Array
    tipped: Array
    quiet: Array
    secured: Array


class Held(NamedTuple):
    """The discrete controller's output latched at the last control instant (``Settings.discrete``).

    output: the law's ``registry.ControlOutput`` (its commands and desired attitude, for ``Diagnostics``).
    command: what goes to the actuators, through the delay line: the wrench ``[F_total, tau_x, tau_y, tau_z]``
        (4,) N, N m under ideal actuators, or the rotor speed commands (n,) rad/s from the mixer.
    """

    output: Any
    command: Array
    estimates: dict  # the active law's estimates at that instant (``Diagnostics``' mass_est ... torque_bound)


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
    airframe: Airframe | None = None  # the rotors' mixer and motors (``Settings.actuators = "rotors"``), else None
    air: Any = None  # wind over deck (``wind_over_deck.AirParams``, ``Settings.wind_model = "airspeed"``), else None
    contact: ContactParams | None = None  # the landing gear and the after-contact policy (``Settings.contact``)
    sensing: Any = None  # the sensors and the filter (``estimation.SensingParams``) unless sensing is "perfect"
    attitude: Any = None  # the attitude estimator's (``estimation.AttitudeParams``) under attitude "estimated"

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
    rotors: Array | None = None  # (n,) rotor speeds, rad/s (``Settings.actuators = "rotors"``), else None
    # The discrete controller (``Settings.discrete``): its output latched at the last control instant, and the
    # commands' delay line (``airframe.discrete.DelayState``, ``Settings.delay_steps > 0``); else None. Neither
    # is integrated by RK4: the step sets them (rollout.integrate_step).
    held: Held | None = None
    delay: Any = None
    # The look-ahead trigger's decimated deck-motion history (``prediction.PredictorState``, ``Settings.predictor``),
    # else None; not integrated by RK4: the events stage sets it (events.predicted_ready).
    predictor: Any = None
    # The sensors and the relative-state filter (``estimation.EstimatorState``) unless ``Settings.sensing`` is
    # "perfect"; advanced at the control instants (rollout), not integrated by RK4.
    estimator: Any = None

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
    foot_force: Array | None = None  # (n,) N, each foot's normal force (``Settings.contact``), else None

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
    contact: ContactTrack | None = None  # the contact record (``Settings.contact``), else None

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
    contact: ContactTrack | None = None  # the contact record (``Settings.contact``), else None
    # () bool: a foot may come within physics.contact.GEAR_MARGIN_M of the deck during the next step (contact with
    # its lever on, ``contact.gear_needed``; computed with the lowest clearance after each step), else None
    gear_near: Array | None = None

class SampleContext(NamedTuple):
    """What is drawn once per sample and fixed along its flight (batched under ``vmap``, while the
    shared ``Params`` stay unbatched)."""

    quad: QuadParams  # the dispersed true plant, ``Vec3`` form
    noise_key: tuple[Array, Array]  # the two uint32 words of the noise key (``rng.split_key``)
    waves: Array | None = None  # the spectral sea: the sample's phasors [cos eps, sin eps] (2K,)
    # under a [sensing] preset other than "perfect": the sensors' keys of the sample (``estimation.stream_keys``),
    # hashed once here instead of at every step
    sensor_keys: Any = None

    def params(self, params: Params) -> Params:
        """The sample's parameters: ``params`` with its dispersed plant."""
        return params._replace(quad=self.quad)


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

def _zeros_like(tree: Any) -> Any:
    return jax.tree_util.tree_map(jnp.zeros_like, tree)
