"""PID margins (design/margins.py): python-control and the frequency sweep against the closed
form of a delayed discrete integrator, against each other on today's PID, and the loop's
transfer function against the law's own difference equations."""
import dataclasses
import math

import control
import numpy as np
import pytest

from scipy.signal import lsim

import design.margins
from design.margins import (
    LinearStage,
    PidGains,
    effects_continuous,
    effects_ss,
    loop_margins,
    loop_margins_with_effects,
    pid_loop,
    pid_margins,
    pid_tf,
    sweep_margins,
)

TS = 1e-4
NOMINAL = LinearStage(2.17, 1078.0, 3e5)
# The PID tuned on the nominal plant alone (default.toml before ensemble tuning).
TODAYS_PID = {"kp": 1.45623, "ki_per_s": 967.762, "kd_s": 1.53241e-06, "derivative_filter_Hz": 506.047}
# Route 1 (python-control on the polynomial form) and route 2 (the sweep) compute the same margins:
# measured within 8e-8 deg and 1.4e-7 dB on today's nominal loop, 4.3e-7 deg and 7.5e-5 dB on the
# effects loops below (the polynomial's roots, LAPACK). The bounds leave over 100x for other
# BLAS/LAPACK builds and still catch a 0.3 deg disagreement (which design.margins.AGREE_DEG passes).
ROUTES_DEG = 1e-4
ROUTES_DB = 1e-2


def assert_routes_agree(first, second):
    """Both routes' margins (Margins or their to_dict()) within ROUTES_DEG and ROUTES_DB."""
    first, second = (m if isinstance(m, dict) else m.to_dict() for m in (first, second))
    assert abs(first["phase_margin_deg"] - second["phase_margin_deg"]) <= ROUTES_DEG, (first, second)
    assert abs(first["gain_margin_dB"] - second["gain_margin_dB"]) <= ROUTES_DB, (first, second)


def _integrator_closed_form(k, delay):
    """L(z) = K Ts / (z - 1) z^-d: |L| = K Ts / (2 sin(wTs/2)), arg L = -pi/2 - (d + 1/2) w Ts."""
    wc = 2 * math.asin(k * TS / 2) / TS
    pm = 90.0 - math.degrees((delay + 0.5) * wc * TS)
    w180 = math.pi / ((2 * delay + 1) * TS)
    gm = 20 * math.log10(2 * math.sin(w180 * TS / 2) / (k * TS))
    return pm, gm, wc / (2 * math.pi), w180 / (2 * math.pi)


@pytest.mark.parametrize("k, delay", [(2 * math.pi * 500, 1), (2 * math.pi * 500, 2), (2 * math.pi * 100, 1),
                                      (2 * math.pi * 50, 3)])
def test_margins_of_a_delayed_integrator_match_the_closed_form(k, delay):
    pm, gm, f_c, f_180 = _integrator_closed_form(k, delay)
    loop = control.tf([k * TS], [1.0, -1.0], TS) * control.tf([1.0], [1.0] + [0.0] * delay, TS)
    by_control = loop_margins(loop)
    by_sweep = sweep_margins(lambda w: k * TS / (np.exp(1j * w * TS) - 1) * np.exp(-1j * w * TS * delay), TS)
    for m in (by_control, by_sweep):
        assert m.phase_margin_deg == pytest.approx(pm, abs=1e-6)
        assert m.gain_margin_dB == pytest.approx(gm, abs=1e-6)
        assert m.gain_crossover_Hz == pytest.approx(f_c, rel=1e-6)
        assert m.phase_crossover_Hz == pytest.approx(f_180, rel=1e-6)
    assert by_control.closed_loop_stable


def test_an_unstable_loop_is_seen_as_unstable():
    k = 2 * math.pi * 2500  # the delayed integrator's gain margin is below 0 dB here
    loop = control.tf([k * TS], [1.0, -1.0], TS) * control.tf([1.0], [1.0, 0.0], TS)
    m = loop_margins(loop)
    assert m.gain_margin_dB < 0 and not m.closed_loop_stable


def test_todays_pid_has_the_fragile_margins_and_both_routes_agree():
    gains = PidGains(**TODAYS_PID)
    margins = {d: pid_margins(gains, NOMINAL, TS, d) for d in (0, 1)}
    for m in margins.values():  # the numbers themselves, not pid_margins' looser `agree`
        assert_routes_agree(m["control"], m["sweep"])
    assert margins[0]["control"]["phase_margin_deg"] == pytest.approx(7.9, abs=0.1)
    assert margins[0]["control"]["gain_margin_dB"] == pytest.approx(5.0, abs=0.1)
    # one more sample of computation delay only takes margin away
    assert margins[1]["control"]["phase_margin_deg"] < margins[0]["control"]["phase_margin_deg"]


def test_a_seeded_disagreement_of_the_routes_is_caught(monkeypatch):
    """Route 2 off by 0.3 deg: pid_margins still says they agree (AGREE_DEG 0.5), the check above does not."""
    sweep = design.margins.sweep_margins

    def shifted(*args, **kwargs):
        m = sweep(*args, **kwargs)
        return dataclasses.replace(m, phase_margin_deg=m.phase_margin_deg + 0.3)

    monkeypatch.setattr(design.margins, "sweep_margins", shifted)
    m = pid_margins(PidGains(**TODAYS_PID), NOMINAL, TS, 0)
    assert m["agree"]
    with pytest.raises(AssertionError):
        assert_routes_agree(m["control"], m["sweep"])


def test_the_pid_loop_is_the_laws_difference_equations():
    """Route 1's transfer function and the PID's own step (design/laws.py form) give the same
    response to an error impulse."""
    g = PidGains(**TODAYS_PID)
    e = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    y = control.forced_response(pid_tf(g, TS), T=np.arange(len(e)) * TS, U=e).outputs
    a = math.exp(-2 * math.pi * g.derivative_filter_Hz * TS)
    integral = deriv = 0.0
    e_prev = 0.0
    out = []
    for ek in e:
        deriv = a * deriv + (1 - a) * (ek - e_prev) / TS
        e_prev = ek
        integral += TS * ek
        out.append(g.kp * ek + g.ki_per_s * integral + g.kd_s * deriv)
    assert np.allclose(np.ravel(y), out, rtol=1e-9, atol=1e-12)


def _staircase_response(a, b, c, delay_samples, inputs, fine=64):
    """The continuous chain driven by the DAC's held inputs, delayed by delay_samples samples,
    integrated by scipy.signal.lsim on a grid `fine` times finer than Ts, sampled at t_k."""
    n = len(inputs)
    t = np.arange(n * fine + 1) * TS / fine
    shifted = np.floor(t / TS - delay_samples + 1e-9).astype(int)  # the sample whose code is on the DAC at t
    drive = np.where(shifted >= 0, np.asarray(inputs)[np.clip(shifted, 0, n - 1)], 0.0)
    _, y, _ = lsim((a, b, c, np.zeros((1, 1))), drive, t, interp=False)
    return y[::fine][1:]  # y(t_1) ... y(t_n): the sample after each input


@pytest.mark.parametrize("delay", [0.0, 0.25, 0.5, 1.0, 1.75])
def test_the_effects_discretisation_matches_a_fine_time_integration(delay):
    """effects_ss (exact, augmented matrix exponentials) against lsim of the continuous chain on
    a 64x finer grid with the input switched at t_k + d Ts: the two agree where the switching
    instants fall on the grid (the fractions used are multiples of 1/64)."""
    stage = LinearStage(2.17, 300.0, 3e5, 1.1, dac_delay_samples=delay, amplifier_bandwidth_Hz=3000.0,
                        sensor_bandwidth_Hz=8000.0, mode_frequency_Hz=2500.0, mode_damping=0.02, mode_gain=0.04)
    rng = np.random.default_rng(3)
    inputs = rng.normal(0.0, 1e-6, 400)
    a, b, c = effects_continuous(stage)
    expected = _staircase_response(a, b, c, delay, inputs)
    sys = effects_ss(stage, TS)
    whole = int(math.floor(delay))
    _, y = control.forced_response(sys, U=np.concatenate([np.zeros(whole), inputs])[:len(inputs)])
    got = np.asarray(y).ravel()  # y(t_k) from inputs up to k-1: the ZOH's own sample of delay
    # measured 1.4e-13 to 1.7e-13 of the peak (both exact up to rounding): 1e-10 leaves 500x
    assert np.max(np.abs(got[1:] - expected[:-1])) <= 1e-10 * np.max(np.abs(expected))


def test_margins_with_effects_agree_with_python_control_where_the_loop_is_well_conditioned():
    """A delay and an amplifier corner alone give a low-order loop: the sweep's margins and the
    state-space stability equal python-control's on the polynomial form."""
    pid = PidGains(**TODAYS_PID)
    for stage in (LinearStage(2.17, 1078.0, 3e5, dac_delay_samples=0.5, amplifier_bandwidth_Hz=2000.0),
                  LinearStage(2.17, 107.8, 3e5, dac_delay_samples=1.0, amplifier_bandwidth_Hz=1000.0)):
        swept = loop_margins_with_effects(pid, stage, TS)
        by_control = loop_margins(pid_loop(pid, stage, TS))
        assert_routes_agree(swept, by_control)
        assert swept.closed_loop_stable == by_control.closed_loop_stable


def test_a_second_mode_the_pid_excites_is_seen_as_unstable():
    """The robust PID before the effects were in its constraint (kd 1.67e-3 s) against a 2.6 kHz
    mode of gain 0.024: unstable on the linear loop, as its campaign draw 13 diverged (12-17 um);
    a slow PI (kp 0.1, ki 25 /s) is stable with margin on the same loop, and the slow PI's
    closed loop iterated 20,000 samples from a unit state stays bounded while the other grows."""
    stage = LinearStage(2.72, 997.0, 2.51e5, dac_delay_samples=0.478, amplifier_bandwidth_Hz=9054.0,
                        mode_frequency_Hz=2600.0, mode_damping=0.0152, mode_gain=0.024)
    fast = PidGains(1.67536, 117.965, 0.00166837, 478.689)
    slow = PidGains(0.1, 25.0, 1e-7, 500.0)
    assert loop_margins_with_effects(fast, stage, TS).closed_loop_stable is False
    m = loop_margins_with_effects(slow, stage, TS)
    assert m.closed_loop_stable and m.gain_margin_dB > 6.0 and m.phase_margin_deg > 30.0
    for pid, grows in ((fast, True), (slow, False)):
        closed = control.feedback(control.tf2ss(pid_tf(pid, TS)) * effects_ss(stage, TS), 1)
        x = np.ones(closed.A.shape[0])
        for _ in range(20_000):
            x = closed.A @ x
            if np.linalg.norm(x) > 1e6:
                break
        assert (np.linalg.norm(x) > 1e3) == grows
