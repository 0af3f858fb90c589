"""Gains that scale with the stage: the "stage" gain sets, derived from m, b, k, Ts and the working range.

The paper's gains (Table 1, and the sets tuned on its stage) are numbers for one stage: 2.17 kg,
3e5 N/m, 100 us. On a stage of 0.05 kg the same boundary-layer gain puts the sliding loop's
corner beyond the sample rate. The "stage" sets (`controller.gain_set = "stage"`,
`controller.pid_gain_set = "stage"`) derive every value from the spec's stage instead, by
these rules (w_n = sqrt(k / m), zeta = b / (2 sqrt(k m)), fs = 1 / Ts):

- target impedance: mb = m; kb = mb w_t^2 with w_t = min(w_n / sqrt(3), 2 pi fs / 100)
  (the paper's kb = k / 3, a target below the stage's own resonance, at most a hundredth of the
  sample rate); bb for a damping ratio of 0.7 (the tuned paper set's 0.69);
- observer bandwidth f_o = min(8 f_t, fs / 10), f_t = w_t / 2 pi (the paper's 300 Hz is 8.8 f_t);
  the load-cell filter and the PID's derivative filter at f_o;
- boundary layer phi = w_t * (working_max - working_min): the speed of an error the size of the
  working range at the target's bandwidth; lambda = m w_t / 20 and gamma = m w_t phi / 20, so
  the sliding loop's linear corner (lambda + gamma / phi) / m is w_t / 10 (the tuned paper set's
  is smaller still: the loop is carried by the estimate and the impedance terms);
- PID: kp = zeta / 6 (at most 0.5), ki = min(0.1 zeta w_n, 0.02 fs), kd = 0: a slow PI whose
  crossover stays a decade below the resonance's damped gain peak (the robust paper set is
  kp 0.107, ki 25.7; the rule gives 0.111, 24.8 on the paper's stage).

These are starting values that keep every loop well inside its stability limits, not tuned
optima; `python -m sim tune` improves them on the spec's stage.
"""
from __future__ import annotations

import math

TARGET_STIFFNESS_RATIO = 3.0  # kb = k / 3 (the paper's Table 1)
TARGET_DAMPING_RATIO = 0.7
TARGET_RATE_FRACTION = 100.0  # w_t <= 2 pi fs / 100
OBSERVER_FACTOR = 8.0
OBSERVER_RATE_FRACTION = 10.0  # f_o <= fs / 10
SLIDING_FRACTION = 20.0  # lambda / m = gamma / (phi m) = w_t / 20
PID_KP_PER_ZETA = 1.0 / 6.0
PID_KP_MAX = 0.5
PID_KI_PER_ZETA_WN = 0.1
PID_KI_RATE_FRACTION = 0.02  # ki <= 0.02 fs


def stage_gains(m: float, b: float, k: float, ts: float, working_span_m: float) -> dict:
    """The "stage" gain sets of a stage (module note).

    Parameters
    ----------
    m : float
        Moving mass (kg).
    b : float
        Viscous coefficient (N s/m).
    k : float
        Stiffness (N/m).
    ts : float
        Sample time (s).
    working_span_m : float
        working_max - working_min (m).

    Returns
    -------
    dict
        `impedance` (mb kg, bb N s/m, kb N/m), `smc` (lambda N s/m, gamma N, phi m/s,
        force_filter_Hz), `observer_bandwidth_Hz` and `pid` (kp, ki_per_s 1/s, kd_s s,
        derivative_filter_Hz), and `rule` (the figures the rules start from: w_n rad/s, zeta,
        w_t rad/s).
    """
    wn, zeta, fs = math.sqrt(k / m), b / (2.0 * math.sqrt(k * m)), 1.0 / ts
    wt = min(wn / math.sqrt(TARGET_STIFFNESS_RATIO), 2.0 * math.pi * fs / TARGET_RATE_FRACTION)
    mb = m
    kb = mb * wt * wt
    bb = 2.0 * TARGET_DAMPING_RATIO * math.sqrt(kb * mb)
    fo = min(OBSERVER_FACTOR * wt / (2.0 * math.pi), fs / OBSERVER_RATE_FRACTION)
    phi = wt * working_span_m
    smc = {"lambda": m * wt / SLIDING_FRACTION, "gamma": m * wt * phi / SLIDING_FRACTION, "phi": phi,
           "force_filter_Hz": fo}
    pid = {"kp": min(PID_KP_PER_ZETA * zeta, PID_KP_MAX),
           "ki_per_s": min(PID_KI_PER_ZETA_WN * zeta * wn, PID_KI_RATE_FRACTION * fs),
           "kd_s": 0.0, "derivative_filter_Hz": fo}
    return {"impedance": {"mb": mb, "bb": bb, "kb": kb}, "smc": smc, "observer_bandwidth_Hz": fo, "pid": pid,
            "rule": {"w_n": wn, "zeta": zeta, "w_t": wt}}
