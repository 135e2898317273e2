"""The built-in controllers: the paper's RPC (approach) and RAC (descent), the cascaded PID and the
geometric SE(3) baselines (both phases): :data:`BUILTINS`, which the registry registers on first use."""

from __future__ import annotations

import jax.numpy as jnp

from landing_jax.control import geometric, pid
from landing_jax.control.interface import Controller, Measurements
from landing_jax.control.rac import RACGains, RACState, rac_law
from landing_jax.control.rpc import RPCGains, RPCState, rpc_law
from landing_jax.control.stability import project
from landing_jax.physics.vec3 import Vec3, vectors

_ESTIMATE_NAMES = ("mass_est", "drag_est", "rot_drag_est", "inertia_est", "force_bound", "torque_bound")


def _rpc_init(gains: RPCGains, est, meas: Measurements, bounds, phase: str) -> RPCState:
    """Section 5.1's initial estimates; the command filter (23) starts on the initial attitude command so
    that it has no start-up transient."""
    z3 = jnp.zeros_like(est.drag)
    state = vectors(RPCState(est.drag, est.mass, est.force_bound, z3, z3, z3, est.rot_drag, est.inertia,
                             est.torque_bound, z3))
    out, _ = rpc_law(state, meas.quad, meas.rel, gains, bounds, meas.gravity, meas.adapt_disturbance)
    return state._replace(filter_pos=out.desired_euler)


def _rpc_law(state, meas: Measurements, gains, bounds, phase: str):
    return rpc_law(state, meas.quad, meas.rel, gains, bounds, meas.gravity, meas.adapt_disturbance)


def _rac_init(gains: RACGains, est, meas: Measurements, bounds, phase: str) -> RACState:
    z1 = jnp.zeros_like(est.mass)
    z3 = jnp.zeros_like(est.drag)
    return vectors(RACState(est.drag[2], est.mass, est.force_bound, z1, est.rot_drag, est.inertia,
                            est.torque_bound, z3))


def _rac_law(state, meas: Measurements, gains, bounds, phase: str):
    return rac_law(state, meas.quad, meas.vessel, meas.rel, gains, bounds, meas.gravity, meas.adapt_disturbance)


def _rpc_estimates(state) -> dict:
    return {k: getattr(state, k) for k in _ESTIMATE_NAMES}


def _rac_estimates(state) -> dict:
    nan = jnp.full_like(state.drag_est, jnp.nan)  # RAC estimates only the z drag
    return {k: Vec3(nan, nan, state.drag_est) if k == "drag_est" else getattr(state, k) for k in _ESTIMATE_NAMES}


def _rpc_project(values: dict) -> dict:
    return project(values)


RPC = Controller(
    name="rpc", gains_type=RPCGains, defaults=None, init_state=_rpc_init, law=_rpc_law,
    fastest_mode=lambda gains, inertia, mass: gains.k4 / jnp.asarray(inertia)[0],
    estimates=_rpc_estimates, project=_rpc_project, phases=("approach",))
RAC = Controller(
    name="rac", gains_type=RACGains, defaults=None, init_state=_rac_init, law=_rac_law,
    fastest_mode=lambda gains, inertia, mass: gains.k8 / jnp.asarray(inertia)[0],
    estimates=_rac_estimates, project=_rpc_project, phases=("descent",))
PID = Controller(
    name="pid", gains_type=pid.PIDGains, defaults=None, init_state=pid.pid_init, law=pid.pid_law,
    fastest_mode=pid.pid_fastest_mode, project=pid.pid_project)
GEOMETRIC = Controller(
    name="geometric", gains_type=geometric.GeometricGains, defaults=None, init_state=geometric.geometric_init,
    law=geometric.geometric_law, fastest_mode=geometric.geometric_fastest_mode)
BUILTINS = (RPC, RAC, PID, GEOMETRIC)  # registered in this order by ``control.registry`` on first use
