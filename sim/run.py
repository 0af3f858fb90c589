"""`python -m sim run`: one controller of a design, one scenario, metrics and figures."""
from __future__ import annotations

import json
from pathlib import Path

from .closed_loop import metrics as loop_metrics, run_closed_loop
from .scenario import load_scenario


def controller_for(design: dict, name: str):
    """A controller adapter by name; float laws now, firmware adapters as they land."""
    from design.laws import LAWS

    if name not in LAWS:
        raise ValueError(f"unknown controller {name!r}: choose one of {', '.join(sorted(LAWS))}")
    return LAWS[name](design)


def run_command(design_path, scenario_path, controller: str, out_dir, progress: bool = True) -> dict:
    from design.pipeline import read_design

    from .figures import closed_loop_figures

    design = read_design(design_path)
    scenario = load_scenario(scenario_path)
    ctrl = controller_for(design, controller)
    run = run_closed_loop(scenario, ctrl, progress=progress, label=f"{scenario.run.name} {controller}")
    result = {"controller": controller, "scenario": scenario.run.name, "steps": len(run["time"]),
              **loop_metrics(run, design)}
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "metrics.json").write_text(json.dumps(result, indent=2) + "\n")
    closed_loop_figures(scenario, run, result, controller, out)
    return result
