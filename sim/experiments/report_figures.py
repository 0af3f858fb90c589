"""PNG figures of the report: analogues of the paper's Figs. 8, 9, 10a, 10b and 11, error
traces, and the identified hysteresis loop beside the plant's."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from design.pi_model import PIModel
from design.typed import Design, as_design
from sim.experiments.figures import UM, _save, plt
from sim.experiments.openloop import record_arrays
from sim.plant.scenario import load_scenario

LABELS = {"proposed_fixed": "proposed (fixed-point C)", "proposed_float": "proposed (float)",
          "pid_fixed": "PID (fixed-point C)", "pid_float": "PID (float)"}


def report_figures(design: Design | dict, signals: dict, out: Path) -> list[Path]:
    design = as_design(design)
    t2 = {key: sig for (scenario, key), sig in signals.items() if scenario == "table2"}
    paths = [_temperature(t2["proposed_fixed"], out / "fig8_temperature.png"),
             _force(t2, out / "fig9_contact_force.png"),
             _tracking(t2["proposed_fixed"], "Proposed controller (fixed-point C) at 45 degC", out / "fig10a_proposed.png"),
             _tracking(t2["pid_fixed"], "PID (fixed-point C) at 45 degC", out / "fig10b_pid.png"),
             _tracking(signals[("fig11", "proposed_fixed")], "Proposed controller, 10 Hz reference (fig11)",
                       out / "fig11_high_frequency.png", periods=4),
             _errors(t2, out / "error_traces.png"),
             _hysteresis(design, out / "hysteresis_identified.png")]
    return paths


def _temperature(sig, path):
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(sig["time"], sig["temperature"])
    ax.set(xlabel="time (s)", ylabel="temperature (degC)", title="Fig. 8: temperature of the table2 run")
    ax.grid(alpha=0.3)
    return _save(fig, path)


def _force(t2, path):
    fig, ax = plt.subplots(figsize=(8, 3.5))
    for key in ("pid_fixed", "proposed_fixed"):
        ax.plot(t2[key]["time"], t2[key]["contact_force"], lw=0.5, label=LABELS[key])
    ax.set(xlabel="time (s)", ylabel="contact force (N)", title="Fig. 9: intermittent load-cell force")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return _save(fig, path)


def _tracking(sig, title, path, periods=2):
    t = sig["time"]
    centre = t[int(np.argmax(sig["temperature"]))] if np.ptp(sig["temperature"]) > 0 else t[len(t) // 2]
    freq = 1.0 / max(1e-9, _period(sig))
    window = (t >= centre - periods / (2 * freq)) & (t <= centre + periods / (2 * freq))
    fig, axes = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    axes[0].plot(t[window], sig["xd"][window] * UM, lw=0.9, label="reference")
    axes[0].plot(t[window], sig["position"][window] * UM, lw=0.7, label="position")
    axes[0].legend(fontsize=8)
    axes[0].set_ylabel("position (um)")
    axes[1].plot(t[window], (sig["position"] - sig["xd"])[window] * UM, lw=0.6, color="C3")
    axes[1].set(xlabel="time (s)", ylabel="error (um)")
    axes[0].set_title(title)
    for ax in axes:
        ax.grid(alpha=0.3)
    return _save(fig, path)


def _period(sig) -> float:
    """The reference's period, from its spectrum."""
    x = sig["xd"] - np.mean(sig["xd"])
    spectrum = np.abs(np.fft.rfft(x))
    freqs = np.fft.rfftfreq(len(x), sig["time"][1] - sig["time"][0])
    return 1.0 / freqs[1 + int(np.argmax(spectrum[1:]))]


def _errors(t2, path):
    fig, axes = plt.subplots(len(t2), 1, figsize=(9, 8), sharex=True)
    for ax, (key, sig) in zip(axes, t2.items()):
        ax.plot(sig["time"], (sig["position"] - sig["xd"]) * UM, lw=0.4)
        ax.set_ylabel("error (um)")
        ax.set_title(LABELS[key], fontsize=9)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time (s)")
    return _save(fig, path)


def _hysteresis(design, path):
    _, volts, measured = record_arrays(load_scenario("identification"))
    model = PIModel.from_dict(design.pi_model)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    axes[0].plot(volts, measured * UM, lw=0.6, label="plant (identification record)")
    axes[0].plot(volts, model.forward(volts) * UM, lw=0.6, ls="--", label="identified PI model")
    axes[0].set(xlabel="amplifier voltage (V)", ylabel="displacement (um)", title="Hysteresis: plant and model")
    axes[0].legend(fontsize=8)
    err = (model.forward(volts) - measured) * UM
    axes[1].plot(np.arange(len(err)) * design.sample_time_s, err, lw=0.4)
    axes[1].set(xlabel="time (s)", ylabel="model - plant (um)", title="Identification error")
    for ax in axes:
        ax.grid(alpha=0.3)
    return _save(fig, path)
