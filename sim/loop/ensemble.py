"""The fixed ensemble of perturbed plants that both laws are tuned and judged on.

The ensemble is the nominal tuning scenario (sim/plant/scenarios/tuning.toml) plus the eight
plants of `TUNING_ENSEMBLE`, each a plain `Scenario.replace` override (section -> {key: value}),
so a campaign file can hold the same list later. They were drawn once by `draw_ensemble(SEED)`
and are listed literally below, so that a reviewer reads the plants and a change to the drawing
code cannot change them silently (a test checks that the draw still gives this list).

The draw is a Latin hypercube (scipy.stats.qmc, seed `SEED`) over eight factors, so each
factor's range is cut into eight strata and every stratum is visited once: each member perturbs
every factor at once, and each factor's extremes are covered within 1/8 of its range.

    stage mass          x 0.7 .. 1.3          (uniform)
    stage damping       x 0.1 .. 2            (log-uniform)
    stage stiffness     x 0.8 .. 1.2          (uniform)
    hysteresis stroke   x 0.8 .. 1.2          (uniform)
    loop width          x 0.7 .. 1.3          (uniform)
    load stiffness      x 0.3 .. 3            (log-uniform; the load cell is on in every member)
    temperature         26 .. 60 degC at the start and at the end of the run, linear between

The nominal tuning scenario runs in free motion at 26 degC; every member has the load cell
behind its 16 um gap (the 2-18 um reference reaches it at the top of each cycle), so contact,
its stiffness and the switching in and out of it are part of the ensemble. Values are rounded
to three significant figures.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy.stats import qmc

from design.margins import LinearStage
from design.uncertainty import Uncertainty, mode_grid
from sim.plant.scenario import Scenario, load_scenario

SEED = 20240614
MEMBERS = 8
NOMINAL_SCENARIO = "tuning"
IDENTIFIED_ON = "identification"  # the scenario whose record the default PI model is identified from

# (section, key, low, high, log-uniform?) as factors of the nominal value; temperature in degC.
FACTORS = (
    ("stage", "mass_kg", 0.7, 1.3, False),
    ("stage", "damping_Ns_per_m", 0.1, 2.0, True),
    ("stage", "stiffness_N_per_m", 0.8, 1.2, False),
    ("hysteresis", "stroke_um", 0.8, 1.2, False),
    ("hysteresis", "loop_width_pct", 0.7, 1.3, False),
    ("load", "stiffness_N_per_m", 0.3, 3.0, True),
    ("temperature", "start_C", 26.0, 60.0, False),
    ("temperature", "end_C", 26.0, 60.0, False),
)

# draw_ensemble(SEED), written out (see the module note).
TUNING_ENSEMBLE: tuple[dict, ...] = (
    {"stage": {"mass_kg": 2.3, "damping_Ns_per_m": 624.0, "stiffness_N_per_m": 248000.0},
     "hysteresis": {"stroke_um": 27.6, "loop_width_pct": 10.6},
     "load": {"enabled": True, "stiffness_N_per_m": 149000.0},
     "temperature": {"times_s": (0.0, 1.5), "values_C": (50.9, 26.1)}},
    {"stage": {"mass_kg": 1.83, "damping_Ns_per_m": 109.0, "stiffness_N_per_m": 283000.0},
     "hysteresis": {"stroke_um": 29.6, "loop_width_pct": 12.2},
     "load": {"enabled": True, "stiffness_N_per_m": 279000.0},
     "temperature": {"times_s": (0.0, 1.5), "values_C": (38.6, 59.8)}},
    {"stage": {"mass_kg": 1.6, "damping_Ns_per_m": 246.0, "stiffness_N_per_m": 354000.0},
     "hysteresis": {"stroke_um": 25.0, "loop_width_pct": 15.3},
     "load": {"enabled": True, "stiffness_N_per_m": 37600.0},
     "temperature": {"times_s": (0.0, 1.5), "values_C": (52.6, 39.5)}},
    {"stage": {"mass_kg": 2.66, "damping_Ns_per_m": 1840.0, "stiffness_N_per_m": 267000.0},
     "hysteresis": {"stroke_um": 20.5, "loop_width_pct": 10.0},
     "load": {"enabled": True, "stiffness_N_per_m": 70000.0},
     "temperature": {"times_s": (0.0, 1.5), "values_C": (32.9, 46.6)}},
    {"stage": {"mass_kg": 2.12, "damping_Ns_per_m": 792.0, "stiffness_N_per_m": 309000.0},
     "hysteresis": {"stroke_um": 26.0, "loop_width_pct": 11.3},
     "load": {"enabled": True, "stiffness_N_per_m": 200000.0},
     "temperature": {"times_s": (0.0, 1.5), "values_C": (59.0, 53.1)}},
    {"stage": {"mass_kg": 1.96, "damping_Ns_per_m": 165.0, "stiffness_N_per_m": 334000.0},
     "hysteresis": {"stroke_um": 27.1, "loop_width_pct": 8.71},
     "load": {"enabled": True, "stiffness_N_per_m": 90100.0},
     "temperature": {"times_s": (0.0, 1.5), "values_C": (44.4, 35.9)}},
    {"stage": {"mass_kg": 2.48, "damping_Ns_per_m": 354.0, "stiffness_N_per_m": 293000.0},
     "hysteresis": {"stroke_um": 22.1, "loop_width_pct": 14.6},
     "load": {"enabled": True, "stiffness_N_per_m": 111000.0},
     "temperature": {"times_s": (0.0, 1.5), "values_C": (26.6, 50.8)}},
    {"stage": {"mass_kg": 2.58, "damping_Ns_per_m": 1320.0, "stiffness_N_per_m": 322000.0},
     "hysteresis": {"stroke_um": 23.6, "loop_width_pct": 13.3},
     "load": {"enabled": True, "stiffness_N_per_m": 47000.0},
     "temperature": {"times_s": (0.0, 1.5), "values_C": (41.2, 33.4)}},
)


def effect_corners(stage: LinearStage, with_mode: bool, uncertainty: Uncertainty | None = None) -> list[LinearStage]:
    """A plant's linear loop at the plant effects' worst corners, from the declared uncertainty.

    The longest DAC delay with the amplifier's corner at either end of its range; with the mode,
    the second mode at the band's largest modal gain and smallest damping at each frequency of
    its grid (`design.uncertainty.mode_grid`), each with the delay and the faster amplifier. The
    spec's `[uncertainty]` declares them (its defaults cover sim/campaigns/robustness.toml: a
    test checks that they do).

    Parameters
    ----------
    stage : LinearStage
        The plant's linear part without effects (`linear_stages`).
    with_mode : bool
        Add the second-mode corners.
    uncertainty : design.uncertainty.Uncertainty, optional
        The declared uncertainty; the spec schema's defaults if None.

    Returns
    -------
    list of LinearStage
        The delay with each amplifier corner, then (with_mode) one per mode frequency.
    """
    u = uncertainty or Uncertainty()
    delay, amplifiers = max(u.dac_delay_samples), tuple(sorted(set(u.amplifier_bandwidth_Hz)))
    corners = [replace(stage, dac_delay_samples=delay, amplifier_bandwidth_Hz=hz) for hz in amplifiers]
    if with_mode and u.mode_gain_max:
        corners += [replace(stage, dac_delay_samples=delay, amplifier_bandwidth_Hz=max(amplifiers),
                            mode_frequency_Hz=hz, mode_damping=u.mode_damping_min, mode_gain=u.mode_gain_max)
                    for hz in mode_grid(u)]
    return corners


# Held out of the tuning, to check it on: the two plants that break the nominal-tuned PID
# (stage damping / 10; mass +30 % with stiffness -20 %), each on the nominal tuning scenario.
HELD_OUT: tuple[dict, ...] = (
    {"stage": {"damping_Ns_per_m": 107.8}},
    {"stage": {"mass_kg": 2.821, "stiffness_N_per_m": 240000.0}},
)


def _round(value: float) -> float:
    return float(f"{value:.3g}")


def draw_ensemble(seed: int = SEED, members: int = MEMBERS, nominal: Scenario | None = None) -> list[dict]:
    """Draw the perturbed plants (how `TUNING_ENSEMBLE` was made).

    Parameters
    ----------
    seed : int
        Seed of the Latin hypercube.
    members : int
        Number of plants.
    nominal : Scenario, optional
        The scenario whose values are perturbed; the "tuning" scenario if None.

    Returns
    -------
    list of dict
        One `Scenario.replace` override per plant (SI and the scenario's units: kg, N s/m,
        N/m, um, %, s, degC), values to three significant figures.
    """
    nominal = nominal or load_scenario(NOMINAL_SCENARIO)
    unit = qmc.LatinHypercube(d=len(FACTORS), seed=seed).random(members)
    plants = []
    for row in unit:
        override: dict[str, dict] = {}
        temperatures = {}
        for (section, key, low, high, log), u in zip(FACTORS, row):
            factor = float(np.exp(np.log(low) + u * (np.log(high) - np.log(low))) if log else low + u * (high - low))
            if section == "temperature":
                temperatures[key] = _round(factor)
                continue
            override.setdefault(section, {})[key] = _round(factor * getattr(getattr(nominal, section), key))
        override["load"] = {"enabled": True, **override["load"]}
        override["temperature"] = {"times_s": (0.0, nominal.run.duration_s),
                                   "values_C": (temperatures["start_C"], temperatures["end_C"])}
        plants.append(override)
    return plants


def held_out_scenarios(nominal: Scenario | None = None) -> list[tuple[str, Scenario]]:
    """The held-out check plants (`HELD_OUT`), named.

    Parameters
    ----------
    nominal : Scenario, optional
        The scenario they modify; the "tuning" scenario if None.

    Returns
    -------
    list of (str, Scenario)
        ("held out 1", ...), ("held out 2", ...).
    """
    nominal = nominal or load_scenario(NOMINAL_SCENARIO)
    return [(f"held out {i}", nominal.replace(**o)) for i, o in enumerate(HELD_OUT, 1)]


def ensemble_scenarios(overrides=TUNING_ENSEMBLE, nominal: Scenario | None = None) -> list[tuple[str, Scenario]]:
    """The nominal scenario and one scenario per override, named.

    Parameters
    ----------
    overrides : sequence of dict
        `Scenario.replace` overrides (section -> {key: value}); `TUNING_ENSEMBLE` by default.
    nominal : Scenario, optional
        The scenario they modify; the "tuning" scenario if None.

    Returns
    -------
    list of (str, Scenario)
        ("nominal", nominal) first, then ("member 1", ...), ... in the order given.
    """
    nominal = nominal or load_scenario(NOMINAL_SCENARIO)
    return [("nominal", nominal)] + [(f"member {i}", nominal.replace(**o)) for i, o in enumerate(overrides, 1)]


def describe(override: dict, nominal: Scenario | None = None) -> str:
    """A short text of how a member differs from the nominal scenario.

    Parameters
    ----------
    override : dict
        A `Scenario.replace` override.
    nominal : Scenario, optional
        The scenario it modifies; the "tuning" scenario if None.

    Returns
    -------
    str
        E.g. "m x1.14, b x0.11, k x1.14, stroke x0.86, width x1.14, kc x0.88, 41.8->43.8 degC".
    """
    nominal = nominal or load_scenario(NOMINAL_SCENARIO)
    short = {("stage", "mass_kg"): "m", ("stage", "damping_Ns_per_m"): "b", ("stage", "stiffness_N_per_m"): "k",
             ("hysteresis", "stroke_um"): "stroke", ("hysteresis", "loop_width_pct"): "width",
             ("load", "stiffness_N_per_m"): "kc"}
    parts = []
    for (section, key), name in short.items():
        if key in override.get(section, {}):
            parts.append(f"{name} x{override[section][key] / getattr(getattr(nominal, section), key):.2f}")
    temps = override.get("temperature", {}).get("values_C")
    if temps:
        parts.append("->".join(f"{t:g}" for t in temps) + " degC")
    return ", ".join(parts)


def linear_stages(scenario: Scenario, identified_on: Scenario | None = None) -> dict:
    """The PID loop's linear plant on a scenario: in free motion, and in contact if the load is on.

    The plant's m, b and k, behind an actuator gain g = its stroke / the stroke of the scenario
    the PI model was identified on, times (1 + thermal.stroke_per_K (T_max - T_ref)) at the
    run's hottest temperature (the inverse PI model then asks for too little or too much). In
    contact the load cell's spring and damper add to the stage's (k + kc, b + bc), and the
    actuator force k g x_cmd is unchanged, so the loop's gain is scaled by k / (k + kc).

    Parameters
    ----------
    scenario : Scenario
        The plant.
    identified_on : Scenario, optional
        The scenario the PI model was identified on (its stroke is the compensator's); the
        "identification" scenario if None.

    Returns
    -------
    dict
        "free" and, with the load on, "contact": `design.margins.LinearStage` (kg, N s/m, N/m,
        actuator gain m/m).
    """
    identified_on = identified_on or load_scenario(IDENTIFIED_ON)
    th, hy = scenario.thermal, scenario.hysteresis
    hottest = max(scenario.temperature.values_C)
    gain = (hy.stroke_um / identified_on.hysteresis.stroke_um
            * (1 + th.stroke_per_K * (hottest - hy.reference_temperature_C)))
    st = scenario.stage
    stages = {"free": LinearStage(st.mass_kg, st.damping_Ns_per_m, st.stiffness_N_per_m, gain)}
    if scenario.load.enabled:
        ld = scenario.load
        stages["contact"] = LinearStage(st.mass_kg, st.damping_Ns_per_m + ld.damping_Ns_per_m,
                                        st.stiffness_N_per_m + ld.stiffness_N_per_m,
                                        gain * st.stiffness_N_per_m / (st.stiffness_N_per_m + ld.stiffness_N_per_m))
    return stages


RELATIVE_KEYS = (("stage", "mass_kg"), ("stage", "damping_Ns_per_m"), ("stage", "stiffness_N_per_m"),
                 ("hysteresis", "stroke_um"))  # perturbed as factors of the stage's own values


def on_stage(overrides, nominal: Scenario, built_in: Scenario | None = None) -> list[dict]:
    """The ensemble's perturbations carried onto another stage, as the same factors.

    `TUNING_ENSEMBLE` states absolute values for the built-in stage; on a stage with other m, b,
    k or travel each of those values becomes the same factor of the stage's own value. The other
    keys (load stiffness, temperatures, loop width in %) are kept. A value of a stage equal to
    the built-in one is kept as it is, so the built-in ensemble is unchanged.

    Parameters
    ----------
    overrides : sequence of dict
        `Scenario.replace` overrides for the built-in stage (`TUNING_ENSEMBLE`).
    nominal : Scenario
        The tuning scenario on the stage (`sim.plant.stage.stage_scenario`).
    built_in : Scenario, optional
        The scenario the overrides were drawn around; the "tuning" scenario if None.

    Returns
    -------
    list of dict
        One override per member, for `nominal`.
    """
    built_in = built_in or load_scenario(NOMINAL_SCENARIO)
    carried = []
    for override in overrides:
        new = {section: dict(keys) for section, keys in override.items()}
        for section, key in RELATIVE_KEYS:
            mine, theirs = getattr(getattr(nominal, section), key), getattr(getattr(built_in, section), key)
            if key in new.get(section, {}) and mine != theirs:
                new[section][key] = _round(new[section][key] / theirs * mine)
        carried.append(new)
    return carried
