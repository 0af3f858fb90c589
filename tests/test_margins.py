"""PID margins (design/margins.py): python-control and the frequency sweep against the closed
form of a delayed discrete integrator, against each other on today's PID, and the loop's
transfer function against the law's own difference equations."""
import math

import control
import numpy as np
import pytest

from design.margins import LinearStage, PidGains, loop_margins, pid_margins, pid_tf, sweep_margins

TS = 1e-4
NOMINAL = LinearStage(2.17, 1078.0, 3e5)
# The PID tuned on the nominal plant alone (default.toml before ensemble tuning).
TODAYS_PID = {"kp": 1.45623, "ki_per_s": 967.762, "kd_s": 1.53241e-06, "derivative_filter_Hz": 506.047}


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
    assert all(m["agree"] for m in margins.values())
    assert margins[0]["control"]["phase_margin_deg"] == pytest.approx(7.9, abs=0.1)
    assert margins[0]["control"]["gain_margin_dB"] == pytest.approx(5.0, abs=0.1)
    # one more sample of computation delay only takes margin away
    assert margins[1]["control"]["phase_margin_deg"] < margins[0]["control"]["phase_margin_deg"]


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
