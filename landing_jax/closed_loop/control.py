"""Control stage: the registered controllers' laws (``control/registry.py``) for the phase being flown.

State: ``LoopState.approach`` and ``LoopState.descent``, the two phases' controllers' states; parameters: their
gains (``parameters.controller_gains``) and ``Params.bounds`` (eq. (9)). The paper's configuration evaluates the
laws continuously, inside every RK4 stage.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
from jax import Array

from landing_jax.closed_loop.parameters import controller_gains
from landing_jax.closed_loop.state import Settings, _zeros_like
from landing_jax.control import registry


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


def flow(settings: Settings, s: dict) -> dict:
    """Outputs ``command`` (the active law's ``registry.ControlOutput``), the controller slopes ``approach_dot``
    and ``descent_dot``, ``descending`` (bool, the descent law is active) and ``estimates`` (for
    ``Diagnostics``). ``s["law"]``: "rpc" (approach law only), "rac" (descent law only) or "mission" (both,
    selected by ``s["phase"]``)."""
    mode, y, params, meas = s["law"], s["y"], s["params"], s["estimate"]
    approach, descent = registry.get(settings.approach), registry.get(settings.descent)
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
        descending = s["phase"] == 1
        out = jax.tree_util.tree_map(lambda r, p: jnp.where(descending, r, p), out_r, out_p)
        # selected, not scaled by 0/1: a non-finite slope of the idle law must not leak in
        rpc_dot = jax.tree_util.tree_map(lambda x: jnp.where(descending, 0.0, x).astype(x.dtype), rpc_dot)
        rac_dot = jax.tree_util.tree_map(lambda x: jnp.where(descending, x, 0.0).astype(x.dtype), rac_dot)
    estimates = _estimates(approach, y.approach, descent, y.descent, descending, params.quad.gravity)
    return {"command": out, "approach_dot": rpc_dot, "descent_dot": rac_dot, "descending": descending,
            "estimates": estimates}


def held(settings: Settings, s: dict) -> dict:
    """The control stage of the vector field in discrete time (``Settings.discrete``): the output latched at the
    last control instant (``s["held"]``, a ``Held``) for the diagnostics; the controllers' states are not
    integrated by RK4 (``control_instant`` advances them), so their slopes are None."""
    h = s["held"]
    return {"command": h.output, "approach_dot": None, "descent_dot": None, "descending": s["phase"] == 1,
            "estimates": h.estimates}
