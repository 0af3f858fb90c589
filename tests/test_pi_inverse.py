"""Analytic inverse of the modified PI model, saturation, JSON, and model validation.

Initial-state convention under test: forward and inverse both start at rest (all play states
zero), the forward at x = input_offset, the inverse at H = 0; then forward(inverse(y)) == y.
"""
from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from design.pi_model import (
    SCHEMA,
    ModelError,
    PIModel,
    invert_deadzone,
    invert_superposition,
    play_state_map,
)
from design.pi_operators import deadzone, play_response

EXAMPLES = settings(max_examples=60, deadline=None)


def cumulative_table(draw, sign: float, count: int, first: float | None = None):
    """Thresholds 0, t_1, ... (increasing in |t|) and weights with positive cumulative sums."""
    steps = draw(st.lists(st.floats(0.03, 0.4), min_size=count, max_size=count))
    sums = draw(st.lists(st.floats(0.05, 3.0), min_size=count + 1, max_size=count + 1))
    if first is not None:
        sums[0] = first
    return sign * np.concatenate([[0.0], np.cumsum(steps)]), np.diff(np.concatenate([[0.0], sums]))


@st.composite
def models(draw) -> PIModel:
    r, w = cumulative_table(draw, 1.0, draw(st.integers(0, 7)))
    du, su = cumulative_table(draw, 1.0, draw(st.integers(0, 4)))
    dl, sl = cumulative_table(draw, -1.0, draw(st.integers(0, 4)), first=su[0])  # s_0 is shared
    return PIModel(
        r, w, np.concatenate([dl[:0:-1], du]), np.concatenate([sl[:0:-1], su]),
        play_offset=draw(st.floats(-0.3, 0.3)),
        input_offset=draw(st.floats(-50.0, 50.0)), input_scale=draw(st.floats(0.1, 100.0)),
        output_offset=draw(st.floats(-2e-5, 2e-5)),
        output_scale=draw(st.sampled_from([-1.0, 1.0])) * draw(st.floats(1e-7, 1e-5)),
    )


@st.composite
def trajectories(draw, low: float = -1.0, high: float = 1.0) -> np.ndarray:
    """Piecewise-linear sequence through random turning points: nested and minor loops."""
    points = draw(st.lists(st.floats(low, high), min_size=2, max_size=14))
    steps = draw(st.lists(st.integers(1, 25), min_size=len(points) - 1, max_size=len(points) - 1))
    parts = [np.linspace(a, b, k, endpoint=False) for a, b, k in zip(points, points[1:], steps)]
    return np.concatenate(parts + [[points[-1]]])


def output_range(model: PIModel) -> float:
    return 2 * abs(model.output_scale)  # the nominal output range: normalised output in [-1, 1]


# ----------------------------------------------------------------------- the inversion formulas


@EXAMPLES
@given(st.data())
def test_inverse_table_matches_design_formula_and_is_an_involution(data):
    t, w = cumulative_table(data.draw, 1.0, data.draw(st.integers(0, 8)))
    t_inv, w_inv = invert_superposition(t, w)
    W = np.cumsum(w)
    # docs/laws.md, 1.3, literally
    expected_t = [sum(w[j] * (t[i] - t[j]) for j in range(i + 1)) for i in range(len(t))]
    expected_w = [1 / w[0]] + [-w[i] / (W[i] * W[i - 1]) for i in range(1, len(w))]
    np.testing.assert_allclose(t_inv, expected_t, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(w_inv, expected_w, rtol=1e-12)
    back_t, back_w = invert_superposition(t_inv, w_inv)
    np.testing.assert_allclose(back_t, t, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(back_w, w, rtol=1e-10, atol=1e-12)


@EXAMPLES
@given(models(), st.lists(st.floats(-3.0, 3.0), min_size=1, max_size=50))
def test_deadzone_inverse_both_sides(model, values):
    v = np.asarray(values)
    d_inv, s_inv = invert_deadzone(model.d, model.s)
    assert np.count_nonzero(d_inv == 0) == 1 and np.all(np.diff(d_inv) > 0)
    np.testing.assert_allclose(deadzone(deadzone(v, model.d, model.s), d_inv, s_inv), v, atol=1e-12)
    np.testing.assert_allclose(deadzone(deadzone(v, d_inv, s_inv), model.d, model.s), v, atol=1e-12)


@EXAMPLES
@given(models(), trajectories(-1.5, 1.5))
def test_inverse_play_states_follow_the_state_map(model, u):
    # z' = M z at every sample when both start at rest: what the clamp resynchronisation uses
    inv = model.inverse_table()
    z = play_response(u, model.r, np.zeros(len(model.r)))
    z_inv = play_response(np.ascontiguousarray(z @ model.w), inv.r, np.zeros(len(inv.r)))
    np.testing.assert_allclose(z_inv, z @ play_state_map(model.w).T, atol=1e-12)


# ----------------------------------------------------------------------- exact inversion


@EXAMPLES
@given(models(), trajectories())
def test_forward_of_inverse_is_identity(model, y_normalised):
    target = model.output_offset + model.output_scale * y_normalised
    comp = model.inverse(target)
    assert not comp.saturated.any()
    np.testing.assert_allclose(model.forward(comp.voltage), target, rtol=0, atol=1e-9 * output_range(model))


@EXAMPLES
@given(models(), trajectories())
def test_inverse_of_forward_is_identity(model, u):
    x = model.input_offset + model.input_scale * u
    np.testing.assert_allclose(model.inverse(model.forward(x)).voltage, x, rtol=0, atol=1e-9 * 2 * model.input_scale)


@EXAMPLES
@given(models(), trajectories(-1.5, 1.5), st.floats(0.2, 0.8), st.floats(0.2, 0.8))
def test_saturation_is_clamped_flagged_and_resynchronised(model, y_normalised, lo_frac, hi_frac):
    target = model.output_offset + model.output_scale * y_normalised
    free = model.inverse(target).voltage
    # bounds inside the voltages the targets need, so that both may be hit
    v_min = free.min() + lo_frac * (np.median(free) - free.min())
    v_max = free.max() - hi_frac * (free.max() - np.median(free))
    comp = model.inverse(target, v_min=v_min, v_max=v_max)
    v, sat = comp.voltage, comp.saturated
    assert np.all((v_min <= v) & (v <= v_max))
    assert np.all(np.isin(v[sat], [v_min, v_max]))
    if free.max() > v_max or free.min() < v_min:
        assert sat.any()
    achieved = model.forward(v)
    tol = 1e-9 * output_range(model)
    # exact wherever the voltage was not clamped, also after a saturation episode
    np.testing.assert_allclose(achieved[~sat], target[~sat], rtol=0, atol=tol)
    # where clamped, the output stops short of the target on the side of the bound
    sign = np.sign(model.output_scale)
    at_max, at_min = sat & (v == v_max), sat & (v == v_min)
    assert np.all(sign * (target[at_max] - achieved[at_max]) >= -tol)
    assert np.all(sign * (achieved[at_min] - target[at_min]) >= -tol)


def test_no_saturation_flag_inside_the_bounds():
    model = PIModel([0, 0.3, 0.6], [1.0, 0.3, 0.2], [-0.5, 0, 0.5], [0.2, 1.0, -0.3], 0.0, 50.0, 45.0, 1e-5, 1e-5)
    x = 50 + 40 * np.sin(np.linspace(0, 12, 600)) * np.linspace(1, 0.2, 600)
    comp = model.inverse(model.forward(x), v_min=5.0, v_max=95.0)
    assert not comp.saturated.any()
    np.testing.assert_allclose(comp.voltage, x, atol=1e-9 * 90)
    comp = model.inverse(model.forward(x), v_min=30.0, v_max=95.0)
    assert comp.saturated.any() and comp.voltage.min() == 30.0
    with pytest.raises(ValueError):
        model.inverse(model.forward(x), v_min=60.0, v_max=40.0)


# ----------------------------------------------------------------------- JSON and validation

GOOD = dict(r=[0.0, 0.2, 0.5], w=[0.8, 0.3, -0.2], d=[-0.4, 0.0, 0.3], s=[0.2, 1.0, -0.4])


@EXAMPLES
@given(models())
def test_json_round_trip(model):
    text = model.to_json()
    assert json.loads(text)["schema"] == SCHEMA
    back = PIModel.from_json(text)
    for name in ("r", "w", "d", "s"):
        np.testing.assert_array_equal(getattr(back, name), getattr(model, name))
    x = model.input_offset + model.input_scale * np.sin(np.linspace(0, 9, 200))
    np.testing.assert_array_equal(back.forward(x), model.forward(x))


@pytest.mark.parametrize(
    "change, words",
    [
        (dict(w=[0.0, 0.3, 0.2]), "first weight"),
        (dict(w=[0.8, -0.9, 0.5]), "cumulative sum 1"),
        (dict(s=[0.2, 1.0, -1.0]), "above zero"),
        (dict(s=[-1.2, 1.0, -0.4]), "below zero"),
        (dict(s=[0.2, -0.1, 0.4]), "first weight"),
        (dict(r=[0.1, 0.2, 0.5]), "r_0 = 0"),
        (dict(r=[0.0, 0.5, 0.5]), "increase"),
        (dict(r=[0.0, 0.2]), "thresholds r but"),
        (dict(d=[-0.4, 0.1, 0.3]), "contain 0"),
        (dict(s=[1.0, 0.2]), "thresholds d but"),
        (dict(w=[0.8, float("nan"), 0.1]), "NaN"),
        (dict(w="abc"), "list of numbers"),
        (dict(w=[]), "non-empty"),
        (dict(input_scale=0.0), "input_scale"),
        (dict(output_scale=0.0), "output_scale"),
        (dict(play_offset=float("inf")), "finite"),
    ],
)
def test_bad_models_raise_model_error(change, words):
    with pytest.raises(ModelError, match=words) as info:
        PIModel(**dict(GOOD, **change))
    assert isinstance(info.value, ValueError)


def test_bad_json_raises_model_error():
    data = json.loads(PIModel(**GOOD).to_json())
    tampered = json.loads(json.dumps(data))
    tampered["inverse"]["play"]["w"][1] += 0.01
    missing = {k: v for k, v in data.items() if k != "deadzone"}
    not_invertible = json.loads(json.dumps(data))
    not_invertible["play"]["w"] = [0.8, -0.9, 0.5]
    for text, words in [
        ("[1, 2", "not valid JSON"),
        ("[1, 2]", "JSON object"),
        (json.dumps(dict(data, schema="piezo-fw/pi-model/0")), "schema"),
        (json.dumps(missing), "missing"),
        (json.dumps(tampered), "inverse table"),
        (json.dumps(not_invertible), "not invertible"),
    ]:
        with pytest.raises(ModelError, match=words):
            PIModel.from_json(text)
