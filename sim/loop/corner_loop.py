"""The certificate's second route: a corner plant in the closed loop with the float law.

design/certify.py calls a corner stable or unstable from the eigenvalues of its linearised loop.
Here the same corner is a scenario of the reference plant (hysteresis, creep, the converters,
the plant effects; `corner_scenario`), closed through the Python harness with the float law
(design/laws.py's SmcFloat or PidFloat), and the run is judged by what it does:

- `oscillation`: the tracking error less its moving mean over `SMOOTH_S` (what an unstable loop
  adds: a growing oscillation at tens of Hz or more; not the 1 Hz tracking error, nor the offset
  of the impedance law in contact, which yields to the load cell by design);
- `diverged`: that oscillation beyond `DIVERGED_M`, or the position not finite, after 0.1 s;
- `growth_per_s`: the slope of log of the oscillation's envelope (its largest magnitude over
  windows of 1 ms) up to where it first exceeds
  `FIT_TO_M`, from its smallest value after the start's transient: the growth rate of the unstable mode, which the certificate's -decay_per_s
  predicts. The error of a stable loop never reaches FIT_TO_M, and its slowest decay (the
  proposed law's sliding variable, about 1 /s) hides under the plant's creep in a short run,
  so stable corners are compared by verdict alone.

The tolerance the tests state: on a free-motion corner, the measured growth rate within 30 % of
the predicted one (measured: 385 /s against 462 /s, 81 /s against 92 /s; the plant's hysteresis
makes the actuator's small-signal gain differ from the linear model's). In contact the rates
differ more (one corner: 273 /s measured, 64 /s predicted: the contact is the load cell's
one-sided spring, linear only while the stage presses on it), so there the verdict alone is
compared.
"""
from __future__ import annotations

import math

import numpy as np

from design.laws import PidFloat, SmcFloat
from design.typed import Design
from design.uncertainty import Corner
from sim.loop.closed_loop import run_closed_loop
from sim.plant.scenario import Scenario, load_scenario

DIVERGED_M = 1e-6
FIT_TO_M = 0.5e-6
SMOOTH_S = 10e-3
WINDOW_S = 1e-3
CONTACT_GAP_UM = 0.5  # above the rest, below the reference: the load cell is touched after the start
REFERENCE = {"kind": "ramp", "offset_um": 0.0, "amplitude_um": 12.0, "ramp_rate_um_per_s": 200.0,
             "step_time_s": 0.0}  # from rest to 12 um in 60 ms, then held
FLOAT_LAWS = {"smc": SmcFloat, "pid": PidFloat}


def corner_scenario(corner: Corner, duration_s: float = 0.5, base: str = "tuning") -> Scenario:
    """A scenario of the reference plant at a corner of the declared uncertainty.

    Parameters
    ----------
    corner : Corner
        The corner (SI units): m, b, k, the actuator gain (as the hysteresis stroke's ratio to
        the identification scenario's), kc and bc (the load cell touched throughout, gap
        `CONTACT_GAP_UM`), the DAC delay, the amplifier's and sensor's corners, the second mode.
    duration_s : float
        Length of the run (s).
    base : str
        The scenario it modifies (26 degC, the reference temperature: no thermal gain change).

    Returns
    -------
    Scenario
        The corner's plant; the reference ramps from rest to 12 um in 60 ms and holds
        (`REFERENCE`): no step at the start to hide a growing oscillation, and in contact the
        stage stays on the load cell.
    """
    sc = load_scenario(base)
    stroke = load_scenario("identification").hysteresis.stroke_um * corner.gain
    load = ({"enabled": True, "gap_um": CONTACT_GAP_UM, "stiffness_N_per_m": corner.kc,
             "damping_Ns_per_m": corner.bc} if corner.kc else {"enabled": False})
    mode = ({"frequency_Hz": corner.mode_frequency_Hz, "damping_ratio": corner.mode_damping,
             "modal_gain": corner.mode_gain} if corner.mode_gain else {"modal_gain": 0.0})
    return sc.replace(
        run={"duration_s": duration_s},
        stage={"mass_kg": corner.m, "damping_Ns_per_m": corner.b, "stiffness_N_per_m": corner.k},
        hysteresis={"stroke_um": stroke}, load=load, second_mode=mode,
        reference=REFERENCE,
        signal_chain={"dac_delay_samples": corner.dac_delay_samples,
                      "amplifier_bandwidth_Hz": corner.amplifier_bandwidth_Hz,
                      "position_sensor_bandwidth_Hz": corner.sensor_bandwidth_Hz})


def oscillation(time: np.ndarray, error: np.ndarray) -> np.ndarray:
    """The error less its moving mean over SMOOTH_S (the mean of the samples up to each one).

    Parameters
    ----------
    time : numpy.ndarray
        Sample times (s).
    error : numpy.ndarray
        Tracking error position - xd (m).

    Returns
    -------
    numpy.ndarray
        The oscillation (m), one per sample; non-finite where the error is.
    """
    per = max(1, int(round(SMOOTH_S / float(time[1] - time[0]))))
    sums = np.concatenate([[0.0], np.cumsum(np.nan_to_num(error, nan=0.0, posinf=0.0, neginf=0.0))])
    k = np.arange(1, len(error) + 1)
    mean = (sums[k] - sums[np.maximum(k - per, 0)]) / np.minimum(k, per)
    return error - mean


def growth_rate(time: np.ndarray, error: np.ndarray) -> float:
    """The growth rate of the oscillation's envelope up to FIT_TO_M.

    Parameters
    ----------
    time : numpy.ndarray
        Sample times (s).
    error : numpy.ndarray
        The oscillation (m; `oscillation`).

    Returns
    -------
    float
        Least-squares slope of log(envelope) from its smallest value (before it first passes
        DIVERGED_M) to where it first exceeds FIT_TO_M (1/s); nan when it does not grow back
        to FIT_TO_M or the stretch has fewer than three windows.
    """
    ts = float(time[1] - time[0])
    per = max(1, int(round(WINDOW_S / ts)))
    n = len(error) // per
    env = np.abs(np.nan_to_num(error[:n * per], nan=np.inf)).reshape(n, per).max(axis=1)
    t = time[:n * per].reshape(n, per)[:, 0]
    first = int(np.argmin(env[:_first(env > DIVERGED_M, n)]))  # past the start's transient
    stop = first + _first(env[first:] > FIT_TO_M, n - first)
    if stop >= n or stop - first < 3:
        return math.nan
    return float(np.polyfit(t[first:stop], np.log(env[first:stop]), 1)[0])


def _first(flags: np.ndarray, default: int) -> int:
    hits = np.flatnonzero(flags)
    return int(hits[0]) if len(hits) else default


def run_corner(design: Design, law: str, corner: Corner, duration_s: float = 0.5) -> dict:
    """A corner in the closed loop with the float law: diverged or not, and the growth rate.

    Parameters
    ----------
    design : Design
        The typed design.
    law : str
        "smc" or "pid".
    corner : Corner
        The corner plant.
    duration_s : float
        Length of the run (s).

    Returns
    -------
    dict
        diverged (bool), growth_per_s (1/s; nan unless diverged, or when the fit has too few windows),
        max_oscillation_m (its largest magnitude after 0.1 s, m; inf if not finite).
    """
    rec = run_closed_loop(corner_scenario(corner, duration_s), FLOAT_LAWS[law](design), progress=False)
    wobble = oscillation(rec["time"], rec["position"] - rec["xd"])
    late = wobble[rec["time"] >= 0.1]
    worst = float(np.max(np.abs(late))) if np.all(np.isfinite(late)) else math.inf
    diverged = not worst <= DIVERGED_M
    return {"diverged": diverged, "growth_per_s": growth_rate(rec["time"], wobble) if diverged else math.nan,
            "max_oscillation_m": worst}
