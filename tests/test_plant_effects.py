"""The plant effects of issue 14: each against solve_ivp with that effect on (and a seeded 1 %
error in it failing), each against its own physics, and every default against today's plant."""
import itertools
import json
import math
from pathlib import Path

import numpy as np
import pytest

from sim.plant.bouc_wen import BoucWenTruth, _bw_advance
from sim.plant.ivp_reference import IvpPlant
from sim.plant.model import Plant
from sim.plant.scenario import SECTIONS, Scenario
from sim.plant.signals import disturbance_force, load_position
from tests.nominal_golden import fingerprint, nominal_runs
from tests.test_plant import quasi_static_loop

GOLDEN = Path(__file__).parent / "data" / "nominal_plant.json"

# 50 ms through contact (made and broken), temperature rising 30 -> 50 degC, no sensor noise.
BASE = Scenario().replace(run={"duration_s": 0.05, "seed": 3}, load={"gap_um": 9.0},
                          temperature={"times_s": (0.0, 0.05), "values_C": (30.0, 50.0)},
                          signal_chain={"position_noise_nm": 0.0, "force_noise_mN": 0.0})

NEW_KEYS = {
    "signal_chain": ("dac_delay_samples", "amplifier_bandwidth_Hz", "amplifier_current_limit_mA", "piezo_capacitance_uF",
                     "position_sensor_bandwidth_Hz", "position_drift_nm_per_K"),
    "second_mode": ("frequency_Hz", "damping_ratio", "modal_gain"),
    "disturbance": ("kind", "amplitude_N", "step_time_s", "frequency_Hz", "noise_bandwidth_Hz"),
    "load": ("motion", "motion_amplitude_um", "motion_frequency_Hz", "motion_rate_um_per_s"),
    "hysteresis": ("family",),
}


def drive(t):
    """A 40 Hz sine through the stroke with +-15 V steps at 110 Hz: transients, reversals, contact."""
    return np.clip(50 - 45 * np.cos(2 * np.pi * 40 * t) + 15 * np.sign(np.sin(2 * np.pi * 110 * t)), -20.0, 120.0)


def run(scenario):
    plant = Plant(scenario)
    volts = drive(np.arange(scenario.steps) * scenario.run.sample_time_s)
    return plant, volts, plant.run_voltages(volts)


def ivp_of(scenario, plant, volts, record, rtol=1e-12, truth=None):
    n = len(volts)
    return IvpPlant(scenario, rtol=rtol).run_chain(volts, record["temperature"][:-1], plant._forces[:n], plant._gaps[:n],
                                                   truth or plant.hysteresis)


def worst(ivp, record):
    """Largest difference of position and of the sensor's output at the instants 1..n (m)."""
    return max(np.max(np.abs(ivp["position"] - record["position"][1:])),
               np.max(np.abs(ivp["sensor"] - record["sensor_position"][1:])))


# ------------------------------------------------------------------------------ defaults
# The stored fingerprints come from one machine; the plant's closed forms (eigendecompositions,
# exp) move the last bits on another CPU or BLAS kernel: 3 to 5 ulps of the value were measured
# (issue 23), and 3 ulps of the array's scale between the BLAS and the pairwise dead-zone sums.
# The runs are stable or quantised (codes), so such differences do not grow. 64 ulps of the
# array's scale (about 1e-14 relative) leaves a decade above that, while a change of the physics
# moves them by millions (a 1e-9 relative change of a position is 2^22 ulps). Integer-valued
# arrays (codes) must match exactly: a last-bit difference flips a code only at a rounding point.
ULPS_OF_SCALE = 64


def _same(stored: float, now: float, tolerance: float) -> bool:
    return (math.isnan(stored) and math.isnan(now)) or abs(stored - now) <= tolerance


def fingerprint_differences(stored: dict, now: dict) -> list[str]:
    """How a fresh fingerprint differs from the stored one, beyond the stated tolerance."""
    if now["sha256"] == stored["sha256"]:
        return []
    if now["size"] != stored["size"] or now["integral"] != stored["integral"]:
        return [f"size or kind: {stored['size']}, {stored['integral']} stored, {now['size']}, {now['integral']} now"]
    scale = float.fromhex(stored["scale"])
    tolerance = 0.0 if stored["integral"] else ULPS_OF_SCALE * math.ulp(scale)
    found = [f"spot {i}: {a} stored, {b} now" for i, (a, b) in enumerate(zip(stored["spots"], now["spots"]))
             if not _same(float.fromhex(a), float.fromhex(b), tolerance)]
    if not _same(float.fromhex(stored["scale"]), float.fromhex(now["scale"]), tolerance):
        found.append(f"scale: {stored['scale']} stored, {now['scale']} now")
    if not _same(float.fromhex(stored["sum"]), float.fromhex(now["sum"]), stored["size"] * (tolerance + math.ulp(scale))):
        found.append(f"sum: {stored['sum']} stored, {now['sum']} now")
    return found


def test_defaults_reproduce_the_nominal_plant():
    """Every new key at its default gives the stored outputs: bit for bit where the machine's last
    bits agree with the writer's, else within ULPS_OF_SCALE (codes exactly)."""
    stored = json.loads(GOLDEN.read_text())
    runs = nominal_runs()
    assert set(stored) <= set(runs)
    wrong = {name: d for name in stored if (d := fingerprint_differences(stored[name], fingerprint(runs[name])))}
    assert not wrong, f"nominal outputs changed: {wrong}"


def test_the_fingerprint_check_fails_on_a_seeded_change():
    """100 ulps of the scale on one float sample, a 1e-9 relative change, one code: each is caught;
    a change within the tolerance is not."""
    runs = nominal_runs()
    position, codes = runs["closed.table2.position"], runs["closed.table2.dac_code"]
    stored = fingerprint(position)
    scale = float(np.max(np.abs(position)))
    nudged = position.copy()
    nudged[np.argmax(np.abs(position))] += 100 * math.ulp(scale)
    assert fingerprint_differences(stored, fingerprint(nudged))
    assert fingerprint_differences(stored, fingerprint(position * (1 + 1e-9)))
    within = position.copy()
    within[np.argmax(np.abs(position))] += 8 * math.ulp(scale)
    assert not fingerprint_differences(stored, fingerprint(within))
    flipped = codes.copy()
    flipped[len(codes) // 2] += 1
    assert fingerprint_differences(fingerprint(codes), fingerprint(flipped))


@pytest.mark.parametrize("section,key", [(s, k) for s, keys in NEW_KEYS.items() for k in keys])
def test_each_new_key_stated_at_its_default_keeps_the_nominal_plant(section, key):
    default = getattr(SECTIONS[section](), key)
    s = BASE.replace(**{section: {key: default}})
    assert not Plant(s).effects
    a, b = run(BASE)[2], run(s)[2]
    assert all(np.array_equal(a[name], b[name], equal_nan=True) for name in a)


def test_the_general_integrator_with_no_effect_equals_the_nominal_closed_form():
    """The effects path, switched on by a drift too small to matter, steps the nominal plant
    through contact within 1e-17 m of the nominal closed form: an independent cross-check."""
    s = BASE.replace(signal_chain={"position_drift_nm_per_K": 1e-30})
    plant, _, on = run(s)
    off = run(BASE)[2]
    assert plant.effects and np.count_nonzero(np.diff((off["contact_force"] > 0).astype(int))) >= 3
    assert np.max(np.abs(on["position"] - off["position"])) <= 1e-17
    assert np.max(np.abs(on["contact_force"] - off["contact_force"])) <= 1e-12


# ------------------------------------------------------------------------------ against solve_ivp
# (id, keys with the effect on, the same with one number 1 % off, tolerance in m). The tolerance
# is a few times solve_ivp's own error at rtol 1e-12; the 1 %-off plant must miss it by 10x or more.
AGAINST_IVP = [
    ("dac-delay-fraction", {"signal_chain": {"dac_delay_samples": 0.37}}, {"signal_chain": {"dac_delay_samples": 0.3737}}, 1e-17),
    ("dac-delay-1.6", {"signal_chain": {"dac_delay_samples": 1.6}}, {"signal_chain": {"dac_delay_samples": 1.616}}, 1e-17),
    ("amplifier-lag", {"signal_chain": {"amplifier_bandwidth_Hz": 2000.0}},
     {"signal_chain": {"amplifier_bandwidth_Hz": 2020.0}}, 1e-13),
    ("amplifier-slew", {"signal_chain": {"amplifier_current_limit_mA": 200.0}},
     {"signal_chain": {"amplifier_current_limit_mA": 202.0}}, 1e-13),
    ("amplifier-lag-and-slew", {"signal_chain": {"amplifier_current_limit_mA": 200.0, "amplifier_bandwidth_Hz": 3000.0}},
     {"signal_chain": {"amplifier_current_limit_mA": 200.0, "amplifier_bandwidth_Hz": 3030.0}}, 1e-13),
    ("sensor-lag", {"signal_chain": {"position_sensor_bandwidth_Hz": 3000.0}},
     {"signal_chain": {"position_sensor_bandwidth_Hz": 3030.0}}, 1e-16),
    ("second-mode", {"second_mode": {"modal_gain": 0.05}}, {"second_mode": {"modal_gain": 0.05, "frequency_Hz": 2525.0}}, 1e-16),
    ("disturbance-sine", {"disturbance": {"kind": "sine", "amplitude_N": 0.5, "frequency_Hz": 50.0}},
     {"disturbance": {"kind": "sine", "amplitude_N": 0.505, "frequency_Hz": 50.0}}, 1e-17),
    ("disturbance-step", {"disturbance": {"kind": "step", "amplitude_N": -0.5, "step_time_s": 0.0123}},
     {"disturbance": {"kind": "step", "amplitude_N": -0.505, "step_time_s": 0.0123}}, 1e-17),
    ("disturbance-noise", {"disturbance": {"kind": "noise", "amplitude_N": 0.5, "noise_bandwidth_Hz": 300.0}},
     {"disturbance": {"kind": "noise", "amplitude_N": 0.505, "noise_bandwidth_Hz": 300.0}}, 1e-17),
    ("load-sine", {"load": {"motion": "sine", "motion_amplitude_um": 2.0, "motion_frequency_Hz": 30.0}},
     {"load": {"motion": "sine", "motion_amplitude_um": 2.02, "motion_frequency_Hz": 30.0}}, 1e-17),
    ("load-ramp", {"load": {"motion": "ramp", "motion_rate_um_per_s": -100.0}},
     {"load": {"motion": "ramp", "motion_rate_um_per_s": -101.0}}, 1e-17),
    ("bouc-wen", {"hysteresis": {"family": "bouc_wen"}}, {"hysteresis": {"family": "bouc_wen", "loop_width_pct": 12.12}}, 1e-17),
    # Not exact: under a lagging amplifier the Bouc-Wen Hx is interpolated between nodes 0.1 V apart.
    ("bouc-wen-lagging-amplifier", {"hysteresis": {"family": "bouc_wen"}, "signal_chain": {"amplifier_bandwidth_Hz": 2000.0}},
     {"hysteresis": {"family": "bouc_wen"}, "signal_chain": {"amplifier_bandwidth_Hz": 2020.0}}, 1e-11),
]


@pytest.mark.parametrize("keys,seeded,tol", [c[1:] for c in AGAINST_IVP], ids=[c[0] for c in AGAINST_IVP])
def test_effect_matches_solve_ivp_and_a_seeded_one_percent_error_fails(keys, seeded, tol):
    """Position (stage plus mode) and the sensor's output at every instant, against the effects
    written as one ODE and integrated by solve_ivp (DOP853, rtol 1e-12) through contact."""
    s = BASE.replace(**keys)
    plant, volts, record = run(s)
    assert plant.effects and np.count_nonzero(np.diff((record["contact_force"] > 0).astype(int))) >= 3
    ivp = ivp_of(s, plant, volts, record)
    assert worst(ivp, record) <= tol
    wrong = run(BASE.replace(**seeded))[2]
    assert worst(ivp, wrong) > 10 * tol


# ------------------------------------------------------------------------------ each effect's own physics
def test_dac_delay_of_whole_samples_is_the_command_shifted():
    """A delay of 1 (2) samples is the nominal plant driven by the commands 1 (2) samples late."""
    volts = drive(np.arange(BASE.steps) * BASE.run.sample_time_s)
    for n in (1, 2):
        late = Plant(BASE.replace(signal_chain={"dac_delay_samples": float(n)})).run_voltages(volts)
        shifted = Plant(BASE).run_voltages(np.concatenate([[0.0] * n, volts[:-n]]))  # 0 V held before the first
        assert np.max(np.abs(late["position"] - shifted["position"])) <= 1e-18
        assert np.count_nonzero(np.diff((late["contact_force"] > 0).astype(int))) >= 3


def test_amplifier_voltage_is_a_ramp_at_i_over_c_then_a_first_order_lag():
    fa, i_ma, c_uf = 1500.0, 150.0, 5.0
    s = BASE.replace(load={"enabled": False}, signal_chain={"amplifier_bandwidth_Hz": fa, "amplifier_current_limit_mA": i_ma,
                                                            "piezo_capacitance_uF": c_uf})
    plant = Plant(s)
    n, ts = 40, s.run.sample_time_s
    vp = plant.run_voltages(np.full(n, 80.0))["piezo_voltage"][1:]
    slew, wa = i_ma * 1e-3 / (c_uf * 1e-6), 2 * np.pi * fa
    t = np.arange(1, n + 1) * ts
    t_ramp = (80.0 - slew / wa) / slew   # the ramp lasts until the lag asks for less than the slew rate
    expected = np.where(t <= t_ramp, slew * t, 80.0 - slew / wa * np.exp(-wa * (t - t_ramp)))
    assert np.max(np.abs(vp - expected)) <= 1e-11
    assert 2 < np.count_nonzero(t <= t_ramp) < n - 5


def test_sensor_reads_a_first_order_lag_of_the_position_plus_its_drift():
    s = BASE.replace(load={"enabled": False}, signal_chain={"position_sensor_bandwidth_Hz": 1000.0, "position_drift_nm_per_K": 4.0})
    plant = Plant(s)
    record = plant.run_voltages(drive(np.arange(s.steps) * s.run.sample_time_s))
    drift = 4e-9 * (record["temperature"] - s.hysteresis.reference_temperature_C)
    lagged = record["sensor_position"] - drift
    # A first-order lag s' = ws (x - s): at each instant, s + s'/ws equals x (s' by central differences).
    ws, ts = 2 * np.pi * 1000.0, s.run.sample_time_s
    ds = (lagged[2:] - lagged[:-2]) / (2 * ts)
    assert np.max(np.abs(lagged[1:-1] + ds / ws - record["position"][1:-1])) < 0.02 * np.ptp(record["position"])
    exact = Plant(s.replace(signal_chain={"position_sensor_bandwidth_Hz": 0.0})).run_voltages(
        drive(np.arange(s.steps) * s.run.sample_time_s))
    assert np.max(np.abs(exact["sensor_position"] - exact["position"] - drift)) <= 1e-20


def test_second_mode_rings_at_its_frequency_and_damping_with_its_static_gain():
    """Out of contact the stage does not feel the mode, so y - x is q: a step rings at f and zeta."""
    f, zeta, g = 3000.0, 0.03, 0.02
    # No creep, at the reference temperature (no expansion): the actuator's displacement w is Hx, held.
    s = BASE.replace(load={"enabled": False}, run={"duration_s": 0.02, "sample_time_s": 1e-5}, creep={"weight_per_decade": 0.0},
                     temperature={"times_s": (0.0,), "values_C": (26.0,)},
                     second_mode={"frequency_Hz": f, "damping_ratio": zeta, "modal_gain": g})
    volts = np.full(s.steps, 60.0)
    with_mode = Plant(s).run_voltages(volts)
    without = Plant(s.replace(second_mode={"modal_gain": 0.0})).run_voltages(volts)
    q = with_mode["position"] - without["position"]
    w = with_mode["hysteresis"][-1]
    assert q[-1] == pytest.approx(g * w, rel=1e-4)  # static gain (the ringing has decayed to 1e-5)
    # Ringing about g w: the sampled free response of a second-order system obeys
    # q[n+1] = a1 q[n] + a2 q[n-1]; its poles give f and zeta.
    ring = q[1:600] - g * w
    a1, a2 = np.linalg.lstsq(np.column_stack([ring[1:-1], ring[:-2]]), ring[2:], rcond=None)[0]
    p = np.log(np.roots([1.0, -a1, -a2]).astype(complex)) / s.run.sample_time_s
    wn = abs(p[0])
    assert wn / (2 * np.pi) == pytest.approx(f, rel=2e-3)
    assert -p[0].real / wn == pytest.approx(zeta, rel=0.03)


def test_the_load_cell_sees_stage_plus_mode_against_the_moving_gap():
    s = BASE.replace(second_mode={"modal_gain": 0.05}, load={"motion": "sine", "motion_amplitude_um": 2.0, "motion_frequency_Hz": 30.0})
    record = run(s)[2]
    gap = load_position(s, record["time"])
    ld = s.load
    inside = record["position"] > gap
    expected = np.where(inside, ld.stiffness_N_per_m * (record["position"] - gap) + ld.damping_Ns_per_m * record["velocity"], 0.0)
    assert inside.any() and np.array_equal(record["contact_force"], expected)


def test_disturbance_signals_are_as_set_and_the_noise_has_its_own_stream():
    s = Scenario().replace(run={"duration_s": 20.0, "seed": 5})
    k = np.arange(s.steps + 1)
    step = disturbance_force(s.replace(disturbance={"kind": "step", "amplitude_N": 0.3, "step_time_s": 0.25}), k)
    assert np.all(step[k * 1e-4 >= 0.25] == 0.3) and np.all(step[k * 1e-4 < 0.25] == 0.0)
    sine = disturbance_force(s.replace(disturbance={"kind": "sine", "amplitude_N": 0.3, "frequency_Hz": 7.0}), k)
    assert np.allclose(sine, 0.3 * np.sin(2 * np.pi * 7.0 * k * 1e-4), rtol=0, atol=1e-12)
    noisy = s.replace(disturbance={"kind": "noise", "amplitude_N": 0.3, "noise_bandwidth_Hz": 50.0})
    p = disturbance_force(noisy, k)
    assert np.std(p) == pytest.approx(0.3, rel=0.05)
    a = np.exp(-2 * np.pi * 50.0 * 1e-4)  # first-order spectrum: lag-1 correlation exp(-2 pi fc Ts)
    assert np.corrcoef(p[1:], p[:-1])[0, 1] == pytest.approx(a, abs=2e-3)
    assert np.array_equal(p, disturbance_force(noisy, k))
    assert not np.array_equal(p, disturbance_force(noisy.replace(run={"seed": 6}), k))
    assert np.array_equal(Plant(noisy)._position_noise, Plant(s)._position_noise)


# ------------------------------------------------------------------------------ Bouc-Wen
def test_bouc_wen_closed_form_matches_solve_ivp_in_the_voltage_domain():
    truth = BoucWenTruth(Scenario().hysteresis, Scenario().thermal, [26.0])
    d, alpha = float(truth.d_table[4]), float(truth.alpha_table[4])
    ivp = IvpPlant(Scenario())
    volts = np.concatenate([[0.0, 100.0, 30.0, 70.0, 50.0, 55.0, 0.0], np.random.default_rng(1).uniform(-20, 120, 40)])
    h_exact = h_ivp = 0.0
    errors = []
    for v0, v1 in itertools.pairwise(volts):
        h_exact = _bw_advance(h_exact, v0, v1, d, alpha, truth.beta, truth.gamma)
        h_ivp = ivp._bw_volts(truth, (d, alpha), h_ivp, v0, v1)
        errors.append(abs(h_exact - h_ivp))
    assert max(errors) <= 1e-18  # of a loop a few um wide
    wrong = _bw_advance(0.0, 0.0, 100.0, d, alpha * 1.01, truth.beta, truth.gamma)
    assert abs(wrong - ivp._bw_volts(truth, (d, alpha), 0.0, 0.0, 100.0)) > 1e-12


@pytest.mark.parametrize("temperature", [26.0, 55.0])
def test_bouc_wen_loop_has_the_scenarios_stroke_and_width(temperature):
    s = BASE.replace(hysteresis={"family": "bouc_wen"}, load={"enabled": False}, creep={"weight_per_decade": 0.0},
                     thermal={"expansion_um_per_K": 0.0})
    stroke, width = quasi_static_loop(s, temperature)
    dt = temperature - s.hysteresis.reference_temperature_C
    assert stroke == pytest.approx(s.hysteresis.stroke_um * 1e-6 * (1 + s.thermal.stroke_per_K * dt), rel=0.01)
    assert width / stroke == pytest.approx(s.hysteresis.loop_width_pct / 100 * (1 + s.thermal.width_per_K * dt), rel=0.01)
    pi_stroke, pi_width = quasi_static_loop(s.replace(hysteresis={"family": "pi"}), temperature)
    assert pi_stroke == pytest.approx(stroke, rel=0.01) and pi_width == pytest.approx(width, rel=0.02)
