"""JAX's persistent compilation cache for the ``landing-jax`` command.

Every command compiles its closed-loop programs; a program depends on the static settings only (step,
horizon, dtype, options, batch shape), not on gains, seeds or sample counts, so a repeat run with new
array parameters can load the executable from disk instead of compiling it (docs/guide/cache.md). The
command turns the cache on by default in the platform's per-user cache directory
(``platformdirs.user_cache_dir("landing-jax")/jax``: ``~/.cache/landing-jax/jax`` on Linux).

Where (first match wins): the ``--cache-dir`` / ``--no-cache`` options of ``landing-jax``;
``LANDING_JAX_CACHE_DIR`` (``off`` disables); JAX's own ``JAX_COMPILATION_CACHE_DIR``; the default.
A loaded executable is the one that was compiled, so results are bit-identical to a fresh compile
(``tests/test_guard_rails.py``). The library itself (``import landing_jax``) never turns the cache on.

Beside JAX's cache, which still traces and lowers a program before it looks the executable up (about 2 s of
Python for the closed loop, every run), the command keeps the engine's executables themselves under
``executables/`` (``save_executable`` / ``load_executable``): a repeat run loads one without tracing. Its key
is everything the traced program depends on besides the engine's own key (settings, batch, parameter
shapes, devices): a digest of this package's source and data files, the jax, jaxlib and NumPy versions,
the host CPU's model and flags, every ``jax.config`` flag, ``XLA_FLAGS`` and the compiler options. Any change
is a miss; an entry that does not load is removed and the program compiled as usual; a directory that cannot
be written only skips storing.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import os
import pickle
import shutil
import zlib
from pathlib import Path
from typing import Any

ENV = "LANDING_JAX_CACHE_DIR"
OFF = ("off", "none", "0", "false", "no")


def default_dir() -> Path:
    """The per-user cache directory of this platform, ``.../landing-jax/jax``."""
    import platformdirs

    return Path(platformdirs.user_cache_dir("landing-jax")) / "jax"


def resolve(explicit: str | Path | None = None, disabled: bool = False) -> Path | None:
    """The cache directory a command uses, or None when the cache is off (see the module docstring)."""
    if disabled:
        return None
    for value in (explicit, os.environ.get(ENV), os.environ.get("JAX_COMPILATION_CACHE_DIR")):
        if value is None:
            continue
        text = str(value).strip()
        if not text or text.lower() in OFF:
            return None
        return Path(text).expanduser()
    return default_dir()


def enable(path: Path | None) -> None:
    """Point JAX's persistent compilation cache at ``path`` (None: leave JAX's settings alone)."""
    if path is None:
        return
    import jax

    global _EXECUTABLES_DIR
    path.mkdir(parents=True, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", str(path))
    _EXECUTABLES_DIR = path / EXECUTABLES


# ------------------------------------------------------------------------------------------------------
# The engine's executables, stored whole (no tracing on a repeat run).

EXECUTABLES = "executables"
_EXECUTABLES_DIR: Path | None = None  # set by ``enable``: the library alone stores nothing


@functools.lru_cache(maxsize=1)
def source_digest() -> str:
    """sha256 of every source and data file of the installed ``landing_jax`` package (paths and bytes)."""
    root = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for path in sorted(p for p in root.rglob("*") if p.is_file() and p.suffix in (".py", ".npz", ".toml")):
        digest.update(str(path.relative_to(root)).encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


@functools.lru_cache(maxsize=1)
def _host_cpu() -> str:
    """The host CPU's model and instruction-set flags (Linux ``/proc/cpuinfo``; else ``platform``): an XLA:CPU
    executable is compiled for the host's features, so a cache directory shared by different hosts keeps
    one entry per kind of CPU."""
    import platform

    try:
        lines = Path("/proc/cpuinfo").read_text().splitlines()
    except OSError:
        return f"{platform.machine()} {platform.processor()}"
    wanted = ("model name", "flags", "Features", "CPU part")
    return "\n".join(sorted({line for line in lines if line.split(":", 1)[0].strip() in wanted}))


def executable_key(parts: tuple) -> str:
    """The store's file name for an engine key ``parts`` (its repr), with everything else the traced
    program depends on (module docstring)."""
    import jax
    import jaxlib
    import numpy as np

    environment = (source_digest(), jax.__version__, jaxlib.__version__, np.__version__, _host_cpu(),
                   sorted((k, repr(v)) for k, v in jax.config.values.items()), os.environ.get("XLA_FLAGS", ""))
    return hashlib.sha256(repr((environment, parts)).encode()).hexdigest()


def store_enabled() -> bool:
    """Whether the executable store is on (the command's cache is; one process)."""
    if _EXECUTABLES_DIR is None:
        return False
    import jax

    return jax.process_count() == 1


def compile_fresh(build):
    """``build()`` (a compile) with JAX's persistent cache bypassed, for an executable to be stored: one that
    JAX loaded from its own cache does not serialise whole again (on the CPU, jax 0.10: the copy loads, then
    fails at its first call with "Function ... not found"). Uses JAX's private ``reset_cache``; where that is
    missing, ``build()`` through the cache. Returns (executable, whether it was compiled fresh)."""
    import jax

    try:
        from jax._src.compilation_cache import reset_cache
    except ImportError:
        return build(), False
    previous = jax.config.jax_enable_compilation_cache
    jax.config.update("jax_enable_compilation_cache", False)
    reset_cache()
    try:
        return build(), True
    finally:
        jax.config.update("jax_enable_compilation_cache", previous)
        reset_cache()


def load_executable(key: str, devices: list) -> Any | None:
    """The stored executable ``key`` loaded onto ``devices``, or None (store off, no entry, or an entry that
    does not load: then it is removed)."""
    if not store_enabled():
        return None
    path = _EXECUTABLES_DIR / f"{key}.bin"
    if not path.is_file():
        return None
    import jax
    from jax.experimental import serialize_executable

    try:
        payload, in_template, out_template = pickle.loads(zlib.decompress(path.read_bytes()))
        return serialize_executable.deserialize_and_load(
            payload, jax.tree_util.tree_structure(in_template), jax.tree_util.tree_structure(out_template),
            execution_devices=devices)
    except Exception:  # damaged, or written by another build or host: compile instead
        with contextlib.suppress(OSError):
            path.unlink(missing_ok=True)
        return None


def save_executable(key: str, compiled: Any) -> None:
    """Store a compiled engine executable under ``key`` (atomically; nothing when the store is off or the
    executable cannot be serialised)."""
    if not store_enabled():
        return
    import jax
    from jax.experimental import serialize_executable

    from landing_jax.provenance import atomic_write

    try:
        payload, in_tree, out_tree = serialize_executable.serialize(compiled)
    except (ValueError, NotImplementedError):
        return
    # the tree structures are not picklable; their classes are: keep a template with 0 for each leaf
    templates = tuple(jax.tree_util.tree_unflatten(t, [0] * t.num_leaves) for t in (in_tree, out_tree))
    blob = zlib.compress(pickle.dumps((payload, *templates), protocol=pickle.HIGHEST_PROTOCOL), 1)
    with contextlib.suppress(OSError):  # a read-only or full cache directory: the run goes on unstored
        _EXECUTABLES_DIR.mkdir(parents=True, exist_ok=True)
        atomic_write(_EXECUTABLES_DIR / f"{key}.bin", lambda handle: handle.write(blob))


def info(path: Path | None) -> dict:
    """``{"path", "enabled", "entries", "executables", "bytes"}`` of a cache directory (``entries`` counts
    every file, ``executables`` those of the executable store)."""
    if path is None:
        return {"path": None, "enabled": False, "entries": 0, "executables": 0, "bytes": 0}
    files = [p for p in path.rglob("*") if p.is_file()] if path.is_dir() else []
    stored = sum(1 for p in files if p.parent.name == EXECUTABLES and p.suffix == ".bin")
    return {"path": str(path), "enabled": True, "entries": len(files), "executables": stored,
            "bytes": sum(p.stat().st_size for p in files)}


def clear(path: Path | None) -> int:
    """Remove every entry of the cache directory; returns the bytes freed."""
    if path is None or not path.is_dir():
        return 0
    freed = info(path)["bytes"]
    for child in path.iterdir():
        if child.is_dir() and not child.is_symlink():
            shutil.rmtree(child)
        else:
            child.unlink()
    return freed
