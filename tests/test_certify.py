"""The certificate (issue 25): declared uncertainty, both laws' linear loops at every corner, the
refusal of an uncertified design, and the closed loop on a corner plant as a second route."""
import dataclasses
import math

import control
import numpy as np
import pytest

from design import certify
from design.certificate_text import certificate_paragraph
from design.errors import DesignError, SpecError
from design.laws import PidFloat, SmcFloat
from design.margins import PidGains, loop_margins_with_effects
from design.pipeline import build_design
from design.spec import load_spec
from design.uncertainty import Corner, corners, mode_grid
from sim.experiments.campaign_file import load_campaign
from sim.loop.corner_loop import run_corner
from sim.plant.scenario import load_scenario
from tests.conftest import GENERATED

NOMINAL = dict(m=2.17, b=1078.0, k=3e5, gain=1.0, kc=0.0, bc=0.0, dac_delay_samples=0.0, amplifier_bandwidth_Hz=0.0,
               sensor_bandwidth_Hz=0.0, mode_frequency_Hz=0.0, mode_gain=0.0, mode_damping=0.02)
# A narrow declared uncertainty around the nominal stage that the default proposed law holds
# (smallest alpha 0.80) and the same law with a 600 Hz observer does not.
NARROW = dict(mass_factor=[1.0, 1.0], damping_factor=[1.0, 1.0], stiffness_factor=[1.0, 1.0], actuator_gain=[1.0, 1.0],
              contact_stiffness_N_per_m=[1e5, 1e5], dac_delay_samples=[0.0, 0.5], amplifier_bandwidth_Hz=[1e4, 1e4],
              mode_frequency_Hz=[1500.0, 4000.0], mode_gain_max=0.01, mode_damping_min=0.03, mode_grid_step_Hz=250.0)


@pytest.fixture(scope="module")
def float_typed(default_spec, plant_model):
    return build_design(default_spec, plant_model, fixed_point=False)


@pytest.fixture(scope="module")
def float_design(float_typed):
    return float_typed.to_dict()  # design/certify.py works on design.json's content (it is being reworked)


def _corner(**changes) -> Corner:
    return Corner(**{**NOMINAL, **changes})


def _loops(design, law):
    ts = design["sample_time_s"]
    return certify.LawLoops(certify.CONTROLLERS[law](design), ts, certify.frequency_grid(ts, (1500.0, 4000.0), 0.01))


# -- the declared uncertainty ------------------------------------------------------------------

def _outside(campaign, spec) -> list[str]:
    """Where a robustness campaign draws plants outside the spec's declared uncertainty."""
    base, u, problems = campaign.base, spec.uncertainty, []

    def span(key, nominal):
        v = campaign.vary[key]
        return (v.low * nominal, v.high * nominal) if v.relative else (v.low, v.high)

    def inside(key, drawn, declared):
        if not (declared[0] <= drawn[0] + 1e-9 * abs(drawn[0]) and drawn[1] <= declared[1] + 1e-9 * abs(drawn[1])):
            problems.append(f"{key}: drawn {drawn}, declared {declared}")

    st = spec.stage
    for key, factor, nominal, scenario_value in (
            ("stage.mass_kg", u.mass_factor, st.mass_kg, base.stage.mass_kg),
            ("stage.damping_Ns_per_m", u.damping_factor, st.damping_Ns_per_m, base.stage.damping_Ns_per_m),
            ("stage.stiffness_N_per_m", u.stiffness_factor, st.stiffness_N_per_m, base.stage.stiffness_N_per_m)):
        inside(key, span(key, scenario_value), (factor[0] * nominal, factor[1] * nominal))
    inside("load.stiffness_N_per_m", span("load.stiffness_N_per_m", base.load.stiffness_N_per_m), u.contact_stiffness_N_per_m)
    inside("signal_chain.dac_delay_samples", span("signal_chain.dac_delay_samples", 1.0), u.dac_delay_samples)
    inside("signal_chain.amplifier_bandwidth_Hz", span("signal_chain.amplifier_bandwidth_Hz", 1.0), u.amplifier_bandwidth_Hz)
    inside("second_mode.frequency_Hz", span("second_mode.frequency_Hz", 1.0), u.mode_frequency_Hz)
    inside("second_mode.modal_gain", span("second_mode.modal_gain", 1.0), (0.0, u.mode_gain_max))
    inside("second_mode.damping_ratio", span("second_mode.damping_ratio", 1.0), (u.mode_damping_min, math.inf))
    # the actuator gain: the stroke's factor times the thermal change at the temperatures drawn
    stroke = span("hysteresis.stroke_um", base.hysteresis.stroke_um)
    identified = load_scenario("identification").hysteresis.stroke_um
    temps = [t for profile in campaign.vary["temperature.values_C"].values for t in profile]
    thermal = [1 + base.thermal.stroke_per_K * (t - base.hysteresis.reference_temperature_C) for t in temps]
    inside("hysteresis.stroke_um", (stroke[0] / identified * min(thermal), stroke[1] / identified * max(thermal)),
           u.actuator_gain)
    # what the linear loop does not model: the hysteresis loop's shape, and the temperature beyond its gain
    known = {"stage.mass_kg", "stage.damping_Ns_per_m", "stage.stiffness_N_per_m", "load.stiffness_N_per_m",
             "signal_chain.dac_delay_samples", "signal_chain.amplifier_bandwidth_Hz", "second_mode.frequency_Hz",
             "second_mode.modal_gain", "second_mode.damping_ratio", "hysteresis.stroke_um", "temperature.values_C",
             "hysteresis.loop_width_pct", "hysteresis.family"}
    problems += [f"{key}: drawn by the campaign, not declared" for key in campaign.vary
                 if key not in known and key not in LOOP_INPUTS]
    return problems


# What a campaign may draw that is not the plant the certificate covers: the loop's inputs. The
# noise (its seed), the reference, where the load cell stands (contact timing; its stiffness kc is
# declared) and the disturbance force P(t) change what the loop is asked to do, not its margins.
LOOP_INPUTS = {"run.seed", "reference.kind", "reference.offset_um", "reference.amplitude_um", "reference.frequency_Hz",
               "load.motion", "load.motion_amplitude_um", "load.motion_frequency_Hz", "load.motion_rate_um_per_s",
               "disturbance.kind", "disturbance.amplitude_N", "disturbance.step_time_s", "disturbance.frequency_Hz"}


def test_the_default_campaign_lies_inside_the_declared_uncertainty():
    assert _outside(load_campaign("robustness"), load_spec("default")) == []


def test_a_plant_key_the_uncertainty_does_not_declare_is_caught():
    campaign = load_campaign("robustness")
    drawn = dict(campaign.vary, **{"load.damping_Ns_per_m": campaign.vary["load.stiffness_N_per_m"]})
    assert _outside(dataclasses.replace(campaign, vary=drawn), load_spec("default")) == [
        "load.damping_Ns_per_m: drawn by the campaign, not declared"]


def test_a_narrowed_range_puts_the_campaign_outside_it():
    spec = load_spec("default")
    assert _outside(load_campaign("robustness"), spec.replace(uncertainty={"damping_factor": (0.2, 2.0)})) == [
        "stage.damping_Ns_per_m: drawn (107.80000000000001, 2156.0), declared (215.60000000000002, 2156.0)"]
    narrowed = spec.replace(uncertainty={"mode_gain_max": 0.04, "actuator_gain": (0.8, 1.2)})
    assert [p.split(":")[0] for p in _outside(load_campaign("robustness"), narrowed)] == ["second_mode.modal_gain",
                                                                                          "hysteresis.stroke_um"]


def test_the_uncertainty_section_is_read_strictly(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('extends = "defaults"\n[uncertainty]\ndac_delay_samples = [1.0, 0.5]\n')
    with pytest.raises(SpecError, match=r"'uncertainty.dac_delay_samples' must be \[low, high\]"):
        load_spec(bad)
    bad.write_text('extends = "defaults"\n[uncertainty]\nmode_damping = 0.01\n')
    with pytest.raises(SpecError, match="unknown key 'uncertainty.mode_damping'"):
        load_spec(bad)


def test_the_corners_are_every_end_and_the_band_grid():
    spec = load_spec("default")
    grid = mode_grid(spec.uncertainty)
    assert grid[0] == 1500.0 and grid[-1] == 4000.0 and max(np.diff(grid)) <= 100.0
    cs = corners(spec.stage, spec.uncertainty)
    assert len(cs) == 2 ** 3 * 2 * 3 * 2 * 2 * (1 + len(grid))
    assert {c.m for c in cs} == {0.7 * 2.17, 1.3 * 2.17} and {c.kc for c in cs} == {0.0, 3e4, 3e5}
    assert {c.mode_gain for c in cs} == {0.0, 0.05} and {c.mode_damping for c in cs if c.mode_gain} == {0.01}


def test_the_band_grid_is_fine_enough(float_design):
    """A grid four times finer finds no mode frequency worse by more than 0.01 in alpha."""
    u = load_spec("default").uncertainty
    loops = _loops(float_design, "pid")
    at = lambda step: min(loops.analyse(_corner(dac_delay_samples=1.0, amplifier_bandwidth_Hz=1e4, mode_frequency_Hz=hz,
                                                mode_gain=u.mode_gain_max, mode_damping=u.mode_damping_min))["alpha"]
                          for hz in mode_grid(u, step))
    assert at(u.mode_grid_step_Hz / 4) >= at(u.mode_grid_step_Hz) - 0.01


# -- the linear loops ----------------------------------------------------------------------------

@pytest.mark.parametrize("law, cls", [("smc", SmcFloat), ("pid", PidFloat)])
def test_the_linear_law_is_the_float_law_inside_its_boundary_layer(float_design, float_typed, law, cls):
    """design/laws.py's step (the firmware's reference), driven by codes near zero with zero
    references (no clamp, |S| < phi), against the certifier's state-space law; a law built with
    the wrong observer gain is caught."""
    controller = certify.CONTROLLERS[law](float_design)
    rng = np.random.default_rng(3)
    float_law = cls(float_typed)
    codes = list(zip(rng.integers(13300, 13500, 200), rng.integers(13000, 13200, 200)))

    def worst_difference(model):
        float_law.reset()
        float_law.step(int(codes[0][0]), int(codes[0][1]), 0.0, 0.0, 0.0)
        state = (np.array([*float_law.observer.s, float_law.fe, float_law.u_prev, float_law.s]) if law == "smc"
                 else np.array([float_law.integral, float_law.deriv, float_law.e_prev]))
        diffs, outs = [], []
        for pos, force in codes[1:]:
            float_law.step(int(pos), int(force), 0.0, 0.0, 0.0)
            assert float_law.x_min < float_law.u / float_law.k < float_law.x_max  # no clamp
            if law == "smc":
                assert abs(float_law.s) < 0.01 * float_law.phi  # inside the boundary layer
            v = np.array([float_law.conv.position(int(pos)), float_law.conv.force(int(force))])
            out = model.C @ state + model.D @ v
            state = model.A @ state + model.B @ v
            diffs.append(out[0] - float_law.u / float_law.k)
            outs.append(float_law.u / float_law.k)
        return max(map(abs, diffs)) / max(map(abs, outs))

    assert worst_difference(controller) < 1e-9
    if law == "smc":
        wrong = dict(float_design, observer={**float_design["observer"], "L": [1.01 * g for g in float_design["observer"]["L"]]})
        assert worst_difference(certify.smc_controller(wrong)) > 1e-3


@pytest.mark.parametrize("changes", [{}, {"b": 107.8, "dac_delay_samples": 1.0, "amplifier_bandwidth_Hz": 1000.0},
                                     {"kc": 3e5, "bc": 20.0, "gain": 1.33},
                                     {"mode_frequency_Hz": 2000.0, "mode_gain": 0.05, "mode_damping": 0.01,
                                      "dac_delay_samples": 0.5, "amplifier_bandwidth_Hz": 1e4}])
def test_the_pid_margins_agree_with_design_margins(float_design, changes):
    """The certifier's PID loop against design/margins.py's (python-control's transfer function
    and a swept response, the closed loop's poles): margins within 0.5 deg and 0.1 dB."""
    corner = _corner(**changes)
    mine = _loops(float_design, "pid").analyse(corner)
    theirs = loop_margins_with_effects(PidGains(**{k: float_design["pid"][k] for k in
                                                ("kp", "ki_per_s", "kd_s", "derivative_filter_Hz")}),
                                       certify.corner_stage(corner), float_design["sample_time_s"])
    assert mine["stable"] == theirs.closed_loop_stable
    assert abs(mine["phase_margin_deg"] - theirs.phase_margin_deg) < 0.5
    assert abs(mine["gain_margin_dB"] - theirs.gain_margin_dB) < 0.1


@pytest.mark.parametrize("law", ["smc", "pid"])
def test_the_disk_margin_is_python_controls(float_design, law):
    """alpha = 2 / max |S - T| against python-control's disk_margins (skew 0) on the same loop."""
    ts = float_design["sample_time_s"]
    corner = _corner(b=300.0, dac_delay_samples=1.0, amplifier_bandwidth_Hz=3000.0)
    plant, k = certify.corner_plant(corner, ts), certify.CONTROLLERS[law](float_design)
    p = control.ss(plant.A, plant.B, plant.C, plant.D, ts)
    loop = -control.ss(k.A, k.B, k.C, k.D, ts) * p
    omega = certify.frequency_grid(ts)
    disk, _, _ = control.disk_margins(loop, omega, skew=0.0)
    mine = _loops(float_design, law).analyse(corner)
    assert mine["stable"] and mine["alpha"] == pytest.approx(float(disk), rel=2e-3)


# -- the certificate and the refusal ------------------------------------------------------------

def test_the_certifier_refuses_a_600_hz_observer_naming_the_corner(default_spec, plant_model):
    spec = default_spec.replace(uncertainty=NARROW, fixed_point={"simulation_s": 0.0})
    held = build_design(spec, plant_model, fixed_point=False, certify=True).certificate
    assert held["certified"] and held["laws"]["smc"]["worst"]["alpha"]["value"] >= 0.67
    assert certificate_paragraph(held).endswith(" Certified.")
    fast = spec.replace(tuned={"observer_bandwidth_Hz": 600.0})
    with pytest.raises(DesignError) as refused:
        build_design(fast, plant_model, fixed_point=False, certify=True)
    message = str(refused.value)
    assert message.startswith("the proposed law (SMC) is not certified: disk margin alpha = 0.000 (the closed loop is unstable)")
    assert "at corner 1 (m 2.17 kg, b 1078 N s/m, k 3e+05 N/m, gain 1, free, delay 0 samples, amplifier 10000 Hz, " \
           "ideal sensor, mode 1500 Hz gain 0.01 zeta 0.03)" in message
    built = build_design(fast, plant_model, fixed_point=False, certify=True, allow_uncertified=True).certificate
    assert built["built_uncertified"] and not built["laws"]["smc"]["certified"] and built["laws"]["pid"]["certified"]
    assert "proposed law (SMC): smallest disk margin alpha 0.000 over 48 corners" in certificate_paragraph(built)
    assert certificate_paragraph(built).endswith("BUILT UNCERTIFIED (--allow-uncertified): do not rely on this firmware "
                                                 "holding on a stage anywhere in the declared uncertainty.")


def test_the_committed_header_states_the_default_designs_certificate():
    header = " ".join(line.lstrip(" *") for line in (GENERATED / "pzc_controller.h").read_text().splitlines())
    assert "Certificate: both laws' linearised loops, broken at the plant input" in header
    assert "BUILT UNCERTIFIED (--allow-uncertified)" in header


def test_the_certificate_is_rounded_and_complete(default_spec, plant_model):
    spec = default_spec.replace(uncertainty=NARROW)
    cert = build_design(spec, plant_model, fixed_point=False, certify=True).certificate
    n = len(corners(spec.stage, spec.uncertainty))
    assert len(cert["corners"]) == n and cert["corner_keys"] == list(Corner.__dataclass_fields__)
    for law in ("smc", "pid"):
        rows = cert["laws"][law]["rows"]
        assert len(rows) == n
        for alpha, gm, pm, decay, stable in rows:
            assert alpha == round(alpha, 3) and (gm == "inf" or gm == round(gm, 2)) and stable in (True, False)
            assert (alpha > 0) == stable and (decay > 0) == stable


# -- the second route: the corner plant in the closed loop --------------------------------------

def test_a_corner_called_unstable_diverges_in_the_closed_loop_and_a_stable_one_does_not(float_design, float_typed):
    """The reference plant (hysteresis, creep, converters, the effects) at a corner, closed with
    the float law: the unstable corner diverges at the growth rate the eigenvalues give (within
    30 %), the stable one does not; the same loop without the mode is stable in both routes."""
    unstable = _corner(mode_frequency_Hz=2000.0, mode_gain=0.03, mode_damping=0.02, dac_delay_samples=0.5)
    stable = _corner(mode_frequency_Hz=2000.0, mode_gain=0.005, mode_damping=0.02, dac_delay_samples=0.5)
    loops = _loops(float_design, "smc")
    bad, good = loops.analyse(unstable), loops.analyse(stable)
    assert not bad["stable"] and good["stable"]
    ran_bad, ran_good = run_corner(float_typed, "smc", unstable), run_corner(float_typed, "smc", stable)
    assert ran_bad["diverged"] and not ran_good["diverged"]
    assert ran_bad["growth_per_s"] == pytest.approx(-bad["decay_per_s"], rel=0.3)
    assert ran_good["max_oscillation_m"] < 0.1e-6


# -- the notch in the certified loop ---------------------------------------------------------------

def _response(ss, z: complex, column: int = 0) -> complex:
    """C (zI - A)^-1 B + D of one input, evaluated directly."""
    n = ss.A.shape[0]
    return complex((ss.C @ np.linalg.solve(z * np.eye(n) - ss.A, ss.B[:, column]))[0] + ss.D[0, column])


@pytest.mark.parametrize("law", ["smc", "pid"])
def test_the_certified_loop_has_the_designs_notch_after_the_law(default_spec, plant_model, float_design, law):
    """A design with a notch is certified with it: the analysed controller is the law followed by
    H(z) = (b0 + b1/z + b2/z^2) / (1 + a1/z + a2/z^2), at every frequency and from both inputs;
    without a notch it is the law alone."""
    notched = build_design(default_spec.replace(notch={"centre_Hz": 2000.0, "q": 2.0, "depth_dB": 20.0}),
                           plant_model, fixed_point=False).to_dict()
    assert "notch" not in float_design and certify.law_controller(float_design, law).A.shape == \
        certify.CONTROLLERS[law](float_design).A.shape
    plain, with_notch = certify.CONTROLLERS[law](notched), certify.law_controller(notched, law)
    (b0, b1, b2), (a1, a2) = notched["notch"]["b"], notched["notch"]["a"]
    ts = notched["sample_time_s"]
    for f in (10.0, 500.0, 1900.0, 2000.0, 2100.0, 4000.0):
        z = complex(math.cos(2 * math.pi * f * ts), math.sin(2 * math.pi * f * ts))
        h = (b0 + b1 / z + b2 / z ** 2) / (1 + a1 / z + a2 / z ** 2)
        for column in (0, 1):
            want = _response(plain, z, column) * h
            assert abs(_response(with_notch, z, column) - want) <= 1e-9 * max(abs(want), 1e-30), (f, column)
    centre = complex(math.cos(2 * math.pi * 2000.0 * ts), math.sin(2 * math.pi * 2000.0 * ts))
    assert abs(_response(with_notch, centre)) < 0.2 * abs(_response(plain, centre))  # the 20 dB notch is in the loop
