"""Open-loop experiments (paper section 3, Figs. 3-6 and 8): run, write CSV, draw figures."""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from design.records import write_record
from sim.plant.identification import drive, record_arrays
from sim.plant.model import Plant
from sim.plant.scenario import Scenario
from sim.plant.signals import excitation_voltage, sample_times

CSV_COLUMNS = ("time_s", "input_V", "temperature_C", "position_m", "velocity_m_per_s",
               "contact_force_N", "measured_position_m", "measured_force_N")
MAX_CSV_ROWS = 100_000
CREEP_SETTLED_S = 0.05  # s after the step: the stage's own transient is over, creep is counted from here


def cases(scenario: Scenario) -> list[tuple[str, Plant]]:
    """(label, plant) for each open-loop run the scenario asks for.

    One group per constant temperature of `openloop.temperatures_C` (one on the profile if it
    is empty); in each, the run without the load first if `openloop.compare_load`, then one run
    per load-cell stiffness of `openloop.load_stiffnesses_N_per_m` (the [load] section's alone
    if it is empty).

    Parameters
    ----------
    scenario : Scenario
        The open-loop experiment.

    Returns
    -------
    list of (str, Plant)
        Label ("26degC", "no load", "kc 100 kN/m", "profile", or such parts joined by ", ")
        and a plant at rest, in run order.
    """
    ol = scenario.openloop
    runs = []
    for temp in ol.temperatures_C or (None,):
        where = [] if temp is None else [f"{temp:g}degC"]
        if ol.compare_load:
            free = scenario.replace(load={"enabled": False}, openloop={"load_stiffnesses_N_per_m": ()})
            runs.append((_label(where + ["no load"]), Plant(free, constant_temperature=temp)))
        for kc in ol.load_stiffnesses_N_per_m or (None,):
            loaded = scenario if kc is None else scenario.replace(load={"stiffness_N_per_m": kc})
            level = [] if kc is None else [f"kc {kc / 1e3:g} kN/m"]
            runs.append((_label(where + level), Plant(loaded, constant_temperature=temp)))
    return runs


def run_cases(scenario: Scenario, progress=print) -> dict[str, dict]:
    """Run every case of the scenario open loop from rest; nothing is written.

    Parameters
    ----------
    scenario : Scenario
        The open-loop experiment (its `openloop` section gives the cases, `cases`).
    progress : callable
        Takes each progress line (str); `print` by default.

    Returns
    -------
    dict of str to dict
        Case label -> `sim.plant.identification.drive`'s arrays (SI units: s, V, degC, m, m/s, N).
    """
    volts = excitation_voltage(scenario, sample_times(scenario))
    results = {}
    for label, plant in cases(scenario):
        progress(f"  {scenario.run.name}: {label}, {scenario.steps} steps")
        results[label] = drive(plant, volts)
    return results


def run_openloop(scenario: Scenario, out_dir: str | Path, progress=print) -> dict[str, dict]:
    """Run every case, write `<case>.csv` and the figures into `out_dir`; returns the runs.

    Parameters
    ----------
    scenario : Scenario
        The open-loop experiment (its `openloop` section gives the cases).
    out_dir : str or Path
        Output folder; made if missing.
    progress : callable
        Takes each progress line (str); `print` by default.

    Returns
    -------
    dict of str to dict
        Case label -> `sim.plant.identification.drive`'s arrays (SI units).
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    results = run_cases(scenario, progress)
    for label, run in results.items():
        _write_csv(out_dir / f"{_slug(label)}.csv", run, scenario)
    from sim.experiments.figures import openloop_figures  # matplotlib only when drawing
    for path in openloop_figures(scenario, results, out_dir):
        progress(f"  wrote {path}")
    return results


def loop_summary(run: dict, scenario: Scenario) -> dict:
    """Size of the last whole cycle's hysteresis loop, and the peak load, of a sine run.

    The sine starts at its minimum, so each period rises over its first half and falls over
    its second, through the same voltages in reverse: the loop's width at a voltage is the
    distance between the samples at tau and at T - tau into the period.

    Parameters
    ----------
    run : dict
        One case of `run_cases` (position in m, contact_force in N).
    scenario : Scenario
        Its scenario (a sine excitation; its frequency and the sample time are used).

    Returns
    -------
    dict
        peak_to_peak_um and width_um (largest vertical distance between the branches) of the
        last whole period (um), width_pct (% of peak to peak), and peak_contact_force_N (N)
        over the whole run.
    """
    per = int(round(1.0 / (scenario.excitation.frequency_Hz * scenario.run.sample_time_s)))
    whole = (len(run["position"]) - 1) // per
    if scenario.excitation.kind != "sine" or whole < 1:
        raise ValueError(f"{scenario.run.name}: loop_summary needs a sine excitation of at least one period")
    x = run["position"][(whole - 1) * per:whole * per + 1]
    width = np.max(np.abs(x[::-1][: per // 2 + 1] - x[: per // 2 + 1]))
    return {"peak_to_peak_um": float(np.ptp(x) * 1e6), "width_um": float(width * 1e6),
            "width_pct": float(100 * width / np.ptp(x)),
            "peak_contact_force_N": float(np.max(run["contact_force"]))}


def creep_summary(run: dict, scenario: Scenario, settled_s: float = CREEP_SETTLED_S) -> dict:
    """Creep after the step of a step run: the drift from `settled_s` after the step to the end.

    Parameters
    ----------
    run : dict
        One case of `run_cases` (time in s, position in m).
    scenario : Scenario
        Its scenario (a step excitation; the step time is used).
    settled_s : float
        Time after the step (s) by which the stage's own dynamics have settled (59 Hz, damping
        ratio 0.67: a few ms); the creep is counted from there.

    Returns
    -------
    dict
        step_response_um (displacement at `settled_s` after the step less that just before it,
        um), creep_um (the drift from there to the end, um), creep_pct (% of the step response),
        creep_pct_per_decade (creep_pct over the decades of time it took) and hold_s (time from
        the step to the end, s).
    """
    if scenario.excitation.kind != "step":
        raise ValueError(f"{scenario.run.name}: creep_summary needs a step excitation")
    t, x = run["time"], run["position"]
    t_step = scenario.excitation.step_time_s
    before = x[np.searchsorted(t, t_step) - 1]
    settled = x[np.searchsorted(t, t_step + settled_s)]
    step, creep, hold = settled - before, x[-1] - settled, t[-1] - t_step
    return {"step_response_um": float(step * 1e6), "creep_um": float(creep * 1e6),
            "creep_pct": float(100 * creep / step),
            "creep_pct_per_decade": float(100 * creep / step / np.log10(hold / settled_s)),
            "hold_s": float(hold)}


def record(scenario: Scenario, out_file: str | Path) -> Path:
    """Identification record `time_s,input_V,displacement_m` from the measured position.

    Parameters
    ----------
    scenario : Scenario
        The open-loop run to record (the identification scenario, say).
    out_file : str or Path
        CSV file to write.

    Returns
    -------
    Path
        The file written: time (s), amplifier voltage (V), measured position (m).
    """
    comment = (f"piezo-fw plant record, scenario {scenario.run.name}: {scenario.run.description}\n"
               f"input_V: amplifier output held over each sample; displacement_m: position sensor after its ADC")
    return write_record(out_file, *record_arrays(scenario), comment)


def _write_csv(path: Path, run: dict, scenario: Scenario) -> None:
    every = max(1, -(-len(run["time"]) // MAX_CSV_ROWS))
    keys = ("time", "volts", "temperature", "position", "velocity", "contact_force", "measured_position", "measured_force")
    with path.open("w", newline="") as handle:
        handle.write(f"# scenario {scenario.run.name}; every {every}. sample of Ts = {scenario.run.sample_time_s} s\n")
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(CSV_COLUMNS)
        for row in zip(*(run[k][::every] for k in keys)):
            writer.writerow([f"{v:.9g}" for v in row])


def _label(parts: list[str]) -> str:
    return ", ".join(parts) or "profile"


def _slug(label: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in label).strip("_")
