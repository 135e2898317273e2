"""Provenance recorded in every result file, and atomic file writes."""

from __future__ import annotations

import json
import os
import platform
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
    """Seed, dtype, step, model options, versions, the random-number settings and a config hash.

    ``jax_default_prng_impl`` and ``jax_threefry_partitionable`` are the JAX settings the random numbers
    depend on (pinned at import, ``landing_jax.PRNG_SETTINGS``); ``random_dtype`` is the dtype every
    random number is drawn in, whatever the run's dtype.
    """
    from landing_jax.closed_loop import RANDOM_DTYPE

    return {
        "landing_jax_version": __version__,
        "jax_version": jax.__version__,
        "jaxlib_version": _jaxlib_version(),
        "numpy_version": np.__version__,
        "python_version": platform.python_version(),
        "backend": jax.default_backend(),
        "device_count": jax.device_count(),
        "seed": config["simulation"]["seed"],
        "dtype": config["simulation"]["dtype"],
        "dt_s": config["simulation"]["dt_s"],
        "options": {k: config["options"][k] for k in OPTION_KEYS},
        "config_hash": cfg.config_hash(config),
        "jax_default_prng_impl": str(jax.config.jax_default_prng_impl),
        "jax_threefry_partitionable": bool(jax.config.jax_threefry_partitionable),
        "random_dtype": str(np.dtype(RANDOM_DTYPE)),
        "jax_enable_x64": bool(jax.config.jax_enable_x64),
    }


def _jaxlib_version() -> str | None:
    try:
        import jaxlib

        return jaxlib.__version__
    except (ImportError, AttributeError):  # pragma: no cover
        return None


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
        _fsync_directory(path.parent)
    finally:
        if tmp.exists():
            tmp.unlink()


def _fsync_directory(directory: Path) -> None:
    """Make a rename durable (POSIX); a no-op where directories cannot be opened."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:  # pragma: no cover
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)


def atomic_write_text(path: str | Path, text: str) -> None:
    """``atomic_write`` of a UTF-8 text."""
    atomic_write(path, lambda handle: handle.write(text.encode()))


def atomic_write_json(path: str | Path, data: Any) -> None:
    """``atomic_write`` of indented JSON."""
    atomic_write_text(path, json.dumps(data, indent=2) + "\n")
