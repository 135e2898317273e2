"""The controller registry: controllers (``control.interface.Controller``) by name, the built-in ones
(``control.builtin``) registered on first use.

The closed loop evaluates one controller per phase: ``controller.approach`` (phase 0; "rpc" by default)
and ``controller.descent`` (phase 1; "rac" by default). The contract of a :class:`Controller` is in
``control.interface``, whose names this module re-exports.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from jax import Array

from landing_jax.config_defaults import ConfigError, register_controller_table, unregister_controller_table

# re-exported: the interface's names, where user code (examples/custom_controller.py) and the closed loop read them
from landing_jax.control.interface import PHASES as PHASES
from landing_jax.control.interface import Controller as Controller
from landing_jax.control.interface import Measurements as Measurements
from landing_jax.control.interface import nan_estimates as nan_estimates
from landing_jax.control.interface import phase_reference as phase_reference

_REGISTRY: dict[str, Controller] = {}
_BUILTINS_LOADED = False


class ControllerError(ValueError):
    """A controller definition or choice problem (a ``config.ConfigError`` subclass is raised to users)."""


def register(controller: Controller, replace: bool = False) -> Controller:
    """Add ``controller`` to the registry under ``controller.name`` and return it.

    A controller with ``defaults`` gets the configuration table ``[controller.<name>]`` with them (so
    ``--set controller.<name>.<gain>=...`` works). Raises ``config.ConfigError`` (one line) for a name
    already taken (unless ``replace``), a phase that is not "approach"/"descent", or defaults that miss
    or add a gain of ``gains_type``.
    """
    _load_builtins()
    name = controller.name
    if not name.isidentifier() or name in ("estimates", "approach", "descent"):
        raise ConfigError(f"controller name {name!r} must be an identifier other than estimates/approach/descent")
    if name in _REGISTRY and not replace:
        raise ConfigError(f"controller '{name}' is already registered")
    bad = [p for p in controller.phases if p not in PHASES]
    if bad or not controller.phases:
        raise ConfigError(f"controller '{name}': phases must be among {PHASES}, got {controller.phases!r}")
    if controller.defaults is not None:
        check_gains(name, controller.gains_type, controller.defaults)
        register_controller_table(name, dict(controller.defaults))
    _REGISTRY[name] = controller
    return controller


def unregister(name: str) -> None:
    """Remove a registered controller and its configuration table (tests, notebooks); built-ins stay."""
    if name in ("rpc", "rac", "pid", "geometric"):
        raise ConfigError(f"controller '{name}' is built in")
    controller = _REGISTRY.pop(name, None)
    if controller is not None and controller.defaults is not None:
        unregister_controller_table(name)


def check_gains(name: str, gains_type: type, values: Mapping[str, Any]) -> None:
    """Raise ``config.ConfigError`` if ``values`` misses a gain of ``gains_type`` or has one it does not know."""
    missing = [f for f in gains_type._fields if f not in values]
    if missing:
        raise ConfigError(f"controller '{name}' is missing gain '{missing[0]}' (config key "
                              f"'controller.{name}.{missing[0]}')")
    extra = [k for k in values if k not in gains_type._fields]
    if extra:
        raise ConfigError(f"controller '{name}' has no gain '{extra[0]}' (its gains: "
                              f"{', '.join(gains_type._fields)})")


def get(name: str) -> Controller:
    """The registered controller ``name``; ``config.ConfigError`` naming the known ones otherwise."""
    _load_builtins()
    if name not in _REGISTRY:
        raise ConfigError(f"unknown controller '{name}' (registered: {', '.join(sorted(_REGISTRY))})")
    return _REGISTRY[name]


def names() -> tuple[str, ...]:
    """Names of the registered controllers."""
    _load_builtins()
    return tuple(_REGISTRY)


def gains_from_table(controller: Controller, table: Mapping[str, Any], to_array: Callable[[Any], Array]) -> Any:
    """The gains NamedTuple of ``controller`` from its configuration table (every gain through ``to_array``)."""
    check_gains(controller.name, controller.gains_type, table)
    return controller.gains_type(**{f: to_array(table[f]) for f in controller.gains_type._fields})


def _load_builtins() -> None:
    global _BUILTINS_LOADED
    if not _BUILTINS_LOADED:
        _BUILTINS_LOADED = True
        from landing_jax.control import builtin

        for controller in builtin.BUILTINS:  # rpc, rac, pid, geometric
            register(controller)
