"""identify-dynamics (issue 28): the held model, truth recovery on plant sweeps, a 5-mode response, bad input.

The 20-plant figures are `python -m sim.experiments.dynamics_truth` (docs/dynamics.md); here
two plants keep `make test` short.
"""
from __future__ import annotations

import json
import math
import tomllib

import numpy as np
import pytest

from design.cli import main as design_main
from design.dynamics import model_response
from design.margins import LinearStage, stage_tf
from design.records import write_record
from design.spec import SPEC_DIR, load_spec
from sim.experiments.dynamics_truth import one_plant, truth
from sim.plant.identification import record_arrays
from sim.plant.scenario import ScenarioError, load_scenario
from sim.plant.signals import excitation_voltage, sample_times

PROG = "python -m design identify-dynamics"
TS = 1e-4
PLANTS = [  # a second mode low and high in 1.5-4 kHz, a fractional delay, amplifier corners at 2 and 6 kHz
    {"second_mode": {"frequency_Hz": 1700.0, "damping_ratio": 0.015, "modal_gain": 0.04},
     "signal_chain": {"dac_delay_samples": 0.7, "amplifier_bandwidth_Hz": 2000.0}, "run": {"seed": 7}},
    {"second_mode": {"frequency_Hz": 3400.0, "damping_ratio": 0.04, "modal_gain": 0.02},
     "signal_chain": {"dac_delay_samples": 0.2, "amplifier_bandwidth_Hz": 6000.0}, "run": {"seed": 8}},
]


def test_the_held_model_is_the_plant_chain_discretised_independently():
    # design/margins.py discretises the same chain (amplifier lag, stage, second mode, fractional
    # DAC delay, hold) by its own route (a state-space ZOH, python-control).
    stage = LinearStage(m=2.17, b=1078.0, k=3e5, dac_delay_samples=1.3, amplifier_bandwidth_Hz=3000.0,
                        mode_frequency_Hz=2600.0, mode_damping=0.02, mode_gain=0.03)
    g = stage_tf(stage, TS)
    freq = np.array([10.0, 100.0, 1000.0, 2600.0, 4000.0, 4900.0])
    reference = np.array([complex(np.ravel(g(np.exp(2j * np.pi * f * TS)))[0]) for f in freq])
    w1, zeta1 = math.sqrt(3e5 / 2.17), 1078.0 / (2 * math.sqrt(3e5 * 2.17))
    ours = model_response(freq, np.array([w1, 2 * np.pi * 2600.0]), np.array([zeta1, 0.02]), np.array([1.0, 0.03]),
                          1.3 * TS, 2 * np.pi * 3000.0, TS)
    assert np.max(np.abs(ours / reference - 1.0)) < 1e-9
    # A delay off by a tenth of a sample is seen: the comparison can fail.
    shifted = model_response(freq, np.array([w1, 2 * np.pi * 2600.0]), np.array([zeta1, 0.02]), np.array([1.0, 0.03]),
                             1.4 * TS, 2 * np.pi * 3000.0, TS)
    assert np.max(np.abs(shifted / reference - 1.0)) > 1e-2


@pytest.fixture(scope="module", params=range(len(PLANTS)), ids=["1.7kHz", "3.4kHz"])
def plant_result(request, tmp_path_factory):
    return PLANTS[request.param], one_plant(PLANTS[request.param], str(tmp_path_factory.mktemp("sweep")))


def test_truth_is_recovered_from_a_plant_sweep(plant_result):
    _, row = plant_result
    e = row["errors"]
    assert row["estimate"]["modes"] == 2 and row["estimate"]["lag"] is not None
    assert e["f1"] < 0.02 and e["zeta1"] < 0.02
    assert e["f2"] < 0.01 and e["zeta2"] < 0.2 and e["g2"] < 0.1
    assert e["delay"] < 0.1
    assert row["inside_ranges"], row["intervals"]


def test_the_sweep_record_and_the_spec_fragment(plant_result, tmp_path, capsys):
    keys, row = plant_result
    scenario = load_scenario("sweep").replace(**keys)
    record = row["record"]
    time_s = np.loadtxt(record, delimiter=",", skiprows=1, usecols=0)
    assert time_s[0] == pytest.approx(scenario.excitation.settle_s) and len(time_s) == 100_000
    out, spec_out = tmp_path / "dynamics.json", tmp_path / "stage.toml"
    assert design_main(["identify-dynamics", str(record), "-o", str(out), "--spec-out", str(spec_out),
                        "--stiffness-N-per-m", "3e5"]) == 0
    dyn = json.loads(out.read_text())
    for mode in dyn["modes"]:  # written to SIGNIFICANT digits: nothing depends on the fit's last bits
        assert all(float(f"{mode[k]:.4g}") == mode[k] for k in ("frequency_Hz", "damping_ratio", "gain"))
    assert dyn["fit"]["points"] > 1000 and dyn["selection"]["chosen"] == {"modes": 2, "lag": True}
    fragment = tomllib.loads(spec_out.read_text())
    st = scenario.stage
    assert fragment["stage"]["stiffness_N_per_m"] == 3e5
    assert fragment["stage"]["mass_kg"] == pytest.approx(st.mass_kg, rel=0.02)
    assert fragment["stage"]["damping_Ns_per_m"] == pytest.approx(st.damping_Ns_per_m, rel=0.02)
    u = fragment["uncertainty"]
    t = truth(scenario)
    m = fragment["stage"]["mass_kg"]
    assert u["mass_factor"][0] * m <= st.mass_kg <= u["mass_factor"][1] * m
    assert u["dac_delay_samples"][0] <= t["delay"] <= u["dac_delay_samples"][1]
    assert u["mode_frequency_Hz"][0] <= t["f2"] <= u["mode_frequency_Hz"][1]
    assert u["mode_damping_min"] <= t["zeta2"] and t["g2"] <= u["mode_gain_max"]
    # The fragment is a spec's [stage] and [uncertainty], read by the spec's strict reader.
    (tmp_path / "spec.toml").write_text(f'extends = "{SPEC_DIR / "default.toml"}"\n' + spec_out.read_text())
    spec = load_spec(tmp_path / "spec.toml")
    assert spec.stage.mass_kg == m and list(spec.uncertainty.mode_frequency_Hz) == u["mode_frequency_Hz"]
    capsys.readouterr()
    # Without k or m there is no [stage].
    assert design_main(["identify-dynamics", str(record), "-o", str(out), "--spec-out", str(spec_out)]) == 2
    assert "--stiffness-N-per-m" in capsys.readouterr().err


def five_mode_response(path, noise_seed=5):
    """5 modes at 300 Hz - 2.5 kHz, 12 samples of delay at 25 kHz, coherence falling above 5 kHz."""
    freq = np.arange(5.0, 12500.0, 5.0)
    modes = [(300.0, 0.02, 1e-7), (700.0, 0.015, 3e-8), (1200.0, 0.03, -1.5e-8), (1800.0, 0.01, 1e-8), (2500.0, 0.02, 5e-9)]
    s = 2j * np.pi * freq
    h = sum(g * (2 * np.pi * f) ** 2 / (s * s + 2 * z * 2 * np.pi * f * s + (2 * np.pi * f) ** 2) for f, z, g in modes)
    h = h * np.exp(-s * 12 / 25000.0)
    coherence = np.where(freq <= 5000.0, 0.995, 0.995 * np.exp(-((freq - 5000.0) / 2000.0) ** 2))
    rel = np.sqrt((1 - coherence) / (2 * 20 * coherence))  # H1's spread with 20 averages
    rng = np.random.default_rng(noise_seed)
    h = h * (1 + rel * (rng.standard_normal(len(freq)) + 1j * rng.standard_normal(len(freq))) / math.sqrt(2))
    rows = ["frequency_Hz,magnitude_dB,phase_deg,coherence"]
    rows += [f"{f!r},{m!r},{p!r},{c!r}" for f, m, p, c in
             zip(freq.tolist(), (20 * np.log10(np.abs(h))).tolist(), np.rad2deg(np.angle(h)).tolist(), coherence.tolist())]
    path.write_text("\n".join(rows) + "\n")
    return modes


def test_a_five_mode_response_with_twelve_samples_of_delay(tmp_path, capsys):
    modes = five_mode_response(tmp_path / "frf.csv")
    out = tmp_path / "dynamics.json"
    assert design_main(["identify-dynamics", str(tmp_path / "frf.csv"), "-o", str(out), "--band-Hz", "1", "5000",
                        "--sample-time-s", "4e-5"]) == 0
    dyn = json.loads(out.read_text())
    assert dyn["fit"]["relative_rms"] <= 0.05 and dyn["fit"]["band_Hz"][1] <= 5000.0
    assert [m["frequency_Hz"] for m in dyn["modes"]] == pytest.approx([f for f, _, _ in modes], rel=0.01)
    assert dyn["delay_samples"] == pytest.approx(12.0, abs=0.1)


def _fails(capsys, path, *extra):
    assert design_main(["identify-dynamics", str(path), "-o", str(path.with_suffix(".json")), *extra]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith(f"{PROG}: error: {path}: ")
    return err


def test_bad_frequency_responses_stop_with_one_line(tmp_path, capsys):
    five_mode_response(tmp_path / "good.csv")
    lines = (tmp_path / "good.csv").read_text().splitlines()
    swapped = lines[:10] + [lines[11], lines[10]] + lines[12:]
    (tmp_path / "order.csv").write_text("\n".join(swapped) + "\n")
    assert "strictly increasing" in _fails(capsys, tmp_path / "order.csv")
    (tmp_path / "nan.csv").write_text("\n".join(lines[:20] + [lines[20].replace(lines[20].split(",")[1], "nan")] + lines[21:]))
    assert "NaN or inf" in _fails(capsys, tmp_path / "nan.csv")
    low = [lines[0]] + [",".join(line.split(",")[:3] + ["0.3"]) for line in lines[1:]]
    (tmp_path / "incoherent.csv").write_text("\n".join(low) + "\n")
    assert "coherence above 0.5" in _fails(capsys, tmp_path / "incoherent.csv")


def test_bad_time_records_stop_with_one_line(tmp_path, capsys):
    t = np.arange(20000) * TS
    rng = np.random.default_rng(1)
    # A 5 Hz sine excites no band.
    sine = 50.0 + 40.0 * np.sin(2 * np.pi * 5.0 * t)
    write_record(tmp_path / "sine.csv", t, sine, 1e-7 * sine + 2e-9 * rng.standard_normal(len(t)))
    assert "does not excite a band" in _fails(capsys, tmp_path / "sine.csv")
    # A chirp's first 0.2 s sweeps 10-34 Hz only.
    scenario = load_scenario("sweep").replace(run={"duration_s": 2.3})
    times, volts, position = record_arrays(scenario)
    write_record(tmp_path / "start.csv", times[:2000], volts[:2000], position[:2000])
    assert "does not excite a band" in _fails(capsys, tmp_path / "start.csv")
    # A multisine excites the band every 50 ms, but 0.3 s give frequency points 39 Hz apart: too coarse for a 59 Hz mode.
    multisine = scenario.replace(excitation={"kind": "multisine", "sweep_period_s": 0.05, "band_Hz": (20.0, 4500.0)})
    times, volts, position = record_arrays(multisine)
    write_record(tmp_path / "short.csv", times[:3000], volts[:3000], position[:3000])
    assert "too short for the lowest mode" in _fails(capsys, tmp_path / "short.csv")
    # An inf in the input column.
    write_record(tmp_path / "ok.csv", times[:2000], volts[:2000], position[:2000])
    text = (tmp_path / "ok.csv").read_text().replace(repr(float(volts[500])), "inf", 1)
    (tmp_path / "inf.csv").write_text(text)
    assert "NaN or inf" in _fails(capsys, tmp_path / "inf.csv")


def test_the_sweep_excitation_covers_its_band_and_is_checked():
    scenario = load_scenario("sweep")
    e = scenario.excitation
    t = sample_times(scenario)
    volts = excitation_voltage(scenario, t)
    after = volts[t >= e.settle_s]
    assert volts[0] == 0.0 and abs(after - e.offset_V).max() <= e.amplitude_V + 1e-9
    spectrum = np.abs(np.fft.rfft(after[:10000] - e.offset_V)) ** 2  # one sweep period
    freq = np.fft.rfftfreq(10000, TS)
    inside = spectrum[(freq >= 20.0) & (freq <= 4000.0)]
    assert inside.min() > 1e-3 * inside.max()  # a log chirp: power falls as 1/f, 23 dB over the band
    assert spectrum[freq > 4700.0].max() < 1e-3 * inside.max()
    with pytest.raises(ScenarioError, match="excitation.band_Hz"):
        scenario.replace(excitation={"band_Hz": (10.0, 6000.0)})
    multisine = scenario.replace(excitation={"kind": "multisine", "sweep_period_s": 0.5})
    assert abs(excitation_voltage(multisine, t)[t >= e.settle_s] - e.offset_V).max() == pytest.approx(e.amplitude_V, rel=0.05)
