"""The reference plant reproduces what its scenario sets (issue 2 'Must show')."""
import numpy as np
import pytest

from sim.plant.ivp_reference import IvpPlant
from sim.plant.model import Plant
from sim.plant.scenario import Scenario, load_scenario
from sim.plant.signals import excitation_voltage, sample_times

# A bare stage: no creep, no load, no drift, so each test sees one effect at a time.
BARE = dict(creep={"weight_per_decade": 0.0}, load={"enabled": False}, thermal={"expansion_um_per_K": 0.0},
            signal_chain={"position_noise_nm": 0.0, "force_noise_mN": 0.0})


def bare(**sections):
    merged = {k: dict(v) for k, v in BARE.items()}
    for key, value in sections.items():
        merged.setdefault(key, {}).update(value)
    return Scenario().replace(**merged)


def quasi_static_loop(scenario, temperature, volts_high=None):
    """(stroke, width) of the second cycle of a slow 0..V sine (0.01 Hz: dynamics negligible)."""
    vh = volts_high or scenario.hysteresis.stroke_voltage_V
    s = scenario.replace(run={"duration_s": 200.0, "sample_time_s": 1e-3},
                         excitation={"kind": "sine", "offset_V": vh / 2, "amplitude_V": vh / 2, "frequency_Hz": 0.01})
    run = Plant(s, constant_temperature=temperature).run_voltages(excitation_voltage(s, sample_times(s)))
    second = slice(len(run["time"]) // 2, None)
    v, x = run["volts"][second], run["position"][second]
    top = np.argmax(v)
    grid = np.linspace(0.02 * vh, 0.98 * vh, 400)
    asc = np.interp(grid, v[:top], x[:top])          # second cycle rises, then falls
    desc = np.interp(grid, v[top:][::-1], x[top:][::-1])
    return x.max() - x.min(), np.max(desc - asc)


def free_response_poles(scenario):
    """(wn, zeta) of the plant's simulated free response from x = 1 um at rest."""
    plant = Plant(scenario)
    plant.state[:] = [1e-6, 0.0]
    x = plant.run_voltages(np.zeros(200))["position"]
    # A sampled free response of a 2nd-order system obeys x[n+1] = a1 x[n] + a2 x[n-1] exactly.
    a1, a2 = np.linalg.lstsq(np.column_stack([x[1:-1], x[:-2]]), x[2:], rcond=None)[0]
    z = np.roots([1.0, -a1, -a2])
    p = np.log(z.astype(complex)) / scenario.run.sample_time_s
    return abs(p[0]), -p[0].real / abs(p[0])


# The recursion is exact, so the poles come back to rounding: measured 7e-14 (wn) and 1.1e-13
# (zeta) relative; 1e-10 leaves 1000x for another LAPACK's lstsq and roots, and a 2 % stiffness
# error (1 % in wn, which rel=0.01 let through) fails.
POLES_REL = 1e-10


def test_free_response_matches_table1():
    """Poles of the simulated free response give m, b, k of Table 1."""
    s = bare()
    wn, zeta = free_response_poles(s)
    m, b, k = s.stage.mass_kg, s.stage.damping_Ns_per_m, s.stage.stiffness_N_per_m
    assert wn == pytest.approx(np.sqrt(k / m), rel=POLES_REL)
    assert zeta == pytest.approx(b / (2 * np.sqrt(k * m)), rel=POLES_REL)


def test_a_stiffness_two_percent_off_is_seen_in_the_free_response():
    s = bare()
    m, k = s.stage.mass_kg, s.stage.stiffness_N_per_m
    wn, _ = free_response_poles(bare(stage={"stiffness_N_per_m": 1.02 * k}))
    assert wn == pytest.approx(np.sqrt(k / m), rel=0.01)  # what the old bound let through
    assert wn != pytest.approx(np.sqrt(k / m), rel=POLES_REL)


def test_stroke_and_width_at_reference_temperature():
    s = bare()
    stroke, width = quasi_static_loop(s, s.hysteresis.reference_temperature_C)
    assert stroke == pytest.approx(s.hysteresis.stroke_um * 1e-6, rel=0.01)
    assert width / stroke == pytest.approx(s.hysteresis.loop_width_pct / 100, rel=0.01)


def test_loop_is_asymmetric():
    """The dead zones make the upper part of the loop steeper than the lower part."""
    s = bare()
    plant = Plant(s, constant_temperature=26.0)
    v = np.linspace(0, 100, 2001)
    x = plant.run_voltages(v)["position"][1:]
    slope_low, slope_high = np.polyfit(v[:400], x[:400], 1)[0], np.polyfit(v[-400:], x[-400:], 1)[0]
    assert slope_high > 1.2 * slope_low


def test_hot_loop_differs_as_set():
    s = bare()
    th = s.thermal
    cold_stroke, cold_width = quasi_static_loop(s, 26.0)
    hot_stroke, hot_width = quasi_static_loop(s, 55.0)
    dt = 55.0 - s.hysteresis.reference_temperature_C
    assert hot_stroke / cold_stroke == pytest.approx(1 + th.stroke_per_K * dt, rel=0.01)
    assert (hot_width / hot_stroke) / (cold_width / cold_stroke) == pytest.approx(1 + th.width_per_K * dt, rel=0.01)


def creep_per_decade(scenario, temperature):
    plant = Plant(scenario, constant_temperature=temperature)
    volts = excitation_voltage(scenario, sample_times(scenario))
    run = plant.run_voltages(volts)
    t_step = scenario.excitation.step_time_s
    at = lambda t: np.interp(t_step + t, run["time"], run["position"])  # noqa: E731
    return (at(100.0) - at(1.0)) / 2 / at(0.1)  # per decade, relative to the fast response


def test_creep_grows_with_temperature():
    s = load_scenario("creep").replace(run={"duration_s": 101.5}, thermal={"expansion_um_per_K": 0.0})
    cold, hot = creep_per_decade(s, 26.0), creep_per_decade(s, 55.0)
    assert 0.005 < cold < 0.03  # about 1-2 % of the step per decade at room temperature
    assert hot > 1.5 * cold


def test_contact_force_zero_before_gap_and_spring_beyond():
    s = bare(load={"enabled": True, "gap_um": 10.0, "stiffness_N_per_m": 1e5, "damping_Ns_per_m": 50.0})
    plant = Plant(s, constant_temperature=26.0)
    ramp = np.concatenate([np.linspace(0, 100, 20000), np.full(20000, 100.0)])
    run = plant.run_voltages(ramp)
    x, f, ts = run["position"], run["contact_force"], s.run.sample_time_s
    gap = 10e-6
    assert np.all(f[x <= gap] == 0.0) and np.any(x > gap)
    # Beyond the gap: stiffness times penetration plus damping times velocity (numerical derivative).
    inside = np.flatnonzero(x[1:-1] > gap + 1e-7) + 1
    v_num = (x[inside + 1] - x[inside - 1]) / (2 * ts)
    expected = 1e5 * (x[inside] - gap) + 50.0 * v_num
    assert np.max(np.abs(f[inside] - expected)) < 2e-3 * f.max()
    # Static equilibrium in contact: the stage and the load cell share the actuator's push.
    free = Plant(bare(), constant_temperature=26.0).run_voltages(ramp)["position"][-1]
    assert x[-1] == pytest.approx((3e5 * free + 1e5 * gap) / (3e5 + 1e5), rel=1e-4)


def test_loop_inclination_falls_under_load():
    s = load_scenario("load").replace(creep={"weight_per_decade": 0.0})
    volts = excitation_voltage(s, sample_times(s))
    loaded = Plant(s).run_voltages(volts)
    free = Plant(s.replace(load={"enabled": False}, openloop={"load_stiffnesses_N_per_m": ()})).run_voltages(volts)
    second = slice(len(volts) // 3, None)
    slope = lambda run: np.polyfit(run["volts"][second], run["position"][second], 1)[0]  # noqa: E731
    assert slope(loaded) < 0.9 * slope(free)
    assert loaded["contact_force"].max() > 0.5  # N: the load is real


def test_exact_stepping_matches_solve_ivp_through_contact():
    """Closed-form stepping against solve_ivp (rtol 1e-10), 1 s, contact made and broken twice."""
    s = load_scenario("table2").replace(run={"duration_s": 1.0}, excitation={"frequency_Hz": 2.0})
    plant = Plant(s)
    run = plant.run_voltages(excitation_voltage(s, sample_times(s)))
    touching = run["contact_force"] > 0
    assert np.count_nonzero(np.diff(touching.astype(int)) != 0) >= 4  # made and broken twice
    reference = IvpPlant(s, rtol=1e-10).run(run["position"][0], 0.0, run["hysteresis"][1:], run["temperature"][:-1])
    # Measured 7.6e-17 m (of an 18 um stroke) with scipy 1.17; 3e-16 m leaves a margin of 4.
    assert np.max(np.abs(reference - run["position"][1:])) <= 3e-16


def test_noise_is_reproducible_and_as_set():
    s = bare(signal_chain={"position_noise_nm": 2.0, "position_min_um": -1.0, "position_max_um": 1.0})
    a = Plant(s).run_voltages(np.zeros(20000))
    b = Plant(s).run_voltages(np.zeros(20000))
    assert np.array_equal(a["measured_position"], b["measured_position"])
    assert np.std(a["measured_position"] - a["position"]) == pytest.approx(2e-9, rel=0.05)
    other = Plant(s.replace(run={"seed": 7})).run_voltages(np.zeros(20000))
    assert not np.array_equal(a["measured_position"], other["measured_position"])


def test_step_api_equals_batch_run():
    s = load_scenario("table2").replace(run={"duration_s": 0.2})
    volts = excitation_voltage(s, sample_times(s))
    batch = Plant(s).run_voltages(volts)
    plant = Plant(s)
    positions = []
    for v in volts:
        plant.apply_voltage(v)
        positions.append(plant.position)
    assert np.array_equal(np.array(positions), batch["position"][1:])
