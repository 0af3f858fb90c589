"""The plant's own identification record, and the PI model fitted to it.

The default design's hysteresis model comes from here: the identification scenario run open
loop from rest, recorded through the position sensor, and fitted with the spec's model orders.
A user with a real stage identifies from a measured record instead (`python -m design identify`).
"""
from __future__ import annotations

import numpy as np

from design.pi_identification import identify
from design.pi_model import PIModel
from design.pi_selection import identify_by_validation
from design.spec import Spec
from sim.plant.model import Plant
from sim.plant.scenario import Scenario, load_scenario
from sim.plant.signals import excitation_voltage, sample_times
from sim.plant.stage import stage_scenario
from sim.plant.sweep import SWEEP_KINDS


def drive(plant: Plant, volts_asked) -> dict[str, np.ndarray]:
    """Run the plant open loop through the DAC and amplifier, as a controller would.

    Parameters
    ----------
    plant : Plant
        The plant, run on from its current state.
    volts_asked : array_like
        Piezo voltage asked for at each sample (V); quantised by the DAC, then amplified
        (saturating).

    Returns
    -------
    dict of str to numpy.ndarray
        `Plant.run_voltages`'s arrays over samples 0..n (SI units).
    """
    codes = plant.dac.to_code(np.asarray(volts_asked) / plant.amplifier.gain)
    return plant.run_voltages(plant.amplifier(plant.dac.to_value(codes)))


def record_arrays(scenario: Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(time in s, amplifier voltage in V, measured position in m) of an open-loop run from rest.

    Parameters
    ----------
    scenario : Scenario
        Gives the excitation, the plant and the run's length.

    Returns
    -------
    tuple of numpy.ndarray
        Time (s), amplifier voltage held from each instant (V) and the position sensor's reading
        after its ADC (m), one entry per sample; a sweep's (sim/plant/sweep.py) from its settle_s on.
    """
    run = drive(Plant(scenario), excitation_voltage(scenario, sample_times(scenario)))
    keep = slice(None, -1)
    if scenario.excitation.kind in SWEEP_KINDS:  # the record starts at the working point
        keep = slice(int(round(scenario.excitation.settle_s / scenario.run.sample_time_s)), -1)
    return run["time"][keep], run["volts"][keep], run["measured_position"][keep]


def identify_plant_record(spec: Spec) -> PIModel:
    """Record the plant's identification scenario on the spec's stage and fit a PI model to it.

    The identification scenario runs on the plant built from the spec's [stage] (m, b, k,
    travel, stroke voltage) and converters (`sim.plant.stage.stage_scenario`; the default spec's
    is the scenario itself). The plant starts at rest, so the whole record is fitted (skip = 0),
    initial loading included. The orders are chosen by validation (design.pi_selection), or
    fixed by the spec.

    Parameters
    ----------
    spec : Spec
        [stage], [actuator], [sensors]; `hysteresis_model.orders`: "validation", or "fixed" to
        `.play_operators` and `.deadzone_operators`.

    Returns
    -------
    PIModel
        Voltage (V) to displacement (m).
    """
    _, volts, displacement = record_arrays(stage_scenario(spec, load_scenario("identification")))
    hm = spec.hysteresis_model
    if hm.orders == "fixed":
        return identify(volts, displacement, hm.play_operators, hm.deadzone_operators, skip=0)
    return identify_by_validation(volts, displacement, skip=0)
