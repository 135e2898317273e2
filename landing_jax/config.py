"""Configuration: the built-in default, TOML files, ``--set`` overrides and their validation.

A configuration is a nested ``dict`` whose schema is the built-in default
(``landing_jax/defaults/default.toml``): every key a user gives must exist there and have the same
type (an integer is accepted where a float is expected; lists must have the default's length).
Validation happens before anything is compiled; every problem raises :class:`ConfigError` with a
one-line message that names the key.
"""

from __future__ import annotations

import copy
import difflib
import hashlib
import json
import math
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from landing_jax import config_defaults as defaults
from landing_jax import config_schema as schema

# re-exported: ``landing_jax.config`` is where the rest of the package and users read them
from landing_jax.config_defaults import _DEFAULT as _DEFAULT
from landing_jax.config_defaults import CONTROLLER_SETTINGS as CONTROLLER_SETTINGS
from landing_jax.config_defaults import DEFAULT_SECTIONS as DEFAULT_SECTIONS
from landing_jax.config_defaults import ConfigError as ConfigError
from landing_jax.config_defaults import _flatten as _flatten
from landing_jax.config_defaults import default_config as default_config
from landing_jax.config_defaults import register_controller_table as register_controller_table
from landing_jax.config_defaults import unregister_controller_table as unregister_controller_table
from landing_jax.config_schema import PAPER_CONTROLLER_TABLES as PAPER_CONTROLLER_TABLES

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib  # type: ignore[no-redef]

Config = dict[str, Any]

CHOICES: dict[str, tuple[str, ...]] = {
    "simulation.mode": ("rpc", "rac", "mission"),
    "simulation.dtype": ("float32", "float64"),
    "options.wave_amplitude": ("displacement", "acceleration"),
    "options.turbulence_coupling": ("drag", "force"),
    "initial.start": ("hover", "explicit"),
    "mission.descent_trigger": ("time", "dwell", "quiescence", "predicted", "oracle"),
    "vessel.sea_model": ("table2", "spectrum"),
    "vehicle.preset": ("paper", "iris"),  # airframe.presets.PRESETS (tests/test_vehicle_config.py)
    "vehicle.layout": ("preset", "x", "+"),  # airframe.spec.LAYOUTS
    "wind.model": ("paper", "airspeed"),  # docs/model/wind-over-deck.md
    "airwake.model": ("none", "sfs2", "table"),
    "touchdown.model": ("crossing", "contact"),  # docs/model/contact.md
    "touchdown.thrust_policy": ("ramp", "cut"),
    "sensing.preset": ("perfect", "rtk", "gnss", "vision"),  # sensors.spec.PRESETS
    "sensing.attitude": ("true", "estimated"),  # sensors.spec.ATTITUDE_MODES
}

SEA_STATES = tuple(range(1, 9))
SPECTRAL_SEA_STATES = tuple(range(0, 9))


def __getattr__(name: str) -> Any:
    """``DEFAULT_KEYS``: the dotted keys of the default, read from ``config_defaults`` (registering a
    controller's gain table rebinds it there)."""
    if name == "DEFAULT_KEYS":
        return defaults.DEFAULT_KEYS
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _suggest(key: str) -> str:
    leaf = key.rsplit(".", 1)[-1]
    close = [k for k in defaults.DEFAULT_KEYS if k.rsplit(".", 1)[-1] == leaf][:1]  # a misplaced key
    if not close:
        close = difflib.get_close_matches(key, defaults.DEFAULT_KEYS, n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""


def _type_name(value: Any, detailed: bool = False) -> str:
    """The TOML type of ``value`` as error messages name it; ``detailed`` (the configuration reference's type
    column): "integer" apart from "number", and a list's length ("list of 3 numbers")."""
    if isinstance(value, bool):
        return "boolean"
    if isinstance(value, (int, float)):
        return "integer" if detailed and isinstance(value, int) else "number"
    if isinstance(value, str):
        return "string"
    if isinstance(value, list):
        return f"list of {len(value)} numbers" if detailed else "list"
    if isinstance(value, Mapping):
        return "table"
    return type(value).__name__


def _coerce(key: str, value: Any, reference: Any) -> Any:
    """Check ``value`` against the default ``reference`` and return it in the reference's type."""
    if isinstance(reference, bool):
        if not isinstance(value, bool):
            raise ConfigError(f"config key '{key}' must be true or false, got {_type_name(value)} {value!r}")
        return value
    if isinstance(reference, int) and not isinstance(reference, bool):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or float(value) != int(value):
            raise ConfigError(f"config key '{key}' must be an integer, got {_type_name(value)} {value!r}")
        return int(value)
    if isinstance(reference, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"config key '{key}' must be a number, got {_type_name(value)} {value!r}")
        if not math.isfinite(float(value)):
            raise ConfigError(f"config key '{key}' must be finite, got {value!r}")
        return float(value)
    if isinstance(reference, str):
        if not isinstance(value, str):
            raise ConfigError(f"config key '{key}' must be a string, got {_type_name(value)} {value!r}")
        return value
    if isinstance(reference, list):
        if not isinstance(value, list):
            raise ConfigError(
                f"config key '{key}' must be a list of {len(reference)} numbers, got {_type_name(value)} {value!r}"
            )
        if len(value) != len(reference):
            raise ConfigError(f"config key '{key}' must have {len(reference)} entries, got {len(value)}")
        return [_coerce(f"{key}[{i}]", v, r) for i, (v, r) in enumerate(zip(value, reference))]
    raise ConfigError(f"config key '{key}' has an unsupported type")  # pragma: no cover


def merge(base: Config, update: Mapping[str, Any], prefix: str = "") -> Config:
    """Return ``base`` updated with ``update`` after checking every key and type against the default."""
    out = copy.deepcopy(base)
    for key, value in update.items():
        name = f"{prefix}{key}"
        if key not in out:
            raise ConfigError(f"unknown config key '{name}'{_suggest(name)}")
        if isinstance(out[key], dict):
            if not isinstance(value, Mapping):
                raise ConfigError(f"config key '{name}' must be a table, got {_type_name(value)} {value!r}")
            out[key] = merge(out[key], value, name + ".")
        else:
            if isinstance(value, Mapping):
                raise ConfigError(f"config key '{name}' is a value, not a table")
            out[key] = _coerce(name, value, out[key])
    return out


def parse_override(text: str) -> tuple[list[str], Any]:
    """Parse one ``--set section.key=value`` into the key path and a TOML value (bare words are strings)."""
    if "=" not in text:
        raise ConfigError(f"override '{text}' must look like section.key=value")
    key, raw = (part.strip() for part in text.split("=", 1))
    if not key or any(not part for part in key.split(".")):
        raise ConfigError(f"override '{text}' has an empty key")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return key.split("."), value


def nest(path: list[str], value: Any) -> dict[str, Any]:
    tree: dict[str, Any] = {path[-1]: value}
    for part in reversed(path[:-1]):
        tree = {part: tree}
    return tree


def read_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML file, turning every failure into a one-line :class:`ConfigError`."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ConfigError(f"config file '{path}' does not exist") from None
    except IsADirectoryError:
        raise ConfigError(f"config file '{path}' is a directory") from None
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(f"config file '{path}' cannot be read: {err}") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"config file '{path}' is not valid TOML: {err}") from None


def load_config(
    path: str | Path | None = None,
    overrides: Iterable[str] = (),
    base: Config | None = None,
    given: Iterable[str] = (),
    check_reads: bool = True,
) -> Config:
    """Build a validated configuration.

    Args:
        path: optional TOML file; its keys are merged onto ``base``.
        overrides: ``section.key=value`` strings, applied after the file.
        base: the configuration to start from (default: :func:`default_config`).
        given: dotted keys of ``base`` that a user set explicitly (a study's base and scenario
            overrides); with the file's and the overrides' keys they decide whether an explicit
            ``wind.steady`` / ``wind.sigma`` conflicts with ``wind.condition``.
        check_reads: refuse a key of the file (whose value differs from the default) or of
            ``overrides`` that no active model reads (:func:`check_reads_of`: a gain of a controller that is
            not selected among them); a study checks its
            scenarios together instead (``montecarlo.study.load_study``).

    Returns:
        The merged configuration, with ``wind.condition`` applied, validated by :func:`validate`.
    """
    config = default_config() if base is None else copy.deepcopy(base)
    explicit = set(given)
    user: set[str] = set()  # the keys this call's file and overrides set (no silent no-ops)
    if path is not None:
        raw = read_toml(path)
        config = merge(config, raw)
        explicit |= set(_flatten(raw))
        user |= set_keys(raw)
    for text in overrides:
        key_path, value = parse_override(text)
        update = nest(key_path, value)
        config = merge(config, update)
        explicit |= set(_flatten(update))
        user |= set(_flatten(update))
    apply_wind_condition(config, explicit)
    validate(config)
    if check_reads:
        check_reads_of(config, user)
    return config


def set_keys(raw: Mapping[str, Any]) -> set[str]:
    """The dotted keys of a config file's tables whose value differs from the built-in default (a file that
    repeats a default, such as ``tune``'s complete ``tuned.toml``, sets nothing by it)."""
    out = set()
    for key, value in _flatten(raw).items():
        try:
            default = get(_DEFAULT, key)
        except (KeyError, TypeError):
            out.add(key)
            continue
        if value != default:
            out.add(key)
    return out


def unread_keys(config: Config, keys: Iterable[str]) -> list[str]:
    """One line for each of ``keys`` that no active model of ``config`` reads (``config_schema.READ_WHEN``)."""
    flat = _flatten(config)
    return [r for r in (schema.unread_reason(k, flat) for k in sorted(keys) if k in flat) if r]


def read_keys_only(config: Config) -> Config:
    """A copy of ``config`` in which every key that no active model reads holds its default value: the same
    run, written without values that would be refused as set-but-unread when the file is loaded again (a
    scenario of a study carries the base's keys of the other scenarios, e.g. a mission trigger in a descent)."""
    out = copy.deepcopy(config)
    flat = _flatten(out)
    for key in flat:
        if not schema.is_read(key, flat):
            default = get(_DEFAULT, key)
            node = out
            *head, leaf = key.split(".")
            for part in head:
                node = node[part]
            node[leaf] = copy.deepcopy(default)
    return out


def check_reads_of(config: Config, keys: Iterable[str]) -> None:
    """Raise :class:`ConfigError` for the first of ``keys`` that no active model of ``config`` reads."""
    problems = unread_keys(config, keys)
    if problems:
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        raise ConfigError(problems[0] + more)


def check_command_keys(command: str, keys: Iterable[str]) -> None:
    """Refuse (:class:`ConfigError`) a key set for ``command`` that only other commands read
    (``config_schema.COMMAND_KEYS``: ``sweep.samples`` in ``simulate``)."""
    for key in sorted(keys):
        readers = schema.COMMAND_KEYS.get(key)
        if readers is not None and command not in readers:
            raise ConfigError(f"config key '{key}' is read only by {' and '.join(readers)}, not by {command}")


WIND_CONDITIONS: dict[int, dict[str, float]] = {
    1: {"steady": 0.5, "sigma": 8.0},  # Section 5, wind condition 1
    2: {"steady": 1.0, "sigma": 15.0},  # Section 5, wind condition 2
}


def _check_wind_condition(condition: Any) -> None:
    if condition != 0 and condition not in WIND_CONDITIONS:
        raise ConfigError(f"config key 'wind.condition' must be 0 (explicit wind.steady and wind.sigma), "
                          f"1 (steady 0.5, sigma 8) or 2 (steady 1.0, sigma 15); got {condition!r}")


def apply_wind_condition(config: Config, explicit: Iterable[str] = ()) -> None:
    """Set ``wind.steady`` and ``wind.sigma`` from a non-zero ``wind.condition`` (in place).

    A key in ``explicit`` (set by the user) that disagrees with the condition is a conflict and raises
    :class:`ConfigError`; one that agrees is accepted. Condition 0 leaves both values as they are.
    """
    condition = config["wind"]["condition"]
    _check_wind_condition(condition)
    if condition == 0:
        return
    explicit = set(explicit)
    for key, value in WIND_CONDITIONS[condition].items():
        current = config["wind"][key]
        if f"wind.{key}" in explicit and current != value:
            raise ConfigError(f"config key 'wind.{key}' = {current:g} conflicts with wind.condition = {condition} "
                              f"(which sets wind.{key} = {value:g}); drop one of them or use wind.condition = 0")
        config["wind"][key] = value


def _require(condition: bool, key: str, message: str) -> None:
    if not condition:
        raise ConfigError(f"config key '{key}' {message}")


def validate(config: Config) -> None:
    """Check choices and ranges of an already type-checked configuration; raise :class:`ConfigError`."""
    flat = _flatten(config)
    for key, choices in CHOICES.items():
        _require(flat[key] in choices, key, f"must be one of {', '.join(choices)}; got {flat[key]!r}")
    _check_wind_condition(flat["wind.condition"])
    for key, value in WIND_CONDITIONS.get(flat["wind.condition"], {}).items():
        _require(flat[f"wind.{key}"] == value, f"wind.{key}",
                 f"must be {value:g} under wind.condition = {flat['wind.condition']}; got {flat[f'wind.{key}']:g}")
    if flat["vessel.sea_model"] == "table2":
        _require(flat["vessel.sea_state"] in SEA_STATES, "vessel.sea_state",
                 f"must be a sea state in 1..8 (2 and 6 from Table 2); got {flat['vessel.sea_state']}")
    else:
        _require(flat["vessel.sea_state"] in SPECTRAL_SEA_STATES, "vessel.sea_state",
                 f"must be a sea state in 0..8 under vessel.sea_model = \"spectrum\"; got {flat['vessel.sea_state']}")
    _validate_sea(flat)
    positive = [
        "simulation.duration_s", "simulation.dt_s", "quadrotor.mass_kg", "quadrotor.gravity_m_per_s2",
        "wind.airspeed_mps", "saturation.torque_max_N_m", "initial.hover_height_m",
        "controller.estimates.mass_kg", "controller.rpc.max_tilt_rad", "mission.descent_trigger_time_s",
        "mission.dwell_tolerance_m", "mission.dwell_timeout_s",
    ]
    positive += [k for k in flat if k.startswith(("controller.rpc.k", "controller.rpc.beta", "controller.rac."))]
    positive += ["controller.rpc.omega_n", "controller.rpc.damping_ratio"]
    for key in positive:
        _require(flat[key] > 0, key, f"must be positive; got {flat[key]}")
    vectors = ["quadrotor.inertia_kg_m2", "vessel.inertia", "wind.length_scale_m", "controller.estimates.inertia_kg_m2"]
    for key in vectors:
        _require(all(v > 0 for v in flat[key]), key, f"must have positive entries; got {flat[key]}")
    for key in ["quadrotor.drag_N_s_per_m", "quadrotor.rot_drag_N_m_s_per_rad", "vessel.damping"]:
        _require(all(v >= 0 for v in flat[key]), key, f"must have non-negative entries; got {flat[key]}")
    for key in ["wind.sigma", "wind.noise_intensity", "touchdown.z_touchdown_m",
                "controller.estimates.force_bound", "controller.estimates.torque_bound"]:
        _require(flat[key] >= 0, key, f"must be non-negative; got {flat[key]}")
    for key in ["landing_criteria.pad_radius_m", "landing_criteria.max_vertical_speed_mps",
                "landing_criteria.max_relative_tilt_deg", "landing_criteria.max_deck_inclination_deg",
                "mission.quiescence_threshold", "mission.quiescence_heave_rate_mps", "mission.quiescence_angle_rad",
                "mission.quiescence_rate_radps"]:
        _require(flat[key] > 0, key, f"must be positive; got {flat[key]}")
    _require(flat["mission.quiescence_time_s"] >= 0, "mission.quiescence_time_s", "must be non-negative")
    _validate_prediction(flat)
    _require(flat["simulation.record_every"] >= 1, "simulation.record_every", "must be at least 1")
    _require(flat["mission.dwell_time_s"] >= 0, "mission.dwell_time_s", "must be non-negative")
    for key in ["dispersion.mass_fraction", "dispersion.inertia_fraction", "dispersion.drag_fraction",
                "dispersion.rot_drag_fraction"]:
        _require(0 <= flat[key] < 1, key, f"must be in [0, 1); got {flat[key]}")
    _require(flat["sweep.samples"] >= 1, "sweep.samples", f"must be at least 1; got {flat['sweep.samples']}")
    _require(flat["sweep.chunk_size"] >= 1, "sweep.chunk_size", f"must be at least 1; got {flat['sweep.chunk_size']}")
    _require(flat["controller.rpc.max_tilt_rad"] < math.pi / 2, "controller.rpc.max_tilt_rad",
             "must be below pi/2 rad")
    dt, duration = flat["simulation.dt_s"], flat["simulation.duration_s"]
    _require(dt <= duration, "simulation.dt_s", f"({dt} s) must not exceed simulation.duration_s ({duration} s)")
    lo, hi = flat["saturation.thrust_min_N"], flat["saturation.thrust_max_N"]
    _require(lo < hi, "saturation.thrust_min_N", f"({lo}) must be below saturation.thrust_max_N ({hi})")
    weight = flat["quadrotor.mass_kg"] * flat["quadrotor.gravity_m_per_s2"]
    _require(lo < weight < hi, "saturation.thrust_max_N",
             f"bounds [{lo}, {hi}] N must contain the hover thrust {weight:.3g} N")
    _require(flat["touchdown.z_touchdown_m"] < flat["initial.hover_height_m"], "touchdown.z_touchdown_m",
             "must be below initial.hover_height_m")
    validate_controllers(config)
    validate_vehicle(config)
    validate_wind_over_deck(config)
    if flat["touchdown.model"] == "contact":
        validate_contact(config)
    validate_sensing(config)


def validate_wind_over_deck(config: Config) -> None:
    """``wind.model = "airspeed"`` and ``[airwake]``: speeds, angles, heights, the airwake table (one-line errors)."""
    flat = _flatten(config)
    if flat["wind.model"] != "airspeed":
        _require(flat["airwake.model"] == "none", "airwake.model", 'needs wind.model = "airspeed"')
        _require(not flat["landing_criteria.turbulence"], "landing_criteria.turbulence",
                 'needs wind.model = "airspeed" (the paper\'s wind has no speed in m/s to judge sigma_w on)')
        return
    _require(flat["landing_criteria.max_sigma_w_mps"] > 0, "landing_criteria.max_sigma_w_mps",
             f"must be positive; got {flat['landing_criteria.max_sigma_w_mps']}")
    _require(flat["landing_criteria.sigma_w_height_m"] >= 0, "landing_criteria.sigma_w_height_m",
             f"must be non-negative; got {flat['landing_criteria.sigma_w_height_m']}")
    for key in ("wind.speed_kt", "wind.speed_mps"):
        _require(flat[key] >= 0, key, f"must be non-negative (a wind-over-deck speed); got {flat[key]}")
    direction = flat["wind.relative_direction_deg"]
    _require(0 <= direction < 360, "wind.relative_direction_deg", f"must be in [0, 360) deg; got {direction}")
    for key in ("wind.reference_height_m", "wind.deck_height_m", "wind.air_density_kg_m3"):
        _require(flat[key] > 0, key, f"must be positive; got {flat[key]}")
    _require(0 <= flat["wind.profile_exponent"] < 1, "wind.profile_exponent",
             f"must be in [0, 1); got {flat['wind.profile_exponent']}")
    h = flat["wind.turbulence_height_m"]
    _require(3.048 <= h <= 304.8, "wind.turbulence_height_m",
             f"must be in [3.048, 304.8] m (10 to 1000 ft, MIL-F-8785C's low altitude); got {h}")
    _require(flat["wind.rotor_drag_coefficient"] >= 0, "wind.rotor_drag_coefficient", "must be non-negative")
    _require(all(v >= 0 for v in flat["wind.body_drag_area_m2"]) and len(flat["wind.body_drag_area_m2"]) == 3,
             "wind.body_drag_area_m2", f"must be 3 non-negative entries; got {flat['wind.body_drag_area_m2']}")
    model = flat["airwake.model"]
    _require(model != "sfs2", "airwake.model",
             '"sfs2" is not available: the SFS2 magnitudes could not be read from a citable source in this build '
             '(docs/model/wind-over-deck.md); give your own airwake.model = "table"')
    if model == "table":
        from landing_jax.physics.wind_over_deck import load_table

        _require(bool(flat["airwake.table"]), "airwake.table", 'must name a table under airwake.model = "table"')
        try:
            table = load_table(flat["airwake.table"])
        except ValueError as exc:
            raise ConfigError(f"config key 'airwake.table' {exc}") from None
        angles = table["angle_deg"]
        _require(angles[0] <= direction <= angles[-1], "wind.relative_direction_deg",
                 f"({direction} deg) lies outside the airwake table's angles [{angles[0]:g}, {angles[-1]:g}] deg")
        u = flat["vessel.forward_speed_mps"]
        lo, hi = table.get("ship_speed_min_mps", -math.inf), table.get("ship_speed_max_mps", math.inf)
        _require(lo <= u <= hi, "vessel.forward_speed_mps",
                 f"({u} m/s) lies outside the airwake table's ship speeds [{lo:g}, {hi:g}] m/s")
        for key in ("airwake.length_scale_m",):
            _require(flat[key] > 0, key, f"must be positive; got {flat[key]}")


def validate_contact(config: Config) -> None:
    """``[touchdown]`` under ``model = "contact"`` (docs/model/contact.md): signs and the friction range, and a gear
    whose feet lie below the centre of mass with a support polygon that contains it (one-line errors)."""
    from landing_jax.physics.contact import edge_distances

    flat = _flatten(config)
    for key in ("touchdown.stiffness_N_per_m", "touchdown.friction_velocity_mps", "touchdown.hold_s",
                "touchdown.secure_speed_mps", "touchdown.bounce_limit_m", "touchdown.slide_limit_m",
                "touchdown.deck_radius_m"):
        _require(flat[key] > 0, key, f"must be positive; got {flat[key]}")
    for key in ("touchdown.damping_N_s_per_m", "touchdown.thrust_ramp_s", "touchdown.securing_force_N",
                "touchdown.securing_delay_s", "touchdown.secure_time_s"):
        _require(flat[key] >= 0, key, f"must be non-negative; got {flat[key]}")
    _require(0 <= flat["touchdown.friction"] <= 2, "touchdown.friction",
             f"must be in [0, 2]; got {flat['touchdown.friction']}")
    _require(flat["touchdown.substeps"] >= 0, "touchdown.substeps",
             f"must be 0 (automatic) or a positive number of substeps; got {flat['touchdown.substeps']}")
    feet = gear_feet(config)
    _require(all(z < 0 for _, _, z in feet), "touchdown.feet_z_m",
             f"must place every foot below the centre of mass (z < 0); got {[f[2] for f in feet]}")
    edges = edge_distances(feet)
    _require(len(edges) >= 3 and min(edges) > 1e-3, "touchdown.feet_x_m",
             "with touchdown.feet_y_m: the feet do not form a support polygon around the centre of mass "
             f"(x {[f[0] for f in feet]}, y {[f[1] for f in feet]})")


def gear_feet(config: Config) -> tuple[tuple[float, float, float], ...]:
    """The four feet (x, y, z) of ``[touchdown]`` (body frame, m): ``feet_x_m``/``feet_y_m``/``feet_z_m``, or the
    vehicle preset's gear (``VehicleSpec.gear_feet``, airframe/presets.py ``GEAR_FEET``) when all three are 0."""
    t = config["touchdown"]
    xs, ys, zs = t["feet_x_m"], t["feet_y_m"], t["feet_z_m"]
    if all(v == 0 for v in (*xs, *ys, *zs)):
        from landing_jax.airframe.spec import vehicle_spec

        return vehicle_spec(config).gear_feet
    return tuple((float(x), float(y), float(z)) for x, y, z in zip(xs, ys, zs))


def validate_sensing(config: Config) -> None:
    """``[sensing]``: the sensors resolve against the control rate and the horizon (``sensors.spec``)."""
    from landing_jax.airframe.spec import vehicle_spec
    from landing_jax.sensors.spec import sensing_spec

    sensing_spec(config, vehicle_spec(config).period_steps)


def validate_vehicle(config: Config) -> None:
    """``[vehicle]`` and ``[control]``: the airframe resolves (``airframe.spec.vehicle_spec``, one-line errors)."""
    from landing_jax.airframe.spec import vehicle_spec

    vehicle_spec(config)


# Baseline gains that must be positive (divisors, bandwidths, the model); the others must be non-negative.
_POSITIVE_GAINS = {
    "pid": ("kp_vel_xy", "kp_vel_z", "kp_rate", "derivative_cutoff_radps", "max_tilt_rad", "max_rate_radps",
            "max_velocity_xy", "max_velocity_z", "descent_speed_mps", "mass_kg", "inertia_kg_m2"),
    "geometric": ("k_x", "k_v", "k_R", "k_W", "max_tilt_rad", "descent_speed_mps", "mass_kg", "inertia_kg_m2"),
}


def validate_controllers(config: Config) -> None:
    """``controller.approach`` / ``controller.descent`` name registered controllers that fly that phase;
    the built-in baselines' gains are in range."""
    from landing_jax.control import registry

    known = registry.names()
    for slot, phase in (("approach", "approach"), ("descent", "descent")):
        name = config["controller"][slot]
        key = f"controller.{slot}"
        _require(name in known, key, f"must be a registered controller ({', '.join(known)}); got {name!r}")
        _require(phase in registry.get(name).phases, key,
                 f"names controller '{name}', which does not fly the {phase} (it flies: "
                 f"{', '.join(registry.get(name).phases)})")
        table = config["controller"].get(name)
        if name not in ("rpc", "rac"):
            _require(isinstance(table, dict), key, f"names controller '{name}', which has no [controller.{name}] "
                     "gain table")
            registry.check_gains(name, registry.get(name).gains_type, table)
        for gain, value in (table.items() if name in _POSITIVE_GAINS else ()):
            values = value if isinstance(value, list) else [value]
            positive = gain in _POSITIVE_GAINS[name]
            _require(all(v > 0 if positive else v >= 0 for v in values), f"controller.{name}.{gain}",
                     f"must be {'positive' if positive else 'non-negative'}; got {value}")
        if name in _POSITIVE_GAINS:
            _require(table["max_tilt_rad"] < math.pi / 2, f"controller.{name}.max_tilt_rad", "must be below pi/2 rad")


def _validate_prediction(flat: dict[str, Any]) -> None:
    """The look-ahead triggers' keys (``mission.prediction_*``, docs/model/prediction.md), when a mission's trigger
    reads them ("predicted", "oracle"; set elsewhere they are refused as unread)."""
    if flat["simulation.mode"] != "mission" or flat["mission.descent_trigger"] not in ("predicted", "oracle"):
        return
    dt, interval = flat["simulation.dt_s"], flat["mission.prediction_interval_s"]
    _require(interval > 0, "mission.prediction_interval_s", f"must be positive; got {interval}")
    steps = interval / dt
    _require(abs(steps - round(steps)) < 1e-6 * max(1.0, steps) and round(steps) >= 1, "mission.prediction_interval_s",
             f"({interval} s) must be a whole number of simulation.dt_s steps ({dt} s)")
    order = flat["mission.prediction_order"]
    _require(order >= 1, "mission.prediction_order", f"must be at least 1; got {order}")
    window = flat["mission.prediction_window_s"]
    _require(window > 0, "mission.prediction_window_s", f"must be positive; got {window}")
    samples = int(window / interval + 1e-9)
    _require(samples >= 3 * order, "mission.prediction_window_s",
             f"({window} s = {samples} samples of {interval} s) is too short for the model order "
             f"mission.prediction_order = {order}: it must hold at least 3 x {order} = {3 * order} samples")
    horizon = flat["mission.prediction_horizon_s"]
    _require(horizon > 0, "mission.prediction_horizon_s", f"must be positive; got {horizon}")
    _require(horizon <= window, "mission.prediction_horizon_s",
             f"({horizon} s) must not exceed the window mission.prediction_window_s ({window} s)")
    _require(flat["mission.prediction_descent_speed_mps"] > 0, "mission.prediction_descent_speed_mps",
             f"must be positive; got {flat['mission.prediction_descent_speed_mps']}")
    _require(flat["mission.prediction_hold_s"] >= 0, "mission.prediction_hold_s",
             f"must be non-negative; got {flat['mission.prediction_hold_s']}")


def _validate_sea(flat: dict[str, Any]) -> None:
    """The spectral sea's keys (physics/seas.py) and the deck offset; checked whatever the sea model."""
    for key in ("vessel.significant_wave_height_m", "vessel.peak_period_s"):
        _require(flat[key] >= 0, key, f"must be non-negative (0 = from vessel.sea_state); got {flat[key]}")
    gamma = flat["vessel.jonswap_gamma"]
    _require(1.0 <= gamma <= 10.0, "vessel.jonswap_gamma", f"must be in [1, 10] (1 = Pierson-Moskowitz); got {gamma}")
    heading = flat["vessel.wave_heading_deg"]
    _require(0.0 <= heading < 360.0, "vessel.wave_heading_deg", f"must be in [0, 360) deg; got {heading}")
    _require(flat["vessel.spreading_s"] >= 0, "vessel.spreading_s",
             f"must be non-negative (0 = long-crested); got {flat['vessel.spreading_s']}")
    k = flat["vessel.wave_components"]
    _require(1 <= k <= 4096, "vessel.wave_components", f"must be in 1..4096; got {k}")
    _require(flat["vessel.forward_speed_mps"] >= 0, "vessel.forward_speed_mps",
             f"must be non-negative; got {flat['vessel.forward_speed_mps']}")
    _require(all(abs(c) <= 200.0 for c in flat["vessel.deck_offset_m"]), "vessel.deck_offset_m",
             f"entries must be within 200 m of the reference point; got {flat['vessel.deck_offset_m']}")
    tp = flat["vessel.peak_period_s"]
    if flat["vessel.sea_model"] == "spectrum" and tp > 0:  # the highest component must be resolved by the step
        _require(tp >= 40.0 * flat["simulation.dt_s"], "vessel.peak_period_s",
                 f"({tp} s) must be at least 40 steps (simulation.dt_s = {flat['simulation.dt_s']} s)")
    if flat["vessel.rao_file"]:
        from landing_jax.physics.rao import RAOError, load_rao

        try:
            load_rao(flat["vessel.rao_file"])
        except RAOError as err:
            raise ConfigError(f"config key 'vessel.rao_file': {err}") from None


# The gain conditions of the stability theorems: (controller, theorem, gain a, gain b, offset) reads
# 2 a > b + offset (Theorem 1 for the RPC, eqs. (10)-(28); Theorem 2 for the RAC, eqs. (35)-(47)).
STABILITY_CONDITIONS: tuple[tuple[str, int, str, str, float], ...] = (
    ("rpc", 1, "k2", "kc1", 0.0), ("rpc", 1, "k4", "kc3", 0.0),
    ("rpc", 1, "kc2", "kc1", 1.0), ("rpc", 1, "kc4", "kc3", 1.0),
    ("rac", 2, "k6", "kc5", 0.0), ("rac", 2, "k8", "kc7", 0.0),
    ("rac", 2, "kc6", "kc5", 1.0), ("rac", 2, "kc8", "kc7", 1.0),
)


def stability_violations(config: Config) -> list[str]:
    """The gain conditions of Theorems 1 (RPC) and 2 (RAC) that ``config`` breaks, one line each.

    Checks ``2 k2 > kc1``, ``2 k4 > kc3``, ``2 kc2 > kc1 + 1``, ``2 kc4 > kc3 + 1`` (RPC) and
    ``2 k6 > kc5``, ``2 k8 > kc7``, ``2 kc6 > kc5 + 1``, ``2 kc8 > kc7 + 1`` (RAC), for both controllers
    whatever ``simulation.mode`` is, when ``controller.approach`` is "rpc" (``controller.descent`` "rac").
    Pure: reads ``config["controller"]`` only; an empty list means
    every condition holds.
    """
    out = []
    selected = {config["controller"].get("approach", "rpc"), config["controller"].get("descent", "rac")}
    for ctrl, theorem, a, b, offset in STABILITY_CONDITIONS:
        if ctrl not in selected:  # the theorems say nothing about another controller
            continue
        gains = config["controller"][ctrl]
        va, vb = float(gains[a]), float(gains[b])
        if not 2.0 * va > vb + offset:
            rhs = f"{b} + {offset:g}" if offset else b
            out.append(f"config key 'controller.{ctrl}.{a}' breaks the stability condition 2 {a} > {rhs} of "
                       f"Theorem {theorem} (2 * {va:g} = {2.0 * va:g}, {rhs} = {vb + offset:g})")
    return out


def to_toml(tree: Mapping[str, Any], header: str = "") -> str:
    """TOML text of a nested mapping (``tomli_w``, the writer that pairs with ``tomllib``); ``header`` lines
    are written first as comments."""
    import tomli_w

    comments = "".join(f"# {line}\n" if line else "#\n" for line in header.splitlines())
    return comments + ("\n" if comments else "") + tomli_w.dumps(tree)


def config_hash(config: Config) -> str:
    """A short, stable hash of a configuration (sorted-key JSON, SHA-256)."""
    return hashlib.sha256(json.dumps(config, sort_keys=True).encode()).hexdigest()[:16]


def get(config: Config, dotted: str) -> Any:
    """Read one value by its dotted key."""
    node: Any = config
    for part in dotted.split("."):
        node = node[part]
    return node
