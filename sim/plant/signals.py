"""Input signals of a scenario: the open-loop excitation voltage and the closed-loop reference."""
from __future__ import annotations

import numpy as np

from sim.plant.scenario import Scenario


def sample_times(scenario: Scenario) -> np.ndarray:
    """Sample instants 0, Ts, ..., (N-1) Ts of a run."""
    return np.arange(scenario.steps) * scenario.run.sample_time_s


def excitation_voltage(scenario: Scenario, time) -> np.ndarray:
    """Amplifier output voltage asked for at `time` (s); sines start at their minimum."""
    e = scenario.excitation
    time = np.asarray(time, dtype=float)
    if e.kind == "step":
        return np.where(time >= e.step_time_s, e.offset_V + e.amplitude_V, e.offset_V)
    envelope = np.exp(-e.decay_per_s * time) if e.kind == "decaying_sine" else 1.0
    return e.offset_V - e.amplitude_V * envelope * np.cos(2 * np.pi * e.frequency_Hz * time)


def reference(scenario: Scenario, time) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Desired position (m), velocity (m/s) and acceleration (m/s^2) at `time` (s).

    The sine starts at its minimum with zero velocity, so the loop starts at rest.
    """
    r = scenario.reference
    time = np.asarray(time, dtype=float)
    offset, amp = r.offset_um * 1e-6, r.amplitude_um * 1e-6
    if r.kind == "step":
        on = (time >= r.step_time_s) & (time < r.step_time_s + r.step_duration_s)
        pos = np.where(on, offset + amp, offset)
        return pos, np.zeros_like(time), np.zeros_like(time)
    w = 2 * np.pi * r.frequency_Hz
    c, s = np.cos(w * time), np.sin(w * time)
    return offset - amp * c, amp * w * s, amp * w * w * c
