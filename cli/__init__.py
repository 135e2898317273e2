"""The ``landing-jax`` command line (typer)."""
