"""A test record to identify from: uniformly sampled time, input and output.

The input is taken as held between samples (zero-order hold), as a controller
or a data logger applies and records it; the record's first sample is the
steady state the process sat in before the test (see ``docs/identification.md``).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deadtime.errors import DeadtimeError

FloatArray = NDArray[np.float64]

# Sampling is uniform when every interval is within this share of the median one.
SAMPLING_TOLERANCE = 1e-3
MIN_SAMPLES = 20


@dataclass(frozen=True)
class Record:
    """Samples t_k = t_0 + k·dt of the process input u and output y."""

    t: FloatArray
    u: FloatArray
    y: FloatArray

    @property
    def dt(self) -> float:
        return float((self.t[-1] - self.t[0]) / (self.t.size - 1))

    @property
    def size(self) -> int:
        return int(self.t.size)


def check_record(t: ArrayLike, u: ArrayLike, y: ArrayLike, *, where: str = "data") -> Record:
    """A Record from arrays, or DeadtimeError naming what is wrong with them (samples
    counted from 1; in a CSV with a header, sample n is on line n + 1)."""
    arrays = []
    for name, values in (("time", t), ("input", u), ("output", y)):
        a = np.asarray(values, dtype=float)
        if a.ndim != 1:
            raise DeadtimeError(f"{where}: {name} must be one column of numbers")
        bad = np.flatnonzero(~np.isfinite(a))
        if bad.size:
            raise DeadtimeError(f"{where}: {name} has {bad.size} NaN or infinite value(s), the "
                                f"first at sample {bad[0] + 1}")
        arrays.append(a)
    t_a, u_a, y_a = arrays
    if not (t_a.size == u_a.size == y_a.size):
        raise DeadtimeError(f"{where}: time, input and output have different lengths "
                            f"({t_a.size}, {u_a.size}, {y_a.size})")
    if t_a.size < MIN_SAMPLES:
        raise DeadtimeError(f"{where}: {t_a.size} samples; at least {MIN_SAMPLES} are needed")
    steps = np.diff(t_a)
    if np.any(steps <= 0.0):
        k = int(np.flatnonzero(steps <= 0.0)[0])
        kind = "repeated" if steps[k] == 0.0 else "not increasing"
        raise DeadtimeError(f"{where}: time is {kind} at sample {k + 2} "
                            f"(t = {t_a[k]:g}, then {t_a[k + 1]:g})")
    typical = float(np.median(steps))
    off = np.abs(steps - typical) > SAMPLING_TOLERANCE * typical
    if off.any():
        k = int(np.flatnonzero(off)[0])
        raise DeadtimeError(f"{where}: sampling is not uniform: the interval before sample "
                            f"{k + 2} is {steps[k]:g} s, the typical one {typical:g} s "
                            "(resample the record to a fixed sample time first)")
    if np.ptp(u_a) == 0.0:
        raise DeadtimeError(f"{where}: the input is constant ({u_a[0]:g}): a record without an "
                            "input change has nothing to identify")
    return Record(t_a, u_a, y_a)


def load_csv(path: str | Path, *, time: str | None = None, input: str | None = None,
             output: str | None = None) -> Record:
    """Read a record from a CSV file with a header row.

    Columns are found by name (``time``/``input``/``output``); without names,
    ``t``, ``u``, ``y`` (or ``time``, ``input``, ``output``) if present, else the
    first three columns in that order.
    """
    where = str(path)
    try:
        with open(path, newline="") as handle:
            rows = list(csv.reader(handle))
    except UnicodeDecodeError:
        raise DeadtimeError(f"{where}: not a text CSV file") from None
    rows = [r for r in rows if any(cell.strip() for cell in r)]
    if not rows:
        raise DeadtimeError(f"{where}: the file is empty")
    header = [cell.strip() for cell in rows[0]]
    if all(_is_number(cell) for cell in header):
        raise DeadtimeError(f"{where}: the first row must name the columns (e.g. t,u,y)")
    index = {}
    for role, name, defaults, position in (("time", time, ("t", "time"), 0),
                                           ("input", input, ("u", "input"), 1),
                                           ("output", output, ("y", "output"), 2)):
        if name is not None:
            if name not in header:
                raise DeadtimeError(f"{where}: no column named {name!r} for the {role}; the "
                                    f"columns are {header}")
            index[role] = header.index(name)
            continue
        found = next((header.index(d) for d in defaults if d in header), None)
        if found is None:
            if len(header) < 3:
                raise DeadtimeError(f"{where}: need time, input and output columns; the "
                                    f"columns are {header}")
            found = position
        index[role] = found
    if len(set(index.values())) < 3:
        raise DeadtimeError(f"{where}: time, input and output must be different columns")
    columns: dict[str, list[float]] = {role: [] for role in index}
    for line, row in enumerate(rows[1:], start=2):
        for role, col in index.items():
            if col >= len(row):
                raise DeadtimeError(f"{where}: row {line} has {len(row)} field(s), no "
                                    f"{header[col]!r}")
            try:
                columns[role].append(float(row[col]))
            except ValueError:
                raise DeadtimeError(f"{where}: row {line}, column {header[col]!r}: "
                                    f"{row[col]!r} is not a number") from None
    return check_record(columns["time"], columns["input"], columns["output"], where=where)


def _is_number(text: str) -> bool:
    try:
        return math.isfinite(float(text)) or True
    except ValueError:
        return False
