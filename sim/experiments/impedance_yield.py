"""The proposed law's designed yield in contact, as Table 2 would count it.

The impedance law holds kb x~ = -Fe in contact (quasi-statically), and the load cell pushes
back with Fe = kc (x - gap), so the stage settles at x - xd = -kc/(kb + kc) (xd - gap) while
xd > gap, and tracks (x - xd = 0) out of contact. Along a reference this deflection alone gives
an e_max and an RMS: what Table 2's proposed row measures if the law realises its target.
"""
from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from design.typed import Design, typed_design
from sim.plant.scenario import Scenario
from sim.plant.signals import reference, sample_times

YIELD_FORMULA = "x - xd = -kc/(kb + kc) (xd - gap) while xd > gap, 0 out of contact"


def yield_trace(scenario: Scenario, design: Design) -> np.ndarray:
    """The designed yield of the proposed law along the scenario's reference, per sample (m).

    In contact the target impedance yields: against a load cell of stiffness kc behind a gap,
    the quasi-static deflection is x - xd = -kc/(kb + kc) (xd - gap) while xd > gap, and 0
    out of contact (the law holds kb x~ = -Fe with Fe = kc (x - gap)).

    Parameters
    ----------
    scenario : Scenario
        Gives the reference (sample instants 0, Ts, ...) and the load (gap in um, kc in N/m).
    design : Design
        Gives the target stiffness kb (N/m).

    Returns
    -------
    numpy.ndarray
        x - xd (m) at each sample instant; zeros when the load is disabled.
    """
    design = typed_design(design)
    xd = reference(scenario, sample_times(scenario))[0]
    load, kb = scenario.load, design.impedance.kb
    if not load.enabled:
        return np.zeros_like(xd)
    gap, kc = load.gap_um * 1e-6, load.stiffness_N_per_m
    return np.where(xd > gap, -kc / (kb + kc) * (xd - gap), 0.0)


def designed_yield(scenario: Scenario, design: Design, settle_s: float = 0.5) -> dict:
    """Table 2's e_max and RMS that the designed yield alone gives (`yield_trace`).

    Same window and definitions as the measured ones (`sim.loop.closed_loop.metrics`): the
    samples at or after `settle_s`, e_max the largest |x - xd|, RMS the root mean square.

    Parameters
    ----------
    scenario : Scenario
        The run (table2), with its reference and load.
    design : Design
        The design (its impedance's kb).
    settle_s : float
        Samples before this time (s) are left out, as in `metrics`.

    Returns
    -------
    dict
        e_max_um and rms_um (um), and what they came from: kc_N_per_m, kb_N_per_m (N/m), gap_um
        (um), settle_s (s) and the formula.
    """
    design = typed_design(design)
    keep = sample_times(scenario) >= settle_s
    y = yield_trace(scenario, design)[keep]
    return {"e_max_um": float(np.max(np.abs(y)) * 1e6), "rms_um": float(np.sqrt(np.mean(y**2)) * 1e6),
            "kc_N_per_m": scenario.load.stiffness_N_per_m if scenario.load.enabled else 0.0,
            "kb_N_per_m": design.impedance.kb, "gap_um": scenario.load.gap_um, "settle_s": settle_s,
            "formula": YIELD_FORMULA}


def yield_residual(signals: Mapping[str, np.ndarray], measured: Mapping[str, float], scenario: Scenario,
                   design: Design) -> dict:
    """How far a proposed-law run is from its designed yield.

    Parameters
    ----------
    signals : mapping
        The run's time (s), position and xd (m), as `run_one` keeps them.
    measured : mapping
        Its `metrics` (e_max_um, rms_um in um; settle_s in s).
    scenario : Scenario
        The scenario it ran.
    design : Design
        The design it ran.

    Returns
    -------
    dict
        e_max_minus_predicted_um and rms_minus_predicted_um (measured less `designed_yield`,
        um); residual_rms_um and residual_max_um (um), the RMS and largest |x - xd - yield|
        over the same window: the law's own error against its designed yield, which bounds
        both differences (triangle inequality).
    """
    predicted = designed_yield(scenario, design, measured["settle_s"])
    keep = signals["time"] >= measured["settle_s"]
    residual = (signals["position"] - signals["xd"] - yield_trace(scenario, design))[keep]
    return {"e_max_minus_predicted_um": measured["e_max_um"] - predicted["e_max_um"],
            "rms_minus_predicted_um": measured["rms_um"] - predicted["rms_um"],
            "residual_rms_um": float(np.sqrt(np.mean(residual**2)) * 1e6),
            "residual_max_um": float(np.max(np.abs(residual)) * 1e6)}
