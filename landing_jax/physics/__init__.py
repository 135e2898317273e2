"""Plant models: rotations, the quadrotor, the vessel under waves, and the wind."""
