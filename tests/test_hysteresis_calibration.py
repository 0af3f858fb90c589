"""The hysteresis truths calibrate at every temperature a scenario may ask for (issue 25, step 6),
and a scenario they cannot calibrate stops when it is loaded, naming the key."""
import pytest

from design.errors import CampaignError, ScenarioError
from sim.experiments.campaign_file import draw_scenario, draw_values, load_campaign
from sim.plant.model import Plant
from sim.plant.scenario import Scenario, load_scenario
from tests.test_plant import quasi_static_loop

# Draw 253 of the 256-draw robustness campaign (seed 14): its Bouc-Wen plant stopped with
# "cannot calibrate" at 15 degC, the bottom of its calibration grid (25 degC - 10 K).
DRAW_253 = {"family": "bouc_wen", "stroke_um": 23.30496925268367, "loop_width_pct": 9.608541127551385}
# A plant whose only hysteresis is what we measure: no creep, no thermal drift, no load.
QUIET = dict(load={"enabled": False}, creep={"weight_per_decade": 0.0}, thermal={"expansion_um_per_K": 0.0})


def _asked(s, temperature):
    """The stroke (m) and width / stroke the scenario's keys ask for at this temperature (schema text)."""
    h, th = s.hysteresis, s.thermal
    dt = temperature - h.reference_temperature_C
    return h.stroke_um * 1e-6 * (1 + th.stroke_per_K * dt), h.loop_width_pct / 100 * (1 + th.width_per_K * dt)


def _check_loop(s, temperature, width_rel=0.02):
    stroke, width = quasi_static_loop(s, temperature)
    asked_stroke, asked_fraction = _asked(s, temperature)
    assert stroke == pytest.approx(asked_stroke, rel=0.01)
    assert width / stroke == pytest.approx(asked_fraction, rel=width_rel)
    return width / stroke


def test_the_bouc_wen_plant_of_draw_253_calibrates_at_15_degC():
    s = Scenario().replace(hysteresis=DRAW_253, temperature={"values_C": [25.0, 40.0, 60.0]}, **QUIET)
    plant = Plant(s)
    assert plant.hysteresis.t_grid[0] == 15.0
    _check_loop(s, 15.0)


def test_the_bouc_wen_plant_calibrates_to_the_edges_of_what_the_schema_allows():
    """With table2's thermal keys the loop's width falls to 0 at -74 degC and reaches the widest
    Bouc-Wen loop (alpha = 1/2) near 122 degC; a run from -63 to 111.5 degC calibrates 10 K beyond
    (the grid's ends). The loops are measured at the run's own ends (a constant temperature
    beyond them would widen the grid)."""
    s = Scenario().replace(hysteresis={"family": "bouc_wen"}, temperature={"times_s": [0.0, 1.0],
                                                                           "values_C": [-63.0, 111.5]}, **QUIET)
    assert list(Plant(s).hysteresis.t_grid[[0, -1]]) == [-73.0, 121.5]
    assert _check_loop(s, 111.5) > 0.222
    _check_loop(s, -63.0)  # a loop 1.3 % of its stroke wide


@pytest.mark.parametrize("family, values, message", [
    ("bouc_wen", [31.0, 112.5, 41.0], "wider than the bouc_wen family makes"),
    ("bouc_wen", [31.0, -65.0, 41.0], "non-physical loop"),
    ("pi", [31.0, 260.0, 41.0], "the pi family cannot make a loop"),
])
def test_a_temperature_the_loop_cannot_be_calibrated_at_stops_the_load(tmp_path, family, values, message):
    path = tmp_path / "hot.toml"
    path.write_text(f'extends = "table2"\n[hysteresis]\nfamily = "{family}"\n[temperature]\nvalues_C = {values}\n')
    with pytest.raises(ScenarioError, match=rf"hot.toml: 'temperature.values_C' reaches .*{message}"):
        load_scenario(path)


def test_the_pi_plant_calibrates_from_minus_63_to_220_degC():
    s = Scenario().replace(temperature={"times_s": [0.0, 1.0], "values_C": [-63.0, 220.0]}, **QUIET)
    assert list(Plant(s).hysteresis.t_grid[[0, -1]]) == [-73.0, 230.0]


def test_an_open_loop_temperature_is_named_when_it_is_the_one_out_of_reach():
    with pytest.raises(ScenarioError, match=r"'openloop.temperatures_C' reaches 130 degC"):
        Scenario().replace(hysteresis={"family": "bouc_wen"}, openloop={"temperatures_C": [20.0, 130.0]})


def test_a_campaign_that_would_draw_an_uncalibratable_plant_stops_before_any_run(tmp_path):
    (tmp_path / "bw.toml").write_text('extends = "table2"\n[hysteresis]\nfamily = "bouc_wen"\n')
    hot = '[vary."temperature.values_C"]\ndistribution = "choice"\nvalues = [[31.0, 45.0, 41.0], [31.0, 115.0, 41.0]]\n'
    path = tmp_path / "hot.toml"
    path.write_text('base = "bw.toml"\ndraws = 4\nseed = 1\n' + hot)
    with pytest.raises(CampaignError, match=r"vary.\"temperature.values_C\".*choice reaches .*'temperature.values_C' "
                                            r"reaches 115 degC"):
        load_campaign(path)  # an end of a key's range: refused when the file is read
    # a family and a temperature that fail only together: the draw is refused before any run starts
    path.write_text('base = "table2"\ndraws = 4\nseed = 1\n[vary."hysteresis.family"]\ndistribution = "choice"\n'
                    'values = ["pi", "bouc_wen"]\n' + hot)
    campaign = load_campaign(path)
    bad = [i for i in range(8) if draw_values(campaign, i)["temperature.values_C"][1] == 115.0
           and draw_values(campaign, i)["hysteresis.family"] == "bouc_wen"]
    with pytest.raises(CampaignError, match=rf"draw {bad[0]} is not a valid scenario: 'temperature.values_C' reaches 115"):
        draw_scenario(campaign, bad[0])
