"""PNG figures of the report, each with its caption: the paper's open-loop Figs. 3-6, the
closed-loop Figs. 8, 9, 10a, 10b and 11, error traces, and the identified hysteresis loop
beside the plant's.

A caption says which of the figure's values the paper gives and which are this project's
reading of what it leaves open; the values come from the scenario files, so a caption stays
true when a scenario changes.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from design.pi_model import PIModel
from design.typed import Design, typed_design
from sim.experiments.figures import UM, _save, creep_figure, load_force_figure, loops_figure, plt
from sim.experiments.impedance_yield import yield_trace
from sim.experiments.openloop import CREEP_SETTLED_S, creep_summary, loop_summary, record_arrays, run_cases
from sim.plant.scenario import Scenario, load_scenario

LABELS = {"proposed_fixed": "proposed (fixed-point C)", "proposed_float": "proposed (float)",
          "pid_fixed": "PID (fixed-point C)", "pid_float": "PID (float)"}
READING = "this project's reading"
OPENLOOP_SCENARIOS = ("creep", "hysteresis_temperature", "load")


def report_figures(design: Design, signals: dict, out: Path) -> list[tuple[Path, str]]:
    """The closed-loop figures (Figs. 8-11, error traces) and the identified loop, with captions.

    Parameters
    ----------
    design : Design
        The design that ran (its PI model is drawn).
    signals : dict
        (scenario, controller key) -> the run's kept signals (s, m, N, degC), as
        `sim.experiments.report.run_one` returns them, for table2 and fig11.
    out : Path
        Folder for the PNG files.

    Returns
    -------
    list of (Path, str)
        Each figure and its caption (markdown).
    """
    design = typed_design(design)
    t2 = {key: sig for (scenario, key), sig in signals.items() if scenario == "table2"}
    table2, fig11 = load_scenario("table2"), load_scenario("fig11")
    temp, load, ref = table2.temperature, table2.load, table2.reference
    profile = " -> ".join(f"{v:g}" for v in temp.values_C)
    turns = ", ".join(f"{t:g} s" for t in temp.times_s[1:-1])
    reference = (f"The reference is a {ref.frequency_Hz:g} Hz sine from {ref.offset_um - ref.amplitude_um:g} to "
                 f"{ref.offset_um + ref.amplitude_um:g} um ({READING}: the paper gives neither its amplitude nor its "
                 f"frequency); the window is two periods about the hottest instant, {max(temp.values_C):g} degC (paper).")
    return [
        (_temperature(t2["proposed_fixed"], out / "fig8_temperature.png"),
         f"Fig. 8: the temperature of the table2 run, {profile} degC in {temp.times_s[-1]:g} s as in the paper; "
         f"piecewise linear with its turn at {turns} ({READING}: the paper gives no time for the peak)."),
        (_force(t2, out / "fig9_contact_force.png"),
         f"Fig. 9: the load-cell force. The stage meets a load cell behind a gap at {load.gap_um:g} um, stiffness "
         f"{load.stiffness_N_per_m / 1e3:g} kN/m and damping {load.damping_Ns_per_m:g} N s/m ({READING}: the paper "
         "says only that there is a space between the stage and the load cell), on the crests of the reference. "
         "The PID pushes about twice as hard as the proposed law, which yields by design."),
        (_tracking(t2["proposed_fixed"], "Proposed controller (fixed-point C) at 45 degC", out / "fig10a_proposed.png",
                   predicted=yield_trace(table2, design)),
         f"Fig. 10a: the proposed law (fixed-point C firmware) in the loop. {reference} The error on the crests is "
         "the designed yield against the load cell; dashed, its quasi-static prediction -kc/(kb + kc) (xd - gap) "
         "(Table 2)."),
        (_tracking(t2["pid_fixed"], "PID (fixed-point C) at 45 degC", out / "fig10b_pid.png"),
         f"Fig. 10b: the PID (fixed-point C firmware) in the loop. {reference}"),
        (_tracking(signals[("fig11", "proposed_fixed")],
                   f"Proposed controller, {fig11.reference.frequency_Hz:g} Hz reference (fig11)",
                   out / "fig11_high_frequency.png", periods=4, predicted=yield_trace(fig11, design)),
         f"Fig. 11: the proposed law tracking a {fig11.reference.frequency_Hz:g} Hz reference ({READING}: the paper "
         "says only \"a higher frequency reference\"), otherwise the table2 run; four periods about the hottest "
         "instant. Dashed, the quasi-static designed yield: at this frequency the target impedance's own dynamics "
         f"(mb, bb) and the law's {design.smc.force_filter_Hz:.0f} Hz load-cell filter delay and round the yield, and "
         "the free-motion error is larger."),
        (_errors(t2, out / "error_traces.png"),
         "Tracking error x - xd of the four controllers over the table2 run (true position)."),
        (_hysteresis(design, out / "hysteresis_identified.png"),
         "The plant's identification record and the identified PI model's prediction of it; right, their difference."),
    ]


def openloop_report_figures(out: Path, log=print) -> tuple[list[tuple[Path, str]], dict]:
    """The paper's open-loop Figs. 3-6 from the creep, hysteresis_temperature and load scenarios.

    Parameters
    ----------
    out : Path
        Folder for the PNG files.
    log : callable
        Takes each progress line (str).

    Returns
    -------
    figures : list of (Path, str)
        Figs. 3, 4, 5 and 6 and their captions (markdown).
    summary : dict
        Per scenario and case: `sim.experiments.openloop.creep_summary` (creep) or
        `loop_summary` (the others), in um, %, N and s.
    """
    creep, hyst, load = (load_scenario(name) for name in OPENLOOP_SCENARIOS)
    runs = {s.run.name: run_cases(s, log) for s in (creep, hyst, load)}
    summary = {creep.run.name: {label: creep_summary(run, creep) for label, run in runs[creep.run.name].items()}}
    for s in (hyst, load):
        summary[s.run.name] = {label: loop_summary(run, s) for label, run in runs[s.run.name].items()}
    figures = [_fig3(creep, runs[creep.run.name], summary[creep.run.name], out),
               _fig4(hyst, runs[hyst.run.name], summary[hyst.run.name], out),
               *_figs5_6(load, runs[load.run.name], summary[load.run.name], out)]
    return figures, summary


def _fig3(s: Scenario, runs: dict, summary: dict, out: Path) -> tuple[Path, str]:
    e, th = s.excitation, s.thermal
    temps = " and ".join(f"{t:g}" for t in s.openloop.temperatures_C)
    legend = {label: f"{_degrees(label)}: creep {m['creep_pct']:.1f} % ({m['creep_pct_per_decade']:.1f} %/decade)"
              for label, m in summary.items()}
    path = creep_figure(s, runs, out / "fig3_creep.png",
                        f"Fig. 3: creep after a {e.offset_V:g} -> {e.offset_V + e.amplitude_V:g} V step at {temps} degC",
                        legend)
    hold = next(iter(summary.values()))["hold_s"]
    figures = "; ".join(f"{_degrees(label)} {m['creep_um']:.2f} um, {m['creep_pct']:.1f} % of a {m['step_response_um']:.2f} um "
                        f"step response" for label, m in summary.items())
    return path, (
        f"Fig. 3: open loop, a {e.offset_V:g} -> {e.offset_V + e.amplitude_V:g} V step at {e.step_time_s:g} s, held "
        f"{hold:g} s (the paper: \"about four minutes\"), at {temps} degC. The step height and the two temperatures "
        f"are {READING}: the paper gives \"a step voltage\" and names no temperatures for Fig. 3 (these are Fig. 4's). "
        f"Creep from {1e3 * CREEP_SETTLED_S:g} ms after the step to the end: {figures}. Its size and its growth with "
        f"temperature are the plant's parameters (creep.weight_per_decade {s.creep.weight_per_decade:g} per lag, "
        f"thermal.creep_per_K {th.creep_per_K:g} /K), not measurements. The hot curve starts higher by the stack's "
        f"thermal expansion (thermal.expansion_um_per_K {th.expansion_um_per_K:g} um/K).")


def _fig4(s: Scenario, runs: dict, summary: dict, out: Path) -> tuple[Path, str]:
    e = s.excitation
    low, high = e.offset_V - e.amplitude_V, e.offset_V + e.amplitude_V
    legend = {label: f"{_degrees(label)}: {m['peak_to_peak_um']:.1f} um peak to peak, width {m['width_pct']:.0f} % of it"
              for label, m in summary.items()}
    temps = " and ".join(f"{t:g}" for t in s.openloop.temperatures_C)
    path = loops_figure(s, runs, out / "fig4_hysteresis_temperature.png",
                        f"Fig. 4: loops of a {low:g}-{high:g} V, {e.frequency_Hz:g} Hz sine at {temps} degC", legend)
    return path, (
        f"Fig. 4: open loop, a {low:g}-{high:g} V sine at {e.frequency_Hz:g} Hz, at {temps} degC (paper). The paper's "
        f"\"a sine voltage of 60 of amplitude\" gives no unit, offset or frequency: {low:g}-{high:g} V at "
        f"{e.frequency_Hz:g} Hz is {READING}. Dashed: the first cycle, from rest. Width is the largest vertical "
        "distance between the branches of the last cycle, in % of its peak to peak; at this frequency it includes "
        "the stage's phase lag and the creep over a cycle besides the rate-independent hysteresis. The hot loop "
        "sits higher by the stack's thermal expansion.")


def _degrees(label: str) -> str:
    """A case label such as "26degC" as "26 degC"."""
    return label.replace("degC", " degC")


def _figs5_6(s: Scenario, runs: dict, summary: dict, out: Path) -> list[tuple[Path, str]]:
    e, ld = s.excitation, s.load
    low, high = e.offset_V - e.amplitude_V, e.offset_V + e.amplitude_V
    legend = {label: f"{label}: {m['peak_to_peak_um']:.1f} um p-p" + (f", peak {m['peak_contact_force_N']:.2f} N"
                                                                         if m["peak_contact_force_N"] > 0 else "")
              for label, m in summary.items()}
    temperature = "/".join(f"{v:g}" for v in sorted(set(s.temperature.values_C)))
    levels = ", ".join(f"{kc / 1e3:g}" for kc in s.openloop.load_stiffnesses_N_per_m) + " kN/m"
    setup = (f"open loop, a {low:g}-{high:g} V sine at {e.frequency_Hz:g} Hz and {temperature} degC, without load and "
             f"against a load cell behind a gap at {ld.gap_um:g} um of stiffness {levels} (damping "
             f"{ld.damping_Ns_per_m:g} N s/m): the load levels. The paper gives no load values, nor how the load was "
             f"applied or the excitation: all of these are {READING}.")
    loops = loops_figure(s, runs, out / "fig5_load_loops.png",
                         f"Fig. 5: loops of a {low:g}-{high:g} V sine, no load and "
                         f"{len(s.openloop.load_stiffnesses_N_per_m)} load levels",
                         legend)
    force = load_force_figure(s, runs, out / "fig6_load_force.png", "Fig. 6: the load signal: contact force on the stage",
                              legend)
    pp = " / ".join(f"{m['peak_to_peak_um']:.1f}" for m in summary.values())
    peaks = " / ".join(f"{m['peak_contact_force_N']:.2f}" for m in summary.values() if m["peak_contact_force_N"] > 0)
    return [(loops, f"Fig. 5: {setup} Beyond the gap the loop's inclination falls, the more the stiffer the load: "
                    f"peak to peak {pp} um ({', '.join(summary)}). Dashed: the first cycle, from rest."),
            (force, f"Fig. 6: the load of Fig. 5's runs as its own signal: the contact force Fe = kc (x - gap) + bc x' "
                    f"while the stage is beyond the gap, 0 otherwise (the plant's force; the load cell reads it with "
                    f"{s.signal_chain.force_noise_mN:g} mN RMS noise). Peak {peaks} N for {levels}. The load levels "
                    f"are {READING}, as in Fig. 5.")]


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


def _tracking(sig, title, path, periods=2, predicted=None):
    t = sig["time"]
    centre = t[int(np.argmax(sig["temperature"]))] if np.ptp(sig["temperature"]) > 0 else t[len(t) // 2]
    freq = 1.0 / max(1e-9, _period(sig))
    window = (t >= centre - periods / (2 * freq)) & (t <= centre + periods / (2 * freq))
    fig, axes = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    axes[0].plot(t[window], sig["xd"][window] * UM, lw=0.9, label="reference")
    axes[0].plot(t[window], sig["position"][window] * UM, lw=0.7, label="position")
    axes[0].legend(fontsize=8)
    axes[0].set_ylabel("position (um)")
    axes[1].plot(t[window], (sig["position"] - sig["xd"])[window] * UM, lw=0.6, color="C3", label="x - xd")
    if predicted is not None:
        axes[1].plot(t[window], predicted[window] * UM, lw=0.9, ls="--", color="0.2",
                     label="designed yield, quasi-static (predicted)")
        low = min(np.min((sig["position"] - sig["xd"])[window]), np.min(predicted[window])) * UM
        axes[1].set_ylim(1.45 * low, None)  # room for the legend below the troughs
        axes[1].legend(fontsize=8, loc="lower center", ncol=2)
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
