"""Records as users have them (issue 26, step 4): no header, column numbers, units, swapped columns,
a record that starts at rest, and one figure of merit named alike in the table and the JSON line.

The expected values come from the arrays written, not from the reader: a record written in um
must read back as the metres it was made from, and a model identified from a headerless file as
the one identified from the arrays directly.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from design import cli
from design.errors import RecordError
from design.pi_model import PIModel
from design.pi_selection import identify_by_validation
from design.records import read_record, record_warnings, write_record

# A known plays-only stage: 0..90 V gives about 12 um.
STAGE = PIModel(r=[0.0, 0.11, 0.29, 0.47, 0.68], w=[0.5, 0.2, 0.12, 0.08, 0.05], d=[0.0], s=[1.0],
                input_offset=0.0, input_scale=90.0, output_scale=12e-6)


def loops(n: int = 6_000) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.arange(n) * 1e-4
    x = 45.0 + 40.0 * np.sin(2 * np.pi * 20 * t) + 5.0 * np.sin(2 * np.pi * 90 * t)
    return t, x, STAGE.forward(x)


def rest_then_jump() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The issue's shape: at rest at 0 V for 3.3 s, then a jump to -87 V and loops from there."""
    t = np.arange(12_000) * 1e-3
    after = t - 3.3
    x = np.where(t < 3.3, 0.0, -87.0 + 60.0 * (1 - np.cos(2 * np.pi * 1.5 * after)) * (0.5 + 0.5 * np.sin(2 * np.pi * 0.2 * after)))
    y = STAGE.forward(x) + np.random.default_rng(0).normal(0.0, 1e-9, len(x))
    return t, x, y


def _cli(capsys, *argv):
    code = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def _write(path, header, columns, scale=(1.0, 1.0, 1.0)):
    rows = [",".join(repr(float(v) * k) for v, k in zip(row, scale)) for row in zip(*columns)]
    path.write_text("# a user's record\n" + (header + "\n" if header else "") + "\n".join(rows) + "\n")
    return path


def test_a_headerless_record_is_read_by_column_numbers_and_units(tmp_path, capsys):
    t, x, y = loops()
    # columns in another order (output, time, input), output in um, time in ms, no header
    path = _write(tmp_path / "plain.csv", None, (y, t, x), scale=(1e6, 1e3, 1.0))
    code, out, err = _cli(capsys, "identify", path, "--columns", "2,3,1", "--output-unit", "um",
                          "--time-unit", "ms", "--play", 5, "--deadzone", 0, "-o", tmp_path / "m.json")
    assert code == 0, err
    assert "warning" not in err
    notes = [line for line in err.splitlines() if ": note: " in line]  # the one unit not given
    assert len(notes) == 1 and notes[0].endswith("input column 'column 3' read as V (no input unit given)")
    model = PIModel.from_json((tmp_path / "m.json").read_text())
    direct = identify_by_validation(x, y, (5,), (0,))
    assert model.fit["record_units"] == {"time": "ms", "input": "V", "output": "um"}
    assert model.fit["rms_pct"] == pytest.approx(direct.fit["rms_pct"], rel=1e-6)
    assert np.allclose(model.forward(x), direct.forward(x), rtol=0, atol=1e-12)  # metres, not micrometres
    record = read_record(path, 3, 1, 2, time_unit="ms", output_unit="um")
    assert np.allclose(record.time, t, rtol=1e-12) and np.allclose(record.output, y, rtol=1e-12, atol=0)


def test_a_headerless_record_needs_numbers_and_says_so(tmp_path, capsys):
    path = _write(tmp_path / "plain.csv", None, loops())
    code, out, err = _cli(capsys, "identify", path, "-o", tmp_path / "m.json")
    assert code == 2 and err.count("\n") == 1
    assert "no header row" in err and "--columns 1,2,3" in err
    with pytest.raises(RecordError, match="column 4 does not exist: the file has 3"):
        read_record(path, 2, 4, 1)


def test_an_unstated_unit_is_said_and_a_micrometre_output_read_as_metres_is_warned(tmp_path, capsys):
    t, x, y = loops()
    path = _write(tmp_path / "um.csv", "t,u,x", (t, x, y), scale=(1.0, 1.0, 1e6))
    code, out, err = _cli(capsys, "identify", path, "--columns", "t,u,x", "--play", 5, "--deadzone", 0,
                          "-o", tmp_path / "m.json")
    assert code == 0, err
    assert "note" in err and "output column 'x' read as m (no output unit given)" in err
    span = float(np.ptp(y)) * 1e6
    assert f"spans {span:.4g} m" in err and "--output-unit" in err
    # given, the unit is used and nothing is said
    code, out, err = _cli(capsys, "identify", path, "--columns", "t,u,x", "--time-unit", "s", "--input-unit", "V",
                          "--output-unit", "um", "--play", 5, "--deadzone", 0, "-o", tmp_path / "m.json")
    assert code == 0 and err.count("warning") == 0 and "note" not in err


def test_swapped_columns_are_warned_with_the_figures(tmp_path, capsys):
    t, x, y = loops()
    path = write_record(tmp_path / "swapped.csv", t, y, x)  # volts in displacement_m, metres in input_V
    code, out, err = _cli(capsys, "identify", path, "--play", 5, "--deadzone", 0, "-o", tmp_path / "m.json")
    assert code == 0, err
    warnings = [line for line in err.splitlines() if ": warning: " in line]
    assert len(warnings) == 2, err
    assert f"'displacement_m' spans {np.ptp(x):.4g} m" in warnings[0] and "swapped" in warnings[0]
    assert f"'input_V' spans {np.ptp(y):.4g} V" in warnings[1] and "swapped" in warnings[1]
    # against a stage's own travel and stroke, the figures are the ratios
    record = read_record(path)
    lines = record_warnings(record, travel_m=15e-6, stroke_v=100.0)
    assert f"{np.ptp(x) / 15e-6:.3g} times the stage's travel of 15 um" in lines[0]
    assert not record_warnings(read_record(write_record(tmp_path / "right.csv", t, x, y)), 15e-6, 100.0)


def test_a_record_that_starts_at_rest_is_fitted_from_rest(tmp_path, capsys):
    path = write_record(tmp_path / "rest.csv", *rest_then_jump())
    code, out, err = _cli(capsys, "identify", path, "--play", 6, "--deadzone", 0, "-o", tmp_path / "m.json")
    assert code == 0, err
    fit = json.loads((tmp_path / "m.json").read_text())["fit"]
    assert fit["initial_state"] == {"method": "rest", "skipped": 0}
    assert json.loads(out.strip().splitlines()[-1])["initial_state"] == "rest"


def test_the_json_line_and_the_table_name_and_give_the_same_figures(tmp_path, capsys):
    # An estimated initial state: the refit on every block must use it too (it used rest before).
    path = write_record(tmp_path / "rest.csv", *rest_then_jump())
    code, out, err = _cli(capsys, "identify", path, "--play", 6, "--deadzone", 0, "--initial-state", "estimated",
                          "-o", tmp_path / "m.json")
    assert code == 0, err
    lines = out.strip().splitlines()
    header, summary = lines[0].split(), json.loads(lines[-1])
    chosen = next(line for line in lines if line.endswith("<- chosen")).split()
    for name in ("fit_rms_pct", "validation_rms_pct", "validation_max_pct"):
        assert name in header and name in summary
        assert chosen[header.index(name) - 1] == f"{summary[name]:.3f}", name  # "dead zones" is two words
    assert summary["chosen_by"] == "validation_rms_pct"
    assert summary["initial_state"] == "estimated"


def test_the_spec_stage_sets_the_limits_of_the_warning(tmp_path, capsys):
    t, x, y = loops()
    spec = tmp_path / "small.toml"  # a 0.5 um stage: the 8.4 um record is beyond ten times its travel
    spec.write_text('extends = "defaults"\n[stage]\ntravel_um = 0.5\nworking_min_um = 0.1\nworking_max_um = 0.4\n')
    path = write_record(tmp_path / "r.csv", t, x, y)
    code, out, err = _cli(capsys, "identify", path, "--play", 5, "--deadzone", 0, "-o", tmp_path / "m.json")
    assert code == 0 and "warning" not in err
    code, out, err = _cli(capsys, "identify", path, "--spec", spec, "--play", 5, "--deadzone", 0, "-o", tmp_path / "m.json")
    assert code == 0 and f"{np.ptp(y) / 0.5e-6:.3g} times the stage's travel of 0.5 um" in err
