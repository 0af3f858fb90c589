"""PNG figures of simulation runs (matplotlib, no screen needed)."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

UM = 1e6


def openloop_figures(scenario, runs: dict, out_dir: Path) -> list[Path]:
    """Loops (Figs. 4-5), time traces (Figs. 6, 8, 9) and, for a step, creep (Fig. 3)."""
    paths = [_loops(scenario, runs, out_dir / "hysteresis_loops.png"), _traces(scenario, runs, out_dir / "timeseries.png")]
    if scenario.excitation.kind == "step":
        paths.append(_creep(scenario, runs, out_dir / "creep.png"))
    return paths


def _loops(scenario, runs, path):
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for label, run in runs.items():
        ax.plot(run["volts"], run["position"] * UM, lw=0.8, label=label)
    ax.set(xlabel="amplifier voltage (V)", ylabel="displacement (um)", title=f"{scenario.run.name}: hysteresis loops")
    ax.grid(alpha=0.3)
    ax.legend()
    return _save(fig, path)


def _traces(scenario, runs, path):
    fig, axes = plt.subplots(4, 1, figsize=(8, 8), sharex=True)
    for label, run in runs.items():
        axes[0].plot(run["time"], run["volts"], lw=0.6, label=label)
        axes[1].plot(run["time"], run["measured_position"] * UM, lw=0.6, label=label)
        axes[2].plot(run["time"], run["temperature"], lw=0.8, label=label)
        axes[3].plot(run["time"], run["measured_force"], lw=0.6, label=label)
    for ax, name in zip(axes, ("voltage (V)", "measured position (um)", "temperature (degC)", "load-cell force (N)")):
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title(f"{scenario.run.name}: open loop")
    axes[-1].set_xlabel("time (s)")
    return _save(fig, path)


def _creep(scenario, runs, path):
    fig, ax = plt.subplots(figsize=(6, 4.5))
    t_step = scenario.excitation.step_time_s
    for label, run in runs.items():
        after = run["time"] > t_step
        ax.semilogx(run["time"][after] - t_step, run["position"][after] * UM, label=label)
    ax.set(xlabel="time after the step (s)", ylabel="displacement (um)", title=f"{scenario.run.name}: creep after a voltage step")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    return _save(fig, path)


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def closed_loop_figures(scenario, run: dict, metrics: dict, label: str, out_dir: Path) -> list[Path]:
    """Tracking (Figs. 10a/10b, 11), error, temperature (Fig. 8) and contact force (Fig. 9)."""
    t = run["time"]
    err = (run["position"] - run["xd"]) * UM
    fig, axes = plt.subplots(4, 1, figsize=(9, 9), sharex=True)
    axes[0].plot(t, run["xd"] * UM, lw=0.8, label="reference")
    axes[0].plot(t, run["position"] * UM, lw=0.6, label="position")
    axes[0].legend(loc="upper right", fontsize=8)
    axes[1].plot(t, err, lw=0.5, color="C3")
    axes[2].plot(t, run["temperature"], lw=0.8, color="C2")
    axes[3].plot(t, run["contact_force"], lw=0.5, color="C4")
    for ax, name in zip(axes, ("position (um)", "error (um)", "temperature (degC)", "contact force (N)")):
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
    axes[0].set_title(f"{scenario.run.name}, {label}: e_max {metrics['e_max_um']:.3f} um, RMS {metrics['rms_um']:.3f} um")
    axes[-1].set_xlabel("time (s)")
    paths = [_save(fig, out_dir / "tracking.png")]
    # A close-up of two reference periods at the hottest point of the run.
    hot = t[int(np.argmax(run["temperature"]))]
    period = 1.0 / scenario.reference.frequency_Hz
    window = (t >= max(0.0, hot - period)) & (t <= hot + period)
    fig, axes = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    axes[0].plot(t[window], run["xd"][window] * UM, lw=0.9, label="reference")
    axes[0].plot(t[window], run["position"][window] * UM, lw=0.7, label="position")
    axes[0].legend(fontsize=8)
    axes[1].plot(t[window], err[window], lw=0.6, color="C3")
    axes[0].set_ylabel("position (um)")
    axes[1].set_ylabel("error (um)")
    axes[1].set_xlabel("time (s)")
    axes[0].set_title(f"{label} at {np.max(run['temperature']):.1f} degC")
    for ax in axes:
        ax.grid(alpha=0.3)
    paths.append(_save(fig, out_dir / "tracking_zoom.png"))
    return paths
