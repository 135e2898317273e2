"""Saturated adaptive sliding-mode controllers: RPC (approach, Section 4.1) and RAC (descent, Section 4.2)."""
