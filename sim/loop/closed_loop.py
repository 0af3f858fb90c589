"""Closed-loop harness: the float plant against any controller with the firmware's interface.

Timing, per sample k at t_k = k Ts: the ADCs sample the plant at t_k; the controller computes
the DAC code from those codes and the reference at t_k; the DAC holds that code over
[t_k, t_k+1). (Computation time is taken as negligible against Ts, as on the target.)

A controller is any object with `reset()` and `step(pos_code, force_code, xd, vd, ad) -> code`
and the attributes `u`, `s` and `p_est` (recorded each sample).
"""
from __future__ import annotations

import math
import sys
import time

import numpy as np
from numba import njit
from scipy.signal import cont2discrete

from design.errors import ScenarioError
from design.typed import Design, typed_design
from sim.plant.model import Plant
from sim.plant.scenario import Scenario
from sim.plant.signals import reference, sample_times

SIGNALS = ("time", "xd", "vd", "ad", "position", "velocity", "contact_force", "temperature",
           "pos_code", "force_code", "dac_code", "volts", "u", "s", "p_est")


class Progress:
    """A one-line progress bar on stderr for runs longer than a few seconds."""

    def __init__(self, total: int, label: str, enabled: bool = True, min_seconds: float = 3.0):
        self.total, self.label, self.enabled = total, label, enabled
        self.start = time.perf_counter()
        self.min_seconds = min_seconds
        self.shown = False
        self.next = max(1, total // 100)

    def update(self, done: int) -> None:
        if not self.enabled or done < self.next:
            return
        self.next = done + max(1, self.total // 100)
        elapsed = time.perf_counter() - self.start
        if elapsed < self.min_seconds and not self.shown:
            return
        self.shown = True
        frac = done / self.total
        eta = elapsed / frac * (1 - frac) if frac > 0 else 0.0
        bar = "#" * int(30 * frac)
        print(f"\r  {self.label} [{bar:<30}] {100 * frac:5.1f}%  {elapsed:6.1f} s, {eta:5.1f} s left",
              end="", file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.shown:
            print(file=sys.stderr, flush=True)


# The converters a design is made for, against the scenario's signal chain: (what, the design's
# converter and field, the scenario's [signal_chain] key, the factor from the scenario's unit
# to SI, the unit). Bits compare exactly, reals to a relative 1e-12.
_CONVERTERS = (
    ("DAC bits", "dac", "bits", "dac_bits", None, "bit"),
    ("DAC min", "dac", "min", "dac_min_V", 1.0, "V"),
    ("DAC max", "dac", "max", "dac_max_V", 1.0, "V"),
    ("amplifier gain", None, "amplifier_gain", "amplifier_gain", 1.0, "V/V"),
    ("position ADC bits", "position_adc", "bits", "position_adc_bits", None, "bit"),
    ("position ADC min", "position_adc", "min", "position_min_um", 1e-6, "um"),
    ("position ADC max", "position_adc", "max", "position_max_um", 1e-6, "um"),
    ("force ADC bits", "force_adc", "bits", "force_adc_bits", None, "bit"),
    ("force ADC min", "force_adc", "min", "force_min_N", 1.0, "N"),
    ("force ADC max", "force_adc", "max", "force_max_N", 1.0, "N"),
)
REL_TOL = 1e-12


def _same(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=REL_TOL, abs_tol=0.0)


def _mismatches(design: Design, scenario: Scenario) -> list[tuple]:
    """(what, the design's value in the scenario's unit, the scenario's key, its value, unit, SI value)."""
    differ = []
    if not _same(design.sample_time_s, scenario.run.sample_time_s):
        differ.append(("sample time", design.sample_time_s, "run.sample_time_s", scenario.run.sample_time_s, "s",
                       design.sample_time_s))
    conv, chain = design.converters, scenario.signal_chain
    for what, part, name, key, to_si, unit in _CONVERTERS:
        mine, theirs = getattr(getattr(conv, part) if part else conv, name), getattr(chain, key)
        if to_si is None and int(mine) != int(theirs):
            differ.append((what, int(mine), f"signal_chain.{key}", theirs, unit, int(mine)))
        elif to_si is not None and not _same(mine, theirs * to_si):
            differ.append((what, mine / to_si, f"signal_chain.{key}", theirs, unit, mine))
    return differ


def check_design_scenario(design: Design, scenario: Scenario) -> None:
    """Stop a closed loop whose design was made for another sample time or other converters.

    Every closed loop goes through here (`start_loop`, which `run_closed_loop` and
    `sim.loop.fast_loop.run_firmware_loop` call; so `python -m sim run`, `sim campaign` and
    `sim report` do): a design's gains, observer and fixed-point formats hold only at its own
    sample time and on its own DAC, amplifier gain and ADCs, so a run on others is an error,
    not a silently worse result. Reals agree to a relative 1e-12 (design.json is SI, the
    scenario in its keys' units), bits exactly. The amplifier's saturation and the design's
    voltage limits may differ (the design asks for at most its own range).

    Parameters
    ----------
    design : Design
        The design (design.json).
    scenario : Scenario
        The scenario it is to run on.

    Raises
    ------
    ScenarioError
        Naming every value that differs, the design's and the scenario's, and what to do.
    """
    differ = _mismatches(typed_design(design), scenario)
    if differ:
        parts = [f"{what}: design {mine!r} {unit}, scenario {key} = {theirs!r} {unit}"
                 for what, mine, key, theirs, unit, _ in differ]
        raise ScenarioError(
            f"the design and scenario '{scenario.run.name}' disagree: {'; '.join(parts)}. A design runs only at "
            "the sample time and on the converters it was made for: make a design for the scenario's values "
            "(spec [sampling] sample_time_s, [actuator], [sensors]), or run this design on a scenario with its "
            "values ([run] sample_time_s, [signal_chain])")


def outside_declared_uncertainty(design: Design, scenario: Scenario) -> list[str]:
    """Where a scenario's plant lies outside the uncertainty its design was certified for.

    The certificate's corners (design.json `certificate`) span the spec's declared
    [uncertainty]: a run on a stage beyond them is outside what the certificate says, so it
    deserves a word, not an error (a user may mean to test that). Compared: the stage's m, b and
    k, the contact stiffness (when the load is on), the DAC delay, the amplifier's and the
    sensor's corners (an ideal one, 0, lags less than any declared corner and is not counted),
    and the second mode (frequency, gain, damping) when the scenario has one.

    Parameters
    ----------
    design : Design
        The design (design.json); one without a certificate gives no warning.
    scenario : Scenario
        The scenario it is to run on.

    Returns
    -------
    list of str
        One line per parameter outside, naming it, the scenario's value and the declared range.
    """
    certificate = typed_design(design).certificate
    if not certificate:
        return []
    rows = [dict(zip(certificate["corner_keys"], corner)) for corner in certificate["corners"]]
    span = lambda key, among=rows: (min(r[key] for r in among), max(r[key] for r in among))
    st, chain, mode = scenario.stage, scenario.signal_chain, scenario.second_mode
    checks = [("stage.mass_kg", st.mass_kg, span("m"), " kg"), ("stage.damping_Ns_per_m", st.damping_Ns_per_m, span("b"), " N s/m"),
              ("stage.stiffness_N_per_m", st.stiffness_N_per_m, span("k"), " N/m"),
              ("signal_chain.dac_delay_samples", chain.dac_delay_samples, span("dac_delay_samples"), " samples")]
    in_contact = [r for r in rows if r["kc"] > 0]
    if scenario.load.enabled and in_contact:
        checks.append(("load.stiffness_N_per_m", scenario.load.stiffness_N_per_m, span("kc", in_contact), " N/m"))
    for key, value, corner_key in (("signal_chain.amplifier_bandwidth_Hz", chain.amplifier_bandwidth_Hz, "amplifier_bandwidth_Hz"),
                                   ("signal_chain.position_sensor_bandwidth_Hz", chain.position_sensor_bandwidth_Hz,
                                    "sensor_bandwidth_Hz")):
        lowest = min(r[corner_key] for r in rows)
        if value > 0 and lowest > 0:  # only a slower corner than every declared one lags more
            checks.append((key, value, (lowest, math.inf), " Hz"))
    with_mode = [r for r in rows if r["mode_gain"] > 0]
    if mode.modal_gain > 0:
        if not with_mode:
            checks.append(("second_mode.modal_gain", mode.modal_gain, (0.0, 0.0), ""))
        else:
            checks += [("second_mode.frequency_Hz", mode.frequency_Hz, span("mode_frequency_Hz", with_mode), " Hz"),
                       ("second_mode.modal_gain", mode.modal_gain, (0.0, span("mode_gain", with_mode)[1]), ""),
                       ("second_mode.damping_ratio", mode.damping_ratio, (span("mode_damping", with_mode)[0], math.inf), "")]
    slack = 1e-9  # a corner is a product (0.7 x 2.17 kg): the scenario's 1.519 may sit an ulp beyond it
    return [f"scenario '{scenario.run.name}': {key} = {value:g}{unit} lies outside the design's declared uncertainty "
            f"[{lo:g}, {hi:g}]{unit}: its certificate does not cover this plant (widen the spec's [uncertainty] and "
            "design again)"
            for key, value, (lo, hi), unit in checks
            if value < lo - slack * abs(lo) or value > hi + slack * abs(hi)]


def scenario_for_design(scenario: Scenario, design: Design) -> Scenario:
    """The scenario at the design's sample time and with its converters (values that agree kept).

    For the callers that run a design on a built-in scenario on purpose, whatever sample time
    or converters the design was made for (`sim.loop.ranges`, the verification's vectors):
    the scenario's plant and reference, at the design's rate and through its converters.
    """
    run, chain = {}, {}
    for _, mine, key, _, _, _ in _mismatches(typed_design(design), scenario):
        section, name = key.split(".")
        (run if section == "run" else chain)[name] = mine
    return scenario.replace(run=run, signal_chain=chain) if run or chain else scenario


def start_loop(scenario: Scenario, controller) -> Plant:
    """Set up a closed loop: the design check (`check_design_scenario`, for a controller with a
    `design`), the plant, the controller's reset. Both loops start here."""
    design = getattr(controller, "design", None)
    if design is not None:
        check_design_scenario(design, scenario)
    plant = Plant(scenario)
    controller.reset()
    return plant


def run_closed_loop(scenario: Scenario, controller, progress: bool = True, label: str = "",
                    stop_beyond_m: float | None = None, settle_s: float = 0.5) -> dict:
    """Run the whole scenario in closed loop; returns every signal per sample (SI units).

    Parameters
    ----------
    scenario : Scenario
        The plant, the reference and the run's length.
    controller : object
        Has `reset()`, `step(pos_code, force_code, xd, vd, ad) -> dac_code` (references in m,
        m/s, m/s^2) and the attributes `u`, `s`, `p_est`; it is reset first.
    progress : bool
        Show a progress bar on stderr once the run has taken 3 s.
    label : str
        The bar's label; the scenario's name if empty.
    stop_beyond_m : float, optional
        Stop the run after the first sample at or after `settle_s` whose |position - xd|
        exceeds this (m) or is not finite, as `sim.loop.fast_loop.run_firmware_loop` does: a
        campaign's divergence limit. None (default): run to the end.
    settle_s : float
        Start of the window `stop_beyond_m` watches (s).

    Returns
    -------
    dict of str to numpy.ndarray
        One entry per sample: time (s), xd (m), vd (m/s), ad (m/s^2), position (m), velocity
        (m/s), contact_force (N), temperature (degC), pos_code, force_code, dac_code (codes),
        volts (V), and the controller's u (N), s (its unit: m/s for the SMC's S, m s for the
        PID's integral) and p_est (N). A stopped run's signals end at the sample that stopped
        it; up to there they are the full run's, sample for sample.
    """
    plant = start_loop(scenario, controller)
    t = sample_times(scenario)
    xd, vd, ad = reference(scenario, t)
    n = len(t)
    rec = {name: np.zeros(n) for name in SIGNALS}
    rec["time"], rec["xd"], rec["vd"], rec["ad"] = t, xd, vd, ad
    bar = Progress(n, label or scenario.run.name, progress)
    xd_l, vd_l, ad_l = xd.tolist(), vd.tolist(), ad.tolist()
    position, velocity, force, temp, volts, u, s, p_est = ([0.0] * n for _ in range(8))
    pos_codes, force_codes, dac_codes = [0] * n, [0] * n, [0] * n
    limit = math.inf if stop_beyond_m is None else float(stop_beyond_m)
    settle_k = int(np.searchsorted(t, settle_s, side="left"))
    done = n
    for k in range(n):
        position[k], velocity[k], force[k] = plant.position, plant.velocity, plant.contact_force
        temp[k] = plant.temperature_now()
        pos_code, force_code = plant.measure()
        dac = controller.step(pos_code, force_code, xd_l[k], vd_l[k], ad_l[k])
        volts[k] = plant.apply(dac)
        pos_codes[k], force_codes[k], dac_codes[k] = pos_code, force_code, dac
        u[k], s[k], p_est[k] = controller.u, controller.s, controller.p_est
        if k % 1000 == 0:
            bar.update(k)
        if limit < math.inf and k >= settle_k and not abs(position[k] - xd_l[k]) <= limit:  # beyond, or not finite
            done = k + 1
            break
    bar.close()
    for name in ("time", "xd", "vd", "ad"):
        rec[name] = rec[name][:done]
    for name, values in (("position", position), ("velocity", velocity), ("contact_force", force),
                         ("temperature", temp), ("volts", volts), ("u", u), ("s", s), ("p_est", p_est)):
        rec[name] = np.array(values[:done])
    for name, values in (("pos_code", pos_codes), ("force_code", force_codes), ("dac_code", dac_codes)):
        rec[name] = np.array(values[:done], dtype=np.int64)
    return rec


def target_impedance_deflection(run: dict, mb: float, bb: float, kb: float) -> np.ndarray:
    """x~ that the target impedance mb x~'' + bb x~' + kb x~ = -Fe prescribes for the measured Fe."""

    ts = run["time"][1] - run["time"][0]
    a = np.array([[0.0, 1.0], [-kb / mb, -bb / mb]])  # state-space: no badly scaled polynomials
    b = np.array([[0.0], [-1.0 / mb]])
    ad, bd, _, _, _ = cont2discrete((a, b, np.array([[1.0, 0.0]]), np.zeros((1, 1))), ts, method="zoh")
    return _zoh_position(ad, bd[:, 0], np.asarray(run["contact_force"], dtype=float))


@njit(cache=True)
def _zoh_position(ad, bd, force):
    """scipy's dlsim recursion x[k+1] = Ad x[k] + Bd Fe[k], y[k] = x[k][0], x[0] = 0, compiled
    (dlsim's Python loop took about 10 s of a 75 s run's metrics)."""
    y = np.empty(force.shape[0])
    x0 = x1 = 0.0
    for k in range(force.shape[0]):
        y[k] = x0
        x0, x1 = ad[0, 0] * x0 + ad[0, 1] * x1 + bd[0] * force[k], ad[1, 0] * x0 + ad[1, 1] * x1 + bd[1] * force[k]
    return y


def metrics(run: dict, design: Design, settle_s: float = 0.5) -> dict:
    """Table 2 figures and more, in micrometres and newtons, after `settle_s`.

    Parameters
    ----------
    run : dict
        A closed-loop run (`run_closed_loop`).
    design : Design
        The design it ran (its impedance and voltage limits are used).
    settle_s : float
        Samples before this time (s) are left out.

    Returns
    -------
    dict
        e_max_um, rms_um and their free-motion figures (um), the impedance-realisation RMS and
        max (um), peak_contact_force_N (N), contact_fraction and voltage_saturated_fraction (0..1),
        and settle_s (s).
    """
    design = typed_design(design)
    keep = run["time"] >= settle_s
    err = (run["position"] - run["xd"])[keep]
    contact = (run["contact_force"] > 0)[keep]
    imp, conv = design.impedance, design.converters
    deflection = target_impedance_deflection(run, imp.mb, imp.bb, imp.kb)[keep]
    realisation = err - deflection
    um = 1e6
    rms = lambda a: float(np.sqrt(np.mean(a**2))) if a.size else 0.0  # noqa: E731
    return {
        "e_max_um": float(np.max(np.abs(err)) * um),
        "rms_um": rms(err) * um,
        "free_motion_rms_um": rms(err[~contact]) * um,
        "free_motion_e_max_um": float(np.max(np.abs(err[~contact])) * um) if (~contact).any() else 0.0,
        "peak_contact_force_N": float(np.max(run["contact_force"][keep])),
        "contact_fraction": float(np.mean(contact)),
        "impedance_realisation_rms_um": rms(realisation[contact]) * um,
        "impedance_realisation_max_um": float(np.max(np.abs(realisation[contact])) * um) if contact.any() else 0.0,
        # within 10 mV (a few DAC codes) of a voltage limit counts as saturated
        "voltage_saturated_fraction": float(np.mean((run["volts"] <= conv.voltage_min_V + 0.01)
                                                    | (run["volts"] >= conv.voltage_max_V - 0.01))),
        "settle_s": settle_s,
    }
