"""The reference plant built from a spec's stage: what the plant-side design steps run on.

The built-in scenarios (identification, table2, tuning) describe the paper's stage: m, b, k of
Table 1, a 25 um travel at 100 V, a reference from 2 to 18 um and a load cell at 16 um. A spec
for another stage gets the same experiments on its own stage (`stage_scenario`):

- the stage's m, b and k, and the hysteresis's travel and stroke voltage, are the spec's;
- the converters (DAC, amplifier gain, position and force ADCs, position noise) are the spec's;
- voltages (the open-loop excitation) scale by stroke_voltage_V / 100 V;
- positions (reference offset, load gap) map linearly from the built-in working range
  2 .. 18 um onto the spec's working_min_um .. working_max_um, and the reference's amplitude
  scales with the range.

The paper's spec maps every value onto itself, so the default design is unchanged. A value is
replaced only where it differs from the scenario's.
"""
from __future__ import annotations

from design.spec import Spec
from sim.plant.scenario import Scenario

BUILT_IN_WORKING_UM = (2.0, 18.0)  # the built-in scenarios' reference span (table2, tuning)
BUILT_IN_STROKE_V = 100.0  # the voltage their excitations are written for


def _position_map(spec: Spec):
    lo, hi = BUILT_IN_WORKING_UM
    scale = (spec.stage.working_max_um - spec.stage.working_min_um) / (hi - lo)
    return (lambda p: spec.stage.working_min_um + (p - lo) * scale), scale


def stage_scenario(spec: Spec, scenario: Scenario) -> Scenario:
    """A built-in scenario run on the spec's stage (module note).

    Parameters
    ----------
    spec : Spec
        The design spec: [stage] (m, b, k, travel, stroke voltage, working range), [actuator]
        and [sensors].
    scenario : Scenario
        The experiment, written for the built-in stage (identification, table2, tuning).

    Returns
    -------
    Scenario
        The same experiment on the spec's stage, through the spec's converters.
    """
    st, act, sen = spec.stage, spec.actuator, spec.sensors
    position, scale = _position_map(spec)
    volts = st.stroke_voltage_V / BUILT_IN_STROKE_V
    wanted = {
        "stage": {"mass_kg": st.mass_kg, "damping_Ns_per_m": st.damping_Ns_per_m, "stiffness_N_per_m": st.stiffness_N_per_m},
        "hysteresis": {"stroke_um": st.travel_um, "stroke_voltage_V": st.stroke_voltage_V},
        "signal_chain": {"dac_bits": act.dac_bits, "dac_min_V": act.dac_min_V, "dac_max_V": act.dac_max_V,
                         "amplifier_gain": act.amplifier_gain, "position_adc_bits": sen.position_adc_bits,
                         "position_min_um": sen.position_min_um, "position_max_um": sen.position_max_um,
                         "position_noise_nm": sen.position_noise_nm, "force_adc_bits": sen.force_adc_bits,
                         "force_min_N": sen.force_min_N, "force_max_N": sen.force_max_N},
        "excitation": {"offset_V": scenario.excitation.offset_V * volts,
                       "amplitude_V": scenario.excitation.amplitude_V * volts},
        "reference": {"offset_um": position(scenario.reference.offset_um),
                      "amplitude_um": scenario.reference.amplitude_um * scale},
        "load": {"gap_um": position(scenario.load.gap_um)},
    }
    changes = {}
    for section, keys in wanted.items():
        current = getattr(scenario, section)
        differ = {k: v for k, v in keys.items() if getattr(current, k) != v}
        if differ:
            changes[section] = differ
    return scenario.replace(**changes) if changes else scenario


def describe_stage(spec: Spec, scenario: Scenario) -> str:
    """One line saying which plant a step runs on.

    Parameters
    ----------
    spec : Spec
        The design spec.
    scenario : Scenario
        The built-in experiment (before `stage_scenario`).

    Returns
    -------
    str
        E.g. "the table2 scenario on the spec's stage: m 0.05 kg, b 31.6 N s/m, k 2e+06 N/m,
        travel 15 um at 100 V, working range 2 .. 12 um (reference 2 .. 12 um, load gap 10.8 um)".
    """
    st = spec.stage
    run = stage_scenario(spec, scenario)
    ref = run.reference
    what = (f"reference {ref.offset_um - ref.amplitude_um:.4g} .. {ref.offset_um + ref.amplitude_um:.4g} um"
            + (f", load gap {run.load.gap_um:.4g} um" if run.load.enabled else ", free motion")
            if scenario.run.name != "identification" else
            f"excitation {run.excitation.offset_V - run.excitation.amplitude_V:.4g} .. "
            f"{run.excitation.offset_V + run.excitation.amplitude_V:.4g} V")
    return (f"the {scenario.run.name} scenario on the spec's stage: m {st.mass_kg:.4g} kg, b {st.damping_Ns_per_m:.4g} N s/m, "
            f"k {st.stiffness_N_per_m:.4g} N/m, travel {st.travel_um:.4g} um at {st.stroke_voltage_V:.4g} V, working range "
            f"{st.working_min_um:.4g} .. {st.working_max_um:.4g} um ({what})")
