"""PNG figures of simulation runs (matplotlib, no screen needed)."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from sim.experiments.openloop import CREEP_SETTLED_S  # noqa: E402

UM = 1e6


def openloop_figures(scenario, runs: dict, out_dir: Path) -> list[Path]:
    """Loops (Figs. 4-5), time traces (Figs. 6, 8, 9) and, for a step, creep (Fig. 3)."""
    name = scenario.run.name
    paths = [loops_figure(scenario, runs, out_dir / "hysteresis_loops.png", f"{name}: hysteresis loops"),
             _traces(scenario, runs, out_dir / "timeseries.png")]
    if scenario.excitation.kind == "step":
        paths.append(creep_figure(scenario, runs, out_dir / "creep.png", f"{name}: creep after a voltage step"))
    return paths


def loops_figure(scenario, runs: dict, path: Path, title: str, legend: dict | None = None) -> Path:
    """Displacement against amplifier voltage, one colour per case; the first cycle (from rest) dashed.

    Parameters
    ----------
    scenario : Scenario
        The open-loop experiment (its excitation frequency marks the first cycle; its gap is
        drawn when the load is on).
    runs : dict
        Case label -> `sim.experiments.openloop.run_cases` arrays (V, m).
    path : Path
        PNG to write.
    title : str
        The figure's title.
    legend : dict, optional
        Case label -> legend text (the label itself where missing).

    Returns
    -------
    Path
        `path`.
    """
    legend = legend or {}
    fig, ax = plt.subplots(figsize=(6.5, 4.8))
    first = 1.0 / scenario.excitation.frequency_Hz if scenario.excitation.kind != "step" else 0.0
    for i, (label, run) in enumerate(runs.items()):
        early = run["time"] <= first
        ax.plot(run["volts"][early], run["position"][early] * UM, lw=0.7, ls="--", color=f"C{i}", alpha=0.6)
        ax.plot(run["volts"][~early], run["position"][~early] * UM, lw=1.0, color=f"C{i}", label=legend.get(label, label))
    if first:
        ax.plot([], [], lw=0.7, ls="--", color="0.4", label="first cycle, from rest")
    if scenario.load.enabled and any(np.max(r["contact_force"]) > 0 for r in runs.values()):
        ax.axhline(scenario.load.gap_um, color="0.3", lw=0.8, ls=":", label=f"load cell at {scenario.load.gap_um:g} um")
    ax.set(xlabel="amplifier voltage (V)", ylabel="displacement (um)", title=title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    return _save(fig, path)


def creep_figure(scenario, runs: dict, path: Path, title: str, legend: dict | None = None) -> Path:
    """Step response over the whole hold (linear time), and the creep after it (log time).

    Parameters
    ----------
    scenario : Scenario
        A step experiment (its step time is used).
    runs : dict
        Case label -> `sim.experiments.openloop.run_cases` arrays (s, m).
    path : Path
        PNG to write.
    title : str
        The figure's title.
    legend : dict, optional
        Case label -> legend text (the label itself where missing).

    Returns
    -------
    Path
        `path`: left, displacement against time; right, the drift from
        `sim.experiments.openloop.CREEP_SETTLED_S` after the step, in % of the step response.
    """
    from_s = CREEP_SETTLED_S
    legend = legend or {}
    t_step = scenario.excitation.step_time_s
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.3))
    for label, run in runs.items():
        t, x = run["time"], run["position"]
        axes[0].plot(t, x * UM, lw=1.0, label=legend.get(label, label))
        before = x[np.searchsorted(t, t_step) - 1]
        settled = x[np.searchsorted(t, t_step + from_s)]
        after = t >= t_step + from_s
        axes[1].semilogx(t[after] - t_step, 100 * (x[after] - settled) / (settled - before), lw=1.0,
                         label=legend.get(label, label))
    axes[0].axvline(t_step, color="0.4", lw=0.8, ls=":", label=f"step at {t_step:g} s")
    axes[0].set(xlabel="time (s)", ylabel="displacement (um)", title="displacement", ylim=(None, axes[0].get_ylim()[1] * 1.25))
    axes[1].set(xlabel="time after the step (s, log scale)",
                ylabel=f"drift since {1e3 * from_s:g} ms after the step\n(% of the step response)",
                title="creep")
    for ax in axes:
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8, loc="upper left")
    fig.suptitle(title)
    return _save(fig, path)


def load_force_figure(scenario, runs: dict, path: Path, title: str, legend: dict | None = None) -> Path:
    """The load as its own signal: displacement against the gap, and the contact force, over time.

    Parameters
    ----------
    scenario : Scenario
        The open-loop experiment with the load (its gap is drawn).
    runs : dict
        Case label -> `sim.experiments.openloop.run_cases` arrays (s, m, N).
    path : Path
        PNG to write.
    title : str
        The figure's title.
    legend : dict, optional
        Case label -> legend text (the label itself where missing).

    Returns
    -------
    Path
        `path`.
    """
    legend = legend or {}
    fig, axes = plt.subplots(2, 1, figsize=(10, 5.8), sharex=True, height_ratios=(1, 1.3), layout="constrained")
    for i, (label, run) in enumerate(runs.items()):
        axes[0].plot(run["time"], run["position"] * UM, lw=0.9, color=f"C{i}")
        axes[1].plot(run["time"], run["contact_force"], lw=0.9, color=f"C{i}", label=legend.get(label, label))
    axes[0].axhline(scenario.load.gap_um, color="0.3", lw=0.8, ls=":")
    crest = 0.5 / scenario.excitation.frequency_Hz  # the sines start at their minimum: all runs are high here
    axes[0].annotate(f"load cell at {scenario.load.gap_um:g} um", (crest, scenario.load.gap_um), xytext=(0, -11),
                     textcoords="offset points", fontsize=8, color="0.3", ha="center")
    axes[0].set(ylabel="displacement (um)", title=title)
    axes[1].set(xlabel="time (s)", ylabel="contact force Fe (N)")
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.legend(*axes[1].get_legend_handles_labels(), fontsize=8, loc="outside right center")
    return _save(fig, path, tight=False)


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


def _save(fig, path: Path, tight: bool = True) -> Path:
    if tight:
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
