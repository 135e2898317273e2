"""A small TOML writer for configurations (nested tables of numbers, booleans, strings and lists)."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import Any


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # a TOML basic string is a JSON string for our characters
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def dumps(tree: Mapping[str, Any], header: str = "") -> str:
    """TOML text of a nested mapping; ``header`` lines are written as comments first."""
    lines = [f"# {line}" if line else "#" for line in header.splitlines()]

    def table(node: Mapping[str, Any], prefix: str) -> None:
        scalars = {k: v for k, v in node.items() if not isinstance(v, Mapping)}
        if scalars:
            if prefix:
                lines.append(f"\n[{prefix}]")
            lines.extend(f"{k} = {_value(v)}" for k, v in scalars.items())
        for k, v in node.items():
            if isinstance(v, Mapping):
                table(v, f"{prefix}.{k}" if prefix else k)

    table(tree, "")
    return "\n".join(lines).lstrip("\n") + "\n"
