"""The sweep's error, shared by the driver (``montecarlo.driver``) and its Ray executor (``montecarlo.ray_sweep``)."""


class SweepError(RuntimeError):
    """A sweep that cannot start or continue (one-line message)."""
