"""Reading an envelope's ``envelope.csv`` (written by ``montecarlo.envelope.write_envelope_csv``), for the
envelope itself and for ``plotting.envelope`` (which redraws a directory's maps); imports nothing of the package.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path


def read_envelope_csv(path: str | Path) -> tuple[list[str], list[dict[str, float]]]:
    """``(columns, rows)`` of an ``envelope.csv``, every value a float (NaN where empty)."""
    with open(path, newline="") as handle:
        reader = csv.DictReader(handle)
        rows = [{k: (float(v) if v != "" else math.nan) for k, v in r.items()} for r in reader]
        return list(reader.fieldnames or []), rows
