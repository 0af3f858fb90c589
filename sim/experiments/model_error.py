"""The feedforward's expected error: the PI model's prediction error in micrometres of stroke.

Two figures a user needs before trusting the inverse-PI feedforward on the stage:

- the validation error of the identification (design.pi_selection), converted from % of the
  record's range to micrometres: what the model misses on samples it was not fitted to;
- the model's error on records of the plant at other temperatures (the identification scenario
  run open loop at each temperature), against which the model was never fitted.
"""
from __future__ import annotations

from design.pi_identification import prediction_error
from design.pi_model import PIModel
from sim.plant.identification import record_arrays
from sim.plant.scenario import load_scenario

TEMPERATURES_C = (26.0, 40.0, 55.0)


def feedforward_error(pi_model: dict, temperatures_C=TEMPERATURES_C) -> dict:
    """Expected feedforward error (um): validation, fit, and on records at other temperatures.

    Parameters
    ----------
    pi_model : dict
        The design's PI model (design.json's `pi_model`, identified from the plant, V to m).
    temperatures_C : sequence of float
        Temperatures (degC) of the identification scenario's open-loop records.

    Returns
    -------
    dict
        `validation_rms_um`, `validation_max_um`, `fit_rms_um` (None where the model has no
        such figure), `stroke_um` (the identification record's range) and `by_temperature`:
        per temperature, `rms_um` and `max_um` of the forward prediction over the whole record
        from rest.
    """
    model = PIModel.from_dict(pi_model)
    fit = pi_model.get("fit") or {}
    stroke_um = 1e6 * fit["range"] if "range" in fit else None

    def um(key):
        return None if stroke_um is None or fit.get(key) is None else fit[key] / 100.0 * stroke_um

    rows = []
    for temperature in temperatures_C:
        scenario = load_scenario("identification").replace(temperature={"times_s": [0.0], "values_C": [float(temperature)]})
        _, volts, position = record_arrays(scenario)
        errors = prediction_error(model, volts, position)
        span_um = 1e6 * errors["range"]
        rows.append({"temperature_C": float(temperature), "rms_um": errors["rms_pct"] / 100.0 * span_um,
                     "max_um": errors["max_pct"] / 100.0 * span_um, "stroke_um": span_um})
    return {"validation_rms_um": um("validation_rms_pct"), "validation_max_um": um("validation_max_pct"),
            "fit_rms_um": um("rms_pct"), "stroke_um": stroke_um, "by_temperature": rows}


def feedforward_text(error: dict) -> str:
    """Lines for the log and the report: the expected error, then one line per temperature.

    Parameters
    ----------
    error : dict
        `feedforward_error`'s result.

    Returns
    -------
    str
        Text lines (um).
    """
    def show(value):
        return "n/a" if value is None else f"{value:.3f}"

    lines = [f"Feedforward (inverse PI model) expected error, um of a {show(error['stroke_um'])} um stroke:",
             f"  validation (samples not fitted): RMS {show(error['validation_rms_um'])}, "
             f"max {show(error['validation_max_um'])}; fit RMS {show(error['fit_rms_um'])}"]
    for row in error["by_temperature"]:
        lines.append(f"  identification record at {row['temperature_C']:.0f} degC: RMS {row['rms_um']:.3f}, "
                     f"max {row['max_um']:.3f} (stroke {row['stroke_um']:.2f})")
    return "\n".join(lines)

