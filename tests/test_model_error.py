"""The feedforward's expected error in micrometres (sim/experiments/model_error.py)."""
from __future__ import annotations

import numpy as np
import pytest

from sim.experiments.model_error import feedforward_error, feedforward_text
from sim.plant.identification import record_arrays
from sim.plant.scenario import load_scenario


def test_feedforward_error_in_micrometres(plant_model):
    fit = plant_model.fit
    error = feedforward_error(plant_model.to_dict(), temperatures_C=(26.0, 55.0))
    print("\n" + feedforward_text(error))
    stroke_um = 1e6 * np.ptp(record_arrays(load_scenario("identification"))[2])
    assert error["stroke_um"] == pytest.approx(stroke_um, rel=1e-12)
    assert error["validation_rms_um"] == pytest.approx(fit["validation_rms_pct"] / 100 * stroke_um, rel=1e-12)
    cold, hot = error["by_temperature"]
    # At the identification temperature the record is the fitted one, from rest, scored whole.
    assert cold["rms_um"] == pytest.approx(fit["rms_pct"] / 100 * stroke_um, rel=1e-9)
    # At 55 degC the stroke is larger and the loop wider: the model, fitted at 26 degC, misses more.
    assert hot["stroke_um"] > cold["stroke_um"]
    assert hot["rms_um"] > 5 * cold["rms_um"]
    _, volts, position = record_arrays(load_scenario("identification").replace(temperature={"values_C": [55.0]}))
    recomputed = 1e6 * np.sqrt(np.mean((plant_model.forward(volts) - position) ** 2))
    assert hot["rms_um"] == pytest.approx(recomputed, rel=1e-9)
