"""The closed-loop references: position, velocity and acceleration agree, and each has its shape."""
import numpy as np
import pytest

from sim.plant.scenario import Scenario
from sim.plant.signals import reference

KINDS = [
    ("sine", {}),
    ("step", {"step_time_s": 0.3, "step_duration_s": 0.4}),
    ("triangle", {"corner_fraction": 0.1}),
    ("triangle", {"corner_fraction": 0.6, "frequency_Hz": 3.0}),
    ("triangle", {"corner_fraction": 0.0}),
    ("multisine", {"multisine_frequencies_Hz": (1.0, 3.0, 7.0), "multisine_weights": (1.0, 0.5, 0.25)}),
    ("ramp", {"ramp_rate_um_per_s": 20.0, "step_time_s": 0.2}),
]


def kinks(r):
    """Times where the reference has a kink by design (velocity jumps; no finite difference there)."""
    if r.kind == "step":
        return [r.step_time_s, r.step_time_s + r.step_duration_s]
    if r.kind == "ramp":
        return [r.step_time_s, r.step_time_s + r.amplitude_um / r.ramp_rate_um_per_s]
    if r.kind == "triangle" and r.corner_fraction == 0.0:
        return list(np.arange(0.0, 4.0, 0.5 / r.frequency_Hz))
    return []


@pytest.mark.parametrize("kind,keys", KINDS, ids=[f"{k}-{i}" for i, (k, _) in enumerate(KINDS)])
def test_velocity_and_acceleration_are_the_derivatives(kind, keys):
    """Central differences of position and velocity (h = 1 us) match the returned velocity and
    acceleration to 1e-6 of their peaks at 2,000 random instants; a 1 % error in either fails."""
    s = Scenario().replace(reference={"kind": kind, **keys})
    h = 1e-6
    t = np.sort(np.random.default_rng(0).uniform(0.0, 3.0, 2000))
    t = t[np.all(np.abs(t[:, None] - np.array(kinks(s.reference) or [-1.0])[None, :]) > 3 * h, axis=1)]
    _, v, a = reference(s, t)
    xp, vp, _ = reference(s, t + h)
    xm, vm, _ = reference(s, t - h)
    v_scale = max(np.max(np.abs(v)), 1e-9)
    a_scale = max(np.max(np.abs(a)), 1e-6)
    assert np.max(np.abs((xp - xm) / (2 * h) - v)) <= 1e-6 * v_scale
    assert np.max(np.abs((vp - vm) / (2 * h) - a)) <= 1e-6 * a_scale


@pytest.mark.parametrize("kind", ["sine", "triangle", "multisine"])
def test_periodic_references_span_offset_plus_minus_amplitude_from_rest(kind):
    s = Scenario().replace(reference={"kind": kind})
    r = s.reference
    x, v, _ = reference(s, np.linspace(0.0, 2.0, 200_001))
    assert x[0] == pytest.approx((r.offset_um - r.amplitude_um) * 1e-6, abs=1e-18) and v[0] == 0.0
    assert x.min() >= (r.offset_um - r.amplitude_um) * 1e-6 - 1e-18
    assert x.max() == pytest.approx((r.offset_um + r.amplitude_um) * 1e-6, rel=1e-9)  # 1, 3, 7 Hz: all odd


def test_triangle_is_straight_between_its_corners_and_a_sine_when_all_corner():
    s = Scenario().replace(reference={"kind": "triangle", "corner_fraction": 0.2, "frequency_Hz": 2.0})
    t = np.linspace(0.0, 0.5, 50_001)
    _, v, a = reference(s, t)
    straight = (t > 0.2 * 0.25 / 2 + 1e-6) & (t < 0.25 - 0.2 * 0.25 / 2 - 1e-6)
    assert np.ptp(v[straight]) == 0.0 and np.all(a[straight] == 0.0)
    assert np.allclose(v[t > 0.25 + 0.025 + 1e-6][: 100], -v[straight][0])  # falls at the same speed
    sine = reference(Scenario().replace(reference={"kind": "sine", "frequency_Hz": 2.0}), t)
    round_ = reference(s.replace(reference={"corner_fraction": 1.0}), t)
    for ours, theirs in zip(round_, sine):
        assert np.max(np.abs(ours - theirs)) <= 1e-12 * np.max(np.abs(theirs))


def test_ramp_rises_at_its_rate_by_the_amplitude_then_holds():
    s = Scenario().replace(reference={"kind": "ramp", "ramp_rate_um_per_s": 16.0, "step_time_s": 0.25,
                                      "offset_um": 2.0, "amplitude_um": 8.0})
    x, v, a = reference(s, np.array([0.0, 0.25, 0.5, 0.74, 0.76, 3.0]))
    assert np.allclose(x * 1e6, [2.0, 2.0, 6.0, 9.84, 10.0, 10.0], atol=1e-12)
    assert np.array_equal(v, [0.0, 16e-6, 16e-6, 16e-6, 0.0, 0.0]) and np.all(a == 0.0)
