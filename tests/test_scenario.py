"""Scenario files: the shipped ones load; bad ones stop with the file and the key named."""
import subprocess
import sys
from pathlib import Path

import pytest

from sim.plant.scenario import SCENARIO_DIR, ScenarioError, load_scenario
from sim.plant.schema_doc import schema_markdown

ROOT = Path(__file__).resolve().parents[1]
GOOD = """
extends = "defaults"
[run]
duration_s = 1.0
"""


def write(tmp_path, text, name="bad.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize("name", sorted(p.stem for p in SCENARIO_DIR.glob("*.toml")))
def test_shipped_scenarios_load(name):
    s = load_scenario(SCENARIO_DIR / f"{name}.toml")
    assert s.steps >= 1 and s.run.name == name


def test_table2_defaults_are_the_issue_figures():
    s = load_scenario("table2")
    assert (s.reference.offset_um - s.reference.amplitude_um, s.reference.offset_um + s.reference.amplitude_um) == (2.0, 18.0)
    assert s.reference.frequency_Hz == 1.0 and s.load.gap_um == 16.0 and s.load.stiffness_N_per_m == 1e5
    assert s.signal_chain.position_noise_nm == 2.0 and s.signal_chain.force_noise_mN == 5.0
    assert s.temperature.times_s == (0.0, 40.0, 75.0) and s.temperature.values_C == (31.0, 45.0, 41.0)
    assert s.run.sample_time_s == 1e-4 and s.run.duration_s == 75.0
    assert load_scenario("fig11").reference.frequency_Hz == 10.0


def test_extends_overrides_only_what_it_states(tmp_path):
    s = load_scenario(write(tmp_path, GOOD, "ok.toml"))
    assert s.run.duration_s == 1.0 and s.stage.mass_kg == 2.17


@pytest.mark.parametrize("base", ["table2", "table2.toml"])
def test_extends_names_a_builtin_scenario(tmp_path, base):
    """A user's scenario outside the checkout extends a built-in one by name (issue 26)."""
    s = load_scenario(write(tmp_path, f'extends = "{base}"\n[run]\nsample_time_s = 5e-5\n', "mine.toml"))
    assert s == load_scenario("table2").replace(run={"sample_time_s": 5e-5})


def test_extends_prefers_a_file_beside_the_scenario(tmp_path):
    write(tmp_path, 'extends = "defaults"\n[run]\nname = "beside"\n', "table2.toml")
    s = load_scenario(write(tmp_path, 'extends = "table2.toml"\n', "mine.toml"))
    assert s.run.name == "beside"  # the file beside, of exactly that name, wins over the built-in table2
    assert load_scenario(write(tmp_path, 'extends = "table2"\n', "other.toml")).run.name == "table2"  # no file "table2"


def test_extends_an_unknown_name_lists_the_builtin_scenarios(tmp_path):
    path = write(tmp_path, 'extends = "tabel2"\n', "mine.toml")
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    builtin = ", ".join(["defaults", *sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))])
    assert str(err.value) == (f"{path}: 'extends' names 'tabel2': no such scenario file beside it ({tmp_path / 'tabel2'}) "
                              f"and no built-in scenario of that name (built-in: {builtin})")


def test_extends_a_missing_path_is_still_no_such_file(tmp_path):
    with pytest.raises(ScenarioError, match="no such scenario file"):
        load_scenario(write(tmp_path, 'extends = "sub/table2.toml"\n', "mine.toml"))


BAD = [
    ("missing key", "[run]\nname='x'\n", "missing key 'run.description'"),
    ("missing section", "\n".join(f"[{n}]" for n in ["run"]) + "\n", "missing key 'run.name'"),
    ("unknown key", GOOD + "[stage]\nmas_kg = 2.0\n", "unknown key 'stage.mas_kg'"),
    ("unknown section", GOOD + "[stagee]\nmass_kg = 2.0\n", "unknown section or key 'stagee'"),
    ("wrong type", GOOD.replace("1.0", "'long'"), "'run.duration_s' [s] must be of type float"),
    ("bool for number", GOOD + "[stage]\nmass_kg = true\n", "'stage.mass_kg' [kg] must be of type float"),
    ("negative mass", GOOD + "[stage]\nmass_kg = -2.17\n", "'stage.mass_kg' [kg] must be > 0"),
    ("zero sample time", GOOD.replace("duration_s = 1.0", "sample_time_s = 0.0"), "'run.sample_time_s' [s] must be > 0"),
    ("nan", GOOD + "[stage]\nstiffness_N_per_m = nan\n", "'stage.stiffness_N_per_m' [N/m] must be finite"),
    ("inverted range", GOOD + "[signal_chain]\ndac_min_V = 10.0\ndac_max_V = -10.0\n", "'signal_chain.dac_max_V' must be above signal_chain.dac_min_V"),
    ("bad choice", GOOD + "[excitation]\nkind = 'square'\n", "'excitation.kind' must be one of"),
    ("list lengths", GOOD + "[temperature]\ntimes_s = [0.0, 1.0]\nvalues_C = [20.0]\n", "'temperature.values_C' must have one value per entry"),
    ("list of strings", GOOD + "[creep]\ntime_constants_s = ['a']\n", "'creep.time_constants_s' [s] must be a list of numbers"),
    ("load levels without load", GOOD + "[load]\nenabled = false\n[openloop]\nload_stiffnesses_N_per_m = [1e5]\n",
     "'openloop.load_stiffnesses_N_per_m' needs load.enabled = true"),
    ("zero load level", GOOD + "[openloop]\nload_stiffnesses_N_per_m = [0.0]\n",
     "'openloop.load_stiffnesses_N_per_m' [N/m] must be > 0"),
    ("not toml", "[run\n", "not valid TOML"),
    ("bad extends", 'extends = "nowhere.toml"\n', "no such scenario file"),
    ("corner over a half period", GOOD + "[reference]\nkind = 'triangle'\ncorner_fraction = 1.5\n", "'reference.corner_fraction' must be at most 1"),
    ("multisine lengths", GOOD + "[reference]\nmultisine_frequencies_Hz = [1.0, 2.0]\nmultisine_weights = [1.0]\n", "'reference.multisine_weights' must have one weight per entry"),
    ("multisine all zero", GOOD + "[reference]\nkind = 'multisine'\nmultisine_weights = [0.0, 0.0, 0.0]\n", "'reference.multisine_weights' must have a positive weight"),
    ("negative ramp rate", GOOD + "[reference]\nramp_rate_um_per_s = -1.0\n", "'reference.ramp_rate_um_per_s' [um/s] must be > 0"),
    ("delay 3 samples", GOOD + "[signal_chain]\ndac_delay_samples = 3.0\n", "'signal_chain.dac_delay_samples' must be at most 2 samples"),
    ("negative delay", GOOD + "[signal_chain]\ndac_delay_samples = -0.5\n", "'signal_chain.dac_delay_samples' [samples] must be >= 0"),
    ("negative amplifier bandwidth", GOOD + "[signal_chain]\namplifier_bandwidth_Hz = -1.0\n",
     "'signal_chain.amplifier_bandwidth_Hz' [Hz] must be >= 0"),
    ("negative current limit", GOOD + "[signal_chain]\namplifier_current_limit_mA = -100.0\n",
     "'signal_chain.amplifier_current_limit_mA' [mA] must be >= 0"),
    ("zero capacitance", GOOD + "[signal_chain]\npiezo_capacitance_uF = 0.0\n", "'signal_chain.piezo_capacitance_uF' [uF] must be > 0"),
    ("negative sensor bandwidth", GOOD + "[signal_chain]\nposition_sensor_bandwidth_Hz = -3e3\n",
     "'signal_chain.position_sensor_bandwidth_Hz' [Hz] must be >= 0"),
    ("amplifier on a creep lag", GOOD + "[signal_chain]\namplifier_bandwidth_Hz = 1.5915494309189535\n",
     "'signal_chain.amplifier_bandwidth_Hz' puts the amplifier's time constant on a creep time constant"),
    ("overdamped mode", GOOD + "[second_mode]\ndamping_ratio = 1.5\n", "'second_mode.damping_ratio' must be below 1"),
    ("zero mode frequency", GOOD + "[second_mode]\nfrequency_Hz = 0.0\n", "'second_mode.frequency_Hz' [Hz] must be > 0"),
    ("negative modal gain", GOOD + "[second_mode]\nmodal_gain = -0.1\n", "'second_mode.modal_gain' must be >= 0"),
    ("unknown disturbance", GOOD + "[disturbance]\nkind = 'impulse'\n", "'disturbance.kind' must be one of"),
    ("zero noise bandwidth", GOOD + "[disturbance]\nkind = 'noise'\nnoise_bandwidth_Hz = 0.0\n",
     "'disturbance.noise_bandwidth_Hz' [Hz] must be > 0"),
    ("unknown load motion", GOOD + "[load]\nmotion = 'square'\n", "'load.motion' must be one of"),
    ("unknown hysteresis family", GOOD + "[hysteresis]\nfamily = 'preisach'\n", "'hysteresis.family' must be one of"),
    ("misspelled new key", GOOD + "[signal_chain]\ndac_delay = 0.5\n", "unknown key 'signal_chain.dac_delay'"),
]


@pytest.mark.parametrize("case,text,message", BAD, ids=[c[0] for c in BAD])
def test_bad_scenarios_are_rejected(tmp_path, case, text, message):
    path = write(tmp_path, text)
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    assert message in str(err.value)
    assert "nowhere.toml" in str(err.value) or str(path) in str(err.value)


def test_cli_reports_bad_scenario_without_traceback(tmp_path):
    path = write(tmp_path, GOOD + "[stage]\nmass_kg = -1.0\n")
    proc = subprocess.run([sys.executable, "-m", "sim", "openloop", str(path), "--out", str(tmp_path / "o")],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and "stage.mass_kg" in proc.stderr and str(path) in proc.stderr


def test_schema_doc_is_current():
    assert (ROOT / "docs" / "scenario-schema.md").read_text() == schema_markdown()
