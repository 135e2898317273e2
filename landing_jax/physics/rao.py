"""Vessel response amplitude operators (RAOs): the table, its file formats and its interpolation.

A response amplitude operator gives, for a regular wave of frequency ``omega`` (rad/s) and heading
``beta`` (deg) and unit amplitude, the complex amplitude of the vessel's heave, roll and pitch. This
module is plain numpy: it runs when a run is set up (the seas model turns the table into per-component
amplitudes and phases once), never inside the jitted loop.

Conventions (also those of a user's file; docs/model/rao.md):

* Frame: the simulator's vessel body frame, x forward (bow), y to port, z up (right-handed; the
  inertial frame is z up, ``physics/rotations.py``). The reference point is the centre of gravity (CoG);
  the wave elevation is taken at its horizontal position ``x = y = 0``.
* DOFs, in this order (:data:`RAO_DOFS`): heave ``z`` (m, positive up), roll ``phi`` (rad, positive
  about +x: port side up, starboard down), pitch ``theta`` (rad, positive about +y: bow down). These are
  the signs of the Euler angles ``[phi, theta, psi]`` of ``rotation(eta)`` = ``R_t`` (its third row
  ``[-sin theta, cos theta sin phi, cos theta cos phi]``: a positive ``theta`` lowers the bow, a positive
  ``phi`` raises the port side).
* Heading: the direction the waves come FROM, relative to the bow, deg in [0, 360): 0 = head seas
  (waves from ahead, travelling towards -x), 90 = beam seas from starboard (travelling towards +y),
  180 = following seas, 270 = beam seas from port.
* Phase, time convention ``e^{+i omega t}``: with the wave elevation at the reference point
  ``Re{a e^{i(omega t + eps)}}``, DOF ``j`` moves as ``Re{A_j e^{i phi_j} a e^{i(omega t + eps)}}`` with
  ``A_j`` = ``amplitude[..., j]`` (m/m or rad/m) and ``phi_j`` = ``phase_rad[..., j]``. A positive phase is
  a lead on the wave elevation. (Capytaine and WAMIT use ``e^{-i omega t}``: the conversion conjugates.)
* Frequency: the wave (absolute) frequency of a vessel at zero forward speed, where it equals the
  encounter frequency.

File formats (:func:`load_rao`, :func:`save_rao`; a user's own WAMIT or Capytaine table, converted to
these conventions, is loaded with ``vessel.rao_file``):

* ``.npz``: arrays ``frequency_radps`` (F,), ``heading_deg`` (H,), ``amplitude`` (F, H, 3),
  ``phase_rad`` (F, H, 3), optional ``name`` (a string) and optional ``dofs`` (must be
  ``["heave", "roll", "pitch"]`` when present).
* ``.csv``: a header line with the five columns ``frequency_radps,heading_deg,dof,amplitude,phase_rad``
  (any order), one row per frequency, heading and DOF (``dof`` is ``heave``, ``roll`` or ``pitch``), the
  full grid, every combination once, rows in any order. Lines starting with ``#`` are comments;
  ``# name: TEXT`` gives the table's name.
"""

from __future__ import annotations

import csv
from importlib import resources
from pathlib import Path
from typing import NamedTuple

import numpy as np

RAO_DOFS = ("heave", "roll", "pitch")
CSV_COLUMNS = ("frequency_radps", "heading_deg", "dof", "amplitude", "phase_rad")
DEFAULT_RAO_FILE = "box_hull_rao.npz"


class RAOError(ValueError):
    """A malformed response-operator table; the message is one line naming the file and the problem."""


class RAOTable(NamedTuple):
    """Response amplitude operators of heave, roll and pitch (conventions in the module docstring).

    frequency_radps: (F,) wave frequency, rad/s, strictly increasing, > 0.
    heading_deg: (H,) wave heading (direction the waves come from, 0 = head seas, 90 = beam seas from
        starboard), deg, strictly increasing in [0, 360).
    amplitude: (F, H, 3) ``[heave m/m, roll rad/m, pitch rad/m]`` per metre of wave amplitude, >= 0.
    phase_rad: (F, H, 3) phase lead on the wave elevation at the reference point, rad (``e^{+i omega t}``).
    name: provenance (hull, solver, mesh), free text.
    """

    frequency_radps: np.ndarray
    heading_deg: np.ndarray
    amplitude: np.ndarray
    phase_rad: np.ndarray
    name: str


def rao_complex(table: RAOTable) -> np.ndarray:
    """The complex operators ``amplitude * exp(i phase)``, (F, H, 3)."""
    return table.amplitude * np.exp(1j * table.phase_rad)


def from_complex(frequency_radps, heading_deg, rao: np.ndarray, name: str) -> RAOTable:
    """An :class:`RAOTable` from complex operators ``rao`` (F, H, 3) in this module's conventions."""
    rao = np.asarray(rao, dtype=complex)
    return validate_rao(RAOTable(np.asarray(frequency_radps, dtype=float), np.asarray(heading_deg, dtype=float),
                                 np.abs(rao), np.angle(rao), str(name)), "table")


def validate_rao(table: RAOTable, source: str = "table") -> RAOTable:
    """Check shapes, ordering, ranges and finiteness; returns the table as float arrays.

    Raises:
        RAOError: ``"{source}: {problem}"``, one line.
    """
    def fail(problem: str):
        raise RAOError(f"{source}: {problem}")

    try:
        freq = np.asarray(table.frequency_radps, dtype=float)
        head = np.asarray(table.heading_deg, dtype=float)
        amp = np.asarray(table.amplitude, dtype=float)
        phase = np.asarray(table.phase_rad, dtype=float)
    except (TypeError, ValueError) as exc:
        fail(f"non-numeric operator data ({str(exc).splitlines()[0]})")
    if freq.ndim != 1 or freq.size < 2:
        fail(f"frequency_radps must be a 1-D array of at least 2 frequencies, got shape {freq.shape}")
    if head.ndim != 1 or head.size < 1:
        fail(f"heading_deg must be a 1-D array of at least 1 heading, got shape {head.shape}")
    shape = (freq.size, head.size, len(RAO_DOFS))
    for key, value in (("amplitude", amp), ("phase_rad", phase)):
        if value.shape != shape:
            fail(f"{key} must have shape (frequencies, headings, 3) = {shape}, got {value.shape}")
    for key, value in (("frequency_radps", freq), ("heading_deg", head), ("amplitude", amp), ("phase_rad", phase)):
        if not np.all(np.isfinite(value)):
            fail(f"{key} has non-finite values")
    if freq[0] <= 0.0 or np.any(np.diff(freq) <= 0.0):
        fail("frequency_radps must be positive and strictly increasing")
    if head[0] < 0.0 or head[-1] >= 360.0 or np.any(np.diff(head) <= 0.0):
        fail("heading_deg must be strictly increasing in [0, 360)")
    if np.any(amp < 0.0):
        fail("amplitude must be non-negative (put the sign in phase_rad)")
    return RAOTable(freq, head, amp, phase, str(table.name))


def _load_npz(path: Path) -> RAOTable:
    try:
        with np.load(path, allow_pickle=False) as data:
            keys = set(data.files)
            missing = [k for k in ("frequency_radps", "heading_deg", "amplitude", "phase_rad") if k not in keys]
            if missing:
                raise RAOError(f"{path}: missing array(s) {', '.join(missing)}")
            if "dofs" in keys:
                dofs = tuple(str(d) for d in np.atleast_1d(data["dofs"]))
                if dofs != RAO_DOFS:
                    raise RAOError(f"{path}: dofs must be {list(RAO_DOFS)}, got {list(dofs)}")
            name = str(data["name"]) if "name" in keys else path.name
            arrays = [data[k] for k in ("frequency_radps", "heading_deg", "amplitude", "phase_rad")]
    except RAOError:
        raise
    except Exception as exc:  # zip, pickle or format errors of a corrupt file
        detail = str(exc).splitlines()[0] if str(exc) else ""
        raise RAOError(f"{path}: not a readable .npz file ({type(exc).__name__}: {detail})") from None
    return RAOTable(*arrays, name)


def _load_csv(path: Path) -> RAOTable:
    try:
        lines = path.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise RAOError(f"{path}: cannot read ({type(exc).__name__})") from None
    name = path.name
    body = []
    for line in lines:
        stripped = line.strip()
        if stripped.startswith("#"):
            text = stripped.lstrip("#").strip()
            if text.lower().startswith("name:"):
                name = text[5:].strip()
        elif stripped:
            body.append(line)
    if not body:
        raise RAOError(f"{path}: no header line {','.join(CSV_COLUMNS)}")
    reader = csv.reader(body)
    header = [c.strip() for c in next(reader)]
    if sorted(header) != sorted(CSV_COLUMNS):
        raise RAOError(f"{path}: header must be the columns {','.join(CSV_COLUMNS)}, got {','.join(header)}")
    col = {c: header.index(c) for c in CSV_COLUMNS}
    rows = {}
    for lineno, row in enumerate(reader, start=2):
        if len(row) != len(CSV_COLUMNS):
            raise RAOError(f"{path}: data row {lineno} has {len(row)} fields, expected {len(CSV_COLUMNS)}")
        dof = row[col["dof"]].strip()
        if dof not in RAO_DOFS:
            raise RAOError(f"{path}: data row {lineno}: unknown dof {dof!r} (known: {', '.join(RAO_DOFS)})")
        try:
            f, h, a, p = (float(row[col[k]]) for k in ("frequency_radps", "heading_deg", "amplitude", "phase_rad"))
        except ValueError:
            raise RAOError(f"{path}: data row {lineno}: non-numeric value") from None
        key = (f, h, RAO_DOFS.index(dof))
        if key in rows:
            raise RAOError(f"{path}: data row {lineno}: duplicate frequency {f}, heading {h}, dof {dof}")
        rows[key] = (a, p)
    freqs = np.array(sorted({k[0] for k in rows}))
    heads = np.array(sorted({k[1] for k in rows}))
    amp = np.full((freqs.size, heads.size, 3), np.nan)
    phase = np.full_like(amp, np.nan)
    fi = {f: i for i, f in enumerate(freqs)}
    hi = {h: i for i, h in enumerate(heads)}
    for (f, h, j), (a, p) in rows.items():
        amp[fi[f], hi[h], j] = a
        phase[fi[f], hi[h], j] = p
    if len(rows) != amp.size:
        raise RAOError(f"{path}: incomplete grid: {len(rows)} rows for {freqs.size} frequencies x {heads.size} "
                       f"headings x 3 dofs = {amp.size}")
    return RAOTable(freqs, heads, amp, phase, name)


def load_rao(path: str | Path) -> RAOTable:
    """Load and validate an operator table from ``.npz`` or ``.csv`` (formats in the module docstring).

    Raises:
        RAOError: one line naming the file and the problem (missing file, unknown suffix, missing
            arrays or columns, wrong shapes, non-increasing frequency, heading outside [0, 360),
            non-finite values, negative amplitude, unknown dof).
    """
    path = Path(path)
    if not path.is_file():
        raise RAOError(f"{path}: no such operator file")
    suffix = path.suffix.lower()
    if suffix == ".npz":
        table = _load_npz(path)
    elif suffix == ".csv":
        table = _load_csv(path)
    else:
        raise RAOError(f"{path}: unknown operator file format {suffix!r} (use .npz or .csv)")
    return validate_rao(table, str(path))


def save_rao(table: RAOTable, path: str | Path, extra: dict | None = None) -> Path:
    """Write ``table`` as ``.npz`` or ``.csv`` (by suffix) in the format :func:`load_rao` reads.

    ``extra``: further named arrays stored in a ``.npz`` beside the table (diagnostics; the loader
    ignores them), not allowed for ``.csv``.
    """
    path = Path(path)
    table = validate_rao(table, str(path))
    suffix = path.suffix.lower()
    extra = dict(extra or {})
    if extra and suffix != ".npz":
        raise RAOError(f"{path}: extra arrays can only be stored in a .npz file")
    clash = set(extra) & {*RAOTable._fields, "dofs"}
    if clash:
        raise RAOError(f"{path}: extra arrays may not reuse the table's keys {sorted(clash)}")
    if suffix == ".npz":
        np.savez_compressed(path, frequency_radps=table.frequency_radps, heading_deg=table.heading_deg,
                            amplitude=table.amplitude, phase_rad=table.phase_rad, name=np.array(table.name),
                            dofs=np.array(RAO_DOFS), **{k: np.asarray(v) for k, v in extra.items()})
    elif suffix == ".csv":
        with path.open("w", newline="") as fh:
            fh.write(f"# name: {' '.join(table.name.splitlines())}\n")
            fh.write("# heave m/m, roll and pitch rad/m; phase rad, lead on the wave elevation at the CoG, e^{+iwt}\n")
            writer = csv.writer(fh)
            writer.writerow(CSV_COLUMNS)
            for i, f in enumerate(table.frequency_radps):
                for k, h in enumerate(table.heading_deg):
                    for j, dof in enumerate(RAO_DOFS):
                        writer.writerow([repr(float(f)), repr(float(h)), dof, repr(float(table.amplitude[i, k, j])),
                                         repr(float(table.phase_rad[i, k, j]))])
    else:
        raise RAOError(f"{path}: unknown operator file format {suffix!r} (use .npz or .csv)")
    return path


def default_rao() -> RAOTable:
    """The committed table of the default vessel (``landing_jax/data/box_hull_rao.npz``).

    A 20 m x 6 m x 1.5 m-draught box hull solved with Capytaine (``landing_jax/hydro.py``,
    ``landing-jax rao``; docs/model/rao.md).
    """
    ref = resources.files("landing_jax").joinpath("data", DEFAULT_RAO_FILE)
    with resources.as_file(ref) as path:
        return load_rao(path)


def interpolate_rao(table: RAOTable, frequency_radps, heading_deg) -> tuple[np.ndarray, np.ndarray]:
    """Operators at arbitrary frequencies and headings.

    The complex operator (real and imaginary parts) is interpolated linearly in heading (periodic: the
    interval from the last heading to the first + 360 deg closes the circle; a one-heading table is
    the same at every heading), then linearly in frequency. Outside the table's frequencies: below the
    lowest the operator is held at its lowest-frequency value; above the highest it is 0 (the vessel
    does not follow waves shorter than the table resolves; a frequency equal to the highest is in the
    table).

    Args:
        table: the operators.
        frequency_radps: (K,) wave frequencies, rad/s (a scalar is taken as (1,)).
        heading_deg: () or (K,) wave headings, deg, any real value (taken modulo 360).

    Returns:
        amplitude: (K, 3) ``[heave m/m, roll rad/m, pitch rad/m]``.
        phase: (K, 3) rad in (-pi, pi], the lead on the wave elevation (``e^{+i omega t}``).
    """
    freq = np.atleast_1d(np.asarray(frequency_radps, dtype=float))
    if freq.ndim != 1:
        raise ValueError(f"frequency_radps must be () or (K,), got shape {freq.shape}")
    head = np.broadcast_to(np.asarray(heading_deg, dtype=float), freq.shape)
    rao = rao_complex(table)  # (F, H, 3)
    nodes = table.heading_deg
    # heading: periodic linear interpolation
    if nodes.size == 1:
        by_heading = np.broadcast_to(rao[:, 0, :][:, None, :], (freq.size,) + rao[:, 0, :].shape)  # (K, F, 3)
        by_heading = np.moveaxis(by_heading, 0, 1)  # (F, K, 3)
    else:
        h = np.mod(head, 360.0)
        ext_nodes = np.concatenate([nodes, [nodes[0] + 360.0]])
        h = np.where(h < nodes[0], h + 360.0, h)  # into [nodes[0], nodes[0] + 360)
        upper = np.clip(np.searchsorted(ext_nodes, h, side="right"), 1, nodes.size)
        lower = upper - 1
        w = (h - ext_nodes[lower]) / (ext_nodes[upper] - ext_nodes[lower])  # (K,)
        upper_idx = np.mod(upper, nodes.size)
        by_heading = rao[:, lower, :] * (1.0 - w)[None, :, None] + rao[:, upper_idx, :] * w[None, :, None]  # (F, K, 3)
    # frequency: linear, held below the table, zero above it
    fnodes = table.frequency_radps
    fc = np.clip(freq, fnodes[0], fnodes[-1])
    upper = np.clip(np.searchsorted(fnodes, fc, side="right"), 1, fnodes.size - 1)
    lower = upper - 1
    w = (fc - fnodes[lower]) / (fnodes[upper] - fnodes[lower])  # (K,)
    k = np.arange(freq.size)
    value = by_heading[lower, k, :] * (1.0 - w)[:, None] + by_heading[upper, k, :] * w[:, None]  # (K, 3)
    value = np.where((freq > fnodes[-1])[:, None], 0.0, value)
    return np.abs(value), np.angle(value)

