"""Small-signal sweeps around a working point: the excitation a frequency response is measured with.

`python -m sim record sweep` runs the built-in `sweep` scenario (sim/plant/identification.py,
`record_arrays`): the amplifier voltage rises
smoothly to `excitation.offset_V` and holds there for `excitation.settle_s`, then a log chirp (or
a multisine) of `excitation.amplitude_V` over `excitation.band_Hz` runs to the end. The record
(`design.records` columns) starts after the settle: it is what a user records once the stage
sits at its working point. Below 3.125 V of amplitude (the default truth's first play
threshold) only the linear play moves, so hysteresis is a fixed small-signal gain there; creep
and sensor noise stay on.
"""
from __future__ import annotations

import numpy as np

from sim.plant.scenario import Scenario

SWEEP_KINDS = ("log_chirp", "multisine")


def _rise(time, offset, settle):
    """0 V to `offset` as a raised cosine over the first half of the settle, then held."""
    rise = 0.5 * settle
    if rise <= 0.0:
        return np.full(time.shape, float(offset))
    u = np.clip(time / rise, 0.0, 1.0)
    return offset * 0.5 * (1.0 - np.cos(np.pi * u))


def _log_chirp(t, low, high, period):
    """sin of a log chirp from `low` to `high` over each `period`, its phase carried across repeats."""
    ratio = np.log(high / low)
    per_sweep = 2 * np.pi * low * period / ratio * (high / low - 1.0)
    repeat, within = np.divmod(t, period)
    phase = repeat * per_sweep + 2 * np.pi * low * period / ratio * (np.exp(ratio * within / period) - 1.0)
    return np.sin(phase)


def _multisine(t, low, high, period, step):
    """Every line k / period inside the band, equal amplitudes, Schroeder phases; peak 1 at the samples."""
    k = np.arange(int(np.ceil(low * period)), int(np.floor(high * period)) + 1)
    phases = -np.pi * k * (k - 1) / len(k)

    def shape(tt):
        return np.sum(np.cos(2 * np.pi * np.outer(tt, k) / period + phases), axis=1)

    peak = np.max(np.abs(shape(np.arange(0.0, period, step))))
    return np.concatenate([shape(chunk) for chunk in np.array_split(t, max(1, len(t) // 4096))]) / peak


def sweep_voltage(scenario: Scenario, time) -> np.ndarray:
    """Amplifier voltage asked for at `time` (s) by a log_chirp or multisine excitation.

    Parameters
    ----------
    scenario : Scenario
        Its [excitation]: kind, offset_V, amplitude_V, band_Hz, sweep_period_s, settle_s.
    time : array_like
        Times from the start of the run (s).

    Returns
    -------
    numpy.ndarray
        Voltage (V): the rise to offset_V and the hold until settle_s, then offset_V plus the sweep.
    """
    e = scenario.excitation
    time = np.asarray(time, dtype=float)
    low, high = e.band_Hz
    since = np.maximum(time - e.settle_s, 0.0)
    if e.kind == "log_chirp":
        wave = _log_chirp(since, low, high, e.sweep_period_s)
    else:
        wave = _multisine(since, low, high, e.sweep_period_s, scenario.run.sample_time_s)
    return _rise(time, e.offset_V, e.settle_s) + np.where(time >= e.settle_s, e.amplitude_V * wave, 0.0)
