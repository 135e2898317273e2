"""Environment stage: the sea (the vessel's motion under waves, eqs. (3)-(5)), the drone's motion relative to the
deck, and the wind (turbulence filters and their force and torque on the drone, Section 5, MODEL_NOTES 7-12).

State: ``LoopState.vessel`` (``VesselState``) and ``LoopState.wind`` (``wind.WindState``); parameters
``Params.vessel``, ``Params.wind`` and, under the spectral sea, ``Params.lines``.
"""

from __future__ import annotations

from landing_jax.closed_loop.state import Settings
from landing_jax.closed_loop.xla import materialize
from landing_jax.physics import wind
from landing_jax.physics.relative import relative_motion
from landing_jax.physics.rotations import euler_trig
from landing_jax.physics.vessel import nominal_acceleration, vessel_derivative


def flow(settings: Settings, s: dict) -> dict:
    """Outputs: ``trig`` (the attitudes' sines and cosines), ``v_bar``/``om_bar`` (the vessel's nominal
    accelerations, eq. (3)), ``rel`` (``physics.relative.RelativeMotion``, inertial frame, m, m/s, rad),
    ``force_dist`` (N) and ``torque_dist`` (N m), the wind's on the drone (body frame). The environment's
    slopes are ``slopes``, which the rigid-body stage evaluates after the drone's."""
    t, y, params, false = s["t"], s["y"], s["params"], s["false"]
    # computed once per stage, then read by every consumer (see materialize)
    trig = materialize((euler_trig(y.quad.euler), euler_trig(y.vessel.euler)), false)
    v_bar, om_bar = nominal_acceleration(t, y.vessel, params.vessel, s["wave"])
    rel = relative_motion(y.quad, y.vessel, v_bar, om_bar, trig=trig, deck_offset=settings.deck)
    v_bar, om_bar, rel = materialize((v_bar, om_bar, rel), false)
    force_dist, torque_dist = wind.disturbance(
        t, y.wind, params.wind, params.quad.drag, params.quad.rot_drag, settings.turbulence_coupling
    )
    return {"trig": trig, "v_bar": v_bar, "om_bar": om_bar, "rel": rel, "force_dist": force_dist,
            "torque_dist": torque_dist}


def slopes(settings: Settings, s: dict) -> dict:
    """The environment's slopes ``vessel_dot`` (eqs. (3)-(5)) and ``wind_dot`` (the turbulence filters)."""
    t, y, params, rel = s["t"], s["y"], s["params"], s["rel"]
    return {
        "vessel_dot": vessel_derivative(t, y.vessel, params.vessel, s["wave"], nominal=(s["v_bar"], s["om_bar"]),
                                        trig=rel.vessel_trig),
        "wind_dot": wind.wind_derivative(y.wind, params.wind, s["noise"]),
    }
