"""landing-jax: a batched, differentiable Monte-Carlo engine for autonomous vessel landing of a quadrotor.

Reproduces and extends "Saturated adaptive sliding mode control for autonomous vessel landing of a
quadrotor" (IET Control Theory & Applications, 2018). Frames: the inertial frame is z-up; relative
altitude ``z = z1 - z2`` is positive above the deck; Euler angles are roll-pitch-yaw.
"""

__version__ = "0.1.0"
