"""A design runs only on a scenario of its sample time and converters (issue 26, "Inconsistencies are errors")."""
import dataclasses

import pytest

from design.errors import EXIT_USAGE, ScenarioError
from design.laws import SmcFloat
from design.pipeline import write_design
from sim.__main__ import main
from sim.loop.closed_loop import check_design_scenario, outside_declared_uncertainty, run_closed_loop, scenario_for_design
from sim.loop.fast_loop import run_firmware_loop
from sim.loop.firmware import FirmwareController
from sim.plant.scenario import load_scenario

SHORT = {"duration_s": 0.6}
ADVICE = ("A design runs only at the sample time and on the converters it was made for: make a design for the "
          "scenario's values (spec [sampling] sample_time_s, [actuator], [sensors]), or run this design on a "
          "scenario with its values ([run] sample_time_s, [signal_chain])")


def test_a_design_matches_its_own_scenarios(default_design):
    for name in ("table2", "fig11", "tuning"):
        check_design_scenario(default_design, load_scenario(name))


def test_another_sample_time_is_an_error_naming_both(default_design):
    s = load_scenario("table2").replace(run={**SHORT, "sample_time_s": 5e-5})
    with pytest.raises(ScenarioError) as err:
        check_design_scenario(default_design, s)
    assert str(err.value) == ("the design and scenario 'table2' disagree: sample time: design 0.0001 s, "
                              f"scenario run.sample_time_s = 5e-05 s. {ADVICE}")


def test_other_converters_are_an_error_in_the_scenarios_units(default_design):
    s = load_scenario("table2").replace(signal_chain={"dac_bits": 14, "position_max_um": 30.0, "force_min_N": -1.0,
                                                      "amplifier_gain": 12.0})
    with pytest.raises(ScenarioError) as err:
        check_design_scenario(default_design, s)
    assert str(err.value) == (
        "the design and scenario 'table2' disagree: DAC bits: design 16 bit, scenario signal_chain.dac_bits = 14 bit; "
        "amplifier gain: design 10.0 V/V, scenario signal_chain.amplifier_gain = 12.0 V/V; "
        "position ADC max: design 40.0 um, scenario signal_chain.position_max_um = 30.0 um; "
        f"force ADC min: design -2.0 N, scenario signal_chain.force_min_N = -1.0 N. {ADVICE}")


def test_the_amplifier_saturation_and_noise_may_differ(default_design):
    s = load_scenario("table2").replace(signal_chain={"amplifier_max_V": 100.0, "position_noise_nm": 0.0})
    check_design_scenario(default_design, s)


def test_both_loops_check_before_the_first_step(default_design, firmware):
    s = load_scenario("table2").replace(run={**SHORT, "sample_time_s": 5e-5})
    with pytest.raises(ScenarioError, match="sample time: design 0.0001 s"):
        run_closed_loop(s, SmcFloat(default_design), progress=False)
    with pytest.raises(ScenarioError, match="sample time: design 0.0001 s"):
        run_firmware_loop(s, FirmwareController(default_design, "smc", "fixed", firmware))


def test_scenario_for_design_takes_the_designs_values(default_design):
    table2 = load_scenario("table2")
    assert scenario_for_design(table2, default_design) is table2  # nothing to change
    other = table2.replace(run={"sample_time_s": 5e-5}, signal_chain={"dac_bits": 14, "position_max_um": 30.0})
    fixed = scenario_for_design(other, default_design)
    check_design_scenario(default_design, fixed)
    assert fixed == table2


def test_cli_run_stops_with_status_2(tmp_path, capsys, default_design):
    """A 100 us design against a user scenario `extends = "table2"` at 50 us: one line, status 2."""
    design = write_design(default_design, tmp_path / "design.json")
    scenario = tmp_path / "fast.toml"
    scenario.write_text('extends = "table2"\n[run]\nsample_time_s = 5e-5\nduration_s = 0.6\n')
    rc = main(["run", "--design", str(design), "--scenario", str(scenario), "--controller", "smc-float",
               "--out", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == EXIT_USAGE == 2
    assert err == ("python -m sim run: error: the design and scenario 'table2' disagree: sample time: design 0.0001 s, "
                   f"scenario run.sample_time_s = 5e-05 s. {ADVICE}\n")
    assert not (tmp_path / "out" / "metrics.json").exists()


def test_tuning_a_spec_for_another_sample_time_stops_instead_of_refusing_every_candidate(default_spec, plant_model):
    """The tuning scenario runs at 100 us: a 50 us spec's candidates could never run there, so the
    mismatch stops the tuning with its message (it was counted as one refused candidate after
    another, with no reason given)."""
    from sim.loop.tuning import tune

    spec = default_spec.replace(sampling={"sample_time_s": 5e-5})
    with pytest.raises(ScenarioError, match="sample time: design 5e-05 s, scenario run.sample_time_s = 0.0001 s"):
        tune(spec, plant_model, "smc", max_evaluations=2, log=lambda *a: None)


# -- a scenario beyond the declared uncertainty: a warning naming the parameter -----------------

def test_the_built_in_scenarios_lie_inside_the_declared_uncertainty(default_design):
    for name in ("table2", "fig11", "tuning"):
        assert outside_declared_uncertainty(default_design, load_scenario(name)) == [], name


def test_a_stage_or_mode_beyond_the_declared_uncertainty_is_named(default_design):
    """The default spec declares m within 0.7-1.3 x 2.17 kg and a mode at 1.5-4 kHz: a 5 kg stage
    and a 900 Hz mode are each named with the scenario's value and the declared range; a design
    without a certificate says nothing."""
    heavy = load_scenario("table2").replace(stage={"mass_kg": 5.0})
    [line] = outside_declared_uncertainty(default_design, heavy)
    assert line.startswith("scenario 'table2': stage.mass_kg = 5 kg lies outside the design's declared uncertainty [1.519, 2.821] kg")
    low_mode = load_scenario("table2").replace(second_mode={"frequency_Hz": 900.0, "modal_gain": 0.04, "damping_ratio": 0.02})
    [line] = outside_declared_uncertainty(default_design, low_mode)
    assert "second_mode.frequency_Hz = 900 Hz" in line and "[1500, 4000] Hz" in line
    uncertified = dataclasses.replace(default_design, certificate=None)
    assert outside_declared_uncertainty(uncertified, heavy) == []


def test_sim_run_warns_on_a_scenario_beyond_the_declared_uncertainty(default_design, tmp_path, capsys):
    design = write_design(default_design, tmp_path / "design.json")
    scenario = tmp_path / "heavy.toml"
    scenario.write_text('extends = "table2"\n[run]\nduration_s = 0.6\n[stage]\nmass_kg = 5.0\n')
    assert main(["run", "--design", str(design), "--scenario", str(scenario), "--controller", "smc-float",
                 "--quiet", "--out", str(tmp_path / "run")]) == 0
    err = capsys.readouterr().err
    assert "python -m sim run: warning: scenario 'table2': stage.mass_kg = 5 kg lies outside" in err
