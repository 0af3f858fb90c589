"""The spec describes the user's stage, and the plant-side steps run on it (issue 26, step 1).

A stage that is not the paper's: 0.05 kg, 2e6 N/m, damping ratio 0.05, 15 um of travel at
100 V, 20 kHz. The expected figures are the spec's own numbers (its travel, its working range,
its m and k), never the code's output.
"""
from __future__ import annotations

import json
import math

import pytest

from design.errors import DesignError, SpecError
from design.pi_model import PIModel
from design.pipeline import check_simulated_travel
from design.spec import load_spec
from sim.__main__ import main as sim_main
from sim.loop.ensemble import TUNING_ENSEMBLE, ensemble_scenarios
from sim.loop.tuning import tuning_scenarios
from sim.plant.scenario import load_scenario
from sim.plant.stage import stage_scenario

M, K, ZETA = 0.05, 2e6, 0.05
B = 2 * ZETA * math.sqrt(K * M)
STAGE = f"""extends = "defaults"
[stage]
mass_kg = {M}
damping_Ns_per_m = {B!r}
stiffness_N_per_m = {K}
travel_um = 15.0
stroke_voltage_V = 100.0
working_min_um = 1.5
working_max_um = 12.0
[sampling]
sample_time_s = 5e-5
"""


@pytest.fixture
def stage_spec(tmp_path):
    path = tmp_path / "stage.toml"
    path.write_text(STAGE)
    return path


def test_a_working_range_beyond_the_travel_is_a_spec_error(tmp_path):
    path = tmp_path / "far.toml"
    path.write_text(STAGE.replace("working_max_um = 12.0", "working_max_um = 18.0"))
    with pytest.raises(SpecError, match=r"'stage.working_max_um' \(18 um\) is beyond the stage's travel, "
                                        r"stage.travel_um = 15 um"):
        load_spec(path)


def test_the_paper_spec_runs_the_built_in_scenarios_unchanged():
    spec = load_spec("default")
    for name in ("identification", "table2", "tuning"):
        assert stage_scenario(spec, load_scenario(name)) == load_scenario(name), name
    assert tuning_scenarios(spec) == ensemble_scenarios()


def test_the_scenarios_are_built_from_the_spec_stage(stage_spec):
    spec = load_spec(stage_spec)
    table2 = stage_scenario(spec, load_scenario("table2"))
    assert (table2.stage.mass_kg, table2.stage.stiffness_N_per_m, table2.hysteresis.stroke_um) == (M, K, 15.0)
    ref = table2.reference
    assert ref.offset_um - ref.amplitude_um == pytest.approx(1.5) and ref.offset_um + ref.amplitude_um == pytest.approx(12.0)
    assert 1.5 < table2.load.gap_um < 12.0  # contact within the working range, as on the paper's stage
    members = tuning_scenarios(spec)
    assert members[0][1].stage.mass_kg == M
    first = TUNING_ENSEMBLE[0]["stage"]
    assert members[1][1].stage.mass_kg == pytest.approx(first["mass_kg"] / 2.17 * M, rel=5e-3)  # same factor


def test_sim_design_identifies_on_the_spec_stage_and_says_so(stage_spec, tmp_path, capsys):
    out = tmp_path / "design.json"
    # --allow-uncertified: this test is about the plant; the stage's certificate is issue 25's
    assert sim_main(["design", str(stage_spec), "--allow-uncertified", "-o", str(out)]) == 0
    err = capsys.readouterr().err
    assert "PI model identified on the identification scenario on the spec's stage: m 0.05 kg" in err
    assert "travel 15 um at 100 V" in err and "simulated ranges (2 s) on the table2 scenario on the spec's stage" in err
    design = json.loads(out.read_text())
    model = PIModel.from_dict(design["pi_model"])
    # the first loading's top is near the spec's travel (creep and the first loading add about
    # 10 %), not near the 25 um of the paper's plant
    top = float(model.forward([0.0, 50.0, 100.0])[-1])
    assert top == pytest.approx(15e-6, rel=0.15), top
    assert design["fixed_point"]["simulated_max"]["position"] <= 15e-6


def test_a_simulated_run_beyond_the_travel_stops_the_design():
    with pytest.raises(DesignError, match=r"\|x\^\| = 16 um, beyond the stage's travel stage.travel_um = 15 um"):
        check_simulated_travel({"position": 16e-6}, 15e-6)
    check_simulated_travel({"position": 14e-6}, 15e-6)
