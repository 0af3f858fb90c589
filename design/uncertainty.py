"""The uncertainty a design must hold, as the spec declares it, and the corner plants it spans.

The spec's `[uncertainty]` section (`Uncertainty`) declares ranges, not draws: the stage's m, b
and k as factors of the spec's [stage], the actuator's incremental gain behind the compensator,
the load cell's contact stiffness, the DAC delay, the amplifier's and the position sensor's
first-order corners, and a resonance band (a second structural mode anywhere in a frequency
range, up to a modal gain, down to a damping ratio). `corners` turns them into the corner plants
the certificate (design/certify.py) checks: every end of every range, in free motion and in
contact with either contact stiffness, without the mode and with it at the band's largest gain
and smallest damping on a frequency grid across the band.

The grid: the worst mode frequency is where the loop's phase at the mode is worst, and that
phase moves with the delay's phase (360 deg x f x delay x Ts), far more slowly than the mode's
own width; so a grid step of `mode_grid_step_Hz` (default 100 Hz) brackets it, and a test checks
that a grid four times finer finds no corner worse by more than 0.01 in disk margin.
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

from design.errors import SpecError
from design.toml_schema import param as _p


@dataclass(frozen=True)
class Uncertainty:
    mass_factor: tuple = _p((0.7, 1.3), "x [stage]", "Moving mass m: lowest and highest, as factors of stage.mass_kg.", "pos")
    damping_factor: tuple = _p((0.1, 2.0), "x [stage]", "Viscous damping b: lowest and highest, as factors of "
                               "stage.damping_Ns_per_m.", "pos")
    stiffness_factor: tuple = _p((0.8, 1.2), "x [stage]", "Stiffness k: lowest and highest, as factors of "
                                 "stage.stiffness_N_per_m.", "pos")
    actuator_gain: tuple = _p((0.79, 1.33), "m/m", "Incremental actuator gain behind the inverse PI model (the stroke's "
                              "ratio to the identified one, with its thermal change): lowest and highest.", "pos")
    contact_stiffness_N_per_m: tuple = _p((3e4, 3e5), "N/m", "Load-cell contact stiffness kc: lowest and highest "
                                          "(the stage's stiffness in contact is k + kc).", "pos")
    contact_damping_Ns_per_m: float = _p(20.0, "N s/m", "Load-cell contact damping (added to b in contact).", "nonneg")
    dac_delay_samples: tuple = _p((0.0, 1.0), "samples", "DAC delay after the sampling instant: shortest and longest "
                                  "(at most 2).", "nonneg")
    amplifier_bandwidth_Hz: tuple = _p((1000.0, 10000.0), "Hz", "Amplifier first-order corner: lowest and highest "
                                       "(0: ideal).", "nonneg")
    sensor_bandwidth_Hz: tuple = _p((0.0, 0.0), "Hz", "Position sensor first-order corner: lowest and highest "
                                    "(0: ideal).", "nonneg")
    mode_frequency_Hz: tuple = _p((1500.0, 4000.0), "Hz", "Resonance band: the second structural mode's lowest and "
                                  "highest natural frequency.", "pos")
    mode_gain_max: float = _p(0.05, "m/m", "Resonance band: the mode's largest modal gain (0: no mode).", "nonneg")
    mode_damping_min: float = _p(0.01, "", "Resonance band: the mode's smallest damping ratio.", "pos")
    mode_grid_step_Hz: float = _p(100.0, "Hz", "Step of the frequency grid across the resonance band.", "pos")
    min_disk_margin: float = _p(0.67, "", "Smallest symmetric disk margin alpha the design must have at every corner "
                                "(0.67: +-6 dB and +-37 deg at once).", "pos")


PAIRS = ("mass_factor", "damping_factor", "stiffness_factor", "actuator_gain", "contact_stiffness_N_per_m",
         "dac_delay_samples", "amplifier_bandwidth_Hz", "sensor_bandwidth_Hz", "mode_frequency_Hz")


def check_uncertainty(u: Uncertainty, path) -> None:
    """The cross-key checks of the `[uncertainty]` section (SpecError naming the key).

    Parameters
    ----------
    u : Uncertainty
        The section as loaded.
    path : str or Path
        The spec file, named in the message.

    Returns
    -------
    None
        Raises SpecError for a range that is not (low, high), a delay above 2 samples, a mode
        damping ratio of 1 or more, or a disk margin outside (0, 2).
    """
    for key in PAIRS:
        pair = getattr(u, key)
        if len(pair) != 2 or not pair[0] <= pair[1]:
            raise SpecError(f"{path}: 'uncertainty.{key}' must be [low, high] with low <= high, got {list(pair)}")
    if u.dac_delay_samples[1] > 2.0:
        raise SpecError(f"{path}: 'uncertainty.dac_delay_samples' must be at most 2 samples, got {list(u.dac_delay_samples)}")
    if not u.mode_damping_min < 1.0:
        raise SpecError(f"{path}: 'uncertainty.mode_damping_min' must be below 1, got {u.mode_damping_min}")
    if not u.min_disk_margin < 2.0:
        raise SpecError(f"{path}: 'uncertainty.min_disk_margin' must be below 2 (alpha = 2 is an infinite gain margin), "
                        f"got {u.min_disk_margin}")


@dataclass(frozen=True)
class Corner:
    """One corner plant of the declared uncertainty (SI units).

    Attributes
    ----------
    m, b, k : float
        The stage's mass (kg), damping (N s/m) and stiffness (N/m), without the load cell.
    gain : float
        Actuator gain behind the compensator (m/m).
    kc, bc : float
        Contact stiffness (N/m) and damping (N s/m); kc = 0: free motion.
    dac_delay_samples : float
        DAC delay (samples).
    amplifier_bandwidth_Hz, sensor_bandwidth_Hz : float
        First-order corners (Hz; 0: ideal).
    mode_frequency_Hz, mode_gain, mode_damping : float
        The second mode (Hz, m/m, 1); gain 0: none.
    """
    m: float
    b: float
    k: float
    gain: float
    kc: float
    bc: float
    dac_delay_samples: float
    amplifier_bandwidth_Hz: float
    sensor_bandwidth_Hz: float
    mode_frequency_Hz: float
    mode_gain: float
    mode_damping: float

    @property
    def name(self) -> str:
        """A short text naming the corner, as the refusal and the doc table show it."""
        contact = f"contact kc {self.kc:.3g} N/m" if self.kc else "free"
        mode = (f"mode {self.mode_frequency_Hz:.4g} Hz gain {self.mode_gain:g} zeta {self.mode_damping:g}"
                if self.mode_gain else "no mode")
        amp = f"amplifier {self.amplifier_bandwidth_Hz:g} Hz" if self.amplifier_bandwidth_Hz else "ideal amplifier"
        sensor = f"sensor {self.sensor_bandwidth_Hz:g} Hz" if self.sensor_bandwidth_Hz else "ideal sensor"
        return (f"m {self.m:.4g} kg, b {self.b:.4g} N s/m, k {self.k:.4g} N/m, gain {self.gain:g}, {contact}, "
                f"delay {self.dac_delay_samples:g} samples, {amp}, {sensor}, {mode}")

    def to_dict(self) -> dict:
        """The corner's parameters, JSON-ready.

        Returns
        -------
        dict
            m (kg), b (N s/m), k (N/m), gain (m/m), kc (N/m), bc (N s/m), dac_delay_samples,
            amplifier_bandwidth_Hz, sensor_bandwidth_Hz, mode_frequency_Hz (Hz), mode_gain (m/m),
            mode_damping (1).
        """
        return {name: getattr(self, name) for name in self.__dataclass_fields__}


def mode_grid(u: Uncertainty, step_Hz: float | None = None) -> list[float]:
    """The frequencies of the resonance band's grid: both ends and equal steps between.

    Parameters
    ----------
    u : Uncertainty
        The declared uncertainty.
    step_Hz : float, optional
        The largest step (Hz); `u.mode_grid_step_Hz` if None.

    Returns
    -------
    list of float
        Frequencies (Hz), ascending, the band's ends included; one if the band is a point.
    """
    low, high = u.mode_frequency_Hz
    step = u.mode_grid_step_Hz if step_Hz is None else step_Hz
    n = max(1, math.ceil((high - low) / step - 1e-9))
    return [low] if high == low else [low + (high - low) * i / n for i in range(n + 1)]


def _ends(pair: tuple) -> tuple:
    return tuple(sorted(set(pair)))


def corners(stage, u: Uncertainty, mode_step_Hz: float | None = None) -> list[Corner]:
    """Every corner plant of the declared uncertainty.

    The ends of m, b, k (factors of the spec's stage), of the actuator gain, the DAC delay and
    the amplifier's and sensor's corners; free motion and contact at either end of kc; no mode,
    and the mode at `mode_gain_max` and `mode_damping_min` at each frequency of `mode_grid`.

    Parameters
    ----------
    stage : object
        The spec's nominal stage: mass_kg (kg), damping_Ns_per_m (N s/m), stiffness_N_per_m (N/m).
    u : Uncertainty
        The declared uncertainty.
    mode_step_Hz : float, optional
        Grid step across the resonance band (Hz); `u.mode_grid_step_Hz` if None.

    Returns
    -------
    list of Corner
        In a fixed order (the product of the axes above, in that order).
    """
    masses = [stage.mass_kg * f for f in _ends(u.mass_factor)]
    dampings = [stage.damping_Ns_per_m * f for f in _ends(u.damping_factor)]
    stiffnesses = [stage.stiffness_N_per_m * f for f in _ends(u.stiffness_factor)]
    contacts = [0.0, *_ends(u.contact_stiffness_N_per_m)]
    modes = [(0.0, 0.0)] + ([(hz, u.mode_gain_max) for hz in mode_grid(u, mode_step_Hz)] if u.mode_gain_max else [])
    out = []
    for m, b, k, gain, kc, delay, amp, sensor, (hz, mode_gain) in itertools.product(
            masses, dampings, stiffnesses, _ends(u.actuator_gain), contacts, _ends(u.dac_delay_samples),
            _ends(u.amplifier_bandwidth_Hz), _ends(u.sensor_bandwidth_Hz), modes):
        out.append(Corner(m=m, b=b, k=k, gain=gain, kc=kc, bc=u.contact_damping_Ns_per_m if kc else 0.0,
                          dac_delay_samples=delay, amplifier_bandwidth_Hz=amp, sensor_bandwidth_Hz=sensor,
                          mode_frequency_Hz=hz, mode_gain=mode_gain, mode_damping=u.mode_damping_min if mode_gain else 0.02))
    return out
