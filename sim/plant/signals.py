"""Input signals of a scenario: the open-loop excitation voltage and the closed-loop reference."""
from __future__ import annotations

import numpy as np
from scipy.signal import lfilter

from sim.plant.scenario import Scenario
from sim.plant.sweep import SWEEP_KINDS, sweep_voltage

DISTURBANCE_STREAM = 14  # the noise force's own random stream: the sensor noise stays what it was


def sample_times(scenario: Scenario) -> np.ndarray:
    """Sample instants 0, Ts, ..., (N-1) Ts of a run."""
    return np.arange(scenario.steps) * scenario.run.sample_time_s


def excitation_voltage(scenario: Scenario, time) -> np.ndarray:
    """Amplifier output voltage asked for at `time` (s); sines start at their minimum."""
    e = scenario.excitation
    time = np.asarray(time, dtype=float)
    if e.kind in SWEEP_KINDS:
        return sweep_voltage(scenario, time)
    if e.kind == "step":
        return np.where(time >= e.step_time_s, e.offset_V + e.amplitude_V, e.offset_V)
    envelope = np.exp(-e.decay_per_s * time) if e.kind == "decaying_sine" else 1.0
    return e.offset_V - e.amplitude_V * envelope * np.cos(2 * np.pi * e.frequency_Hz * time)


def disturbance_force(scenario: Scenario, index) -> np.ndarray:
    """The time-varying disturbance force P held over each sample, by sample index.

    step and sine are P(k Ts). noise is Gaussian with RMS amplitude_N and a first-order
    spectrum of corner noise_bandwidth_Hz: the exact sampling of that process (an AR(1)
    sequence started in its stationary distribution), from its own random stream seeded by
    run.seed, one value per sample of the run; past the run it holds its last value.

    Parameters
    ----------
    scenario : Scenario
        Its [disturbance] section, run.seed and the sample time.
    index : array_like of int
        Sample indices k (>= 0).

    Returns
    -------
    numpy.ndarray
        Force (N), one per index.
    """
    d = scenario.disturbance
    index = np.asarray(index, dtype=np.int64)
    time = index * scenario.run.sample_time_s
    if d.kind == "step":
        return np.where(time >= d.step_time_s, d.amplitude_N, 0.0)
    if d.kind == "sine":
        return d.amplitude_N * np.sin(2 * np.pi * d.frequency_Hz * time)
    if d.kind == "noise":
        n = scenario.steps + 1
        eps = np.random.default_rng([scenario.run.seed, DISTURBANCE_STREAM]).standard_normal(n)
        a = np.exp(-2 * np.pi * d.noise_bandwidth_Hz * scenario.run.sample_time_s)
        first = d.amplitude_N * eps[0]
        rest = lfilter([d.amplitude_N * np.sqrt(1.0 - a * a)], [1.0, -a], eps[1:], zi=[a * first])[0]
        return np.concatenate([[first], rest])[np.minimum(index, n - 1)]
    return np.zeros(index.shape)


def load_position(scenario: Scenario, time) -> np.ndarray:
    """Position of the load cell (where contact starts) at `time`, from [load] motion.

    Parameters
    ----------
    scenario : Scenario
        Its [load] section.
    time : array_like
        Times (s).

    Returns
    -------
    numpy.ndarray
        Gap (m): gap_um, plus motion_amplitude_um sin(2 pi f t) or motion_rate_um_per_s t.
    """
    ld = scenario.load
    time = np.asarray(time, dtype=float)
    gap = np.full(time.shape, ld.gap_um * 1e-6)
    if ld.motion == "sine":
        return gap + ld.motion_amplitude_um * 1e-6 * np.sin(2 * np.pi * ld.motion_frequency_Hz * time)
    if ld.motion == "ramp":
        return gap + ld.motion_rate_um_per_s * 1e-6 * time
    return gap


def reference(scenario: Scenario, time) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Desired position (m), velocity (m/s) and acceleration (m/s^2) at `time` (s).

    Velocity and acceleration are the exact derivatives of the position, except where the
    reference itself has a kink (the step, the ramp's start and end, a triangle with
    corner_fraction 0), where the acceleration's Dirac is left out. The sine, the triangle
    and the multisine start at their minimum, with zero velocity (the triangle's only when its
    corners are rounded), so the loop starts at rest.

    Parameters
    ----------
    scenario : Scenario
        Its [reference] section.
    time : array_like
        Times (s).

    Returns
    -------
    tuple of numpy.ndarray
        Position (m), velocity (m/s) and acceleration (m/s^2), each of the shape of `time`.
    """
    r = scenario.reference
    time = np.asarray(time, dtype=float)
    offset, amp = r.offset_um * 1e-6, r.amplitude_um * 1e-6
    if r.kind == "step":
        on = (time >= r.step_time_s) & (time < r.step_time_s + r.step_duration_s)
        pos = np.where(on, offset + amp, offset)
        return pos, np.zeros_like(time), np.zeros_like(time)
    if r.kind == "ramp":
        return _ramp(time - r.step_time_s, offset, amp, r.ramp_rate_um_per_s * 1e-6)
    if r.kind == "triangle":
        return _triangle(time, offset, amp, r.frequency_Hz, r.corner_fraction)
    if r.kind == "multisine":
        return _multisine(time, offset, amp, r.multisine_frequencies_Hz, r.multisine_weights)
    w = 2 * np.pi * r.frequency_Hz
    c, s = np.cos(w * time), np.sin(w * time)
    return offset - amp * c, amp * w * s, amp * w * w * c


def _ramp(since, offset, rise, rate):
    """offset until `since` = 0, then up at `rate` by `rise`, then hold."""
    moving = (since >= 0.0) & (since * rate < rise)
    pos = offset + np.clip(since * rate, 0.0, rise)
    return pos, np.where(moving, rate, 0.0), np.zeros_like(since)


def _triangle(time, offset, amp, frequency, corner):
    """Triangle between offset -/+ amp, starting at its minimum; each corner takes `corner` of a
    half period, over which the velocity turns as a half cosine (acceleration continuous)."""
    half = 0.5 / frequency
    tc = corner * half
    # Peak speed: the half-period rise is 2 amp = speed * (half - tc) + 2 speed tc / pi.
    speed = 2.0 * amp / (half - tc * (1.0 - 2.0 / np.pi))
    u = np.mod(time, 2.0 * half)
    falling = u >= half
    u = np.where(falling, u - half, u)  # time since the last corner's centre, in [0, half)
    low = offset - amp
    pos, vel, acc = np.empty_like(u), np.empty_like(u), np.zeros_like(u)
    straight = np.ones(u.shape, dtype=bool)
    if tc > 0.0:
        k = np.pi / tc
        first = u < tc / 2                 # leaving the lower corner
        last = u >= half - tc / 2          # entering the upper corner
        straight = ~(first | last)
        ua, ub = u[first], half - u[last]
        pos[first] = low + speed / k * (1.0 - np.cos(k * ua))
        vel[first], acc[first] = speed * np.sin(k * ua), speed * k * np.cos(k * ua)
        pos[last] = offset + amp - speed / k * (1.0 - np.cos(k * ub))
        vel[last], acc[last] = speed * np.sin(k * ub), -speed * k * np.cos(k * ub)
    us = u[straight]
    pos[straight] = low + speed * tc / np.pi + speed * (us - tc / 2)
    vel[straight] = speed
    # The falling half mirrors the rising one about the centre line.
    pos = np.where(falling, 2.0 * offset - pos, pos)
    return pos, np.where(falling, -vel, vel), np.where(falling, -acc, acc)


def _multisine(time, offset, amp, frequencies, weights):
    """offset - amp * sum_i w_i cos(2 pi f_i t) / sum_i w_i: at rest at its minimum at t = 0."""
    total = float(sum(weights))
    pos, vel, acc = np.full_like(time, offset), np.zeros_like(time), np.zeros_like(time)
    for f, wt in zip(frequencies, weights):
        a, w = amp * wt / total, 2 * np.pi * f
        c, s = np.cos(w * time), np.sin(w * time)
        pos -= a * c
        vel += a * w * s
        acc += a * w * w * c
    return pos, vel, acc
