"""Whether a scenario's hysteresis truth can be calibrated at every temperature the plant needs.

The plant calibrates its hysteresis on `sim.plant.hysteresis.temperature_grid` of the
temperatures the run can see (temperature.values_C and openloop.temperatures_C), which reaches
10 K beyond them. The loop the scenario asks for (`loop_target`) has a stroke and a width /
stroke that are linear in temperature, so the grid's two ends are where they are smallest and
largest. The scenario loader asks this module about those two ends, so that a scenario the
physics cannot calibrate stops at load time, naming the key, instead of in the middle of a run
or a campaign:

- both families: the stroke must stay positive and the width between 0 and half the stroke;
- bouc_wen: the width / stroke must stay below `sim.plant.bouc_wen.max_width_fraction()`
  (about 0.235). Inside it the calibration is a bracketed root and always succeeds;
- pi: the widest loop depends on the play and dead-zone keys (about 0.36 of the stroke with
  the defaults), so the weights are calibrated at both ends (`pi_weights`, cached).
"""
from __future__ import annotations

from design.errors import ScenarioError
from sim.plant.bouc_wen import max_width_fraction
from sim.plant.hysteresis import loop_target, pi_weights, temperature_grid

MARGIN_NOTE = "the plant calibrates its hysteresis 10 K beyond the run's temperatures"


def calibration_problem(scenario) -> tuple[str, str] | None:
    """The key and the reason why the scenario's hysteresis cannot be calibrated, or None if it can.

    Parameters
    ----------
    scenario : Scenario
        The scenario (its hysteresis, thermal, temperature and openloop sections are read).

    Returns
    -------
    tuple of str, or None
        (the key to change, "section.name"; the reason, with the temperature and the figures), or None.
    """
    h, th = scenario.hysteresis, scenario.thermal
    sources = {"temperature.values_C": list(scenario.temperature.values_C),
               "openloop.temperatures_C": list(scenario.openloop.temperatures_C)}
    temps = [t for values in sources.values() for t in values]
    if not temps:
        return None
    grid = temperature_grid(temps)
    for end, pick in ((grid[0], min), (grid[-1], max)):
        key = next(k for k, values in sources.items() if values and pick(values) == pick(temps))
        where = f"reaches {pick(temps):g} degC, and {MARGIN_NOTE}: at {end:g} degC"
        try:
            stroke, width = loop_target(h, th, float(end))
        except ScenarioError as err:
            return key, f"reaches {pick(temps):g} degC, and {MARGIN_NOTE}: {err}"
        fraction = width / stroke
        if h.family == "bouc_wen" and not fraction < max_width_fraction():
            return key, (f"{where} the loop would be {fraction:.5g} of its stroke wide (hysteresis.loop_width_pct "
                         f"{h.loop_width_pct:g} % x (1 + thermal.width_per_K {th.width_per_K:g} x "
                         f"{end - h.reference_temperature_C:g} K)), wider than the bouc_wen family makes "
                         f"({max_width_fraction():.5g}): narrow the temperatures, or change thermal.width_per_K or "
                         "hysteresis.loop_width_pct")
        if h.family == "pi":
            try:
                pi_weights(h, th, float(end))
            except ScenarioError as err:
                return key, (f"{where} the pi family cannot make a loop {fraction:.4g} of its stroke wide ({' '.join(str(err).split())}): "
                             "narrow the temperatures, or change thermal.width_per_K or hysteresis.loop_width_pct")
    return None
