"""Voltage/displacement records: CSV files with a header row, `#` comment lines allowed.

The simulator writes `time_s,input_V,displacement_m`; measured records (such as
`shared/data/piezo_loop_10Hz_10kHz.csv`) name their columns differently, so the reader
takes the column names as arguments.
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
    if np.any(np.diff(data[:, 0]) <= 0):
        raise RecordError(f"{path}: column {time_column!r} is not strictly increasing")
    return Record(data[:, 0], data[:, 1], data[:, 2], input_column, output_column)


def write_record(path: str | Path, time, input_v, displacement_m, comment: str = "") -> Path:
    """Write `time_s,input_V,displacement_m` (SI units), with an optional `#` comment header.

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
            writer.writerow([f"{t:.6f}", f"{v:.6f}", f"{x:.6e}"])
    return path
