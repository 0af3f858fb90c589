"""The closed-loop harness (issue 5): sample timing, held DAC, seeds, compiled loop, saturation."""
import numpy as np
import pytest

from sim.loop.closed_loop import metrics, run_closed_loop
from sim.loop.fast_loop import run_firmware_loop
from sim.loop.firmware import FirmwareController
from sim.plant.scenario import load_scenario

SHORT = load_scenario("table2").replace(run={"duration_s": 0.3})


class Probe:
    """Records what it is given; puts out a DAC step at sample `k_step`."""

    def __init__(self, k_step=1000, low=32768, high=40000):
        self.k_step, self.low, self.high = k_step, low, high
        self.u = self.s = self.p_est = 0.0

    def reset(self):
        self.k = 0
        self.seen = []

    def step(self, pos_code, force_code, xd, vd, ad):
        self.seen.append((pos_code, force_code, xd))
        code = self.high if self.k >= self.k_step else self.low
        self.k += 1
        return code


def test_adc_at_the_sample_instant_and_dac_held():
    probe = Probe()
    run = run_closed_loop(SHORT, probe, progress=False)
    from sim.plant.model import Plant

    plant = Plant(SHORT)
    pa = plant.position_adc
    # The code the controller saw at k is the ADC of the position at t_k plus that sample's noise.
    expected = [pa.code_of(x + n) for x, n in zip(run["position"], plant._position_noise)]
    assert [s[0] for s in probe.seen] == expected
    # The voltage held over [t_k, t_k+1) is the one of the code returned at k.
    volts = plant.amplifier(plant.dac.to_value(run["dac_code"]))
    assert np.array_equal(run["volts"], volts)
    # A DAC step at k moves the stage only after t_k: up to x(t_k) the run equals one without it.
    k = probe.k_step
    calm = run_closed_loop(SHORT, Probe(k_step=10**9), progress=False)
    assert np.array_equal(run["position"][: k + 1], calm["position"][: k + 1])
    assert run["position"][k + 1] != calm["position"][k + 1]


def test_same_seed_same_run_other_seed_other_noise(default_design):
    from design.laws import PidFloat

    a = run_closed_loop(SHORT, PidFloat(default_design), progress=False)
    b = run_closed_loop(SHORT, PidFloat(default_design), progress=False)
    c = run_closed_loop(SHORT.replace(run={"seed": 99}), PidFloat(default_design), progress=False)
    assert all(np.array_equal(a[k], b[k]) for k in a)
    assert not np.array_equal(a["pos_code"], c["pos_code"])


@pytest.mark.parametrize("law,flavour", [("smc", "fixed"), ("pid", "fixed"), ("smc", "double")])
def test_compiled_loop_is_bit_identical_to_the_python_harness(default_design, firmware, law, flavour):
    fast = run_firmware_loop(SHORT, FirmwareController(default_design, law, flavour, firmware))
    slow = run_closed_loop(SHORT, FirmwareController(default_design, law, flavour, firmware), progress=False)
    for key in slow:
        assert np.array_equal(fast[key], slow[key]), key


# Every effect of issue 14 at once (the Bouc-Wen truth in the second case), with a 5 Hz
# triangle so that the 0.3 s run makes and breaks contact.
ALL_EFFECTS = {
    "signal_chain": {"dac_delay_samples": 0.4, "amplifier_bandwidth_Hz": 3000.0, "amplifier_current_limit_mA": 300.0,
                     "position_sensor_bandwidth_Hz": 5000.0, "position_drift_nm_per_K": 2.0},
    "second_mode": {"modal_gain": 0.01}, "disturbance": {"kind": "noise", "amplitude_N": 0.05},
    "load": {"motion": "sine", "motion_amplitude_um": 0.5, "motion_frequency_Hz": 3.0},
    "reference": {"kind": "triangle", "frequency_Hz": 5.0}}


@pytest.mark.parametrize("family", ["pi", "bouc_wen"])
def test_compiled_loop_is_bit_identical_to_the_python_harness_with_every_effect_on(default_design, firmware, family):
    s = SHORT.replace(hysteresis={"family": family}, **ALL_EFFECTS)
    fast = run_firmware_loop(s, FirmwareController(default_design, "smc", "fixed", firmware))
    slow = run_closed_loop(s, FirmwareController(default_design, "smc", "fixed", firmware), progress=False)
    assert np.count_nonzero(np.diff((slow["contact_force"] > 0).astype(int))) >= 2 and len(set(slow["dac_code"].tolist())) > 100
    for key in slow:
        assert np.array_equal(fast[key], slow[key]), key


@pytest.mark.parametrize("law", ["smc", "pid"])
def test_saturation_recovers_with_anti_windup(default_design, firmware, law):
    s = load_scenario("saturation")
    run = run_firmware_loop(s, FirmwareController(default_design, law, "fixed", firmware))
    vmax = default_design.converters.voltage_max_V
    out_of_reach = (run["time"] > 0.4) & (run["time"] < 0.6)
    assert np.all(run["volts"][out_of_reach] >= vmax - 0.01)  # saturated while out of reach
    back = run["time"] > 0.85
    assert np.max(np.abs(run["position"] - run["xd"])[back]) < 0.05e-6  # recovered within 0.25 s
    m = metrics(run, default_design)
    assert m["voltage_saturated_fraction"] > 0.2


def test_fixed_firmware_tracks_like_the_float_reference_on_table2(default_design, firmware):
    """Issue 4: over the full table2 closed loop the fixed-point RMS is within 2 % of the float's."""
    from design.laws import SmcFloat

    s = load_scenario("table2")
    fixed = metrics(run_firmware_loop(s, FirmwareController(default_design, "smc", "fixed", firmware)), default_design)
    ref = metrics(run_closed_loop(s, SmcFloat(default_design), progress=False), default_design)
    print(f"RMS fixed {fixed['rms_um']:.6f} um, float {ref['rms_um']:.6f} um, "
          f"ratio - 1 = {fixed['rms_um'] / ref['rms_um'] - 1:+.2e}")
    assert fixed["rms_um"] == pytest.approx(ref["rms_um"], rel=0.02)  # the requirement
    # Regression: measured +1.0e-6; 1e-4 leaves 100x for other machines, and a position ADC
    # reading one code off (4.8e-4) fails it, far inside 2 %.
    assert fixed["rms_um"] == pytest.approx(ref["rms_um"], rel=1e-4)
    assert fixed["e_max_um"] <= 1.5 and fixed["rms_um"] <= 0.35  # the paper's figures (issue 5 goal)


def test_u_difference_within_the_computed_quantisation_bound(default_design, tmp_path):
    """The float law, given the fixed law's state before each step, computes u within the
    design's one-step bound of the fixed u, over 100,000 steps of the table2 loop."""
    from sim.experiments.report import shadow_difference

    library = tmp_path / "libpzc.so"
    from tests.conftest import GENERATED, compile_library

    compile_library([GENERATED / "pzc_controller.c", GENERATED / "pzc_controller_f64.c"], library)
    result = shadow_difference(default_design, str(library), "table2", steps=100_000)
    assert 0 < result["max_abs_u_difference_N"] <= result["bound_N"]
