"""Scenario files (TOML): the schema, its documented defaults, and a strict loader.

Every number the plant, the signal chain and the experiments use is a field below, with its
unit and default. A scenario file either states every key, or starts with
`extends = "defaults"` (the defaults below), `extends = "other.toml"` (relative to the file) or
`extends = "table2"` (a built-in scenario of sim/plant/scenarios/, by name, with or without
.toml) and states only what differs. A bare name (no slash) is a file beside the scenario if
there is one (that file wins), else the built-in scenario of that name. Nothing is filled in silently: a missing key (without
`extends`), an unknown or misspelled key, a wrong type or a non-physical value stops the load
with a ScenarioError that names the file and the key.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from design.errors import ScenarioError
from design.toml_schema import load_sections, replace_sections, sections_of
from design.toml_schema import param as _f
from sim.plant.calibration import calibration_problem

SCENARIO_DIR = Path(__file__).parent / "scenarios"


# Checks: "pos" > 0, "nonneg" >= 0, "finite" (any finite), "int_pos" integer >= 1.
@dataclass(frozen=True)
class Run:
    name: str = _f("table2", "", "Short name used in output files.")
    description: str = _f("Closed-loop experiment of the paper's Table 2", "", "Free text.")
    duration_s: float = _f(75.0, "s", "Length of the run.", "pos")
    sample_time_s: float = _f(1e-4, "s", "Controller / converter sample period.", "pos")
    seed: int = _f(1, "", "Seed of the noise generators (same seed, same noise).", "nonneg")


@dataclass(frozen=True)
class Stage:
    mass_kg: float = _f(2.17, "kg", "Moving mass m (paper Table 1).", "pos")
    damping_Ns_per_m: float = _f(1078.0, "N s/m", "Viscous coefficient b (Table 1).", "nonneg")
    stiffness_N_per_m: float = _f(3e5, "N/m", "Stiffness k (Table 1).", "pos")
    disturbance_force_N: float = _f(0.0, "N", "Constant unmodelled force P in m x'' + b x' + k x = k Hx + P - Fe.", "finite")


@dataclass(frozen=True)
class Hysteresis:
    reference_temperature_C: float = _f(26.0, "degC", "Temperature at which stroke and width below hold.", "finite")
    stroke_um: float = _f(25.0, "um", "Peak-to-peak displacement of the periodic major loop 0..stroke_voltage_V.", "pos")
    stroke_voltage_V: float = _f(100.0, "V", "Upper voltage of that major loop (lower is 0 V).", "pos")
    loop_width_pct: float = _f(12.0, "%", "Largest vertical distance between the loop's branches, % of stroke.", "pos")
    play_operators: int = _f(16, "", "Number of play operators; thresholds evenly spaced on [0, stroke_voltage_V/2).", "int_pos")
    play_weight_decay: float = _f(2.5, "", "Hysteretic weights fall as exp(-decay * r_i / r_max).", "nonneg")
    deadzone_thresholds_pct: tuple = _f((35.0, 65.0), "% of stroke", "Dead-zone thresholds of the output superposition (negative: below zero).", "finite")
    deadzone_weights: tuple = _f((0.12, 0.12), "", "Extra slope added beyond each dead-zone threshold (makes the loop asymmetric).", "nonneg")
    family: str = _f("pi", "", "Hysteresis truth: pi (the modified Prandtl-Ishlinskii above) or bouc_wen (rate-independent "
                     "Bouc-Wen, sim/plant/bouc_wen.py, calibrated to the same stroke and width; the play and dead-zone keys "
                     "then do not apply).", choices=("pi", "bouc_wen"))


@dataclass(frozen=True)
class Thermal:
    stroke_per_K: float = _f(0.003, "1/K", "Relative stroke change per kelvin from the reference temperature.", "finite")
    width_per_K: float = _f(0.01, "1/K", "Relative loop-width change per kelvin.", "finite")
    creep_per_K: float = _f(0.04, "1/K", "Relative creep-amplitude change per kelvin.", "finite")
    expansion_um_per_K: float = _f(0.05, "um/K", "Thermal expansion of the stack: displacement drift per kelvin.", "finite")


@dataclass(frozen=True)
class Creep:
    time_constants_s: tuple = _f((0.1, 1.0, 10.0, 100.0), "s", "Linear creep operator: first-order lags, one per decade.", "pos")
    weight_per_decade: float = _f(0.015, "", "Creep per lag at the reference temperature, as a fraction of the step.", "nonneg")


@dataclass(frozen=True)
class Load:
    enabled: bool = _f(True, "", "A load cell behind a gap (false: free motion, Fe = 0).")
    gap_um: float = _f(16.0, "um", "Stage position at which contact with the load cell starts.", "finite")
    stiffness_N_per_m: float = _f(1e5, "N/m", "Contact stiffness.", "nonneg")
    damping_Ns_per_m: float = _f(20.0, "N s/m", "Contact damping (Kelvin-Voigt).", "nonneg")
    motion: str = _f("fixed", "", "The load cell's position (the gap): fixed at gap_um, or gap_um plus a sine or a ramp, "
                     "held per sample (the contact damper acts on the stage's velocity).", choices=("fixed", "sine", "ramp"))
    motion_amplitude_um: float = _f(1.0, "um", "sine: amplitude of the load cell's motion (it starts at gap_um, moving up).", "nonneg")
    motion_frequency_Hz: float = _f(1.0, "Hz", "sine: frequency of the load cell's motion.", "pos")
    motion_rate_um_per_s: float = _f(1.0, "um/s", "ramp: speed of the load cell from gap_um (negative: towards the stage).", "finite")


@dataclass(frozen=True)
class SignalChain:
    dac_bits: int = _f(16, "bit", "DAC resolution.", "int_pos")
    dac_min_V: float = _f(-10.0, "V", "DAC output at code 0.", "finite")
    dac_max_V: float = _f(10.0, "V", "DAC full scale: code 2^bits maps to this (not reached).", "finite")
    amplifier_gain: float = _f(10.0, "V/V", "Piezo amplifier gain.", "pos")
    amplifier_min_V: float = _f(-20.0, "V", "Amplifier output saturation, low.", "finite")
    amplifier_max_V: float = _f(120.0, "V", "Amplifier output saturation, high.", "finite")
    position_noise_nm: float = _f(2.0, "nm RMS", "Strain-gauge sensor noise, white, Gaussian.", "nonneg")
    position_adc_bits: int = _f(16, "bit", "Position ADC resolution.", "int_pos")
    position_min_um: float = _f(-10.0, "um", "Position at ADC code 0.", "finite")
    position_max_um: float = _f(40.0, "um", "Position ADC full scale (code 2^bits, not reached).", "finite")
    force_noise_mN: float = _f(5.0, "mN RMS", "Load-cell noise, white, Gaussian.", "nonneg")
    force_adc_bits: int = _f(16, "bit", "Force ADC resolution.", "int_pos")
    force_min_N: float = _f(-2.0, "N", "Force at ADC code 0.", "finite")
    force_max_N: float = _f(8.0, "N", "Force ADC full scale (code 2^bits, not reached).", "finite")
    dac_delay_samples: float = _f(0.0, "samples", "The DAC takes each new code this long after the sampling instant "
                                  "(compute time); the previous code is held until then. At most 2.", "nonneg")
    amplifier_bandwidth_Hz: float = _f(0.0, "Hz", "First-order lag of the piezo voltage behind the amplifier's "
                                       "(saturated) output; 0: ideal.", "nonneg")
    amplifier_current_limit_mA: float = _f(0.0, "mA", "Amplifier output current limit: the piezo voltage slews at most "
                                           "at I/C; 0: no limit.", "nonneg")
    piezo_capacitance_uF: float = _f(10.0, "uF", "Piezo stack capacitance C of the slew limit I/C.", "pos")
    position_sensor_bandwidth_Hz: float = _f(0.0, "Hz", "First-order lag of the position sensor (before its noise "
                                             "and ADC); 0: ideal.", "nonneg")
    position_drift_nm_per_K: float = _f(0.0, "nm/K", "Position sensor offset per kelvin from "
                                        "hysteresis.reference_temperature_C.", "finite")


@dataclass(frozen=True)
class SecondMode:
    frequency_Hz: float = _f(2500.0, "Hz", "Natural frequency of an unmodelled structural mode "
                             "q'' + 2 zeta w q' + w^2 q = modal_gain w^2 (actuator displacement).", "pos")
    damping_ratio: float = _f(0.02, "", "Its damping ratio zeta (below 1).", "pos")
    modal_gain: float = _f(0.0, "", "Its static gain; q adds to the position the sensor and the load cell see. 0: no mode.", "nonneg")


@dataclass(frozen=True)
class Disturbance:
    kind: str = _f("none", "", "Time-varying force P(t) added to stage.disturbance_force_N, held per sample: none, step, "
                   "sine or noise (Gaussian, first-order band-limited, seeded from run.seed).",
                   choices=("none", "step", "sine", "noise"))
    amplitude_N: float = _f(0.5, "N", "step: height; sine: amplitude; noise: RMS.", "finite")
    step_time_s: float = _f(0.5, "s", "step: time of the step.", "nonneg")
    frequency_Hz: float = _f(10.0, "Hz", "sine: frequency (it starts at zero, rising).", "pos")
    noise_bandwidth_Hz: float = _f(100.0, "Hz", "noise: corner frequency of its first-order spectrum.", "pos")


@dataclass(frozen=True)
class Temperature:
    times_s: tuple = _f((0.0, 40.0, 75.0), "s", "Breakpoints of the piecewise-linear temperature profile (held after the last).", "nonneg")
    values_C: tuple = _f((31.0, 45.0, 41.0), "degC", "Temperature at each breakpoint.", "finite")


@dataclass(frozen=True)
class Excitation:
    kind: str = _f("sine", "", "Open-loop amplifier voltage: sine, decaying_sine, step, or a small-signal sweep around offset_V "
                   "(log_chirp or multisine, sim/plant/sweep.py).", choices=("sine", "decaying_sine", "step", "log_chirp", "multisine"))
    offset_V: float = _f(50.0, "V", "Centre of the sine, or voltage before the step.", "finite")
    amplitude_V: float = _f(50.0, "V", "Sine amplitude, or step height.", "nonneg")
    frequency_Hz: float = _f(1.0, "Hz", "Sine frequency (sines start at their minimum).", "pos")
    decay_per_s: float = _f(0.0, "1/s", "decaying_sine: amplitude falls as exp(-decay t).", "nonneg")
    step_time_s: float = _f(1.0, "s", "step: time of the step.", "nonneg")
    band_Hz: tuple = _f((10.0, 4500.0), "Hz", "log_chirp, multisine: lowest and highest frequency of the sweep.", "pos")
    sweep_period_s: float = _f(1.0, "s", "log_chirp: one sweep low to high, repeated; multisine: its period.", "pos")
    settle_s: float = _f(2.0, "s", "log_chirp, multisine: a smooth rise to offset_V and a hold, left out of the record.", "nonneg")


@dataclass(frozen=True)
class Reference:
    kind: str = _f("sine", "", "Closed-loop position reference: sine (starts at its minimum), step, triangle (rounded corners, "
                   "starts at its minimum), multisine (starts at rest at its minimum) or ramp (then hold).",
                   choices=("sine", "step", "triangle", "multisine", "ramp"))
    offset_um: float = _f(10.0, "um", "Centre of the sine, triangle or multisine (10 um: 2 to 18 um), or level before the step or ramp.", "finite")
    amplitude_um: float = _f(8.0, "um", "Peak excursion from offset_um of the sine, triangle or multisine; step height; ramp rise.", "nonneg")
    frequency_Hz: float = _f(1.0, "Hz", "Sine and triangle frequency.", "pos")
    step_time_s: float = _f(0.5, "s", "step: time of the step; ramp: time the ramp starts.", "nonneg")
    step_duration_s: float = _f(1e9, "s", "step: how long the step lasts before the reference returns to offset_um.", "pos")
    corner_fraction: float = _f(0.1, "", "triangle: each corner is rounded over this fraction of a half period (raised-cosine "
                                "velocity, so acceleration is continuous); 0 sharp corners, 1 a sine. At most 1.", "nonneg")
    multisine_frequencies_Hz: tuple = _f((1.0, 3.0, 7.0), "Hz", "multisine: component frequencies.", "pos")
    multisine_weights: tuple = _f((1.0, 0.5, 0.25), "", "multisine: component weights, one per frequency; normalised by their "
                                  "sum, so the excursion from offset_um is at most amplitude_um (reached at t = 0).", "nonneg")
    ramp_rate_um_per_s: float = _f(10.0, "um/s", "ramp: rate from offset_um up by amplitude_um, then hold.", "pos")


@dataclass(frozen=True)
class OpenLoop:
    temperatures_C: tuple = _f((), "degC", "Open-loop runs at these constant temperatures (empty: one run on the profile).", "finite")
    compare_load: bool = _f(False, "", "Also run without the load, to compare loops (paper Fig. 5).")
    load_stiffnesses_N_per_m: tuple = _f((), "N/m", "Open-loop runs at each of these load-cell stiffnesses, the load levels "
                                         "of Figs. 5-6 (empty: load.stiffness_N_per_m alone).", "pos")


@dataclass(frozen=True)
class Scenario:
    run: Run = field(default_factory=Run)
    stage: Stage = field(default_factory=Stage)
    hysteresis: Hysteresis = field(default_factory=Hysteresis)
    thermal: Thermal = field(default_factory=Thermal)
    creep: Creep = field(default_factory=Creep)
    load: Load = field(default_factory=Load)
    signal_chain: SignalChain = field(default_factory=SignalChain)
    second_mode: SecondMode = field(default_factory=SecondMode)
    disturbance: Disturbance = field(default_factory=Disturbance)
    temperature: Temperature = field(default_factory=Temperature)
    excitation: Excitation = field(default_factory=Excitation)
    reference: Reference = field(default_factory=Reference)
    openloop: OpenLoop = field(default_factory=OpenLoop)

    @property
    def steps(self) -> int:
        return int(round(self.run.duration_s / self.run.sample_time_s))

    def replace(self, **sections: dict) -> "Scenario":
        """A copy with some keys changed: replace(load={"enabled": False})."""
        merged = replace_sections(self, **sections)
        _check_consistency(merged, "<replace>")
        return merged


SECTIONS = sections_of(Scenario)


def defaults_as_dict() -> dict[str, dict[str, Any]]:
    return {name: dataclasses.asdict(cls()) for name, cls in SECTIONS.items()}


def load_scenario(path: str | Path) -> Scenario:
    """Load and validate a scenario file; a bare name is looked up in sim/plant/scenarios/.

    Its `extends` may name "defaults", a file relative to it, or a built-in scenario by name
    (`extends = "table2"`): a bare name (no slash, with or without .toml) is the file beside
    it when there is one (the file wins), else sim/plant/scenarios/NAME.toml; an unknown name
    is a ScenarioError that lists the built-in names.

    Parameters
    ----------
    path : str or Path
        Scenario TOML file, or a bare name such as "table2".

    Returns
    -------
    Scenario
        The scenario; ScenarioError names the file and key of any bad value.
    """
    path = Path(path)
    if not path.exists() and not path.suffix and (SCENARIO_DIR / f"{path}.toml").exists():
        path = SCENARIO_DIR / f"{path}.toml"
    scenario = load_sections(path, Scenario, ScenarioError, "scenario", builtin_dir=SCENARIO_DIR)
    _check_consistency(scenario, path)
    return scenario


def _check_consistency(s: Scenario, path) -> None:
    """Checks that involve several keys: ranges, list lengths, limits of the converters."""

    def need(ok, key, message):
        if not ok:
            raise ScenarioError(f"{path}: '{key}' {message}")

    sc = s.signal_chain
    for low, high in (("dac_min_V", "dac_max_V"), ("amplifier_min_V", "amplifier_max_V"),
                      ("position_min_um", "position_max_um"), ("force_min_N", "force_max_N")):
        need(getattr(sc, low) < getattr(sc, high), f"signal_chain.{high}",
             f"must be above signal_chain.{low} (inverted range {getattr(sc, low)} .. {getattr(sc, high)})")
    for bits in ("dac_bits", "position_adc_bits", "force_adc_bits"):
        need(getattr(sc, bits) <= 24, f"signal_chain.{bits}", "must be at most 24 (codes are held in 32-bit words)")
    need(s.run.sample_time_s <= s.run.duration_s, "run.sample_time_s", "must not exceed run.duration_s")
    need(s.run.sample_time_s >= 1e-7, "run.sample_time_s", "must be at least 1e-7 s")
    need(sc.dac_delay_samples <= 2.0, "signal_chain.dac_delay_samples",
         f"must be at most 2 samples, got {sc.dac_delay_samples}")
    tau_amp = 1.0 / (2 * math.pi * sc.amplifier_bandwidth_Hz) if sc.amplifier_bandwidth_Hz > 0 else 0.0
    need(all(abs(tau_amp - t) > 1e-6 * t for t in s.creep.time_constants_s), "signal_chain.amplifier_bandwidth_Hz",
         "puts the amplifier's time constant on a creep time constant: move it by more than 1e-6")
    need(s.second_mode.damping_ratio < 1.0, "second_mode.damping_ratio",
         f"must be below 1 (a structural mode is underdamped), got {s.second_mode.damping_ratio}")
    h = s.hysteresis
    need(len(h.deadzone_thresholds_pct) == len(h.deadzone_weights), "hysteresis.deadzone_weights",
         "must have one weight per entry of hysteresis.deadzone_thresholds_pct")
    need(0 < h.loop_width_pct < 50, "hysteresis.loop_width_pct", "must be between 0 and 50 %")
    t = s.temperature
    need(len(t.times_s) == len(t.values_C) and len(t.times_s) >= 1, "temperature.values_C",
         "must have one value per entry of temperature.times_s (at least one)")
    need(all(b > a for a, b in zip(t.times_s, t.times_s[1:])), "temperature.times_s", "must be strictly increasing")
    need(len(s.creep.time_constants_s) >= 1, "creep.time_constants_s", "must list at least one time constant")
    need(s.load.enabled or not s.openloop.load_stiffnesses_N_per_m, "openloop.load_stiffnesses_N_per_m",
         "needs load.enabled = true (load levels of a disabled load)")
    e = s.excitation
    sweep = e.kind in ("log_chirp", "multisine")
    need(len(e.band_Hz) == 2 and (not sweep or e.band_Hz[0] < e.band_Hz[1] < 0.5 / s.run.sample_time_s), "excitation.band_Hz",
         f"must be [low, high] with low < high < the Nyquist frequency, got {list(e.band_Hz)}")
    need(not sweep or e.settle_s < s.run.duration_s, "excitation.settle_s",
         "must be shorter than run.duration_s (the record is what follows it)")
    r = s.reference
    need(r.corner_fraction <= 1.0, "reference.corner_fraction", f"must be at most 1 (a whole half period), got {r.corner_fraction}")
    need(len(r.multisine_frequencies_Hz) == len(r.multisine_weights), "reference.multisine_weights",
         "must have one weight per entry of reference.multisine_frequencies_Hz")
    need(r.kind != "multisine" or sum(r.multisine_weights) > 0, "reference.multisine_weights",
         "must have a positive weight when reference.kind is multisine")
    problem = calibration_problem(s)  # last: it needs the checks above (widths, one value per time)
    if problem:
        need(False, *problem)
