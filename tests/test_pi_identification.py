"""Identification of the modified PI model: fit quality, solver agreement, constraints, errors."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from design import cli
from design.errors import DataError
from design.pi_identification import MIN_SLOPE, default_skip, fit_problem, identify, solve
from design.pi_model import PIModel
from design.pi_operators import play_response
from design.records import read_record, write_record
from tests.conftest import MINOR_LOOPS_RECORD

ROOT = Path(__file__).resolve().parents[1]
# Per measured record: the fit RMS the default orders reach on it (% of the output's span),
# and the longest warm-up default_skip may drop (fraction of the record).
MEASURED_LIMITS = {"minor_loops_200Hz": (1.0, 0.02), "loop_10Hz_10kHz": (0.3, 0.01)}

# A known model with an asymmetric dead zone, a falling output (negative scale) and offsets,
# and thresholds that are not on the identification grid.
TRUE = PIModel(
    r=[0.0, 0.07, 0.19, 0.33, 0.52, 0.71, 0.93],
    w=[0.55, 0.20, 0.12, 0.08, 0.06, 0.05, 0.04],
    d=[-0.6, -0.25, 0.0, 0.3, 0.7],
    s=[0.15, 0.1, 1.0, -0.2, -0.25],
    play_offset=0.05, input_offset=50.0, input_scale=45.0,
    output_offset=12e-6, output_scale=-10e-6,
)


def excitation(n: int, freq: float = 2.0, minor: float = 7.0, amplitude: float = 45.0) -> np.ndarray:
    """Decaying-amplitude input with minor loops (a faster component), starting at rest."""
    t = np.linspace(0.0, 1.0, n)
    amp = amplitude * np.exp(-2.0 * t)
    wave = 0.75 * np.sin(2 * np.pi * freq * 5 * t) + 0.25 * np.sin(2 * np.pi * minor * 5 * t)
    return 50.0 + amp * wave


@pytest.fixture(scope="module", params=list(MEASURED_LIMITS))
def measured(request):
    """Each measured record: the project's own copy, and the external one beside the checkout."""
    path = MINOR_LOOPS_RECORD if request.param == "minor_loops_200Hz" else request.getfixturevalue("external_record")
    record = read_record(path, output_column="sensor_V")
    return SimpleNamespace(input=record.input, output=record.output, limits=MEASURED_LIMITS[request.param])


@pytest.fixture(scope="module")
def measured_model(measured):
    return identify(measured.input, measured.output, n_play=10, n_deadzone=3)


def side_sums(model: PIModel):
    """Cumulative weights outward from zero: plays, dead zone above, dead zone below (and inverse)."""
    k = int(np.flatnonzero(model.d == 0)[0])
    inv = model.inverse_table()
    return [np.cumsum(model.w), np.cumsum(model.s[k:]), np.cumsum(model.s[k::-1]),
            np.cumsum(inv.s[k:]), np.cumsum(inv.s[k::-1])]


# ---------------------------------------------------------------------------- measured record


def test_measured_record_fit_within_its_limit(measured, measured_model):
    fit = measured_model.fit
    print(f"\nmeasured record, 10 plays, 3+3 dead zones: {json.dumps(fit)}")
    assert fit["n_play"] >= 10
    assert fit["rms_pct"] <= measured.limits[0]
    # the figure is the forward model's prediction, recomputed here independently
    y = measured.output
    err = (measured_model.forward(measured.input) - y)[fit["skipped"]:] / np.ptp(y) * 100
    assert np.sqrt(np.mean(err**2)) == pytest.approx(fit["rms_pct"], rel=1e-9)
    assert fit["skipped"] < measured.limits[1] * len(y)  # only the initial transient is left out


def test_measured_record_casadi_and_scipy_agree(measured, measured_model):
    other = identify(measured.input, measured.output, n_play=10, n_deadzone=3, solver="scipy")
    a, b = measured_model.fit["objective"], other.fit["objective"]
    print(f"\nobjective casadi {a!r} scipy {b!r} rel {abs(a - b) / b:.2e}")
    assert abs(a - b) <= 1e-6 * b
    np.testing.assert_allclose(measured_model.w, other.w, rtol=1e-5, atol=1e-8)


def test_identified_model_satisfies_invertibility(measured_model):
    for sums in side_sums(measured_model):
        assert sums[0] > 0 and np.all(sums > 0)
    assert np.all(np.cumsum(measured_model.w) >= MIN_SLOPE * (1 - 1e-12))


# ---------------------------------------------------------------------------- synthetic records


def test_synthetic_record_recovered_within_0p5_percent():
    x = excitation(20_000)
    y = TRUE.forward(x)
    model = identify(x, y, n_play=10, n_deadzone=3)
    assert model.fit["rms_pct"] <= 0.5
    assert model.fit["rms_pct_all"] <= 0.5
    assert model.output_scale < 0  # the falling output was detected
    # prediction of a different trajectory inside the identified input range, not used in the fit
    xv = excitation(5_000, freq=1.3, minor=11.0, amplitude=38.0)
    assert x.min() <= xv.min() and xv.max() <= x.max()
    yv = TRUE.forward(xv)
    err = (model.forward(xv) - yv) / np.ptp(yv) * 100
    assert np.sqrt(np.mean(err**2)) <= 0.5
    # the model is also exactly invertible, so it compensates the true plant to the same level
    comp = model.inverse(yv)
    err = (TRUE.forward(comp.voltage) - yv) / np.ptp(yv) * 100
    assert np.sqrt(np.mean(err**2)) <= 0.5


def test_shifted_and_negated_record_gives_the_mirrored_model():
    x = excitation(8_000)
    y = TRUE.forward(x)
    a = identify(x, y, 10, 3)
    b = identify(x + 7.0, -3.0 * y + 4e-5, 10, 3)
    assert b.fit["rms_pct"] == pytest.approx(a.fit["rms_pct"], rel=1e-6)
    np.testing.assert_allclose(b.forward(x + 7.0), -3.0 * a.forward(x) + 4e-5, rtol=0, atol=1e-9 * np.ptp(y))
    assert b.input_offset == pytest.approx(a.input_offset + 7.0)
    assert np.sign(b.output_scale) == -np.sign(a.output_scale)


def test_constraints_active_when_the_data_asks_for_a_non_invertible_model():
    # Output leads the input (clockwise loop, falling loading-curve slope): the unconstrained
    # least squares wants negative cumulative weights.
    x = excitation(6_000)
    u = (x - 50.0) / 45.0
    y = u - 1.5 * play_response(u, np.array([0.4]), np.zeros(1))[:, 0]
    problem, *_ = fit_problem(x, y, 8, 2)
    free = np.linalg.lstsq(problem.A, problem.b, rcond=None)[0]
    assert free.min() < 0  # the test case really needs the constraints
    objectives = {}
    for solver in ("casadi", "scipy"):
        theta = solve(problem, solver)
        assert np.all(theta >= problem.lower)
        assert np.isclose(theta[: problem.n_play].min(), MIN_SLOPE)  # a bound is active
        objectives[solver] = problem.objective(theta)
    assert abs(objectives["casadi"] - objectives["scipy"]) <= 1e-6 * objectives["scipy"]
    model = identify(x, y, 8, 2)
    for sums in side_sums(model):
        assert np.all(sums > 0)


def test_solvers_agree_when_plays_are_frozen_after_the_warmup():
    # One large swing, then small loops only: with the swing skipped, the largest plays never
    # move in the fitted samples and their weights trade off against the offset. The ridge
    # makes the solution unique, so both solvers return the same model, not just the objective
    # (without it they differ by a factor of about 18 in those weights; with it, by < 1 %, as
    # that direction is only weakly curved).
    t = np.linspace(0.0, 1.0, 6000)
    x = np.where(t < 0.2, 50 + 45 * np.sin(2 * np.pi * 5 * t), 50 + 15 * np.sin(2 * np.pi * 20 * t))
    y = TRUE.forward(x)
    problem, _, skip = fit_problem(x, y, 10, 3, skip=901)
    theta = {solver: solve(problem, solver) for solver in ("casadi", "scipy")}
    np.testing.assert_allclose(theta["casadi"], theta["scipy"], rtol=1e-2)
    a, b = problem.objective(theta["casadi"]), problem.objective(theta["scipy"])
    assert abs(a - b) <= 1e-6 * b
    # by default such a long warm-up is kept and the record is taken to start at rest
    assert default_skip(x) == 0 and identify(x, y, 10, 3).fit["rms_pct"] <= 0.5


def test_default_skip_only_drops_a_short_warmup(measured):
    assert 0 < default_skip(measured.input) < measured.limits[1] * len(measured.input)
    assert default_skip(excitation(4000)) == 0  # synthetic records start at rest


# ---------------------------------------------------------------------------- bad data


@pytest.mark.parametrize(
    "x, y, column",
    [
        (np.r_[np.nan, np.linspace(0, 1, 999)], np.linspace(0, 1, 1000), "input"),
        (np.linspace(0, 1, 1000), np.r_[np.linspace(0, 1, 999), np.inf], "output"),
        (np.full(1000, 3.0), np.linspace(0, 1, 1000), "input"),
        (np.linspace(0, 1, 1000), np.full(1000, 2.0), "output"),
        (np.linspace(0, 1, 20), np.linspace(0, 1, 20), None),  # too few samples
        (np.linspace(0, 1, 1000), np.linspace(0, 1, 999), None),  # lengths differ
    ],
)
def test_identify_rejects_bad_data(x, y, column):
    with pytest.raises(DataError) as info:
        identify(x, y, 10, 3)
    assert info.value.column == column


@pytest.mark.parametrize("n_play, n_deadzone", [(0, 3), (10, -1), (2.5, 1)])
def test_identify_rejects_bad_counts(n_play, n_deadzone):
    x = excitation(2000)
    with pytest.raises(ValueError):
        identify(x, TRUE.forward(x), n_play, n_deadzone)


def _write_csv(path: Path, header: str, rows) -> Path:
    path.write_text(header + "\n" + "".join(",".join(str(v) for v in row) + "\n" for row in rows))
    return path


def _run_cli(capsys, *argv):
    code = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def good_csv(tmp_path):
    x = excitation(3000)
    return write_record(tmp_path / "good.csv", np.arange(3000) * 1e-4, x, TRUE.forward(x))


def test_cli_bad_records(tmp_path, capsys):
    t = np.arange(500) * 1e-4
    ramp = np.sin(np.arange(500) / 20)
    cases = {
        "nan.csv": ("time_s,input_V,displacement_m", [(a, "nan" if i == 7 else b, b) for i, (a, b) in enumerate(zip(t, ramp))], "input_V"),
        "const.csv": ("time_s,input_V,displacement_m", [(a, 3.0, b) for a, b in zip(t, ramp)], "input_V"),
        "flat.csv": ("time_s,input_V,displacement_m", [(a, b, 1.0) for a, b in zip(t, ramp)], "displacement_m"),
        "short.csv": ("time_s,input_V,displacement_m", [(a, b, b) for a, b in zip(t[:30], ramp)], None),
        "cols.csv": ("time_s,volts,displacement_m", [(a, b, b) for a, b in zip(t, ramp)], "input_V"),
    }
    for name, (header, rows, column) in cases.items():
        path = _write_csv(tmp_path / name, header, rows)
        code, out, err = _run_cli(capsys, "identify", path, "-o", tmp_path / "m.json")
        assert code == 2, name
        assert err.count("\n") == 1 and "Traceback" not in err
        assert str(path) in err
        if column:
            assert column in err, (name, err)
        assert not (tmp_path / "m.json").exists()
    code, _, err = _run_cli(capsys, "identify", tmp_path / "missing.csv", "-o", tmp_path / "m.json")
    assert code == 2 and "missing.csv" in err and err.count("\n") == 1
    good = write_record(tmp_path / "ok.csv", t, np.sin(t * 50), np.sin(t * 50))
    code, _, err = _run_cli(capsys, "identify", good, "--play", 10, "--deadzone", 3, "--skip", 490, "-o", tmp_path / "m.json")
    assert code == 2 and "skip" in err and "ok.csv" in err


def test_cli_identify_and_check_model(tmp_path, capsys, good_csv):
    model_path = tmp_path / "model.json"
    code, out, err = _run_cli(capsys, "identify", good_csv, "--play", 10, "--deadzone", 2, "-o", model_path)
    assert code == 0, err
    data = json.loads(model_path.read_text())
    assert data["schema"] == "piezo-fw/pi-model/1"
    assert set(data["fit"]) >= {"rms_pct", "max_pct"}
    assert len(data["play"]["w"]) == 10 and len(data["deadzone"]["s"]) == 5
    assert data["fit"]["rms_pct"] <= 0.5
    # check against another record: no refitting, one JSON line
    x = excitation(3000, freq=1.7, minor=9.0, amplitude=40.0)
    other = write_record(tmp_path / "other.csv", np.arange(3000) * 1e-4, x, TRUE.forward(x))
    code, out, err = _run_cli(capsys, "check-model", model_path, other)
    assert code == 0, err
    line = json.loads(out)
    assert out.count("\n") == 1 and line["rms_pct"] <= 0.5 and line["max_pct"] >= line["rms_pct"]
    assert json.loads(model_path.read_text()) == data  # not rewritten


def test_cli_bad_models(tmp_path, capsys, good_csv):
    model_path = tmp_path / "model.json"
    assert _run_cli(capsys, "identify", good_csv, "-o", model_path)[0] == 0
    data = json.loads(model_path.read_text())
    bad = dict(data, play=dict(data["play"], w=[-1.0] + data["play"]["w"][1:]))
    cases = {"garbage.json": "{not json", "bad.json": json.dumps(bad), "old.json": json.dumps(dict(data, schema="x/0"))}
    for name, text in cases.items():
        (tmp_path / name).write_text(text)
        code, out, err = _run_cli(capsys, "check-model", tmp_path / name, good_csv)
        assert code == 2 and name in err and err.count("\n") == 1 and out == ""
    code, _, err = _run_cli(capsys, "check-model", tmp_path / "none.json", good_csv)
    assert code == 2 and "none.json" in err


@pytest.mark.parametrize("option", [["--play", "0"], ["--deadzone", "-1"], ["--skip", "x"]])
def test_cli_bad_options_are_usage_errors(capsys, good_csv, tmp_path, option):
    with pytest.raises(SystemExit) as info:
        cli.main(["identify", str(good_csv), *option, "-o", str(tmp_path / "m.json")])
    assert info.value.code == 2 and option[0] in capsys.readouterr().err


def test_cli_missing_spec_is_a_clear_error(capsys):
    code, _, err = _run_cli(capsys, "stage.toml", "--model", "m.json", "-o", "design.json")
    assert code == 2 and "stage.toml: no such spec file" in err


def test_python_m_design_end_to_end(tmp_path, good_csv):
    model_path = tmp_path / "model.json"
    run = [sys.executable, "-m", "design"]
    done = subprocess.run(run + ["identify", str(good_csv), "-o", str(model_path)], cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    done = subprocess.run(run + ["check-model", str(model_path), str(tmp_path / "nope.csv")], cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 2 and "Traceback" not in done.stderr and "nope.csv" in done.stderr
