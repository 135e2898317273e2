"""landing-jax: a batched, differentiable Monte-Carlo engine for autonomous vessel landing of a quadrotor.

Reproduces and extends "Saturated adaptive sliding mode control for autonomous vessel landing of a
quadrotor" (IET Control Theory & Applications, 2018). Frames: the inertial frame is z-up; relative
altitude ``z = z1 - z2`` is positive above the deck; Euler angles are roll-pitch-yaw.
"""

__version__ = "0.1.0"

import jax as _jax  # noqa: E402

# The random-number settings every result depends on, pinned to the values the results were made with
# (and recorded in every summary.json by ``landing_jax.provenance.run_metadata``): a change of JAX's
# defaults, or a JAX_* environment variable, cannot silently change the samples.
PRNG_SETTINGS = {"jax_default_prng_impl": "threefry2x32", "jax_threefry_partitionable": True}
for _name, _value in PRNG_SETTINGS.items():
    _jax.config.update(_name, _value)
