"""Provenance recorded in every result file, and atomic file writes."""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

import jax
import numpy as np

from landing_jax import __version__
from landing_jax import config as cfg

OPTION_KEYS = ("wave_amplitude", "zero_mean_rates", "centre_wave_displacement", "turbulence_coupling",
               "disturbance_adaptation")


def run_metadata(config: cfg.Config) -> dict[str, Any]:
    """Seed, dtype, step, model options, package versions, the PRNG implementation and a config hash."""
    return {
        "landing_jax_version": __version__,
        "jax_version": jax.__version__,
        "numpy_version": np.__version__,
        "seed": config["simulation"]["seed"],
        "dtype": config["simulation"]["dtype"],
        "dt_s": config["simulation"]["dt_s"],
        "options": {k: config["options"][k] for k in OPTION_KEYS},
        "config_hash": cfg.config_hash(config),
        "jax_default_prng_impl": str(jax.config.jax_default_prng_impl),
        "jax_threefry_partitionable": bool(jax.config.jax_threefry_partitionable),
    }


def atomic_write(path: str | Path, write: Callable[[IO[bytes]], None]) -> None:
    """Write a file through ``write(fileobj)`` into a temporary sibling, fsync it, then rename it.

    A reader never sees a half-written file: either the old one (or none) or the complete new one.
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        with open(tmp, "wb") as handle:
            write(handle)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def atomic_write_text(path: str | Path, text: str) -> None:
    """``atomic_write`` of a UTF-8 text."""
    atomic_write(path, lambda handle: handle.write(text.encode()))


def atomic_write_json(path: str | Path, data: Any) -> None:
    """``atomic_write`` of indented JSON."""
    atomic_write_text(path, json.dumps(data, indent=2) + "\n")
