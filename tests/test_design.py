"""Design pipeline in floating point (issue 3 'Must show'): specs, identification on the
plant's record, the float SMC in closed loop, impedance in contact, drift rejection."""
import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from design.laws import PidFloat, SmcFloat, impedance_facts
from design.pipeline import SCHEMA, read_design, write_design
from design.spec import SpecError, load_spec, spec_markdown
from sim.loop.closed_loop import metrics, run_closed_loop
from sim.plant.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
SENSOR_NOISE_NM = 2.0


# The session's design fixtures (tests/conftest.py), built once per worker.
@pytest.fixture
def spec(default_spec):
    return default_spec


@pytest.fixture
def model(plant_model):
    return plant_model


@pytest.fixture
def design(default_design):
    return default_design


def free_motion(**changes):
    """26 degC, no load, 1 Hz sine of 10 um amplitude (1 to 21 um), 1.5 s."""
    base = dict(run={"duration_s": 1.5}, temperature={"times_s": (0.0,), "values_C": (26.0,)},
                load={"enabled": False}, reference={"kind": "sine", "offset_um": 11.0, "amplitude_um": 10.0, "frequency_Hz": 1.0})
    for key, value in changes.items():
        base.setdefault(key, {}).update(value)
    return load_scenario("table2").replace(**base)


def test_identification_on_the_plants_record(model):
    assert model.fit["rms_pct"] <= 0.5
    assert model.fit["skipped"] == 0  # the plant starts at rest: the whole record is fitted


def test_design_artefact_has_what_codegen_and_sim_need(design, tmp_path):
    assert design.schema == SCHEMA
    for key in ("stage", "impedance", "smc", "observer", "pid", "pi_model", "compensator", "converters", "ranges"):
        assert getattr(design, key) is not None
    report = design.observer.report
    assert max(report["eigenvalue_magnitudes"]) < 1 and report["lyapunov"]["min_eig_P"] > 0
    path = tmp_path / "design.json"
    write_design(design, path)
    assert read_design(path).smc == design.smc


def test_impedance_facts_warn_for_table1_damping():
    facts = impedance_facts(0.8, 5.0, 1e5)
    assert facts["damping_ratio"] == pytest.approx(5.0 / (2 * np.sqrt(1e5 * 0.8)))
    assert facts["natural_frequency_Hz"] == pytest.approx(np.sqrt(1e5 / 0.8) / (2 * np.pi))
    assert facts["warnings"] and "below 0.1" in facts["warnings"][0]
    assert not impedance_facts(0.8, 200.0, 1e5)["warnings"]


def test_tuned_set_keeps_mb_and_kb(spec, design):
    assert design.smc.gain_set == "tuned"
    assert design.impedance.mb == spec.impedance.mass_kg == 0.8
    assert design.impedance.kb == spec.impedance.stiffness_N_per_m == 1e5


def test_float_smc_tracks_within_four_times_sensor_noise(design):
    # The ensemble-tuned gains trade a little nominal tracking for the perturbed plants: about
    # 6.5 nm RMS here (the gains tuned on the nominal plant alone gave 4.9 nm, under 3x noise).
    run = run_closed_loop(free_motion(), SmcFloat(design), progress=False)
    m = metrics(run, design, settle_s=0.5)
    assert m["contact_fraction"] == 0.0
    assert m["rms_um"] * 1e3 <= 4 * SENSOR_NOISE_NM, m


def test_steady_contact_realises_the_target_stiffness(design):
    """Pressed into the load cell, the stage yields: x - xd = -Fe / kb within 5 %."""
    s = free_motion(run={"duration_s": 1.0}, load={"enabled": True, "gap_um": 10.0, "stiffness_N_per_m": 1e5},
                    reference={"kind": "step", "offset_um": 8.0, "amplitude_um": 5.0, "step_time_s": 0.2})
    run = run_closed_loop(s, SmcFloat(design), progress=False)
    last = run["time"] > 0.8
    deflection = np.mean((run["position"] - run["xd"])[last])
    force = np.mean(run["contact_force"][last])
    assert force > 0.1  # N: really in contact
    assert deflection == pytest.approx(-force / design.impedance.kb, rel=0.05)


def test_temperature_drift_is_rejected(design):
    cold = metrics(run_closed_loop(free_motion(), SmcFloat(design), progress=False), design)
    hot = metrics(run_closed_loop(free_motion(temperature={"values_C": (45.0,)}), SmcFloat(design), progress=False), design)
    assert hot["rms_um"] <= 2 * cold["rms_um"], (cold, hot)


def test_pid_runs_through_the_same_feedforward(design):
    """The PID's feedback corrects what the feedforward leaves: against the same loop with its
    gains at zero (the inverse PI model alone), the robust PID (a slow PI, crossover 4 Hz) halves
    the error at 26 degC (measured 0.068 against 0.148 um RMS) and cuts the thermal error at
    45 degC by more than ten (0.146 against 2.15 um)."""
    open_loop = dataclasses.replace(design, pid=dataclasses.replace(design.pid, kp=0.0, ki_per_s=0.0, kd_s=0.0))
    for temperature, factor in ((26.0, 0.6), (45.0, 0.1)):
        scenario = free_motion(temperature={"values_C": (temperature,)})
        with_feedback = metrics(run_closed_loop(scenario, PidFloat(design), progress=False), design)
        alone = metrics(run_closed_loop(scenario, PidFloat(open_loop), progress=False), open_loop)
        assert with_feedback["rms_um"] < factor * alone["rms_um"], (temperature, with_feedback, alone)
    assert with_feedback["rms_um"] < 0.2  # tracks; the comparison itself is Table 2's job


def test_saturation_is_recovered_with_anti_windup(design):
    """A reference beyond the stroke for 0.3 s drives the voltage to its limit; once the
    reference is reachable again, the SMC is back on track within 0.2 s."""
    s = free_motion(run={"duration_s": 1.0},
                    reference={"kind": "step", "offset_um": 10.0, "amplitude_um": 30.0, "step_time_s": 0.3, "step_duration_s": 0.3})
    run = run_closed_loop(s, SmcFloat(design), progress=False)
    during = (run["time"] > 0.4) & (run["time"] < 0.6)
    assert np.all(run["volts"][during] >= design.converters.voltage_max_V - 0.01)
    after = run["time"] > 0.8
    assert np.max(np.abs(run["position"] - run["xd"])[after]) < 0.05e-6
    assert np.max(np.abs(run["s"])) < 1.0  # S did not wind up


def test_bad_specs_are_rejected(tmp_path):
    cases = [
        ("[stage]\nmass_kg = 1.0\n", "missing key 'stage.damping_Ns_per_m'"),
        ('extends = "defaults"\n[stage]\nmass_kg = -1.0\n', "'stage.mass_kg' [kg] must be > 0"),
        ('extends = "defaults"\n[stag]\nmass_kg = 1.0\n', "unknown section or key 'stag'"),
        ('extends = "defaults"\n[observer]\nbandwith_Hz = 100.0\n', "unknown key 'observer.bandwith_Hz'"),
        ('extends = "defaults"\n[sampling]\nsample_time_s = 0.0\n', "'sampling.sample_time_s' [s] must be > 0"),
        ('extends = "defaults"\n[observer]\nbandwidth_Hz = 4000.0\n', "'observer.bandwidth_Hz' must be below"),
        ('extends = "defaults"\n[actuator]\nvoltage_min_V = 100.0\nvoltage_max_V = -20.0\n', "inverted range"),
        ('extends = "defaults"\n[controller]\ngain_set = "best"\n', "must be one of ['table1', 'tuned', 'stage']"),
    ]
    for text, message in cases:
        path = tmp_path / "bad.toml"
        path.write_text(text)
        with pytest.raises(SpecError) as err:
            load_spec(path)
        assert message in str(err.value) and str(path) in str(err.value)


def test_design_cli_writes_a_design_and_rejects_a_bad_spec(tmp_path):
    """The default spec is not certified against its declared uncertainty (issue 25): refused,
    one error line naming the law, the corner and the margin; built with --allow-uncertified,
    which the design's certificate and a warning say."""
    out = tmp_path / "design.json"
    done = subprocess.run([sys.executable, "-m", "sim", "design", "default", "-o", str(out)], cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 2 and not out.exists()
    lines = done.stderr.strip().splitlines()  # the plant-side notes (which plant it ran on), then one error line
    assert lines[-1].startswith("python -m sim design: error: the proposed law (SMC) is not certified: disk margin alpha = ")
    assert "at corner " in lines[-1] and sum("error:" in line for line in lines) == 1
    assert all(line.startswith("python -m sim design: ") for line in lines)
    done = subprocess.run([sys.executable, "-m", "sim", "design", "default", "--allow-uncertified", "-o", str(out)], cwd=ROOT,
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "warning: built uncertified (--allow-uncertified)" in done.stderr
    design = read_design(out)
    assert design.schema == SCHEMA and design.certificate["built_uncertified"]
    bad = tmp_path / "bad.toml"
    bad.write_text('extends = "defaults"\n[stage]\nmass_kg = nan\n')
    done = subprocess.run([sys.executable, "-m", "sim", "design", str(bad), "-o", str(tmp_path / "x.json")], cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 2 and "stage.mass_kg" in done.stderr and "Traceback" not in done.stderr
    assert not (tmp_path / "x.json").exists()


def test_the_design_cli_builds_from_data_alone(tmp_path, model):
    """python -m design takes the spec and a model; a spec that asks for simulated ranges is
    sent to python -m sim design, which runs the plant."""
    model_path = tmp_path / "model.json"
    model_path.write_text(model.to_json())
    run = lambda *args: subprocess.run([sys.executable, "-m", "design", *map(str, args)], cwd=ROOT,  # noqa: E731
                                       capture_output=True, text=True)
    done = run("default", "--model", model_path, "-o", tmp_path / "a.json")
    assert done.returncode == 2 and "python -m sim design" in done.stderr and not (tmp_path / "a.json").exists()
    pure = tmp_path / "pure.toml"
    pure.write_text(f'extends = "{ROOT / "design/specs/default.toml"}"\n[fixed_point]\nsimulation_s = 0.0\n')
    done = run(pure, "--model", model_path, "--allow-uncertified", "-o", tmp_path / "b.json")
    assert done.returncode == 0, done.stderr
    assert read_design(tmp_path / "b.json").fixed_point.simulated_max is None


def test_sim_run_writes_metrics_and_figures(tmp_path, design):
    path = write_design(design, tmp_path / "design.json")
    scen = tmp_path / "short.toml"
    scen.write_text('extends = "' + str(ROOT / "sim/plant/scenarios/table2.toml") + '"\n[run]\nduration_s = 1.0\n')
    done = subprocess.run([sys.executable, "-m", "sim", "run", "--design", str(path), "--scenario", str(scen),
                           "--controller", "smc-float", "--out", str(tmp_path / "out"), "--quiet"], cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    result = json.loads((tmp_path / "out" / "metrics.json").read_text())
    for key in ("e_max_um", "rms_um", "free_motion_rms_um", "peak_contact_force_N", "impedance_realisation_rms_um"):
        assert np.isfinite(result[key])
    assert (tmp_path / "out" / "tracking.png").stat().st_size > 1000
    done = subprocess.run([sys.executable, "-m", "sim", "run", "--design", str(path), "--scenario", str(scen),
                           "--controller", "smc-magic", "--out", str(tmp_path / "o2")], cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 2 and "unknown controller 'smc-magic'" in done.stderr


def test_spec_schema_doc_is_current():
    assert (ROOT / "docs" / "spec-schema.md").read_text() == spec_markdown()


def test_a_simulated_run_beyond_the_position_adc_is_refused(spec, model):
    """issue 26: a 15 um stage whose design simulated 106 um (ADC span 40 um) was accepted silently.
    A simulation that leaves the position ADC's span now stops the design, naming both figures;
    one inside it (the default's 17 um against 40 um) is accepted."""
    from design.errors import DesignError
    from design.pipeline import build_design

    seen = {"position": 1.06e-4, "velocity": 1e-3, "acceleration": 1.0, "force": 1.0, "sliding": 1e-4, "integral": 1e-8}
    with pytest.raises(DesignError, match=r"reaches \|x\^\| = 106 um, beyond the position ADC's span \[-10, 40\] um"):
        build_design(spec, model, simulate=lambda design, seconds: seen)
    inside = build_design(spec, model, simulate=lambda design, seconds: {**seen, "position": 1.7e-5})
    assert inside.fixed_point.simulated_max["position"] == 1.7e-5


def test_design_json_reads_back_the_same_and_keeps_rows_on_one_line(default_design):
    """design.json as written is the design exactly (every number's text as json.dumps writes it),
    a certificate row on one line, and well under the size of the plain two-space indent."""
    from design.pipeline import design_json

    content = default_design.to_dict()
    text = design_json(content)
    assert json.loads(text) == content
    row = default_design.certificate["laws"]["smc"]["rows"][0]
    assert json.dumps(row) + "," in [line.strip() for line in text.splitlines()]
    assert len(text) < 0.6 * len(json.dumps(content, indent=2))
    assert design_json({"a": [], "b": {}, "c": [[1, 2], {"d": None}]}) == \
        '{\n  "a": [],\n  "b": {},\n  "c": [\n    [1, 2],\n    {\n      "d": null\n    }\n  ]\n}'
