"""Spec + identified PI model -> design artefact (design.json): everything codegen and sim need."""
from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path

from design.errors import DesignError
from design.fixed_point import design_fixed_point
from design.laws import displacement_range, impedance_facts, notch_coefficients
from design.observer import design_observer, observer_report
from design.pi_model import PIModel
from design.spec import Spec
from design.typed import Design

SCHEMA = "piezo-fw/design/1"


def build_design(spec: Spec, pi_model: PIModel, fixed_point: bool = True,
                 simulate: Callable[[dict, float], dict[str, float]] | None = None) -> dict:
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
        `seconds` s (SI units). Needed when the spec's `fixed_point.simulation_s` is above 0;
        `sim.loop.ranges.simulated_ranges` is the one on the reference plant.

    Returns
    -------
    dict
        The design (design.json's content), SI units throughout.

    Notes
    -----
    Every real is computed by machine-independent operations (`design.numerics`), so the same
    spec and model give the same design on every machine (docs/fixed-point.md, "Canonical design
    numbers").
    """
    design = _float_design(spec, pi_model)
    if fixed_point:
        seconds = spec.fixed_point.simulation_s
        if seconds > 0 and simulate is None:
            raise DesignError(f"the spec asks for {seconds:g} s of simulated ranges (fixed_point.simulation_s): "
                              "build it with `python -m sim design`, which runs the plant, or set simulation_s = 0")
        simulated = simulate(design, seconds) if seconds > 0 else None
        if simulated:
            check_simulated_position(design, simulated)
        design["fixed_point"] = design_fixed_point(design, spec.fixed_point, simulated)
    return design


def check_simulated_position(design: dict, simulated: dict[str, float]) -> None:
    """Refuse a design whose simulated run leaves the position sensor's span.

    A stage that moves beyond what its ADC can read (a spec's stage or PI model that is not the
    stage's, say) gives firmware whose feedback saturates; nothing downstream would say so.

    Parameters
    ----------
    design : dict
        The float design (`converters.position_adc`: min and max, m).
    simulated : dict of str to float
        Largest magnitudes of the simulated run (`position`: |x^|, m).

    Raises
    ------
    DesignError
        |x^| beyond the larger magnitude of the ADC's ends, with both figures in um.
    """
    adc = design["converters"]["position_adc"]
    reach, seen = max(abs(adc["min"]), abs(adc["max"])), simulated.get("position", 0.0)
    if seen > reach:
        raise DesignError(
            f"the simulated table2 run reaches |x^| = {seen * 1e6:.3g} um, beyond the position ADC's "
            f"span [{adc['min'] * 1e6:.3g}, {adc['max'] * 1e6:.3g}] um: the stage would leave its sensor's "
            "range. Check [stage], [actuator] and [ranges] against [sensors] position_min_um/position_max_um, "
            "and identify the PI model on this stage (--model)")


def _float_design(spec: Spec, pi_model: PIModel) -> dict:
    st, imp = spec.stage, spec.impedance
    if spec.controller.gain_set == "table1":
        g, bb, bandwidth = spec.smc_table1, imp.damping_Ns_per_m, spec.observer.bandwidth_Hz
        gains = {"lambda": g.lambda_Ns_per_m, "gamma": g.gamma_N, "phi": g.phi_m_per_s,
                 "force_filter_Hz": spec.observer.force_filter_Hz}
    else:
        t = spec.tuned
        bb, bandwidth = t.impedance_damping_Ns_per_m, t.observer_bandwidth_Hz
        gains = {"lambda": t.lambda_Ns_per_m, "gamma": t.gamma_N, "phi": t.phi_m_per_s,
                 "force_filter_Hz": t.force_filter_Hz}
    pid = spec.pid_gains
    ts = spec.sampling.sample_time_s
    obs = design_observer(st.mass_kg, st.damping_Ns_per_m, st.stiffness_N_per_m, ts,
                          2 * math.pi * bandwidth, spec.observer.pattern)
    report = observer_report(obs)
    noise = spec.sensors.position_noise_nm * 1e-9
    act, sen = spec.actuator, spec.sensors
    model = pi_model.to_dict()
    x_lo, x_hi = displacement_range(model, act.voltage_min_V, act.voltage_max_V)
    facts = impedance_facts(imp.mass_kg, bb, imp.stiffness_N_per_m)
    table1_facts = impedance_facts(imp.mass_kg, imp.damping_Ns_per_m, imp.stiffness_N_per_m)
    notch = spec.notch
    design = {
        "schema": SCHEMA,
        "sample_time_s": ts,
        "stage": {"m": st.mass_kg, "b": st.damping_Ns_per_m, "k": st.stiffness_N_per_m},
        "impedance": {"mb": imp.mass_kg, "bb": bb, "kb": imp.stiffness_N_per_m, **facts,
                      "table1": {"bb": imp.damping_Ns_per_m, **table1_facts}},
        "smc": {"gain_set": spec.controller.gain_set, **gains,
                "sliding_limit": spec.fixed_point.sliding_limit_phi * gains["phi"]},
        "observer": {**obs.to_dict(), "bandwidth_Hz": bandwidth, "report": report,
                     "noise_std_at_sensor_noise": {k: v * noise for k, v in report["noise_gain_per_m"].items()}},
        "pid": {"gain_set": spec.controller.pid_gain_set, "kp": pid.kp, "ki_per_s": pid.ki_per_s, "kd_s": pid.kd_s,
                "derivative_filter_Hz": pid.derivative_filter_Hz},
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
    if notch.centre_Hz > 0:
        design["notch"] = notch_coefficients(notch.centre_Hz, notch.q, notch.depth_dB, ts)
    return design


def design_summary(design: dict) -> dict:
    """A one-line view of a design, for the command line.

    Parameters
    ----------
    design : dict
        The design (`build_design`).

    Returns
    -------
    dict
        Gain set, PI orders, fit and validation RMS (% of range), observer bandwidth (Hz),
        impedance damping ratio,
        the SMC gains (lambda N s/m, gamma N, phi m/s, force filter Hz) and the PID gains.
    """
    fit = design["pi_model"].get("fit") or {}
    return {"gain_set": design["smc"]["gain_set"], "pi_orders": [fit.get("n_play"), fit.get("n_deadzone")],
            "pi_fit_rms_pct": fit.get("rms_pct"), "pi_validation_rms_pct": fit.get("validation_rms_pct"),
            "observer_bandwidth_Hz": design["observer"]["bandwidth_Hz"],
            "impedance_damping_ratio": design["impedance"]["damping_ratio"],
            "smc": {k: design["smc"][k] for k in ("lambda", "gamma", "phi", "force_filter_Hz")},
            "pid": design["pid"]}


def write_design(design: dict, path: str | Path) -> Path:
    """Write a design as design.json (indented JSON, keys in the order built).

    Parameters
    ----------
    design : dict
        As `build_design` returns it.
    path : str or Path
        The file to write; its folder is made if missing.

    Returns
    -------
    Path
        The file written.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(design, indent=2, sort_keys=False) + "\n")
    return path


def read_design(path: str | Path) -> dict:
    """Read a design file, checked field by field as it is loaded (design.typed.Design).

    Parameters
    ----------
    path : str or Path
        A design.json written by `write_design` (SI units throughout).

    Returns
    -------
    dict
        The design, as `build_design` returns it.

    Raises
    ------
    DesignError
        No such file, not JSON, another schema, or a missing, unknown or mistyped field,
        named as "<path>: <field path>: ...".
    """
    path = Path(path)
    try:
        design = json.loads(path.read_text())
    except FileNotFoundError:
        raise DesignError(f"{path}: no such design file") from None
    except json.JSONDecodeError as err:
        raise DesignError(f"{path}: not valid JSON: {err}") from None
    if not isinstance(design, dict) or design.get("schema") != SCHEMA:
        raise DesignError(f"{path}: schema is {design.get('schema') if isinstance(design, dict) else None!r}, expected {SCHEMA!r}")
    Design.from_dict(design, where=str(path))
    return design
