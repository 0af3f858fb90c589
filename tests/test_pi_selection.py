"""Order selection by validation, the initial state, --validate, and bad records (issue 13).

The k-fold figures are recomputed here by a second, plainer route (row masks on the whole fit
problem, `PIModel.forward` over the whole record), not by the selection's own Gram-matrix sums.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from design import cli
from design.errors import DataError, RecordError
from design.pi_identification import FitProblem, fit_problem, identify, model_from_theta, solve
from design.pi_model import PIModel
from design.pi_selection import ORDER_TOLERANCE, identify_by_validation, validation_blocks
from design.records import read_record, write_record
from tests.conftest import MINOR_LOOPS_RECORD

# A known model without dead zones, thresholds on no identification grid.
PLAYS_ONLY = PIModel(r=[0.0, 0.11, 0.29, 0.47, 0.68], w=[0.5, 0.2, 0.12, 0.08, 0.05], d=[0.0], s=[1.0],
                     input_offset=50.0, input_scale=45.0, output_scale=12e-6)


def loops(n: int, cycles: float = 12.0, minor: float = 5.0) -> np.ndarray:
    """Full-range loops with a smaller, faster component: many cycles, starting at rest (50 V)."""
    t = np.linspace(0.0, 1.0, n)
    return 50.0 + 34.0 * np.sin(2 * np.pi * cycles * t) + 10.0 * np.sin(2 * np.pi * cycles * minor * t)


@pytest.fixture(scope="module")
def shipped():
    record = read_record(MINOR_LOOPS_RECORD, output_column="sensor_V")
    return record, identify_by_validation(record.input, record.output)


def test_the_rule_picks_the_smallest_model_within_tolerance_of_the_best(shipped):
    _, model = shipped
    selection = model.fit["selection"]
    rows = selection["candidates"]
    print("\n" + cli.candidates_table(model.fit))
    best = min(r["validation_rms_pct"] for r in rows)
    admissible = [r for r in rows if r["validation_rms_pct"] <= (1 + ORDER_TOLERANCE) * best]
    smallest = min(r["weights"] for r in admissible)
    chosen = selection["chosen"]
    assert chosen["n_play"] + 2 * chosen["n_deadzone"] == smallest
    assert (model.fit["n_play"], model.fit["n_deadzone"]) == (chosen["n_play"], chosen["n_deadzone"])
    assert len(model.w) == chosen["n_play"] and len(model.d) == 2 * chosen["n_deadzone"] + 1
    assert model.fit["validation_rms_pct"] == chosen["validation_rms_pct"]
    # validation is on unseen samples: on a record of repeated loops it is near the fit, not below it
    assert model.fit["rms_pct"] <= model.fit["validation_rms_pct"] <= 1.5 * model.fit["rms_pct"]
    assert model.fit["initial_state"]["method"] == "warm-up"
    # the default orders of the earlier releases (10 plays, 3 dead zones) are not the choice
    assert (chosen["n_play"], chosen["n_deadzone"]) != (10, 3)


def test_validation_figures_recomputed_by_row_masks(shipped):
    """For the chosen candidate: fit on four blocks by masking rows, predict the fifth, pool.

    The masked rows are the scored block's: its outputs cannot enter its own fit.
    """
    record, model = shipped
    chosen = model.fit["selection"]["chosen"]
    n, m, smoothing = chosen["n_play"], chosen["n_deadzone"], chosen["smoothing"]
    problem, norm, state = fit_problem(record.input, record.output, n, m, smoothing=smoothing)
    blocks = model.fit["selection"]["blocks"]
    assert blocks == [list(b) for b in validation_blocks(record.input, state.skip)]
    assert blocks[0][0] == state.skip and blocks[-1][1] == len(record.input)
    errors = []
    for first, end in blocks:
        rows = np.ones(len(problem.b), dtype=bool)
        rows[first - state.skip:end - state.skip] = False  # problem rows start after the warm-up
        fold = FitProblem(problem.A[rows], problem.b[rows], problem.lower, n, m, problem.ridge, smoothing)
        fold_model = model_from_theta(solve(fold, "scipy"), n, m, norm)
        prediction = fold_model.forward(record.input)[first:end]
        errors.append(100 * (prediction - record.output[first:end]) / np.ptp(record.output))
    rms = float(np.sqrt(np.mean(np.concatenate(errors) ** 2)))
    assert rms == pytest.approx(chosen["validation_rms_pct"], rel=1e-5)


def test_a_plays_only_plant_is_identified_without_dead_zones():
    x = loops(20_000)
    y = PLAYS_ONLY.forward(x)
    model = identify_by_validation(x, y, skip=0)
    assert model.fit["n_deadzone"] == 0
    assert model.fit["validation_rms_pct"] < 0.5
    assert model.fit["selection"]["reason"].startswith("the smallest model")


def test_fixed_orders_still_choose_the_smoothing_by_validation(shipped):
    record, _ = shipped
    model = identify_by_validation(record.input, record.output, (10,), (3,))
    assert len(model.fit["selection"]["candidates"]) == 1
    assert model.fit["selection"]["reason"] == "orders fixed by the caller; smoothing chosen by validation"
    assert model.fit["smoothing"] == model.fit["selection"]["chosen"]["smoothing"]


def test_10khz_record_fit_and_validation(external_record):
    record = read_record(external_record, output_column="sensor_V")
    model = identify_by_validation(record.input, record.output)
    fit = model.fit
    print(f"\n10 kHz record: {fit['selection']['reason']}; fit RMS {fit['rms_pct']:.3f} %, "
          f"validation RMS {fit['validation_rms_pct']:.3f} %")
    assert fit["rms_pct"] <= 0.25
    assert fit["rms_pct"] <= fit["validation_rms_pct"]


# ---------------------------------------------------------------------------- initial state


def test_a_record_starting_mid_history_has_its_turning_point_estimated():
    # The actuator went to 92 V before the record, came back to 50 V, and the record's loops
    # then grow slowly, so the warm-up (both extremes reached) is most of the record.
    t = np.linspace(0.0, 1.0, 12_000)
    x = 50.0 + (4.0 + 36.0 * t) * np.sin(2 * np.pi * 15 * t)
    history = np.concatenate([np.linspace(50.0, 92.0, 400), np.linspace(92.0, 50.0, 400)[1:-1]])
    y = PLAYS_ONLY.forward(np.concatenate([history, x]))[len(history):]
    estimated = identify(x, y, 8, 0)
    assert estimated.fit["initial_state"]["method"] == "estimated"
    assert estimated.fit["initial_state"]["turning_point_input"] == pytest.approx(92.0, abs=3.0)
    at_rest = identify(x, y, 8, 0, initial_state="rest")
    print(f"\nfit RMS from the estimated state {estimated.fit['rms_pct']:.3f} %, from rest "
          f"{at_rest.fit['rms_pct']:.3f} %")
    assert estimated.fit["rms_pct"] < 0.5 < at_rest.fit["rms_pct"]
    # the model itself keeps the convention: its plays start at rest (the firmware's inverse too)
    assert np.array_equal(estimated.forward(x), estimated.forward(x, np.zeros(len(estimated.r))))


def test_a_record_from_rest_is_not_given_a_history():
    x = loops(8_000)
    y = PLAYS_ONLY.forward(x)
    model = identify(x, y, 5, 0, initial_state="estimated")
    assert model.fit["initial_state"]["method"] == "rest"


# ---------------------------------------------------------------------------- the command line


def _cli(capsys, *argv):
    code = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_cli_validate_reports_the_other_record(tmp_path, capsys):
    x, xo = loops(6_000), loops(6_000, cycles=9.0, minor=3.0)
    a = write_record(tmp_path / "a.csv", np.arange(6000) * 1e-4, x, PLAYS_ONLY.forward(x))
    b = write_record(tmp_path / "b.csv", np.arange(6000) * 1e-4, xo, PLAYS_ONLY.forward(xo))
    code, out, err = _cli(capsys, "identify", a, "--validate", b, "-o", tmp_path / "m.json")
    assert code == 0, err
    summary = json.loads(out.strip().splitlines()[-1])
    other = json.loads((tmp_path / "m.json").read_text())["fit"]["other_record"]
    assert other["record"] == str(b) and summary["other_record"]["rms_pct"] == other["rms_pct"]
    assert "chosen:" in out and "<- chosen" in out
    # the figure is the forward prediction on b, recomputed here
    model = PIModel.from_json((tmp_path / "m.json").read_text())
    y = PLAYS_ONLY.forward(xo)
    err_b = 100 * (model.forward(xo) - y)[other["skipped"]:] / np.ptp(y)
    assert other["rms_pct"] == pytest.approx(float(np.sqrt(np.mean(err_b**2))), rel=1e-9)
    assert other["rms_pct"] < 0.5


def _bad_records(tmp_path):
    t = np.arange(4000) * 1e-3
    x = 50 + 45 * np.sin(2 * np.pi * 2 * t)
    y = PLAYS_ONLY.forward(x)
    ramp = np.linspace(0.0, 100.0, 4000)
    time_back = t.copy()
    time_back[2000] = t[1990]
    mixed = y.copy()
    mixed[2500:] *= 1e6  # metres, then micrometres
    return {
        "few_cycles.csv": ((t[:700], x[:700], y[:700]), "too few cycles to validate"),
        "ramp.csv": ((t, ramp, PLAYS_ONLY.forward(ramp)), "the input never reverses"),
        "unrelated.csv": ((t, x, np.random.default_rng(1).normal(size=4000) * 1e-6), "does not follow the input"),
        "time.csv": ((time_back, x, y), "is not strictly increasing"),
        "units.csv": ((t, x, mixed), "a mixture of units"),
    }


def test_cli_bad_records_name_the_file_and_the_problem(tmp_path, capsys):
    for name, (columns, problem) in _bad_records(tmp_path).items():
        path = tmp_path / name
        if name == "time.csv":  # write_record is strict about nothing here; write it plainly
            path.write_text("time_s,input_V,displacement_m\n" + "".join(f"{a!r},{b!r},{c!r}\n" for a, b, c in
                                                                          zip(*(map(float, c) for c in columns))))
        else:
            write_record(path, *columns)
        code, out, err = _cli(capsys, "identify", path, "-o", tmp_path / "m.json")
        assert code == 2, (name, out)
        assert err.startswith(f"python -m design identify: error: {path}") and problem in err, (name, err)
        assert err.count("\n") == 1 and "Traceback" not in err
        assert not (tmp_path / "m.json").exists()


def test_mixed_units_are_a_record_error_while_a_real_burst_is_not(tmp_path):
    t = np.arange(4000) * 1e-3
    x = 50 + 45 * np.sin(2 * np.pi * 2 * t)
    y = PLAYS_ONLY.forward(x)
    mixed = y.copy()
    mixed[:1500] *= 1e3  # millimetres first, then metres
    write_record(tmp_path / "mixed.csv", t, x, mixed)
    with pytest.raises(RecordError, match="mixture of units"):
        read_record(tmp_path / "mixed.csv")
    # rest, then an excitation: both columns change level together, so this is a real record
    burst_x = np.where(t < 1.0, 50.0, x)
    write_record(tmp_path / "burst.csv", t, burst_x, PLAYS_ONLY.forward(burst_x))
    assert len(read_record(tmp_path / "burst.csv").input) == 4000


def test_a_record_file_reads_back_bit_for_bit(tmp_path):
    rng = np.random.default_rng(5)
    t, v, x = np.cumsum(rng.uniform(1e-5, 2e-4, 500)), rng.normal(50, 30, 500), rng.normal(0, 1e-5, 500)
    record = read_record(write_record(tmp_path / "r.csv", t, v, x))
    assert np.array_equal(record.time, t) and np.array_equal(record.input, v) and np.array_equal(record.output, x)


def test_too_few_cycles_with_fixed_orders_fits_and_says_it_did_not_validate():
    x = loops(3_000, cycles=3.0, minor=1.0)
    y = PLAYS_ONLY.forward(x)
    with pytest.raises(DataError, match="too few cycles"):
        identify_by_validation(x, y, skip=0)
    model = identify_by_validation(x, y, (5,), (0,), skip=0)
    assert model.fit["validation_rms_pct"] is None
    assert "not validated: too few cycles" in model.fit["selection"]["reason"]
