"""Design specs (TOML): what the controller designer states about the stage and the controller.

The spec is the controller's view of the world (Table 1 model, converter scalings, gains); the
scenario (sim/) is the plant's. They are kept apart on purpose: a design made from a spec must
work on plants that differ from it. Same strict loader as the scenarios: see docs/spec-schema.md.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from design.errors import SpecError
from design.scaling import stage_gains
from design.toml_schema import load_sections, replace_sections, schema_markdown, sections_of
from design.toml_schema import param as _p
from design.uncertainty import Uncertainty, check_uncertainty

SPEC_DIR = Path(__file__).parent / "specs"
PID_GAIN_SETS = ("robust", "nominal", "stage")
GAIN_SETS = ("table1", "tuned", "stage")


@dataclass(frozen=True)
class Stage:
    mass_kg: float = _p(2.17, "kg", "Nominal moving mass m (Table 1).", "pos")
    damping_Ns_per_m: float = _p(1078.0, "N s/m", "Nominal viscous coefficient b (Table 1).", "nonneg")
    stiffness_N_per_m: float = _p(3e5, "N/m", "Nominal stiffness k (Table 1); u = k * (displacement asked of the inverse).", "pos")
    # The stage's travel and working range: the plant-side steps (`python -m sim design`, `sim tune`)
    # build their reference plant and its runs from these (sim/plant/stage.py).
    travel_um: float = _p(25.0, "um", "Displacement of the stage's major loop from 0 V to stroke_voltage_V (its travel): "
                          "the reference plant of identification, simulated ranges and tuning is built with it.", "pos")
    stroke_voltage_V: float = _p(100.0, "V", "Piezo voltage that gives travel_um (from 0 V).", "pos")
    working_min_um: float = _p(2.0, "um", "Lowest position the stage is used at: the simulated-ranges and tuning "
                               "references span working_min_um .. working_max_um.", "finite")
    working_max_um: float = _p(18.0, "um", "Highest position the stage is used at (at most travel_um).", "finite")


@dataclass(frozen=True)
class Sampling:
    sample_time_s: float = _p(1e-4, "s", "Controller sample period Ts.", "pos")


@dataclass(frozen=True)
class Impedance:
    mass_kg: float = _p(0.8, "kg", "Target mass mb (Table 1).", "pos")
    damping_Ns_per_m: float = _p(5.0, "N s/m", "Target damping bb (Table 1).", "nonneg")
    stiffness_N_per_m: float = _p(1e5, "N/m", "Target stiffness kb (Table 1).", "pos")


@dataclass(frozen=True)
class SmcGains:
    lambda_Ns_per_m: float = _p(0.3, "N s/m", "Linear sliding gain lambda (S is in m/s).", "nonneg")
    gamma_N: float = _p(250.0, "N", "Switching gain gamma.", "nonneg")
    phi_m_per_s: float = _p(0.05, "m/s", "Boundary layer phi of sat(S/phi).", "pos")


@dataclass(frozen=True)
class Tuned:
    """The tuned set: keeps mb and kb, may retune bb and the gains (written by `python -m sim tune`)."""
    impedance_damping_Ns_per_m: float = _p(5.0, "N s/m", "Retuned target damping bb.", "nonneg")
    lambda_Ns_per_m: float = _p(0.3, "N s/m", "Tuned lambda.", "nonneg")
    gamma_N: float = _p(250.0, "N", "Tuned gamma.", "nonneg")
    phi_m_per_s: float = _p(0.05, "m/s", "Tuned phi.", "pos")
    observer_bandwidth_Hz: float = _p(300.0, "Hz", "Tuned observer bandwidth.", "pos")
    force_filter_Hz: float = _p(300.0, "Hz", "Tuned corner of the load-cell low-pass filter.", "pos")
    # The stage model the law and its observer are designed on, as factors of [stage] (the plant
    # side keeps [stage] itself): a robust design may model the stage away from its nominal, as
    # `python -m design tune-certified` does (design/certified_tuning.py).
    model_mass_factor: float = _p(1.0, "x [stage]", "Mass of the law's and observer's stage model, as a factor of "
                                  "stage.mass_kg.", "pos")
    model_damping_factor: float = _p(1.0, "x [stage]", "Damping of the law's and observer's stage model, as a factor "
                                     "of stage.damping_Ns_per_m.", "nonneg")
    model_stiffness_factor: float = _p(1.0, "x [stage]", "Stiffness of the law's and observer's stage model, as a factor "
                                       "of stage.stiffness_N_per_m.", "pos")


@dataclass(frozen=True)
class Controller:
    gain_set: str = _p("stage", "", "Which SMC gains and target impedance the design uses: stage (derived from [stage], "
                       "[sampling] and the working range by the rules of design/scaling.py; [impedance] and the gains "
                       "below are then not used), table1 (the paper's Table 1: [impedance], [smc_table1], [observer]) "
                       "or tuned ([tuned], with [impedance]'s mb and kb).", choices=GAIN_SETS)
    pid_gain_set: str = _p("stage", "", "Which PID gains the design uses: stage (derived from the stage, "
                           "design/scaling.py), robust ([pid], tuned on the paper stage's ensemble with the margin "
                           "constraint) or nominal ([pid_nominal], tuned on its nominal plant alone).",
                           choices=PID_GAIN_SETS)


@dataclass(frozen=True)
class Observer:
    bandwidth_Hz: float = _p(300.0, "Hz", "Observer bandwidth omega_o / 2 pi (table1 gain set).", "pos")
    pattern: str = _p("butterworth", "", "Pole pattern: butterworth or spread.", choices=("butterworth", "spread"))
    force_filter_Hz: float = _p(300.0, "Hz", "First-order low-pass on the load-cell force before the law uses it (table1 set).", "pos")


@dataclass(frozen=True)
class Pid:
    kp: float = _p(0.5, "", "Proportional gain on the position error (output is a displacement).", "nonneg")
    ki_per_s: float = _p(400.0, "1/s", "Integral gain.", "nonneg")
    kd_s: float = _p(0.0, "s", "Derivative gain.", "nonneg")
    derivative_filter_Hz: float = _p(1000.0, "Hz", "Corner of the first-order derivative filter.", "pos")


@dataclass(frozen=True)
class PidNominal:
    """The PID tuned on the nominal plant alone (before ensemble tuning), kept for comparison."""
    kp: float = _p(1.45623, "", "Proportional gain (pid_gain_set = nominal).", "nonneg")
    ki_per_s: float = _p(967.762, "1/s", "Integral gain (pid_gain_set = nominal).", "nonneg")
    kd_s: float = _p(1.53241e-06, "s", "Derivative gain (pid_gain_set = nominal).", "nonneg")
    derivative_filter_Hz: float = _p(506.047, "Hz", "Derivative-filter corner (pid_gain_set = nominal).", "pos")


@dataclass(frozen=True)
class HysteresisModel:
    orders: str = _p("validation", "", "How the identified PI model's orders are set: validation (chosen by "
                     "k-fold validation over blocks of the record) or fixed (the two numbers below).",
                     choices=("validation", "fixed"))
    play_operators: int = _p(10, "", "Play operators of the identified PI model (orders = fixed).", "int_pos")
    deadzone_operators: int = _p(4, "", "Dead zones per side of the identified PI model (orders = fixed).", "nonneg")


@dataclass(frozen=True)
class Actuator:
    dac_bits: int = _p(16, "bit", "DAC resolution.", "int_pos")
    dac_min_V: float = _p(-10.0, "V", "DAC output at code 0.", "finite")
    dac_max_V: float = _p(10.0, "V", "DAC full scale (code 2^bits, not reached).", "finite")
    amplifier_gain: float = _p(10.0, "V/V", "Piezo amplifier gain.", "pos")
    voltage_min_V: float = _p(-20.0, "V", "Lowest piezo voltage the controller may ask for.", "finite")
    voltage_max_V: float = _p(100.0, "V", "Highest piezo voltage the controller may ask for.", "finite")


@dataclass(frozen=True)
class Sensors:
    position_adc_bits: int = _p(16, "bit", "Position ADC resolution.", "int_pos")
    position_min_um: float = _p(-10.0, "um", "Position at ADC code 0.", "finite")
    position_max_um: float = _p(40.0, "um", "Position ADC full scale.", "finite")
    position_noise_nm: float = _p(2.0, "nm RMS", "Expected position noise (for the noise report).", "nonneg")
    force_adc_bits: int = _p(16, "bit", "Force ADC resolution.", "int_pos")
    force_min_N: float = _p(-2.0, "N", "Force at ADC code 0.", "finite")
    force_max_N: float = _p(8.0, "N", "Force ADC full scale.", "finite")


@dataclass(frozen=True)
class Ranges:
    position_min_um: float = _p(-5.0, "um", "Reference position range, low.", "finite")
    position_max_um: float = _p(30.0, "um", "Reference position range, high.", "finite")
    velocity_max_um_per_s: float = _p(2000.0, "um/s", "Largest |reference velocity|.", "pos")
    acceleration_max_m_per_s2: float = _p(1.0, "m/s^2", "Largest |reference acceleration|.", "pos")


@dataclass(frozen=True)
class Notch:
    """A second-order notch on both laws' displacement command, before the compensator (docs/laws.md, 5)."""
    centre_Hz: float = _p(0.0, "Hz", "Centre frequency of the notch; 0: no notch.", "nonneg")
    q: float = _p(2.0, "", "Quality factor: the notch's -3 dB width is centre_Hz / q.", "pos")
    depth_dB: float = _p(20.0, "dB", "Attenuation at the centre (about; exact for a narrow notch).", "pos")


@dataclass(frozen=True)
class FixedPoint:
    word_bits: int = _p(32, "bit", "Storage word of every signal, state and coefficient (16..32; int32 holds it).", "int_pos")
    range_margin: float = _p(2.0, "", "Headroom factor on every worst-case range when choosing a Q format.", "pos")
    sliding_limit_phi: float = _p(8.0, "phi", "S saturates at +- this many boundary layers (its declared range).", "pos")
    simulation_s: float = _p(2.0, "s", "Length of the table2 float run whose signal ranges are checked against the worst case (0: none).", "nonneg")


@dataclass(frozen=True)
class Spec:
    stage: Stage = field(default_factory=Stage)
    sampling: Sampling = field(default_factory=Sampling)
    impedance: Impedance = field(default_factory=Impedance)
    smc_table1: SmcGains = field(default_factory=SmcGains)
    tuned: Tuned = field(default_factory=Tuned)
    controller: Controller = field(default_factory=Controller)
    observer: Observer = field(default_factory=Observer)
    pid: Pid = field(default_factory=Pid)
    pid_nominal: PidNominal = field(default_factory=PidNominal)
    hysteresis_model: HysteresisModel = field(default_factory=HysteresisModel)
    actuator: Actuator = field(default_factory=Actuator)
    sensors: Sensors = field(default_factory=Sensors)
    ranges: Ranges = field(default_factory=Ranges)
    notch: Notch = field(default_factory=Notch)
    fixed_point: FixedPoint = field(default_factory=FixedPoint)
    uncertainty: Uncertainty = field(default_factory=Uncertainty)

    def replace(self, **sections: dict) -> "Spec":
        """A copy with some keys changed; the cross-key checks of `load_spec` run again.

        Parameters
        ----------
        **sections : dict
            Section name -> {key: value}, e.g. ``pid={"kp": 1.0}`` (units as in the schema).

        Returns
        -------
        Spec
            The new spec; SpecError if the cross-key checks fail.
        """
        new = replace_sections(self, **sections)
        _check_consistency(new, "<replace>")
        return new

    @property
    def pid_gains(self) -> Pid | PidNominal:
        """The PID gain set that `controller.pid_gain_set` selects: [pid] (robust), [pid_nominal] or the stage's."""
        if self.controller.pid_gain_set == "stage":
            return Pid(**self.stage_gains["pid"])
        return self.pid_nominal if self.controller.pid_gain_set == "nominal" else self.pid

    @property
    def stage_gains(self) -> dict:
        """The "stage" gain sets of this spec's stage (`design.scaling.stage_gains`, SI units)."""
        st = self.stage
        return stage_gains(st.mass_kg, st.damping_Ns_per_m, st.stiffness_N_per_m, self.sampling.sample_time_s,
                           (st.working_max_um - st.working_min_um) * 1e-6)


def load_spec(path: str | Path) -> Spec:
    """Load and validate a spec; a bare name is looked up in design/specs/.

    Parameters
    ----------
    path : str or Path
        Spec TOML file, or a bare name such as "default".

    Returns
    -------
    Spec
        The spec; SpecError names the file and key of any bad value.
    """
    path = Path(path)
    if not path.exists() and not path.suffix and (SPEC_DIR / f"{path}.toml").exists():
        path = SPEC_DIR / f"{path}.toml"
    spec = load_sections(path, Spec, SpecError, "spec")
    _check_consistency(spec, path)
    return spec


def _check_consistency(s: Spec, path) -> None:
    def need(ok, key, message):
        if not ok:
            raise SpecError(f"{path}: '{key}' {message}")

    pairs = [("actuator", "dac_min_V", "dac_max_V"), ("actuator", "voltage_min_V", "voltage_max_V"),
             ("sensors", "position_min_um", "position_max_um"), ("sensors", "force_min_N", "force_max_N"),
             ("ranges", "position_min_um", "position_max_um"), ("stage", "working_min_um", "working_max_um")]
    for section, low, high in pairs:
        lo, hi = getattr(getattr(s, section), low), getattr(getattr(s, section), high)
        need(lo < hi, f"{section}.{high}", f"must be above {section}.{low} (inverted range {lo} .. {hi})")
    for section, bits in (("actuator", "dac_bits"), ("sensors", "position_adc_bits"), ("sensors", "force_adc_bits")):
        need(getattr(getattr(s, section), bits) <= 16, f"{section}.{bits}", "must be at most 16 (codes are uint16)")
    _check_stage_travel(s, need)
    need(8 <= s.fixed_point.word_bits <= 32, "fixed_point.word_bits", "must be between 8 and 32")
    need(s.fixed_point.range_margin >= 1.0, "fixed_point.range_margin", "must be at least 1")
    nyquist = 0.5 / s.sampling.sample_time_s
    for key, hz in (("observer.bandwidth_Hz", s.observer.bandwidth_Hz), ("tuned.observer_bandwidth_Hz", s.tuned.observer_bandwidth_Hz),
                    ("pid.derivative_filter_Hz", s.pid.derivative_filter_Hz),
                    ("pid_nominal.derivative_filter_Hz", s.pid_nominal.derivative_filter_Hz),
                    ("observer.force_filter_Hz", s.observer.force_filter_Hz),
                    ("tuned.force_filter_Hz", s.tuned.force_filter_Hz)):
        need(hz < 0.4 * nyquist, key, f"must be below 0.4 x Nyquist = {0.4 * nyquist:g} Hz for Ts = {s.sampling.sample_time_s} s")
    check_uncertainty(s.uncertainty, path)
    need(s.notch.centre_Hz < 0.9 * nyquist, "notch.centre_Hz", f"must be below 0.9 x Nyquist = {0.9 * nyquist:g} Hz")


def _check_stage_travel(s: Spec, need) -> None:
    """The working range lies within the travel, the declared position range and the position ADC's span."""
    st, lo, hi = s.stage, s.stage.working_min_um, s.stage.working_max_um
    need(hi <= st.travel_um, "stage.working_max_um",
         f"({hi:g} um) is beyond the stage's travel, stage.travel_um = {st.travel_um:g} um")
    need(s.ranges.position_min_um <= lo and hi <= s.ranges.position_max_um, "stage.working_min_um",
         f".. working_max_um ({lo:g} .. {hi:g} um) must lie within ranges.position_min_um .. position_max_um "
         f"({s.ranges.position_min_um:g} .. {s.ranges.position_max_um:g} um)")
    need(s.sensors.position_min_um <= lo and hi <= s.sensors.position_max_um, "stage.working_min_um",
         f".. working_max_um ({lo:g} .. {hi:g} um) must lie within the position ADC's span, sensors.position_min_um "
         f".. position_max_um ({s.sensors.position_min_um:g} .. {s.sensors.position_max_um:g} um)")


SPEC_INTRO = [
    "Generated by `python -m design schema` from `design/spec.py`; a test keeps this file in step.",
    "",
    "A design spec is a TOML file with the sections below, loaded as strictly as a scenario",
    '(`extends = "defaults"` or `extends = "other.toml"` to state only what differs).',
]


def spec_markdown() -> str:
    """The spec schema as markdown (docs/spec-schema.md).

    Returns
    -------
    str
        Markdown: one table per section with each key's unit, default and meaning.
    """
    return schema_markdown(Spec, "Design spec schema", SPEC_INTRO)


SECTIONS = sections_of(Spec)
