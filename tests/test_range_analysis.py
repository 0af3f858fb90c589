"""Range analysis of the fixed-point design (issue 11, item 5): a dot that reads its own previous
output must have an invariant declared interval (one step from it stays inside it), that
interval is the tight one of its recursion, and every signal's interval lies inside its class's
range. The designs here are built without the float range simulation (`simulation_s = 0`)."""
import numpy as np
import pytest

from design.fixed_point import FixedDesigner, FixedPointError, observer_bounds
from design.spec import load_spec
from sim.loop.plant_design import design_from_spec


@pytest.fixture
def model(plant_model):
    """The default orders' model, identified once per worker (tests/conftest.py)."""
    return plant_model


def design_with(model, **fixed_point):
    spec = load_spec("default").replace(fixed_point={"simulation_s": 0.0, **fixed_point})
    return design_from_spec(spec, model)


def one_step(dot, intervals):
    """The dot's output interval from its terms' intervals (real values, no clamp)."""
    lo = hi = dot["bias_value"]
    for t in dot["terms"]:
        s_lo, s_hi = intervals[t["signal"]]
        lo += min(t["value"] * s_lo, t["value"] * s_hi)
        hi += max(t["value"] * s_lo, t["value"] * s_hi)
    return lo, hi


def inside(inner, outer, rel=1e-12):
    tol = rel * max(map(abs, (*inner, *outer)))
    return outer[0] - tol <= inner[0] and inner[1] <= outer[1] + tol


@pytest.mark.parametrize("margin", [1.0, 1.1])
def test_a_range_margin_near_one_still_gives_a_consistent_design(model, margin):
    """With no headroom, the margin no longer hides a declared interval that one step leaves:
    the design builds only when each recursion's declared interval is invariant, and every
    signal lies inside its class's range."""
    fp = design_with(model, range_margin=margin).to_dict()["fixed_point"]  # the section as design.json holds it
    iv = {name: tuple(v) for name, v in fp["intervals"].items()}
    self_referencing = [name for name, dot in fp["dots"].items() if dot["out"] in [t["signal"] for t in dot["terms"]]]
    assert {"force_filter", "pid_deriv"} <= set(self_referencing)
    for name in self_referencing:
        dot = fp["dots"][name]
        assert "clamp" not in dot
        assert inside(one_step(dot, iv), iv[dot["out"]]), (name, one_step(dot, iv), iv[dot["out"]])
    for name, (lo, hi) in iv.items():
        klass = fp["signal_class"][name]
        bound = fp["class_bounds"][klass] * (1.0 if klass == "code" else margin)
        assert max(abs(lo), abs(hi)) <= bound * (1 + 1e-12), (name, klass, (lo, hi), bound)
    # The PID's derivative: |e(k) - e(k-1)| <= (xd_hi - xd_lo) + (y_hi - y_lo) = 35 + 50 um, and
    # the invariant bound of D = a D + (1 - a)/Ts de is max|de| / Ts = 0.85 m/s.
    assert iv["pid_de"] == pytest.approx((-85e-6, 85e-6), rel=1e-12)
    assert iv["pid_D"] == pytest.approx((-0.85, 0.85), rel=1e-12)
    assert iv["fe"] == pytest.approx((-2.0, 8.0), rel=1e-12)



def test_one_block_designs_alone(model):
    """design_fixed_point is one function per block over the typed design: the PID's, given only
    its classes and the signals it reads (xd, y), records its own dots and its recursion, the
    derivative declared at its invariant interval."""
    from design.fixed_point import add_loop_classes, input_ranges, observer_ranges, pid_dots, pid_ranges
    d = design_with(model)
    inputs = input_ranges(d)
    pid = pid_ranges(d, inputs)
    fx = FixedDesigner(32, 2.0)
    add_loop_classes(fx, d, inputs, observer_ranges(d, inputs), pid)
    fx.signal("xd", "position", inputs.xd)
    fx.signal("y", "position", inputs.y)
    pid_dots(fx, d, pid)
    assert list(fx.dots) == ["pid_deriv", "pid_integral", "pid_out", "pid_applied"]
    assert [r["dot"] for r in fx.recursions] == ["pid_deriv"]
    assert fx.intervals["pid_D"] == pytest.approx((-0.85, 0.85), rel=1e-12)
    assert fx.intervals["pid_D"] == pytest.approx(tuple(fx.recursions[0]["invariant"]), rel=1e-12)

def test_a_self_referencing_dot_with_a_non_invariant_interval_is_refused():
    fx = FixedDesigner(32, 2.0)
    fx.add_class("velocity", 2.0)
    fx.signal("s", "velocity", (-0.5, 0.5))
    fx.signal("lowpass", "velocity", (-0.5, 0.5))
    with pytest.raises(FixedPointError) as err:
        fx.dot("my_filter", "lowpass", [(0.9, "lowpass"), (0.2, "s")])  # one step: 0.45 + 0.1 = 0.55
    message = str(err.value)
    assert message.startswith("my_filter:") and "lowpass" in message
    assert "[-0.55, 0.55]" in message and "[-0.5, 0.5]" in message  # computed and declared
    assert "[-1, 1]" in message  # the invariant interval 0.2 * 0.5 / (1 - 0.9)
    # Declared at the invariant interval, it is accepted; so is a clamp that keeps it inside.
    fx.signal("lowpass", "velocity", (-1.0, 1.0))
    fx.dot("my_filter", "lowpass", [(0.9, "lowpass"), (0.2, "s")])
    fx.signal("clamped", "velocity", (-0.5, 0.5))
    fx.dot("clamped_filter", "clamped", [(0.9, "clamped"), (0.2, "s")], clamp=(-0.5, 0.5))
    # |a| >= 1: no bounded interval is invariant.
    fx.signal("integrator", "velocity", (-1.0, 1.0))
    with pytest.raises(FixedPointError, match=r"^leaky: .*integrator.*no bounded invariant interval"):
        fx.dot("leaky", "integrator", [(1.0, "integrator"), (1e-4, "s")])


def test_a_signal_outside_its_class_is_refused_with_its_name():
    fx = FixedDesigner(32, 2.0)
    fx.add_class("position", 1e-4)
    fx.signal("inside", "position", (-2e-4, 2e-4))  # class bound times the margin
    with pytest.raises(FixedPointError, match=r"^outside: interval \[-0\.00021, 0\] exceeds its class position"):
        fx.signal("outside", "position", (-2.1e-4, 0.0))


def test_a_declared_output_the_dot_leaves_is_refused():
    fx = FixedDesigner(32, 2.0)
    fx.add_class("force", 10.0)
    fx.signal("a", "force", (-1.0, 1.0))
    fx.signal("b", "force", (-1.0, 1.0))
    with pytest.raises(FixedPointError, match=r"^sum: computes \[-1\.5, 1\.5\] for b, outside its declared interval \[-1, 1\]"):
        fx.dot("sum", "b", [(1.0, "a"), (0.5, "a")])
    with pytest.raises(FixedPointError, match=r"^c = a - b: \[-2, 2\] is outside its declared interval \[-1, 1\]"):
        fx.signal("c", "force", (-1.0, 1.0))
        fx.sub("c", "a", "b")


@pytest.mark.parametrize("a", [0.99, 0.7276, 0.3, 0.0, -0.5, -0.95])
def test_the_first_order_invariant_interval_is_attained_and_never_exceeded(a):
    """y <- a y + s, s in [L, H]: worst-case drives reach the interval's ends (constant H or L
    for a >= 0; alternating for a < 0) and no drive leaves it."""
    from design.fixed_point import first_order_invariant

    drive = (-0.3, 1.0)
    lo, hi = first_order_invariant(a, drive)
    n = 20000
    rng = np.random.default_rng(1)
    for start in (lo, hi, 0.0):
        for sequence in (np.full(n, drive[1]), np.full(n, drive[0]), np.resize(drive, n), np.resize(drive[::-1], n),
                         rng.uniform(*drive, n), rng.choice(drive, n)):
            y, seen = start, [start]
            for s in sequence:
                y = a * y + s
                seen.append(y)
            assert lo - 1e-12 <= min(seen) and max(seen) <= hi + 1e-12
    # attained: the worst case from the middle approaches each end
    def run(sequence, y=0.0):
        seen = []
        for s in sequence:
            y = a * y + s
            seen.append(y)
        return seen
    worst_hi = np.full(n, drive[1]) if a >= 0 else np.resize(drive[::-1], n)
    worst_lo = np.full(n, drive[0]) if a >= 0 else np.resize(drive, n)
    assert max(run(worst_hi)) == pytest.approx(hi, rel=1e-9)
    assert min(run(worst_lo)) == pytest.approx(lo, rel=1e-9, abs=1e-12)


def test_the_defaults_recursions_are_declared_at_their_tight_invariant_bound(model):
    """Simulating each self-referencing dot with its worst-case inputs (each input at the end
    of its interval that pushes the output outwards, every step) approaches the declared
    interval and never exceeds it."""
    fp = design_with(model).to_dict()["fixed_point"]
    iv = fp["intervals"]
    for name in ("force_filter", "pid_deriv"):
        dot = fp["dots"][name]
        out = dot["out"]
        (a,) = [t["value"] for t in dot["terms"] if t["signal"] == out]
        others = [t for t in dot["terms"] if t["signal"] != out]
        assert 0 < a < 1
        for side, end in ((1, iv[out][1]), (-1, iv[out][0])):
            drive = dot["bias_value"] + sum(t["value"] * (max if side * t["value"] > 0 else min)(iv[t["signal"]]) for t in others)
            y, peak = 0.0, 0.0
            for _ in range(int(40 / (1 - a))):
                y = a * y + drive
                peak = max(peak, side * y)
            assert peak <= side * end * (1 + 1e-12), (name, side, peak, end)
            assert peak == pytest.approx(side * end, rel=1e-9), (name, side, peak, end)
    recursions = {r["dot"]: r for r in fp["recursions"]}
    assert set(recursions) == {"force_filter", "pid_deriv", "obs_correct_x", "obs_correct_v", "obs_correct_d"}
    assert recursions["pid_deriv"]["invariant"] == pytest.approx(iv["pid_D"], rel=1e-12)
    assert recursions["force_filter"]["invariant"] == pytest.approx(iv["fe"], rel=1e-12)
    for name in ("obs_correct_x", "obs_correct_v", "obs_correct_d"):  # the l1 bound, tighter than one step
        out = recursions[name]["out"]
        assert recursions[name]["declared"] == list(iv[out]) and recursions[name]["invariant"] is None
        assert inside(iv[out], recursions[name]["one_step"])


def test_the_observer_states_stay_inside_their_l1_bounds(model):
    """The observer's box is not one-step invariant (rho(|A_e|) > 1: no box is), so its states
    are declared at their l1 bound, which holds for every trajectory: check it against the
    worst-case inputs of each state (the signs of its impulse responses) from the worst start."""
    d = design_with(model).to_dict()
    obs, fp = d["observer"], d["fixed_point"]
    ad, bd, L = np.array(obs["Ad"]), np.array(obs["Bd"]), np.array(obs["L"])
    ic = np.eye(3) - np.outer(L, [1.0, 0.0, 0.0])
    a_e, b_w = ic @ ad, ic @ bd
    assert max(abs(np.linalg.eigvals(np.abs(a_e)))) > 1
    y_max, w_max = max(map(abs, fp["intervals"]["y"])), fp["intervals"]["w"][1]
    declared = np.array([fp["intervals"][s][1] for s in ("x", "v", "d")])
    k, fe_max = d["stage"]["k"], max(map(abs, fp["intervals"]["fe_raw"]))
    n = 3000
    h_y, h_w = [L], [b_w]
    for _ in range(n - 1):
        h_y.append(a_e @ h_y[-1])
        h_w.append(a_e @ h_w[-1])
    for j in range(3):
        # inputs y(k - t) = y_max sign(h_y[t][j]), w(k - 1 - t) = w_max sign(h_w[t][j]), run from the start
        ys = y_max * np.sign([h[j] for h in h_y])[::-1]
        ws = w_max * np.sign([h[j] for h in h_w])[::-1]
        for y0 in (y_max, -y_max):
            s = np.array([y0, 0.0, k * y0 + fe_max * np.sign(y0)])
            peak = abs(s[j])
            for t in range(n):
                s = a_e @ s + b_w * ws[t] + L * ys[t]
                peak = max(peak, abs(s[j]))
            assert peak <= declared[j]
            assert peak >= 0.5 * declared[j]  # the l1 part is reached; the start's part is loose
    assert np.allclose(declared, observer_bounds(obs, y_max, w_max, np.array([y_max, 0.0, k * y_max + fe_max])))


# Second-order recursions y(k) = a1 y(k-1) + a2 y(k-2) + s(k) (a notch's, a biquad's): (a1, a2),
# named by their roots. Lightly damped complex pairs, real pairs of either sign, a double root.
def _pair(r, theta):
    return 2 * r * np.cos(theta), -r * r


SECOND_ORDER = {
    "resonant r=0.99 at 0.3 rad": _pair(0.99, 0.3),
    "resonant r=0.95 at 1.2 rad": _pair(0.95, 1.2),
    "resonant r=0.9 at 2.6 rad (a1 < 0)": _pair(0.9, 2.6),
    "real 0.9 and 0.5": (1.4, -0.45),
    "real 0.8 and -0.6": (0.2, 0.48),
    "double root 0.7": (1.4, -0.49),
}
DRIVE = (-0.3, 1.0)


def impulse(a1, a2, n):
    h = [1.0, a1]
    while len(h) < n:
        h.append(a1 * h[-1] + a2 * h[-2])
    return np.array(h[:n])


def run2(a1, a2, sequence, y1=0.0, y2=0.0):
    """Every value of y(k) = a1 y(k-1) + a2 y(k-2) + s(k) from (y(-1), y(-2)) = (y1, y2)."""
    seen = []
    for s in sequence:
        y1, y2 = a1 * y1 + a2 * y2 + s, y1
        seen.append(y1)
    return np.array(seen)


def check_second_order_bound(a1, a2, drive, bound, n=6000, seed=2):
    """The bound holds every trajectory from rest under random, bang-bang and worst-case
    drives (sign(h) patterns), and the worst-case drives reach its ends."""
    assert bound is not None, "no bound for a stable recursion"
    lo, hi = bound
    tol = 1e-12 * max(abs(lo), abs(hi))
    rng = np.random.default_rng(seed)
    c, r = 0.5 * (drive[0] + drive[1]), 0.5 * (drive[1] - drive[0])
    sign = np.sign(impulse(a1, a2, n))[::-1]  # s(k) = c + r sign(h(n - 1 - k)): y(n - 1) at the upper end
    worst_hi, worst_lo = c + r * sign, c - r * sign
    for sequence in (rng.uniform(*drive, n), rng.choice(drive, n), np.resize(drive, n), np.full(n, drive[1]),
                     np.full(n, drive[0]), worst_hi, worst_lo):
        seen = run2(a1, a2, sequence)
        assert lo - tol <= seen.min() and seen.max() <= hi + tol, (a1, a2, (seen.min(), seen.max()), bound)
    assert run2(a1, a2, worst_hi)[-1] == pytest.approx(hi, rel=1e-8)
    assert run2(a1, a2, worst_lo)[-1] == pytest.approx(lo, rel=1e-8)


@pytest.mark.parametrize("name", SECOND_ORDER)
def test_the_second_order_bound_holds_every_trajectory_and_is_reached(name):
    from design.fixed_point import second_order_invariant

    a1, a2 = SECOND_ORDER[name]
    check_second_order_bound(a1, a2, DRIVE, second_order_invariant(a1, a2, DRIVE))


def test_the_second_order_bound_of_a_slow_resonance_counts_its_long_tail():
    """r = 0.999: the impulse response needs about 20,000 terms to decay to 1e-9."""
    from design.fixed_point import second_order_invariant

    a1, a2 = _pair(0.999, 0.05)
    check_second_order_bound(a1, a2, DRIVE, second_order_invariant(a1, a2, DRIVE), n=40000)


@pytest.mark.parametrize("a", [0.99, 0.7276, 0.3, 0.0, -0.5, -0.95])
def test_the_second_order_bound_with_a2_zero_is_the_first_order_invariant(a):
    from design.fixed_point import first_order_invariant, second_order_invariant

    lo2, hi2 = second_order_invariant(a, 0.0, DRIVE)
    lo1, hi1 = first_order_invariant(a, DRIVE)
    assert lo2 <= lo1 and hi1 <= hi2  # sound: the tail's bound only widens it
    assert (lo2, hi2) == pytest.approx((lo1, hi1), rel=1e-8)


@pytest.mark.parametrize("a1, a2", [(1.0, 0.0), (0.5, 0.6), (-0.5, 0.6), (0.0, -1.0), _pair(1.0, 0.4), _pair(1.001, 1.0)])
def test_an_unstable_second_order_recursion_has_no_bound(a1, a2):
    from design.fixed_point import second_order_invariant

    assert second_order_invariant(a1, a2, DRIVE) is None


def test_a_second_order_start_is_joined_on_the_drive():
    """From rest with a drive that excludes 0 (a step from 0 to [0.9, 1]), a resonant pair's
    step response overshoots the drive's own interval: the start joins the drive (s0 = 0 before
    the first step), and that interval holds the trajectories from rest, as it does from a start
    y0 held before (s0 = y0 (1 - a1 - a2)). The box J x J is not one-step invariant."""
    from design.fixed_point import second_order_invariant

    a1, a2 = _pair(0.95, 0.3)
    drive, n = (0.9, 1.0), 3000
    _, hi_alone = second_order_invariant(a1, a2, drive)
    assert run2(a1, a2, np.full(n, drive[1])).max() > 1.2 * hi_alone  # the overshoot
    lo, hi = second_order_invariant(a1, a2, drive, start=0.0)
    assert (lo, hi) == second_order_invariant(a1, a2, (0.0, 1.0))
    rng = np.random.default_rng(3)
    for sequence in (np.full(n, drive[1]), np.full(n, drive[0]), rng.uniform(*drive, n), rng.choice(drive, n)):
        seen = run2(a1, a2, sequence)
        assert lo <= seen.min() and seen.max() <= hi
    y0 = 40.0
    lo, hi = second_order_invariant(a1, a2, drive, start=y0)
    for sequence in (np.full(n, drive[0]), np.full(n, drive[1]), rng.choice(drive, n)):
        seen = run2(a1, a2, sequence, y0, y0)
        assert lo <= seen.min() and seen.max() <= hi
    # One step from the box J x J (a1 > 0 > a2) reaches a1 hi + a2 lo + H, beyond hi.
    assert a1 * hi + a2 * lo + drive[1] > hi


SEEDED_SECOND_ORDER_FAULTS = {  # _impulse_l1 -> its faulty replacement
    # the l1 norm without its tail's bound: short by the tail it stopped at
    "no tail bound": lambda l1: lambda a1, a2: (l1(a1, a2)[0], 0.0),
    # sum(h) for sum|h|: the alternating part of h dropped
    "sum h for sum |h|": lambda l1: lambda a1, a2: (abs(1 / (1 - a1 - a2)), 0.0),
}


@pytest.mark.parametrize("fault, pair", [("no tail bound", "resonant r=0.99 at 0.3 rad"),
                                         ("sum h for sum |h|", "resonant r=0.99 at 0.3 rad"),
                                         ("a2 sign flipped", "real 0.8 and -0.6"),  # still stable flipped
                                         ("a2 sign flipped", "resonant r=0.99 at 0.3 rad")])  # unstable flipped: None
def test_seeded_faults_in_the_second_order_bound_fail_its_check(fault, pair, monkeypatch):
    """Each seeded fault in second_order_invariant makes check_second_order_bound fail (a
    permanent form of the faults seeded by hand in its source). With real positive roots h >= 0,
    so sum h is sum |h| there: that fault shows only on an oscillating response."""
    import design.fixed_point as fp

    a1, a2 = SECOND_ORDER[pair]
    if fault == "a2 sign flipped":
        bound = fp.second_order_invariant(a1, -a2, DRIVE)
    else:
        monkeypatch.setattr(fp, "_impulse_l1", SEEDED_SECOND_ORDER_FAULTS[fault](fp._impulse_l1))
        bound = fp.second_order_invariant(a1, a2, DRIVE)
    with pytest.raises(AssertionError):
        check_second_order_bound(a1, a2, DRIVE, bound)
