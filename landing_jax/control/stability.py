"""The stability conditions of Theorems 1 (RPC) and 2 (RAC) on the paper's gains, and the projection
that enforces them.

Each condition ``2 a > b`` (or ``2 a > b + 1``) is enforced as ``a >= margin * b / 2``
(``margin * (b + 1) / 2``) by raising ``a``: the ``Controller.project`` of the RPC and the RAC
(``control.builtin``), applied by ``analysis.tuning`` after each step.
"""

from __future__ import annotations

# (gain raised by the projection, gain on the right, offset): 2 lhs > rhs + offset (Theorems 1 and 2)
STABILITY_CONDITIONS = (
    ("k2", "kc1", 0.0), ("k4", "kc3", 0.0), ("kc2", "kc1", 1.0), ("kc4", "kc3", 1.0),
    ("k6", "kc5", 0.0), ("k8", "kc7", 0.0), ("kc6", "kc5", 1.0), ("kc8", "kc7", 1.0),
)
MARGIN = 1.05


def project(values: dict[str, float], margin: float = MARGIN) -> dict[str, float]:
    """Raise gains so every stability condition holds with ``margin``; ``values`` maps paper names."""
    out = dict(values)
    for lhs, rhs, offset in STABILITY_CONDITIONS:
        if lhs in out and rhs in out:
            out[lhs] = max(out[lhs], margin * (out[rhs] + offset) / 2.0)
    return out


def satisfies_conditions(values: dict[str, float]) -> bool:
    """Whether every stability condition among ``values`` holds strictly, and all gains are positive."""
    ok = all(v > 0 for v in values.values())
    for lhs, rhs, offset in STABILITY_CONDITIONS:
        if lhs in values and rhs in values:
            ok &= 2 * values[lhs] > values[rhs] + offset
    return bool(ok)
