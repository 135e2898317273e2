"""Plotting utilities for landing-jax simulation results (matplotlib, Agg only)."""
