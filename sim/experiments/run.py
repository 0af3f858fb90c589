"""`python -m sim run`: one controller of a design, one scenario, metrics and figures."""
from __future__ import annotations

import json
import sys
from pathlib import Path

from design.errors import UsageError
from design.laws import LAWS
from design.pipeline import read_design
from design.typed import Design, typed_design
from sim.experiments.campaign_run import CONTROLLER_KINDS, FIRMWARE_FLAVOUR
from sim.experiments.figures import closed_loop_figures
from sim.loop.closed_loop import metrics as loop_metrics
from sim.loop.closed_loop import outside_declared_uncertainty, run_closed_loop
from sim.loop.fast_loop import run_firmware_loop
from sim.loop.firmware import DEFAULT_LIBRARY, Firmware, FirmwareController
from sim.plant.scenario import load_scenario
from sim.verification.bittrue import BitTrueController

# The campaign's law-flavour names (the C firmware's fixed, double and float32 flavours and the
# Python float reference), and the bit-true model of the fixed-point firmware.
CONTROLLER_NAMES = (*CONTROLLER_KINDS, "smc-bittrue", "pid-bittrue")


def controller_for(design: Design, name: str, library=None):
    """A controller adapter by name (CONTROLLER_NAMES): the C firmware, the bit-true model or the float reference.

    `design` is the typed `Design`.
    """
    design = typed_design(design)
    law, _, flavour = name.partition("-")
    if name in CONTROLLER_KINDS and name not in LAWS:
        return FirmwareController(design, law, FIRMWARE_FLAVOUR.get(flavour, flavour), Firmware(library or DEFAULT_LIBRARY))
    if flavour == "bittrue" and name in CONTROLLER_NAMES:
        return BitTrueController(design, law)
    if name not in LAWS:
        raise UsageError(f"unknown controller {name!r}: choose one of {', '.join(CONTROLLER_NAMES)}")
    return LAWS[name](design)


def run_command(design_path, scenario_path, controller: str, out_dir, progress: bool = True, library=None,
                warn=lambda line: print(line, file=sys.stderr)) -> dict:
    """Run one controller of a design on one scenario; write metrics.json and the figures.

    Parameters
    ----------
    design_path : str or Path
        design.json.
    scenario_path : str or Path
        Scenario TOML file, or a bare name such as "table2".
    controller : str
        One of CONTROLLER_NAMES: smc-fixed, pid-fixed, smc-double, pid-double, smc-float32,
        pid-float32 (the C firmware, as in a campaign), smc-float, pid-float (the Python float
        reference), smc-bittrue, pid-bittrue.
    out_dir : str or Path
        Folder for metrics.json and the figures; made if missing.
    progress : bool
        Show a progress bar (the Python harness only; the firmware loop is compiled).
    library : str or Path, optional
        Firmware library for the C firmware's controllers; build/libpzc.so if None.
    warn : callable
        Takes each warning line (a scenario outside the design's declared uncertainty,
        `sim.loop.closed_loop.outside_declared_uncertainty`); stderr by default.

    Returns
    -------
    dict
        controller, scenario, steps, and `sim.loop.closed_loop.metrics` (um, N).
    """
    design = read_design(design_path)
    scenario = load_scenario(scenario_path)
    for line in outside_declared_uncertainty(design, scenario):
        warn(f"warning: {line}")
    ctrl = controller_for(design, controller, library)
    if isinstance(ctrl, FirmwareController):
        run = run_firmware_loop(scenario, ctrl)
    else:
        run = run_closed_loop(scenario, ctrl, progress=progress, label=f"{scenario.run.name} {controller}")
    result = {"controller": controller, "scenario": scenario.run.name, "steps": len(run["time"]),
              **loop_metrics(run, design)}
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "metrics.json").write_text(json.dumps(result, indent=2) + "\n")
    closed_loop_figures(scenario, run, result, controller, out)
    return result
