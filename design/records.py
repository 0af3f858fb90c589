"""Voltage/displacement records: CSV files, with or without a header row, `#` comment lines allowed.

The simulator writes `time_s,input_V,displacement_m` in SI units; measured records name their
columns differently (data/records/piezo_minor_loops_200Hz.csv), or have no header at all, so the
reader takes each column by name or by number (counted from 1, as `cut` and `awk` count), and
each column's unit as an argument. Values are converted to SI (s, V, m). A unit that is not given
is assumed SI, and `Record.assumed` says so, unless the column is the simulator's own (its name
declares it). `record_warnings` says when the magnitudes suggest swapped columns or a wrong unit.
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from design.errors import RecordError

TIME_COLUMN = "time_s"
INPUT_COLUMN = "input_V"
OUTPUT_COLUMN = "displacement_m"

# Units each column may be given in, and their factor to SI. "raw" is an uncalibrated sensor
# output, taken as it is (a model identified on it is not in metres, and its magnitude is not checked).
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6}
INPUT_UNITS = {"V": 1.0, "mV": 1e-3, "kV": 1e3}
OUTPUT_UNITS = {"m": 1.0, "mm": 1e-3, "um": 1e-6, "nm": 1e-9, "raw": 1.0}
SI_UNITS = {"time": "s", "input": "V", "output": "m"}
DECLARED = {TIME_COLUMN: "s", INPUT_COLUMN: "V", OUTPUT_COLUMN: "m"}  # the simulator's names state their units

# Magnitudes that make a column implausible when the spec's stage is not known: a
# nanopositioning stage moves less than 1 mm, and its actuator is driven over more than 1 mV.
OUTPUT_SPAN_LIMIT_M = 1e-3
INPUT_SPAN_LIMIT_V = 1e-3
TRAVEL_FACTOR = 10.0  # an output span over 10 times the travel is not the stage's position
STROKE_FRACTION = 1e-3  # an input span under 1/1000 of the stroke voltage is not the drive


@dataclass(frozen=True)
class Record:
    """One input/output record in SI units (s, V, m; or "raw" output), sampled at `time`.

    `units` holds each column's unit as read (before conversion); `assumed` says which units
    were assumed rather than given.
    """

    time: np.ndarray
    input: np.ndarray
    output: np.ndarray
    input_name: str = INPUT_COLUMN
    output_name: str = OUTPUT_COLUMN
    units: dict = field(default_factory=lambda: dict(SI_UNITS))
    assumed: tuple = ()

    @property
    def sample_time(self) -> float:
        """Median sample interval (s)."""
        return float(np.median(np.diff(self.time)))


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _column_index(path: Path, role: str, column, header: list[str] | None, width: int) -> tuple[int, str]:
    """(0-based index, name) of a column given by name or by number counted from 1."""
    if isinstance(column, int) or (isinstance(column, str) and column.strip().isdigit()):
        number = int(column)
        if not 1 <= number <= width:
            raise RecordError(f"{path}: {role} column {number} does not exist: the file has {width} column(s), "
                              "numbered from 1")
        return number - 1, header[number - 1] if header else f"column {number}"
    if header is None:
        raise RecordError(f"{path}: no header row, so the {role} column {column!r} cannot be found by name; "
                          "give the columns by number, e.g. --columns 1,2,3 (time, input, output)")
    if column not in header:
        raise RecordError(f"{path}: missing column(s) [{column!r}]; the file has {header}")
    return header.index(column), column


def _unit(path: Path, role: str, name: str, unit: str | None, units: dict, assumed: list) -> float:
    """The factor to SI of a column's unit; an absent unit is SI, noted unless the name declares it."""
    if unit is None:
        unit = SI_UNITS[role]
        if DECLARED.get(name) != unit:
            assumed.append(f"{role} column {name!r} read as {unit} (no {role} unit given)")
    table = {"time": TIME_UNITS, "input": INPUT_UNITS, "output": OUTPUT_UNITS}[role]
    if unit not in table:
        raise RecordError(f"{path}: unknown {role} unit {unit!r}; one of {sorted(table)}")
    units[role] = unit
    return table[unit]


def read_record(
    path: str | Path,
    input_column: str | int = INPUT_COLUMN,
    output_column: str | int = OUTPUT_COLUMN,
    time_column: str | int = TIME_COLUMN,
    min_samples: int = 10,
    *,
    time_unit: str | None = None,
    input_unit: str | None = None,
    output_unit: str | None = None,
) -> Record:
    """Read a record in SI units; raise RecordError naming the file and column for any bad content.

    Parameters
    ----------
    path : str or Path
        CSV file: a header row or none (a first row that is all numbers is data), `#` comment
        lines allowed.
    input_column, output_column, time_column : str or int
        Each column's name in the header, or its number counted from 1 (an int, or a string of
        digits); a headerless file needs numbers.
    min_samples : int
        Fewest data rows accepted.
    time_unit : str, optional
        Unit of the time column, one of TIME_UNITS; s if None.
    input_unit : str, optional
        Unit of the input column, one of INPUT_UNITS; V if None.
    output_unit : str, optional
        Unit of the output column, one of OUTPUT_UNITS ("raw": uncalibrated, taken as it is);
        m if None.

    Returns
    -------
    Record
        time (s), input (V) and output (m, or raw) as float arrays, the column names, the units
        read and the units assumed.
    """
    path = Path(path)
    if not path.is_file():
        raise RecordError(f"{path}: no such record file")
    with path.open(newline="") as handle:
        rows = list(csv.reader(line for line in handle if line.strip() and not line.lstrip().startswith("#")))
    if not rows:
        raise RecordError(f"{path}: empty record (no rows)")
    first = [cell.strip() for cell in rows[0]]
    header = None if all(_is_number(cell) for cell in first) else first
    data_rows = rows if header is None else rows[1:]
    first_line = 1 if header is None else 2
    roles = ("time", "input", "output")
    located = [_column_index(path, role, column, header, len(first))
               for role, column in zip(roles, (time_column, input_column, output_column))]
    index = [i for i, _ in located]
    wanted = [name for _, name in located]
    values = []
    for line_no, row in enumerate(data_rows, start=first_line):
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
        raise RecordError(f"{path}: column {wanted[0]!r} is not strictly increasing "
                          f"(data row {row + first_line}: {float(data[row, 0])!r} after {float(data[row - 1, 0])!r})")
    for col, other in ((1, 2), (2, 1)):
        change = unit_change(data[:, col], data[:, other])
        if change is not None:
            first_row, last_row, factor = change
            raise RecordError(f"{path}: column {wanted[col]!r} changes scale by a factor of {factor:.3g} between data "
                              f"rows {first_row + first_line} and {last_row + first_line} while {wanted[other]!r} does "
                              "not: a mixture of units (m and um, V and mV)? Convert the column to one unit")
    units, assumed = {}, []
    scale = [_unit(path, role, name, unit, units, assumed)
             for role, name, unit in zip(roles, wanted, (time_unit, input_unit, output_unit))]
    return Record(data[:, 0] * scale[0], data[:, 1] * scale[1], data[:, 2] * scale[2], wanted[1], wanted[2],
                  units, tuple(assumed))


def record_warnings(record: Record, travel_m: float | None = None, stroke_v: float | None = None) -> list[str]:
    """What in a record's magnitudes suggests swapped columns or a wrong unit, with the figures.

    The output (m) should span no more than the stage moves: TRAVEL_FACTOR times its travel,
    or OUTPUT_SPAN_LIMIT_M without one; the input (V) should span more than a position would:
    STROKE_FRACTION of the stroke voltage, or INPUT_SPAN_LIMIT_V without one. A "raw" output is
    not checked.

    Parameters
    ----------
    record : Record
        The record, in SI units (`read_record`).
    travel_m : float, optional
        The stage's travel (m), e.g. the spec's `stage.travel_um` * 1e-6.
    stroke_v : float, optional
        The voltage that gives the travel (V), e.g. the spec's `actuator.stroke_v`.

    Returns
    -------
    list of str
        One line per suspicious column; empty if none.
    """
    lines = []
    out_span, in_span = float(np.ptp(record.output)), float(np.ptp(record.input))
    if record.units.get("output") != "raw":
        limit = OUTPUT_SPAN_LIMIT_M if travel_m is None else TRAVEL_FACTOR * travel_m
        against = ("a stage's motion is under 1 mm" if travel_m is None else
                   f"{out_span / travel_m:.3g} times the stage's travel of {travel_m * 1e6:.4g} um")
        if out_span > limit:
            lines.append(f"the output column {record.output_name!r} spans {out_span:.4g} m ({against}): is it a "
                         "voltage (input and output swapped?), or in another unit (give --output-unit, e.g. um)?")
    limit = INPUT_SPAN_LIMIT_V if stroke_v is None else STROKE_FRACTION * stroke_v
    if in_span < limit:
        against = ("a drive spans more than 1 mV" if stroke_v is None else
                   f"{in_span / stroke_v:.3g} of the stroke voltage {stroke_v:.4g} V")
        lines.append(f"the input column {record.input_name!r} spans {in_span:.4g} V ({against}): is it a position "
                     "(input and output swapped?), or in another unit (give --input-unit)?")
    return lines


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
