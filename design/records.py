"""Voltage/displacement records: CSV files with a header row, `#` comment lines allowed.

The simulator writes `time_s,input_V,displacement_m`; measured records (such as
data/records/piezo_minor_loops_200Hz.csv, or a second one not shipped with the repository for
want of a licence) name their columns differently, so the reader takes the column names as
arguments.
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from design.errors import RecordError

TIME_COLUMN = "time_s"
INPUT_COLUMN = "input_V"
OUTPUT_COLUMN = "displacement_m"


@dataclass(frozen=True)
class Record:
    """One input/output record, sampled at `time` (s)."""

    time: np.ndarray
    input: np.ndarray
    output: np.ndarray
    input_name: str = INPUT_COLUMN
    output_name: str = OUTPUT_COLUMN

    @property
    def sample_time(self) -> float:
        """Median sample interval (s)."""
        return float(np.median(np.diff(self.time)))


def read_record(
    path: str | Path,
    input_column: str = INPUT_COLUMN,
    output_column: str = OUTPUT_COLUMN,
    time_column: str = TIME_COLUMN,
    min_samples: int = 10,
) -> Record:
    """Read a record; raise RecordError naming the file and column for any bad content.

    Parameters
    ----------
    path : str or Path
        CSV file: header row, `#` comment lines allowed.
    input_column, output_column, time_column : str
        Names of the input, output and time columns; values are taken as they are (the
        simulator's are V, m and s).
    min_samples : int
        Fewest data rows accepted.

    Returns
    -------
    Record
        time, input and output as float arrays, with the column names.
    """
    path = Path(path)
    if not path.is_file():
        raise RecordError(f"{path}: no such record file")
    with path.open(newline="") as handle:
        rows = csv.reader(line for line in handle if line.strip() and not line.lstrip().startswith("#"))
        try:
            header = [name.strip() for name in next(rows)]
        except StopIteration:
            raise RecordError(f"{path}: empty record (no header row)") from None
        wanted = [time_column, input_column, output_column]
        missing = [name for name in wanted if name not in header]
        if missing:
            raise RecordError(f"{path}: missing column(s) {missing}; the file has {header}")
        index = [header.index(name) for name in wanted]
        values = []
        for line_no, row in enumerate(rows, start=2):
            try:
                values.append([float(row[i]) for i in index])
            except (ValueError, IndexError):
                raise RecordError(f"{path}: data row {line_no} is not numeric in {wanted}: {row}") from None
    data = np.asarray(values, dtype=float).reshape(-1, 3)
    if len(data) < min_samples:
        raise RecordError(f"{path}: {len(data)} samples, at least {min_samples} are needed")
    for col, name in enumerate(wanted):
        bad = ~np.isfinite(data[:, col])
        if bad.any():
            raise RecordError(f"{path}: column {name!r} has {int(bad.sum())} NaN or inf value(s)")
    steps = np.diff(data[:, 0])
    if np.any(steps <= 0):
        row = int(np.flatnonzero(steps <= 0)[0]) + 1
        raise RecordError(f"{path}: column {time_column!r} is not strictly increasing "
                          f"(data row {row + 2}: {float(data[row, 0])!r} after {float(data[row - 1, 0])!r})")
    for col, other in ((1, 2), (2, 1)):
        change = unit_change(data[:, col], data[:, other])
        if change is not None:
            first, last, factor = change
            raise RecordError(f"{path}: column {wanted[col]!r} changes scale by a factor of {factor:.3g} between data "
                              f"rows {first + 2} and {last + 2} while {wanted[other]!r} does not: a mixture of "
                              "units (m and um, V and mV)? Convert the column to one unit")
    return Record(data[:, 0], data[:, 1], data[:, 2], input_column, output_column)


UNIT_JUMP = 100.0  # a level change this large, alone in one column, is taken for mixed units


def unit_change(values, reference) -> tuple[int, int, float] | None:
    """Where a column switches scale by UNIT_JUMP or more while the other column does not.

    The record is cut into up to 50 segments; a segment's level is its largest magnitude. A
    column has mixed units where its level changes between neighbouring segments by UNIT_JUMP
    or more (SI prefixes differ by 1000) while the reference column's level stays within a
    factor 3: a real change of excitation moves both columns.

    Parameters
    ----------
    values : numpy.ndarray
        The column checked.
    reference : numpy.ndarray
        Another column of the same record (the input for the output, and the reverse).

    Returns
    -------
    tuple of (int, int, float) or None
        (first, last) sample of the two segments, and the factor later / earlier; or None.
    """
    a, ref = np.abs(np.asarray(values, dtype=float)), np.abs(np.asarray(reference, dtype=float))
    edges = np.linspace(0, len(a), max(2, min(50, len(a) // 20)) + 1).astype(int)
    level = np.array([a[i:j].max() for i, j in zip(edges[:-1], edges[1:])])
    ref_level = np.array([ref[i:j].max() for i, j in zip(edges[:-1], edges[1:])])
    for k in range(len(level) - 1):
        if min(level[k], level[k + 1]) <= 0.0 or min(ref_level[k], ref_level[k + 1]) <= 0.0:
            continue
        factor = level[k + 1] / level[k]
        steady = abs(math.log10(ref_level[k + 1] / ref_level[k])) < math.log10(3.0)
        if steady and abs(math.log10(factor)) >= math.log10(UNIT_JUMP):
            return int(edges[k]), int(edges[k + 2] - 1), float(factor)
    return None


def write_record(path: str | Path, time, input_v, displacement_m, comment: str = "") -> Path:
    """Write `time_s,input_V,displacement_m` (SI units), with an optional `#` comment header.

    Values are written in the shortest form that reads back to the same double, so a model
    identified from the file equals one identified from the arrays.

    Parameters
    ----------
    path : str or Path
        CSV file to write; missing folders are made.
    time : array_like
        Sample times (s).
    input_v : array_like
        Input voltage (V).
    displacement_m : array_like
        Displacement (m).
    comment : str
        Text written as `#` lines above the header; none if empty.

    Returns
    -------
    Path
        The file written.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as handle:
        for line in comment.splitlines():
            handle.write(f"# {line}\n")
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow([TIME_COLUMN, INPUT_COLUMN, OUTPUT_COLUMN])
        for t, v, x in zip(time, input_v, displacement_m):
            if not (math.isfinite(t) and math.isfinite(v) and math.isfinite(x)):
                raise RecordError(f"{path}: refusing to write a non-finite sample at t={t}")
            writer.writerow([repr(float(t)), repr(float(v)), repr(float(x))])  # lossless: reads back bit for bit
    return path
