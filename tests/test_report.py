"""The report's additions: the paper's open-loop Figs. 3-6, the values the paper leaves open, and
Table 2's designed-yield prediction beside the proposed rows."""
import math
import tomllib

import pytest

from sim.experiments import robustness_section
from sim.experiments.impedance_yield import YIELD_FORMULA, designed_yield
from sim.experiments.openloop import cases
from sim.experiments.report import PAPER, paper_readings, table2_text, yield_summary
from sim.experiments.report_figures import READING, openloop_report_figures
from sim.loop.closed_loop import metrics
from sim.loop.fast_loop import run_firmware_loop
from sim.loop.firmware import FirmwareController
from sim.plant.scenario import SCENARIO_DIR, load_scenario

# The measured proposed-law figures differ from the designed yield by at most the law's own error
# against it (x - xd - yield; on table2 its RMS is about 0.03 um and its max about 0.12 um), which
# bounds both differences (triangle inequality). On table2 they are about 0.5 % (e_max) and 0.1 %
# (RMS) of the prediction; the stated tolerance is 3 %.
YIELD_TOLERANCE = 0.03


def independent_yield(kb: float, settle_s: float = 0.5) -> tuple[float, float]:
    """e_max and RMS (um) of -kc/(kb + kc) (xd - gap), sample by sample from table2.toml's own numbers."""
    raw = tomllib.loads((SCENARIO_DIR / "table2.toml").read_text())
    run, load, ref = raw["run"], raw["load"], raw["reference"]
    assert ref["kind"] == "sine" and load["enabled"]
    ts, n = run["sample_time_s"], round(run["duration_s"] / run["sample_time_s"])
    kc, gap = load["stiffness_N_per_m"], load["gap_um"] * 1e-6
    worst = total = 0.0
    count = 0
    for k in range(n):
        t = k * ts
        if t < settle_s:
            continue
        xd = (ref["offset_um"] - ref["amplitude_um"] * math.cos(2 * math.pi * ref["frequency_Hz"] * t)) * 1e-6
        y = -kc / (kb + kc) * (xd - gap) if xd > gap else 0.0
        worst, total, count = max(worst, abs(y)), total + y * y, count + 1
    return worst * 1e6, math.sqrt(total / count) * 1e6


def test_the_yield_prediction_equals_an_independent_computation(default_design):
    kb = default_design.impedance.kb
    e_max, rms = independent_yield(kb)
    predicted = designed_yield(load_scenario("table2"), default_design)
    assert predicted["e_max_um"] == pytest.approx(e_max, rel=1e-12)
    assert predicted["rms_um"] == pytest.approx(rms, rel=1e-12)
    # The crest xd = 18 um is a sample instant: e_max is the yield there, kc/(kb + kc) (18 - 16) um.
    assert predicted["e_max_um"] == pytest.approx(1e5 / (kb + 1e5) * 2.0, rel=1e-12)
    assert (predicted["kc_N_per_m"], predicted["kb_N_per_m"], predicted["gap_um"]) == (1e5, kb, 16.0)
    assert predicted["formula"] == YIELD_FORMULA


def test_the_measured_proposed_row_is_the_designed_yield(default_design, firmware):
    """The report's prediction (yield_summary, as build_report calls it) beside a firmware run of table2."""
    run = run_firmware_loop(load_scenario("table2"), FirmwareController(default_design, "smc", "fixed", firmware))
    measured = metrics(run, default_design)
    summary = yield_summary(default_design, {"proposed_fixed": measured}, {"proposed_fixed": run})
    predicted = summary["proposed_yield_predicted"]
    e_max, rms = independent_yield(default_design.impedance.kb, measured["settle_s"])
    assert (predicted["e_max_um"], predicted["rms_um"]) == (pytest.approx(e_max, rel=1e-12), pytest.approx(rms, rel=1e-12))
    assert measured["e_max_um"] == pytest.approx(predicted["e_max_um"], rel=YIELD_TOLERANCE)
    assert measured["rms_um"] == pytest.approx(predicted["rms_um"], rel=YIELD_TOLERANCE)
    against = summary["proposed_against_yield"]["proposed_fixed"]
    assert against["e_max_minus_predicted_um"] == pytest.approx(measured["e_max_um"] - predicted["e_max_um"])
    # Same window on both sides: the law's error against the yield bounds the differences.
    assert abs(against["e_max_minus_predicted_um"]) <= against["residual_max_um"] + 1e-12
    assert abs(against["rms_minus_predicted_um"]) <= against["residual_rms_um"] + 1e-12
    assert 0 < against["residual_rms_um"] < 0.1 * predicted["rms_um"]


def test_table2_text_shows_the_prediction_under_the_proposed_rows():
    rows = {key: {"e_max_um": 0.1, "rms_um": 0.01} for key in ("pid_fixed", "pid_float")}
    rows |= {key: {"e_max_um": 1.005, "rms_um": 0.348} for key in ("proposed_fixed", "proposed_float")}
    predicted = {"e_max_um": 1.0, "rms_um": 0.3481, "kc_N_per_m": 1e5, "kb_N_per_m": 1e5, "gap_um": 16.0,
                 "settle_s": 0.5, "formula": YIELD_FORMULA}
    lines = table2_text({**rows, "paper": PAPER, "proposed_yield_predicted": predicted}).splitlines()
    labels = [line[:30].strip() for line in lines[2:7]]
    assert labels == ["PID, fixed-point C", "PID, float", "Proposed, fixed-point C", "Proposed, float",
                      "Proposed, designed yield only"]
    assert lines[6].split()[4:7] == ["1.000", "0.348", "(predicted)"]
    assert YIELD_FORMULA in lines[7] and "kc 1e+05 N/m" in lines[7] and "gap 16 um" in lines[7]
    assert len(table2_text({**rows, "paper": PAPER}).splitlines()) == 6  # without a prediction, the table alone


def test_the_load_levels_are_cases_of_the_load_scenario():
    runs = cases(load_scenario("load"))
    assert [label for label, _ in runs] == ["no load", "kc 50 kN/m", "kc 100 kN/m", "kc 200 kN/m"]
    assert [(p.scenario.load.enabled, p.scenario.load.stiffness_N_per_m) for _, p in runs] == \
        [(False, 1e5), (True, 5e4), (True, 1e5), (True, 2e5)]
    assert [label for label, _ in cases(load_scenario("creep"))] == ["26degC", "55degC"]


def test_the_report_draws_the_papers_open_loop_figures(tmp_path):
    figures, summary = openloop_report_figures(tmp_path, log=lambda line: None)
    assert [p.name for p, _ in figures] == ["fig3_creep.png", "fig4_hysteresis_temperature.png",
                                            "fig5_load_loops.png", "fig6_load_force.png"]
    for path, caption in figures:
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 20_000
        assert caption.startswith(f"Fig. {path.name[3]}:") and READING in caption
    captions = dict((p.name, c) for p, c in figures)
    assert "0 -> 60 V step" in captions["fig3_creep.png"] and "0-60 V sine at 1 Hz" in captions["fig4_hysteresis_temperature.png"]
    assert "contact force" in captions["fig6_load_force.png"]
    # Fig. 3: creep amplified by temperature; Fig. 4: the loop changes with it.
    creep = summary["creep"]
    assert 1.0 < creep["26degC"]["creep_pct_per_decade"] < 2.0  # docs/plant.md, 3: 1-2 % of the step per decade
    assert creep["55degC"]["creep_pct"] > 1.5 * creep["26degC"]["creep_pct"]
    assert creep["26degC"]["hold_s"] == 240.0
    hyst = summary["hysteresis_temperature"]
    assert hyst["55degC"]["peak_to_peak_um"] > hyst["26degC"]["peak_to_peak_um"]
    assert hyst["55degC"]["width_um"] > hyst["26degC"]["width_um"]
    # Figs. 5-6: three load levels beside no load; the stiffer the load, the harder it pushes and the
    # flatter the loop.
    load = list(summary["load"].values())
    assert len(load) >= 4 and load[0]["peak_contact_force_N"] == 0.0
    forces = [m["peak_contact_force_N"] for m in load]
    strokes = [m["peak_to_peak_um"] for m in load]
    assert all(a < b for a, b in zip(forces, forces[1:])) and all(a > b for a, b in zip(strokes, strokes[1:]))


def test_the_values_the_paper_leaves_open_are_labelled():
    readings = paper_readings()
    where = {figure for figure, _, _ in readings}
    assert {"Fig. 3", "Fig. 4", "Figs. 5-6", "Fig. 8", "Fig. 9", "Figs. 10a-b, Table 2", "Fig. 11", "Table 2"} <= where
    ours = {figure: " ".join(o for f, _, o in readings if f == figure) for figure in where}
    assert "0 -> 60 V" in ours["Fig. 3"] and "10 Hz" in ours["Fig. 11"] and "50, 100, 200 kN/m" in ours["Figs. 5-6"]
    assert "after 0.5 s" in ours["Table 2"] and "10 kHz" in ours["Table 2"]


def _campaign_summary(smc_diverged: int, pid_diverged: int) -> dict:
    stats = {"p50": 0.01, "p95": 0.02, "p99": 0.03, "max": 0.04, "max_draw": 3, "non_finite": 0}
    ctrl = {"ok": 64, "failed": 0, "metrics": {m: dict(stats) for m, _ in robustness_section.SHOWN}}
    return {"campaign": {"file": "robustness.toml", "base": "table2", "seed": 1, "draws": 64, "duration_s": 20.0,
                         "divergence_limit_um": 10.0, "varied": {"stage.mass_kg": "uniform x0.7..x1.3"}},
            "per_controller": {"smc-fixed": dict(ctrl, diverged=smc_diverged),
                               "pid-fixed": dict(ctrl, diverged=pid_diverged)},
            "figures": ["figures/cdf_e_max_um.png", "figures/e_max_um_vs_parameters.png"]}


@pytest.mark.parametrize("smc, pid, verdict", [(0, 38, "claim holds"), (0, 0, "not borne out"), (2, 38, "does not hold")])
def test_the_robustness_statement_follows_the_divergence_counts(smc, pid, verdict, tmp_path):
    summary = _campaign_summary(smc, pid)
    text = robustness_section.claim_statement(summary)
    assert verdict in text and f"{smc} of 64" in text and f"{pid} of 64" in text
    lines = robustness_section.robustness_markdown(summary, tmp_path / "campaign", tmp_path)
    assert any(line.startswith("| smc-fixed | e_max |") for line in lines)
    assert [line for line in lines if line.startswith("![")] == ["![cdf_e_max_um](campaign/figures/cdf_e_max_um.png)"]


def test_the_robustness_statement_names_which_pid_held():
    summary = _campaign_summary(0, 0)
    summary["per_controller"]["pid-nominal"] = dict(summary["per_controller"]["pid-fixed"], diverged=40)
    text = robustness_section.claim_statement(summary)
    assert "so did pid-fixed" in text and "pid-nominal did not" in text and "not against every PID" in text
    assert "40 of 64" in text
