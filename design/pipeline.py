"""Spec + identified PI model -> design artefact (design.json): everything codegen and sim need."""
from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path

from design.certify import certify as certify_design
from design.certify import check_certificate
from design.errors import DesignError
from design.fixed_point import design_fixed_point
from design.laws import displacement_range, impedance_facts, notch_coefficients
from design.observer import design_observer, observer_report
from design.pi_model import PIModel
from design.provenance import derived_from
from design.spec import Spec
from design.typed import Design, load_design

SCHEMA = "piezo-fw/design/1"


def build_design(spec: Spec, pi_model: PIModel, fixed_point: bool = True,
                 simulate: Callable[[Design, float], dict[str, float]] | None = None,
                 certify: bool = False, allow_uncertified: bool = False) -> Design:
    """The design for the spec's gain sets (SMC: table1 or tuned; PID: robust or nominal), with its fixed-point numbers.

    Parameters
    ----------
    spec : Spec
        The design spec (`design.spec.load_spec`).
    pi_model : PIModel
        The identified hysteresis model (`python -m design identify`).
    fixed_point : bool
        Also choose the fixed-point formats (the `fixed_point` section).
    simulate : callable (design, seconds) -> {class: magnitude}, optional
        Measures the largest magnitude of each fixed-point class in a float closed-loop run of
        `seconds` s (SI units) of the float design (a `Design` without `fixed_point`). Needed when the spec's `fixed_point.simulation_s` is above 0;
        `sim.loop.ranges.simulated_ranges` is the one on the reference plant.
    certify : bool
        Compute both laws' margins at every corner of the spec's [uncertainty]
        (design/certify.py) into `certificate`, and refuse (DesignError naming the law, the
        corner and the margin) a design whose disk margin falls below
        `uncertainty.min_disk_margin` anywhere.
    allow_uncertified : bool
        With `certify`, build such a design anyway; its certificate says so
        (`certificate.built_uncertified`), and so does the generated header.

    Returns
    -------
    Design
        The typed design (`design.typed.Design`; design.json's content is its `to_dict()`), SI
        units throughout; `fixed_point` is None when `fixed_point` is False.

    Notes
    -----
    Every real is computed by machine-independent operations (`design.numerics`), so the same
    spec and model give the same design on every machine (docs/fixed-point.md, "Canonical design
    numbers"). The sections are assembled as design.json's dict and typed once, at the end.
    """
    design = _float_design(spec, pi_model)
    seconds = spec.fixed_point.simulation_s
    if fixed_point and seconds > 0 and simulate is None:  # before the certificate: the cheap refusal first
        raise DesignError(f"the spec asks for {seconds:g} s of simulated ranges (fixed_point.simulation_s): "
                          "build it with `python -m sim design`, which runs the plant, or set simulation_s = 0")
    if certify:
        certificate = certify_design(design, spec.stage, spec.uncertainty)  # certify.py takes the dict (being reworked)
        certified = all(law["certified"] for law in certificate["laws"].values())
        if not certified and not allow_uncertified:
            check_certificate(certificate)
        design["certificate"] = {**certificate, "certified": certified, "built_uncertified": not certified}
    if fixed_point:
        float_design = Design.from_dict(design, fixed_point_required=False)
        simulated = simulate(float_design, seconds) if seconds > 0 else None
        if simulated:
            check_simulated_position(float_design, simulated)
            check_simulated_travel(simulated, spec.stage.travel_um * 1e-6)
        design["fixed_point"] = design_fixed_point(float_design, spec.fixed_point, simulated)
        design["derived_from"] = derived_from(design)  # codegen refuses the design if a field is edited later
    if "certificate" in design:  # last in design.json: the float design's keys keep their order
        design["certificate"] = design.pop("certificate")
    return Design.from_dict(design, fixed_point_required=fixed_point)


def check_simulated_position(design: Design, simulated: dict[str, float]) -> None:
    """Refuse a design whose simulated run leaves the position sensor's span.

    A stage that moves beyond what its ADC can read (a spec's stage or PI model that is not the
    stage's, say) gives firmware whose feedback saturates; nothing downstream would say so.

    Parameters
    ----------
    design : Design
        The float design (`converters.position_adc`: min and max, m).
    simulated : dict of str to float
        Largest magnitudes of the simulated run (`position`: |x^|, m).

    Raises
    ------
    DesignError
        |x^| beyond the larger magnitude of the ADC's ends, with both figures in um.
    """
    adc = design.converters.position_adc
    reach, seen = max(abs(adc.min), abs(adc.max)), simulated.get("position", 0.0)
    if seen > reach:
        raise DesignError(
            f"the simulated table2 run reaches |x^| = {seen * 1e6:.3g} um, beyond the position ADC's "
            f"span [{adc.min * 1e6:.3g}, {adc.max * 1e6:.3g}] um: the stage would leave its sensor's "
            "range. Check [stage], [actuator] and [ranges] against [sensors] position_min_um/position_max_um, "
            "and identify the PI model on this stage (--model)")


def check_simulated_travel(simulated: dict[str, float], travel_m: float) -> None:
    """Refuse a design whose simulated run moves the stage further than its travel.

    Parameters
    ----------
    simulated : dict of str to float
        Largest magnitudes of the simulated run (`position`: |x^|, m).
    travel_m : float
        The stage's travel (m), the spec's `stage.travel_um`.

    Raises
    ------
    DesignError
        |x^| above the travel, with both figures in um.
    """
    seen = simulated.get("position", 0.0)
    if seen > travel_m:
        raise DesignError(
            f"the simulated table2 run reaches |x^| = {seen * 1e6:.3g} um, beyond the stage's travel "
            f"stage.travel_um = {travel_m * 1e6:.3g} um: the reference or the gains ask for more than the stage "
            "can move. Check stage.working_min_um/working_max_um, the gains, and the PI model (identify it on "
            "this stage: python -m sim design without --model)")


def law_sections(spec: Spec) -> dict:
    """The laws' part of the float design, from the spec alone (no hysteresis model needed).

    Parameters
    ----------
    spec : Spec
        The design spec; its gain sets choose the SMC's and the PID's values.

    Returns
    -------
    dict
        sample_time_s (s), stage (the stage model the laws are designed on: the spec's [stage]
        times the tuned set's model factors, with the factors when any is not 1), impedance, smc,
        observer, pid and, if the spec asks for one, notch: design.json's sections, SI units.
    """
    st, imp = spec.stage, spec.impedance
    mb, kb = imp.mass_kg, imp.stiffness_N_per_m
    factors = (1.0, 1.0, 1.0)
    if spec.controller.gain_set == "stage":  # every value from the stage (design/scaling.py)
        derived = spec.stage_gains
        mb, bb, kb = (derived["impedance"][key] for key in ("mb", "bb", "kb"))
        bandwidth, gains = derived["observer_bandwidth_Hz"], dict(derived["smc"])
    elif spec.controller.gain_set == "table1":
        g, bb, bandwidth = spec.smc_table1, imp.damping_Ns_per_m, spec.observer.bandwidth_Hz
        gains = {"lambda": g.lambda_Ns_per_m, "gamma": g.gamma_N, "phi": g.phi_m_per_s,
                 "force_filter_Hz": spec.observer.force_filter_Hz}
    else:
        t = spec.tuned
        bb, bandwidth = t.impedance_damping_Ns_per_m, t.observer_bandwidth_Hz
        gains = {"lambda": t.lambda_Ns_per_m, "gamma": t.gamma_N, "phi": t.phi_m_per_s,
                 "force_filter_Hz": t.force_filter_Hz}
        factors = (t.model_mass_factor, t.model_damping_factor, t.model_stiffness_factor)
    m, b, k = (value * factor for value, factor in zip((st.mass_kg, st.damping_Ns_per_m, st.stiffness_N_per_m), factors))
    stage = {"m": m, "b": b, "k": k}
    if factors != (1.0, 1.0, 1.0):  # say that the laws' model is not the spec's stage
        stage.update(mass_factor=factors[0], damping_factor=factors[1], stiffness_factor=factors[2])
    pid = spec.pid_gains
    ts = spec.sampling.sample_time_s
    obs = design_observer(m, b, k, ts, 2 * math.pi * bandwidth, spec.observer.pattern)
    report = observer_report(obs)
    noise = spec.sensors.position_noise_nm * 1e-9
    facts = impedance_facts(mb, bb, kb)
    table1_facts = impedance_facts(imp.mass_kg, imp.damping_Ns_per_m, imp.stiffness_N_per_m)
    sections = {
        "sample_time_s": ts,
        "stage": stage,
        "impedance": {"mb": mb, "bb": bb, "kb": kb, **facts,
                      "table1": {"bb": imp.damping_Ns_per_m, **table1_facts}},
        "smc": {"gain_set": spec.controller.gain_set, **gains,
                "sliding_limit": spec.fixed_point.sliding_limit_phi * gains["phi"]},
        "observer": {**obs.to_dict(), "bandwidth_Hz": bandwidth, "report": report,
                     "noise_std_at_sensor_noise": {k: v * noise for k, v in report["noise_gain_per_m"].items()}},
        "pid": {"gain_set": spec.controller.pid_gain_set, "kp": pid.kp, "ki_per_s": pid.ki_per_s, "kd_s": pid.kd_s,
                "derivative_filter_Hz": pid.derivative_filter_Hz},
    }
    if spec.notch.centre_Hz > 0:
        sections["notch"] = notch_coefficients(spec.notch.centre_Hz, spec.notch.q, spec.notch.depth_dB, ts)
    return sections


def _float_design(spec: Spec, pi_model: PIModel) -> dict:
    laws = law_sections(spec)
    act, sen = spec.actuator, spec.sensors
    model = pi_model.to_dict()
    x_lo, x_hi = displacement_range(model, act.voltage_min_V, act.voltage_max_V)
    design = {
        "schema": SCHEMA,
        **{key: laws[key] for key in ("sample_time_s", "stage", "impedance", "smc", "observer", "pid")},
        "pi_model": model,
        "compensator": {"displacement_min_m": x_lo, "displacement_max_m": x_hi},
        "converters": {
            "dac": {"bits": act.dac_bits, "min": act.dac_min_V, "max": act.dac_max_V},
            "amplifier_gain": act.amplifier_gain,
            "voltage_min_V": act.voltage_min_V, "voltage_max_V": act.voltage_max_V,
            "position_adc": {"bits": sen.position_adc_bits, "min": sen.position_min_um * 1e-6, "max": sen.position_max_um * 1e-6},
            "force_adc": {"bits": sen.force_adc_bits, "min": sen.force_min_N, "max": sen.force_max_N},
        },
        "ranges": {"position_min_m": spec.ranges.position_min_um * 1e-6, "position_max_m": spec.ranges.position_max_um * 1e-6,
                   "velocity_max_m_per_s": spec.ranges.velocity_max_um_per_s * 1e-6,
                   "acceleration_max_m_per_s2": spec.ranges.acceleration_max_m_per_s2},
    }
    if "notch" in laws:
        design["notch"] = laws["notch"]
    return design


def design_summary(design: Design) -> dict:
    """A one-line view of a design, for the command line.

    Parameters
    ----------
    design : Design
        The design (`build_design`).

    Returns
    -------
    dict
        Gain set, PI orders, fit and validation RMS (% of range), observer bandwidth (Hz),
        impedance damping ratio,
        the SMC gains (lambda N s/m, gamma N, phi m/s, force filter Hz) and the PID gains.
    """
    fit = design.pi_model.get("fit") or {}  # pi_model is a plain dict (its own schema)
    smc = design.smc
    return {"gain_set": smc.gain_set, "pi_orders": [fit.get("n_play"), fit.get("n_deadzone")],
            "pi_fit_rms_pct": fit.get("rms_pct"), "pi_validation_rms_pct": fit.get("validation_rms_pct"),
            "observer_bandwidth_Hz": design.observer.bandwidth_Hz,
            "impedance_damping_ratio": design.impedance.damping_ratio,
            "smc": {"lambda": smc.lambda_, "gamma": smc.gamma, "phi": smc.phi, "force_filter_Hz": smc.force_filter_Hz},
            "pid": design.pid.to_dict()}


def write_design(design: Design, path: str | Path) -> Path:
    """Write a design as design.json (indented JSON, keys in the order built).

    Parameters
    ----------
    design : Design
        As `build_design` or `read_design` returns it; written as its `to_dict()`.
    path : str or Path
        The file to write; its folder is made if missing.

    Returns
    -------
    Path
        The file written.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(design_json(design.to_dict()) + "\n")
    return path


def design_json(value, indent: int = 0) -> str:
    """JSON indented by two spaces, except that a list of numbers, strings, booleans or nulls stays
    on one line: a certificate row, a corner or a matrix row is read across (and design.json is
    a third of the size of `json.dumps(indent=2)`'s). Numbers as `json.dumps` writes them.

    Parameters
    ----------
    value : object
        A JSON-able value (dicts, lists, str, int, float, bool, None).
    indent : int
        The indent of the line it starts on (spaces).

    Returns
    -------
    str
        The JSON text, no trailing newline.
    """
    pad, inner = " " * indent, " " * (indent + 2)
    if isinstance(value, dict) and value:
        items = [f"{inner}{json.dumps(key)}: {design_json(item, indent + 2)}" for key, item in value.items()]
        return "{\n" + ",\n".join(items) + f"\n{pad}}}"
    if isinstance(value, list) and any(isinstance(item, (dict, list)) for item in value):
        return "[\n" + ",\n".join(inner + design_json(item, indent + 2) for item in value) + f"\n{pad}]"
    return json.dumps(value)


def read_design(path: str | Path) -> Design:
    """Read a design file, checked field by field as it is loaded: the typed design.

    The file boundary: design.json's dict exists only here and in `write_design`; every
    consumer reads the `Design`'s attributes.

    Parameters
    ----------
    path : str or Path
        A design.json written by `write_design` (SI units throughout).

    Returns
    -------
    Design
        The typed design (`design.typed.load_design`), as `build_design` returns it.

    Raises
    ------
    DesignError
        No such file, not JSON, another schema, a design without its `fixed_point` section, or a
        missing, unknown or mistyped field, named as "<path>: <field path>: ...".
    """
    return load_design(path)
