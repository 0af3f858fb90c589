"""The design steps that need the reference plant, composed: what `python -m sim design` runs.

design/ takes the spec and data and returns the design; it does not run the plant. Two of the
default design's inputs come from the plant: the PI model (identified from the plant's own
record, unless a model is given) and the simulated ranges (a float closed-loop run on table2).
"""
from __future__ import annotations

from design.pi_model import PIModel
from design.pipeline import build_design
from design.spec import Spec
from design.typed import Design
from sim.loop.ranges import simulated_ranges
from sim.plant.identification import identify_plant_record
from sim.plant.scenario import load_scenario
from sim.plant.stage import describe_stage, stage_scenario


def design_from_spec(spec: Spec, pi_model: PIModel | None = None, fixed_point: bool = True,
                     certify: bool = False, allow_uncertified: bool = False) -> Design:
    """The design of a spec on the reference plant.

    Parameters
    ----------
    spec : Spec
        The design spec.
    pi_model : PIModel, optional
        The hysteresis model; identified from the identification record of the plant built
        from the spec's stage if None (`sim.plant.stage.stage_scenario`).
    fixed_point : bool
        Also choose the fixed-point formats, with ranges simulated on table2 on the spec's stage.
    certify : bool
        Certify both laws at every corner of the spec's [uncertainty] (`build_design`), as
        `python -m sim design` does: a DesignError below its disk margin.
    allow_uncertified : bool
        With `certify`, build such a design anyway (its certificate says so).

    Returns
    -------
    Design
        The typed design (`build_design`), SI units.
    """
    model = identify_plant_record(spec) if pi_model is None else pi_model
    table2 = stage_scenario(spec, load_scenario("table2"))
    return build_design(spec, model, fixed_point, simulate=lambda design, seconds: simulated_ranges(design, seconds, table2),
                        certify=certify, allow_uncertified=allow_uncertified)


def plant_notes(spec: Spec, identified: bool) -> list[str]:
    """What `design_from_spec` ran on, one line per plant-side step.

    Parameters
    ----------
    spec : Spec
        The design spec.
    identified : bool
        Whether the PI model was identified on the plant (no --model given).

    Returns
    -------
    list of str
        "PI model identified on ...", "simulated ranges on ..." (the latter if
        `fixed_point.simulation_s` is above 0).
    """
    lines = [f"PI model identified on {describe_stage(spec, load_scenario('identification'))}"] if identified else []
    if spec.fixed_point.simulation_s > 0:
        lines.append(f"simulated ranges ({spec.fixed_point.simulation_s:g} s) on "
                     f"{describe_stage(spec, load_scenario('table2'))}")
    return lines
