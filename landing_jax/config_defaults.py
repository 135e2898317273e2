"""The built-in default configuration (the schema every configuration is checked against) and the gain
tables that registered controllers add to it; :class:`ConfigError`.

The lowest piece of the configuration: ``control.registry`` adds a controller's ``[controller.<name>]``
table here, and ``landing_jax.config`` (a layer above the controllers, since its validation reads the
registry) re-exports every name. Imports nothing of the package.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from importlib import resources
from typing import Any

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib  # type: ignore[no-redef]

Config = dict[str, Any]


class ConfigError(ValueError):
    """A configuration problem, with a one-line message naming the key."""


def _load_default() -> Config:
    text = resources.files("landing_jax").joinpath("defaults/default.toml").read_text()
    return tomllib.loads(text)


_DEFAULT = _load_default()


def default_config() -> Config:
    """Return a fresh copy of the built-in default configuration (Section 5.2 descent)."""
    return copy.deepcopy(_DEFAULT)


def _flatten(tree: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(_flatten(value, name + "."))
        else:
            flat[name] = value
    return flat


DEFAULT_KEYS = tuple(_flatten(_DEFAULT))
DEFAULT_SECTIONS = tuple(_DEFAULT)
# Tables of [controller] that are not a controller's gains.
CONTROLLER_SETTINGS = ("approach", "descent", "estimates")


def register_controller_table(name: str, defaults: Mapping[str, Any]) -> None:
    """Add the gain table ``[controller.<name>]`` of a registered controller to the configuration schema.

    Called by ``control.registry.register``; a table that exists already must have the same defaults.
    """
    global DEFAULT_KEYS
    table = _DEFAULT["controller"]
    if name in CONTROLLER_SETTINGS:
        raise ConfigError(f"controller name '{name}' is reserved")
    if name in table and table[name] != dict(defaults):
        raise ConfigError(f"config table 'controller.{name}' exists with other defaults")
    table[name] = copy.deepcopy(dict(defaults))
    DEFAULT_KEYS = tuple(_flatten(_DEFAULT))


def unregister_controller_table(name: str) -> None:
    """Remove a table added by :func:`register_controller_table`."""
    global DEFAULT_KEYS
    _DEFAULT["controller"].pop(name, None)
    DEFAULT_KEYS = tuple(_flatten(_DEFAULT))
