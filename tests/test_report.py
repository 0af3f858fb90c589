"""The report's additions: the paper's open-loop Figs. 3-6 and the values the paper leaves open."""
from sim.experiments.openloop import cases
from sim.experiments.report import paper_readings
from sim.experiments.report_figures import READING, openloop_report_figures
from sim.plant.scenario import load_scenario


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
    assert 1.0 < creep["26degC"]["creep_pct_per_decade"] < 2.0  # DESIGN.md: 1-2 % of the step per decade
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
