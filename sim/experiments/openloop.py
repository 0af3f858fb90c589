"""Open-loop experiments (paper section 3, Figs. 3-6 and 8): run, write CSV, draw figures."""
from __future__ import annotations

import csv
from pathlib import Path

from design.records import write_record
from sim.plant.identification import drive, record_arrays
from sim.plant.model import Plant
from sim.plant.scenario import Scenario
from sim.plant.signals import excitation_voltage, sample_times

CSV_COLUMNS = ("time_s", "input_V", "temperature_C", "position_m", "velocity_m_per_s",
               "contact_force_N", "measured_position_m", "measured_force_N")
MAX_CSV_ROWS = 100_000


def cases(scenario: Scenario) -> list[tuple[str, Plant]]:
    """(label, plant) for each open-loop run the scenario asks for."""
    temps = scenario.openloop.temperatures_C or (None,)
    runs = []
    for temp in temps:
        label = "profile" if temp is None else f"{temp:g}degC"
        runs.append((label, Plant(scenario, constant_temperature=temp)))
        if scenario.openloop.compare_load:
            free = scenario.replace(load={"enabled": False})
            runs.append((f"{label}, no load", Plant(free, constant_temperature=temp)))
    return runs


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
    volts = excitation_voltage(scenario, sample_times(scenario))
    results = {}
    for label, plant in cases(scenario):
        progress(f"  {scenario.run.name}: {label}, {scenario.steps} steps")
        results[label] = drive(plant, volts)
        _write_csv(out_dir / f"{_slug(label)}.csv", results[label], scenario)
    from sim.experiments.figures import openloop_figures  # matplotlib only when drawing
    for path in openloop_figures(scenario, results, out_dir):
        progress(f"  wrote {path}")
    return results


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


def _slug(label: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in label).strip("_")
