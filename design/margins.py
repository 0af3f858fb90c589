"""Gain and phase margins of the PID's discrete loop, by two independent routes.

The loop is the one the firmware closes (design/laws.py's PidFloat, sim/loop/closed_loop.py's
timing), cut at the actuator command:

    e(k)   = xd(k) - y(k)
    C(z)   = kp + ki Ts z / (z - 1) + kd (1 - a) / Ts (z - 1) / (z - a),   a = exp(-2 pi fd Ts)
             (the integral includes e(k); the derivative is the first difference through the
             first-order filter, exactly as PidFloat.step computes them)
    G(z)   = ZOH[ g k / (m s^2 + b s + k) ]      x_cmd (m) -> x (m): the stage behind an ideal
             inverse-PI compensator of incremental gain g (1 on the nominal plant)
    L(z)   = C(z) G(z) z^-d

The ZOH model carries the firmware's one-sample delay: the code computed from y(k) is held over
[t_k, t_k+1), so it first shows in y(k+1) (G is strictly proper). `delay_samples` = d adds whole
samples of computation delay on top (d = 1: a target that writes the DAC one sample after it
reads the ADC, the worst case of a compute time that delays the DAC write by part of a sample:
docs/plant.md, 7.2). The feedforward xd is outside the loop and does not change it.

Route 1 (`loop_margins`): python-control builds L as a transfer function (`control.c2d`) and
`control.stability_margins` (what `control.margin` returns) finds the crossings. Route 2
(`sweep_margins`): the same loop evaluated point by point on the unit circle from scipy's
state-space ZOH (`scipy.signal.cont2discrete`) and the PID's difference equations, crossings
bracketed on a dense frequency grid and refined with `scipy.optimize.brentq`. The two share no
code beyond numpy; `pid_margins` runs both and reports their difference.
"""
from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import control
import numpy as np
from scipy.linalg import expm
from scipy.optimize import brentq
from scipy.signal import cont2discrete

# Robust PID's constraint on the nominal loop (both delays, see module note).
MIN_PHASE_MARGIN_DEG = 45.0
MIN_GAIN_MARGIN_DB = 6.0
# Route 1 and route 2 must agree to this (a sanity check of the numbers reported).
AGREE_DEG = 0.5
AGREE_DB = 0.1


@dataclass(frozen=True)
class LinearStage:
    """The stage's linear part as the PID's loop sees it.

    Attributes
    ----------
    m : float
        Moving mass (kg).
    b : float
        Viscous damping (N s/m).
    k : float
        Stiffness (N/m).
    gain : float
        Incremental actuator gain g behind the compensator (m/m): 1 when the inverse PI model
        matches the stage, the stroke ratio when it does not.
    dac_delay_samples : float
        Delay between the sample and the DAC update (samples, fractions allowed; 0: none), as
        `signal_chain.dac_delay_samples` of a scenario.
    amplifier_bandwidth_Hz : float
        First-order corner of the amplifier (Hz; 0: ideal). Its slew limit is not linear and
        is left out.
    sensor_bandwidth_Hz : float
        First-order corner of the position sensor (Hz; 0: ideal).
    mode_frequency_Hz, mode_damping, mode_gain : float
        The unmodelled second structural mode (Hz, 1, m/m; gain 0: none), driven by the
        actuator displacement and seen by the sensor: q'' + 2 zeta wq q' + wq^2 q = g_m wq^2 w.

    With any effect on, `stage_tf` discretises the whole linear chain exactly (`effects_ss`).
    """
    m: float
    b: float
    k: float
    gain: float = 1.0
    dac_delay_samples: float = 0.0
    amplifier_bandwidth_Hz: float = 0.0
    sensor_bandwidth_Hz: float = 0.0
    mode_frequency_Hz: float = 0.0
    mode_damping: float = 0.02
    mode_gain: float = 0.0

    @property
    def has_effects(self) -> bool:
        """Whether any of the plant effects of sim/plant/effects.py is on (else the plain stage)."""
        return bool(self.dac_delay_samples or self.amplifier_bandwidth_Hz or self.sensor_bandwidth_Hz
                    or (self.mode_frequency_Hz and self.mode_gain))


@dataclass(frozen=True)
class Margins:
    """Stability margins of a loop L(z) under negative unity feedback.

    Attributes
    ----------
    gain_margin_dB : float
        Smallest 20 log10(1 / |L|) over the frequencies where L crosses the negative real axis
        (dB); inf when it never does.
    phase_margin_deg : float
        Smallest 180 + arg L over the frequencies where |L| = 1 (degrees); inf when |L| never
        crosses 1.
    phase_crossover_Hz : float
        Frequency of that gain margin (Hz); nan when none.
    gain_crossover_Hz : float
        Frequency of that phase margin (Hz); nan when none.
    closed_loop_stable : bool or None
        All closed-loop poles inside the unit circle (route 1); None where not computed.
    """
    gain_margin_dB: float
    phase_margin_deg: float
    phase_crossover_Hz: float
    gain_crossover_Hz: float
    closed_loop_stable: bool | None = None

    def to_dict(self) -> dict:
        """The margins as a JSON-ready dict.

        Returns
        -------
        dict
            The attributes by name (dB, degrees, Hz; inf and nan as floats).
        """
        return {"gain_margin_dB": self.gain_margin_dB, "phase_margin_deg": self.phase_margin_deg,
                "phase_crossover_Hz": self.phase_crossover_Hz, "gain_crossover_Hz": self.gain_crossover_Hz,
                "closed_loop_stable": self.closed_loop_stable}


def _filter_pole(derivative_filter_Hz: float, ts: float) -> float:
    return math.exp(-2 * math.pi * derivative_filter_Hz * ts)


def pid_tf(pid, ts: float) -> control.TransferFunction:
    """The PID of design/laws.py as a discrete transfer function, error (m) -> command (m).

    Parameters
    ----------
    pid : object
        Has kp (m/m), ki_per_s (1/s), kd_s (s) and derivative_filter_Hz (Hz): a spec's `pid`
        section, a typed design's `pid`, or `PidGains`.
    ts : float
        Sample time (s).

    Returns
    -------
    control.TransferFunction
        C(z) with sample time `ts`.
    """
    a = _filter_pole(pid.derivative_filter_Hz, ts)
    z = control.tf([1.0, 0.0], [1.0], ts)
    return (pid.kp + pid.ki_per_s * ts * z / (z - 1)
            + pid.kd_s * (1 - a) / ts * (z - 1) / (z - a))


def stage_tf(stage: LinearStage, ts: float) -> control.TransferFunction:
    """ZOH discretisation of g k / (m s^2 + b s + k), command (m) -> position (m), or of the whole
    chain with the plant effects (`effects_ss`, times z^-n for whole samples of DAC delay).

    Parameters
    ----------
    stage : LinearStage
        m (kg), b (N s/m), k (N/m), actuator gain g (m/m) and the effects.
    ts : float
        Sample time (s).

    Returns
    -------
    control.TransferFunction
        G(z) with sample time `ts`.
    """
    if stage.has_effects:
        whole = int(math.floor(stage.dac_delay_samples))
        return control.ss2tf(effects_ss(stage, ts)) * control.tf([1.0], [1.0] + [0.0] * whole, ts)
    plant = control.tf([stage.gain * stage.k], [stage.m, stage.b, stage.k])
    return control.c2d(plant, ts, method="zoh")


def effects_continuous(stage: LinearStage) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The linear chain command -> sensed position with the plant effects, as (A, B, C).

    State [(a), x, x', (q, q'), (s)], as sim/plant/effects.py integrates them: the amplifier's
    output a' = wa (w - a) (a = w when ideal); the stage m x'' + b x' + k x = k g a; the second
    mode q'' + 2 zeta wq q' + wq^2 q = g_m wq^2 g a; the sensor s' = ws (x + q - s). Output s
    (or x + q with an ideal sensor).

    Parameters
    ----------
    stage : LinearStage
        The stage and its effects (the DAC delay is not part of it: see `effects_ss`).

    Returns
    -------
    A, B, C : numpy.ndarray
        Continuous state space, input the command w (m), output the sensed position (m).
    """
    wa = 2 * math.pi * stage.amplifier_bandwidth_Hz
    ws = 2 * math.pi * stage.sensor_bandwidth_Hz
    has_mode = bool(stage.mode_frequency_Hz and stage.mode_gain)
    names = (["a"] if wa > 0 else []) + ["x", "v"] + (["q", "qd"] if has_mode else []) + (["s"] if ws > 0 else [])
    i = {name: j for j, name in enumerate(names)}
    n = len(names)
    a, b, c = np.zeros((n, n)), np.zeros((n, 1)), np.zeros((1, n))
    drive = np.zeros(n)  # the row vector that a (or w itself) enters with: d/dt X += drive * a
    a[i["x"], i["v"]] = 1.0
    a[i["v"], i["x"]], a[i["v"], i["v"]] = -stage.k / stage.m, -stage.b / stage.m
    drive[i["v"]] = stage.k * stage.gain / stage.m
    seen = [i["x"]]
    if has_mode:
        wq = 2 * math.pi * stage.mode_frequency_Hz
        a[i["q"], i["qd"]] = 1.0
        a[i["qd"], i["q"]], a[i["qd"], i["qd"]] = -wq * wq, -2 * stage.mode_damping * wq
        drive[i["qd"]] = stage.mode_gain * wq * wq * stage.gain
        seen.append(i["q"])
    if wa > 0:
        a[:, i["a"]] += drive
        a[i["a"], i["a"]], b[i["a"], 0] = -wa, wa
    else:
        b[:, 0] = drive
    if ws > 0:
        a[i["s"], i["s"]] = -ws
        a[i["s"], seen] = ws
        c[0, i["s"]] = 1.0
    else:
        c[0, seen] = 1.0
    return a, b, c


def held_with_fraction(a: np.ndarray, b: np.ndarray, ts: float, frac: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Phi, G0 and G1 of a continuous chain behind a ZOH whose input changes a fraction f into the sample.

    Parameters
    ----------
    a, b : ndarray
        The continuous chain, x' = A x + B u (SI units, one input).
    ts : float
        Sample time (s).
    frac : float
        The fractional DAC delay f, in [0, 1) (samples).

    Returns
    -------
    tuple of ndarray
        Phi = e^{A Ts}, G0 = int_0^{(1-f) Ts} e^{A s} B ds and G1 = e^{A (1-f) Ts}
        int_0^{f Ts} e^{A s} B ds (`effects_ss`), each from one augmented matrix exponential.
    """
    n = a.shape[0]

    def held(t):  # (e^{A t}, int_0^t e^{A s} ds B)
        block = np.zeros((n + 1, n + 1))
        block[:n, :n], block[:n, n:] = a * t, b * t
        e = expm(block)
        return e[:n, :n], e[:n, n:]

    phi, _ = held(ts)
    late, g0 = held((1 - frac) * ts)
    _, early = held(frac * ts)
    return phi, g0, late @ early


def effects_ss(stage: LinearStage, ts: float) -> control.StateSpace:
    """Exact discretisation of `effects_continuous` behind a ZOH with the fractional DAC delay f.

    With the delay d = n + f (samples), over sample k the chain is driven by u(k-n-1) for the
    first f Ts, then by u(k-n) (sim/plant/effects.py). For the fraction, with Phi = e^{A Ts}:
        X(k+1) = Phi X(k) + G1 u(k-1) + G0 u(k),
        G1 = e^{A (1-f) Ts} int_0^{f Ts} e^{A s} B ds,   G0 = int_0^{(1-f) Ts} e^{A s} B ds,
    each integral from one augmented matrix exponential; u(k-1) is one more state. The whole
    samples n are z^-n (`stage_tf`).

    Parameters
    ----------
    stage : LinearStage
        The stage and its effects.
    ts : float
        Sample time (s).

    Returns
    -------
    control.StateSpace
        Command (m) -> sensed position (m), sample time `ts`, without the whole samples of delay.
    """
    a, b, c = effects_continuous(stage)
    n = a.shape[0]
    phi, g0, g1 = held_with_fraction(a, b, ts, stage.dac_delay_samples - math.floor(stage.dac_delay_samples))
    ad = np.zeros((n + 1, n + 1))
    ad[:n, :n], ad[:n, n:] = phi, g1
    bd = np.vstack([g0, [[1.0]]])
    cd = np.hstack([c, [[0.0]]])
    return control.ss(ad, bd, cd, np.zeros((1, 1)), ts)


def pid_loop(pid, stage: LinearStage, ts: float, delay_samples: int = 0) -> control.TransferFunction:
    """The loop L(z) = C(z) G(z) z^-d cut at the actuator command (module note).

    Parameters
    ----------
    pid : object
        The PID's gains (see `pid_tf`).
    stage : LinearStage
        The stage's linear part.
    ts : float
        Sample time (s).
    delay_samples : int
        Whole samples of computation delay beyond the ZOH's (>= 0).

    Returns
    -------
    control.TransferFunction
        L(z), dimensionless, sample time `ts`.
    """
    loop = pid_tf(pid, ts) * stage_tf(stage, ts)
    if delay_samples:
        loop = loop * control.tf([1.0], [1.0] + [0.0] * delay_samples, ts)
    return loop


def loop_margins(loop: control.TransferFunction) -> Margins:
    """Route 1: margins by python-control, and closed-loop stability from the poles.

    Parameters
    ----------
    loop : control.TransferFunction
        A discrete loop L(z).

    Returns
    -------
    Margins
        The smallest gain margin (dB) and phase margin (degrees) over all crossings, their
        frequencies (Hz) and whether the closed loop L / (1 + L) is stable. python-control falls back from its exact polynomial
        method to a frequency-response one for loops whose polynomials are badly conditioned;
        its warning about that is silenced here, and route 2 checks the result.
    """
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="stability_margins: Falling back", category=UserWarning)
        gms, pms, _, w180s, wcs, _ = control.stability_margins(loop, returnall=True)
    poles = control.feedback(loop, 1).poles()
    to_hz = 1 / (2 * math.pi)
    # every crossing counts (a resonance gives several): the smallest margin of each kind; an
    # integrator's "crossing" at w = 0 (|L| infinite there) is none
    gm_db = [(float(20 * np.log10(g)), float(w)) for g, w in zip(np.atleast_1d(gms), np.atleast_1d(w180s))
             if np.isfinite(g) and g > 0 and w > 0]
    pm_deg = [(float((p + 180.0) % 360.0 - 180.0), float(w)) for p, w in zip(np.atleast_1d(pms), np.atleast_1d(wcs))
              if np.isfinite(p)]
    gm, w180 = min(gm_db) if gm_db else (math.inf, math.nan)
    pm, wc = min(pm_deg) if pm_deg else (math.inf, math.nan)
    return Margins(gain_margin_dB=gm, phase_margin_deg=pm, phase_crossover_Hz=w180 * to_hz,
                   gain_crossover_Hz=wc * to_hz, closed_loop_stable=bool(np.max(np.abs(poles)) < 1.0))


def loop_margins_with_effects(pid, stage: LinearStage, ts: float, delay_samples: int = 0) -> Margins:
    """The PID loop's margins on a stage with plant effects: every crossing, and stability.

    A lightly damped second mode gives a loop of high order whose polynomial form is badly
    conditioned (python-control's crossings then include spurious ones), so here the margins
    come from the frequency response (`sweep_margins` over `pid_loop_response`, every crossing,
    the smallest of each kind) and the closed loop's stability from the eigenvalues of its
    state-space form (C(z) and `effects_ss` in series, unity feedback).

    Parameters
    ----------
    pid : object
        The PID's gains (see `pid_tf`).
    stage : LinearStage
        The stage and its effects.
    ts : float
        Sample time (s).
    delay_samples : int
        Whole samples of computation delay beyond the ZOH's and the stage's DAC delay (>= 0).

    Returns
    -------
    Margins
        As `loop_margins`.
    """
    swept = sweep_margins(pid_loop_response(pid, stage, ts, delay_samples), ts)
    whole = delay_samples + int(math.floor(stage.dac_delay_samples))
    loop = control.tf2ss(pid_tf(pid, ts)) * effects_ss(stage, ts)
    if whole:
        loop = loop * control.tf2ss(control.tf([1.0], [1.0] + [0.0] * whole, ts))
    closed = control.feedback(loop, 1)
    stable = bool(np.max(np.abs(np.linalg.eigvals(closed.A))) < 1.0)
    return Margins(swept.gain_margin_dB, swept.phase_margin_deg, swept.phase_crossover_Hz, swept.gain_crossover_Hz,
                   closed_loop_stable=stable)


def pid_loop_response(pid, stage: LinearStage, ts: float, delay_samples: int = 0
                      ) -> Callable[[np.ndarray], np.ndarray]:
    """Route 2's loop: L(e^{j w Ts}) evaluated pointwise, from scipy's state-space ZOH.

    Parameters
    ----------
    pid : object
        The PID's gains (see `pid_tf`).
    stage : LinearStage
        The stage's linear part.
    ts : float
        Sample time (s).
    delay_samples : int
        Whole samples of computation delay beyond the ZOH's (>= 0).

    Returns
    -------
    callable
        omega (rad/s, array) -> L (complex array).
    """
    if stage.has_effects:  # the exact discretisation of route 1 (the margins are still found independently)
        sys = effects_ss(stage, ts)
        ad, bd, cd = sys.A, sys.B, sys.C
        delay_samples = delay_samples + int(math.floor(stage.dac_delay_samples))
    else:
        a_c = np.array([[0.0, 1.0], [-stage.k / stage.m, -stage.b / stage.m]])
        b_c = np.array([[0.0], [stage.gain * stage.k / stage.m]])
        ad, bd, cd, _, _ = cont2discrete((a_c, b_c, np.array([[1.0, 0.0]]), np.zeros((1, 1))), ts, method="zoh")
    size = ad.shape[0]
    a = _filter_pole(pid.derivative_filter_Hz, ts)

    def response(omega):
        z = np.exp(1j * np.atleast_1d(np.asarray(omega, dtype=float)) * ts)
        inv_z = 1 / z
        # PidFloat.step: integral(k) = integral(k-1) + Ts e(k); deriv(k) = a deriv(k-1) + (1-a)(e(k)-e(k-1))/Ts
        integral = ts / (1 - inv_z)
        deriv = (1 - a) * (1 - inv_z) / ts / (1 - a * inv_z)
        c = pid.kp + pid.ki_per_s * integral + pid.kd_s * deriv
        g = (cd @ np.linalg.solve(z[:, None, None] * np.eye(size) - ad, bd))[:, 0, 0]  # Cd (zI - Ad)^-1 Bd
        return c * g * inv_z**delay_samples

    return response


def sweep_margins(response: Callable[[np.ndarray], np.ndarray], ts: float, points: int = 20000,
                  lowest_Hz: float = 0.01) -> Margins:
    """Route 2: margins of a discrete loop from its frequency response alone.

    The crossings of |L| = 1 and of the negative real axis (Im L = 0 with Re L < 0) are
    bracketed on a log grid from `lowest_Hz` to Nyquist and refined with brentq.

    Parameters
    ----------
    response : callable
        omega (rad/s, array) -> L(e^{j omega Ts}) (complex array).
    ts : float
        Sample time (s).
    points : int
        Grid size.
    lowest_Hz : float
        Bottom of the grid (Hz); crossings below it are not seen.

    Returns
    -------
    Margins
        As `loop_margins`, with closed_loop_stable None (a frequency response alone does not
        give it without counting encirclements).
    """
    nyquist = math.pi / ts
    omega = np.geomspace(2 * math.pi * lowest_Hz, nyquist, points)
    values = response(omega)
    mag_minus_1 = lambda w: float(np.abs(response(np.array([w]))[0]) - 1.0)
    imag = lambda w: float(response(np.array([w]))[0].imag)

    phase_margins, gain_margins = [], []
    for i in np.flatnonzero(np.diff(np.sign(np.abs(values) - 1.0)) != 0):
        w = brentq(mag_minus_1, omega[i], omega[i + 1], xtol=1e-12, rtol=1e-12)
        angle = math.degrees(np.angle(response(np.array([w]))[0]))
        phase_margins.append(((angle + 180.0 + 180.0) % 360.0 - 180.0, w))
    for i in np.flatnonzero(np.diff(np.sign(values.imag)) != 0):
        w = brentq(imag, omega[i], omega[i + 1], xtol=1e-12, rtol=1e-12)
        value = response(np.array([w]))[0]
        if value.real < 0:
            gain_margins.append((-20 * math.log10(abs(value)), w))
    end = values[-1]  # at Nyquist L is real: a crossing there counts if it is on the negative side
    if abs(end.imag) <= 1e-9 * abs(end) and end.real < 0:
        gain_margins.append((-20 * math.log10(abs(end)), nyquist))
    to_hz = 1 / (2 * math.pi)
    pm, wc = min(phase_margins) if phase_margins else (math.inf, math.nan)
    gm, w180 = min(gain_margins) if gain_margins else (math.inf, math.nan)
    return Margins(gain_margin_dB=gm, phase_margin_deg=pm, phase_crossover_Hz=w180 * to_hz,
                   gain_crossover_Hz=wc * to_hz)


def pid_margins(pid, stage: LinearStage, ts: float, delay_samples: int = 0) -> dict:
    """The PID loop's margins by both routes, and whether they agree.

    Parameters
    ----------
    pid : object
        The PID's gains (see `pid_tf`).
    stage : LinearStage
        The stage's linear part.
    ts : float
        Sample time (s).
    delay_samples : int
        Whole samples of computation delay beyond the ZOH's (>= 0).

    Returns
    -------
    dict
        `control` and `sweep`: `Margins.to_dict()` of route 1 and route 2; `agree`: both
        margins within AGREE_DEG degrees and AGREE_DB dB (or both infinite); delay_samples.
    """
    first = loop_margins(pid_loop(pid, stage, ts, delay_samples))
    second = sweep_margins(pid_loop_response(pid, stage, ts, delay_samples), ts)

    def close(x, y, tol):
        return (math.isinf(x) and math.isinf(y)) or abs(x - y) <= tol

    agree = (close(first.phase_margin_deg, second.phase_margin_deg, AGREE_DEG)
             and close(first.gain_margin_dB, second.gain_margin_dB, AGREE_DB))
    return {"control": first.to_dict(), "sweep": second.to_dict(), "agree": bool(agree),
            "delay_samples": delay_samples}


def meets_margins(margins: Margins | dict, min_phase_deg: float = MIN_PHASE_MARGIN_DEG,
                  min_gain_dB: float = MIN_GAIN_MARGIN_DB) -> bool:
    """Whether a loop is closed-loop stable with at least the required margins.

    Parameters
    ----------
    margins : Margins or dict
        As `loop_margins` returns it (or its `to_dict()`).
    min_phase_deg : float
        Required phase margin (degrees).
    min_gain_dB : float
        Required gain margin (dB).

    Returns
    -------
    bool
        True if stable (or not known to be unstable), PM >= min_phase_deg and GM >= min_gain_dB.
    """
    d = margins.to_dict() if isinstance(margins, Margins) else margins
    return (d["closed_loop_stable"] is not False and d["phase_margin_deg"] >= min_phase_deg
            and d["gain_margin_dB"] >= min_gain_dB)


@dataclass(frozen=True)
class PidGains:
    """PID gains as the spec and the design name them.

    Attributes
    ----------
    kp : float
        Proportional gain (m/m).
    ki_per_s : float
        Integral gain (1/s).
    kd_s : float
        Derivative gain (s).
    derivative_filter_Hz : float
        Corner of the derivative filter (Hz).
    """
    kp: float
    ki_per_s: float
    kd_s: float
    derivative_filter_Hz: float
