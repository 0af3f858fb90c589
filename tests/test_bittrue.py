"""The bit-true model of the fixed-point step (sim/verification/bittrue.py) against docs/fixed-point.md and
against the float reference laws (design/laws.py).

- the integer helpers, on hand-computed cases and against an exact-rational formula;
- every dot of the design, fast path against the literal rule (`dot_reference`);
- closed loop on a short table2: tracking RMS within 2 % of the float laws;
- shadow runs on one recorded input stream (see the notes there on what can and cannot agree);
- the state words, and 100,000 random steps over the full input ranges, for W = 32 and W = 24.
"""
import dataclasses
import math
import random
from fractions import Fraction

import numpy as np
import pytest

from design.laws import PidFloat, SmcFloat
from design.typed import FixedPoint, FrozenDict, Term
from sim.loop.closed_loop import metrics, run_closed_loop
from sim.loop.plant_design import design_from_spec
from sim.plant.scenario import load_scenario
from sim.verification.bittrue import (
    INT64_MAX,
    INT64_MIN,
    BitTrueController,
    BitTruePid,
    BitTrueSmc,
    Dot,
    add,
    add64,
    clamp,
    dot_reference,
    sat,
    shift_round,
    sub,
    to_q,
)
from tests.code_compare import EXPLAINED, code_bound, code_reason, dot_bound, float_code, running_code_bound

SHORT_S = 2.0


# The session's design fixtures (tests/conftest.py), built once per worker.
@pytest.fixture(scope="module")
def spec(default_spec):
    return default_spec


@pytest.fixture(scope="module")
def pi_record(plant_model):
    return plant_model


@pytest.fixture(scope="module")
def dsg(default_design):
    return default_design


@pytest.fixture(scope="module")
def dsg24(spec, pi_record):
    """The same design on 24-bit words (the W-bit saturations then differ from int32's)."""
    s24 = dataclasses.replace(spec, fixed_point=dataclasses.replace(spec.fixed_point, word_bits=24))
    return design_from_spec(s24, pi_record)


@pytest.fixture(scope="module")
def short_table2():
    return load_scenario("table2").replace(run={"duration_s": SHORT_S})


@pytest.fixture(scope="module")
def float_runs(dsg, short_table2):
    """One closed-loop run of each float law: the RMS baseline and the recorded input streams."""
    return {law: run_closed_loop(short_table2, cls(dsg), progress=False)
            for law, cls in (("smc", SmcFloat), ("pid", PidFloat))}


def inputs_of(run):
    return list(zip(run["pos_code"].tolist(), run["force_code"].tolist(),
                    run["xd"].tolist(), run["vd"].tolist(), run["ad"].tolist()))


# ------------------------------------------------------------------------------ integer helpers

def test_shift_round_hand_cases():
    assert shift_round(-3, 1) == -1    # -1.5 -> -1 (half up)
    assert shift_round(3, 1) == 2      # 1.5 -> 2
    assert shift_round(-5, 1) == -2    # -2.5 -> -2 (half up, not away from zero)
    assert shift_round(5, 1) == 3
    assert shift_round(-1, 1) == 0     # -0.5 -> 0
    assert shift_round(1, 1) == 1      # 0.5 -> 1
    assert shift_round(-7, 2) == -2    # -1.75 -> -2
    assert shift_round(-6, 2) == -1    # -1.5 -> -1
    assert shift_round(6, 2) == 2      # 1.5 -> 2
    assert shift_round(5, 2) == 1      # 1.25 -> 1
    assert shift_round(12345, 0) == 12345
    assert shift_round(-12345, 0) == -12345
    assert shift_round(3, -4) == 48
    assert shift_round(-3, -4) == -48
    # left shifts saturate to 64 bits
    assert shift_round(1, -62) == 2**62
    assert shift_round(1, -63) == INT64_MAX
    assert shift_round(-1, -63) == INT64_MIN   # -2^63 is representable
    assert shift_round(-1, -64) == INT64_MIN
    assert shift_round(2**31 - 1, -40) == INT64_MAX
    # the largest product, shifted right: exact, no overflow
    assert shift_round(2**62, 62) == 1
    assert shift_round(-(2**62), 63) == 0      # -0.5 -> 0
    assert shift_round(2**62, 63) == 1         # 0.5 -> 1


def test_shift_round_matches_exact_rationals():
    rng = random.Random(7)
    for _ in range(20000):
        x = rng.randint(-(2**63), 2**63 - 1) >> rng.randrange(0, 63)
        sh = rng.randrange(1, 63)
        assert shift_round(x, sh) == math.floor(Fraction(x, 2**sh) + Fraction(1, 2))
        # a tie exactly
        t = (2 * rng.randint(-(2**20), 2**20) + 1) << (sh - 1)
        assert shift_round(t, sh) == math.floor(Fraction(t, 2**sh) + Fraction(1, 2))


def test_saturation_at_word_limits():
    assert sat(2**31 - 1, 32) == 2**31 - 1
    assert sat(2**31, 32) == 2**31 - 1
    assert sat(-(2**31), 32) == -(2**31)
    assert sat(-(2**31) - 1, 32) == -(2**31)
    assert sat(2**23 - 1, 24) == 2**23 - 1
    assert sat(2**23, 24) == 2**23 - 1
    assert sat(-(2**23), 24) == -(2**23)
    assert sat(-(2**23) - 1, 24) == -(2**23)
    assert sat(10**30, 24) == 2**23 - 1
    assert sat(0, 24) == 0
    assert sub(2**23 - 1, -1, 24) == 2**23 - 1
    assert sub(-(2**23), 1, 24) == -(2**23)
    assert sub(-(2**31), 2**31 - 1, 32) == -(2**31)
    assert sub(5, 7, 24) == -2
    assert add(2**31 - 1, 1, 32) == 2**31 - 1
    assert add(-(2**23), -(2**23), 24) == -(2**23)
    assert add(-3, 5, 24) == 2
    assert clamp(5, -2, 3) == 3 and clamp(-5, -2, 3) == -2 and clamp(1, -2, 3) == 1


def test_add64_saturates():
    assert add64(INT64_MAX, 1) == INT64_MAX
    assert add64(INT64_MAX, INT64_MAX) == INT64_MAX
    assert add64(INT64_MIN, -1) == INT64_MIN
    assert add64(INT64_MIN, INT64_MIN) == INT64_MIN
    assert add64(INT64_MAX, INT64_MIN) == -1
    assert add64(INT64_MAX - 5, 5) == INT64_MAX
    assert add64(INT64_MIN + 5, -5) == INT64_MIN
    assert add64(2**62, 2**62) == INT64_MAX
    assert add64(-(2**62), -(2**62)) == INT64_MIN
    assert add64(17, -20) == -3


def test_to_q_rounds_half_up_and_saturates():
    assert to_q(0.5, 0, 32) == 1
    assert to_q(-0.5, 0, 32) == 0
    assert to_q(-1.5, 0, 32) == -1
    assert to_q(2.5, 0, 32) == 3
    assert to_q(0.49999999999999994, 0, 32) == 0      # naive floor(x + 0.5) in doubles gives 1
    assert to_q(4503599627370497.0, 0, 64) == 4503599627370497  # 2^52 + 1: naive gives 2^52 + 2
    assert to_q(1e-6, 42, 32) == math.floor(Fraction(1e-6) * 2**42 + Fraction(1, 2))
    assert to_q(-3.3e-6, 42, 32) == math.floor(Fraction(-3.3e-6) * 2**42 + Fraction(1, 2))
    assert to_q(1.0, 31, 32) == 2**31 - 1             # saturates, 2^31 does not fit
    assert to_q(-1.0, 31, 32) == -(2**31)
    assert to_q(1.0, 23, 24) == 2**23 - 1
    assert to_q(1e300, 60, 24) == 2**23 - 1           # ldexp overflow -> saturation
    assert to_q(-math.inf, 10, 24) == -(2**23)
    assert to_q(math.inf, 10, 32) == 2**31 - 1
    assert to_q(3, 2, 32) == 12 and to_q(Fraction(-5, 8), 2, 32) == -2  # -2.5 -> -2
    with pytest.raises(ValueError):
        to_q(math.nan, 10, 32)
    rng = random.Random(3)
    for _ in range(20000):
        v = rng.choice((rng.uniform(-1, 1) * 2.0 ** rng.randint(-70, 20), (rng.randint(-999, 999) + 0.5) * 2.0 ** -rng.randint(0, 50)))
        f, bits = rng.randint(-8, 62), rng.choice((24, 32))
        assert to_q(v, f, bits) == sat(math.floor(Fraction(v) * Fraction(2) ** f + Fraction(1, 2)), bits), (v, f)


# ------------------------------------------------------------------------------ dots

def test_design_numbers_are_self_consistent(dsg):
    """shift = coef_frac_bits + f_signal - f_out and out_frac_bits = f(out class), for every term."""
    fp = dsg.to_dict()["fixed_point"]  # the numbers as design.json holds them
    fmt, cls = fp["formats"], fp["signal_class"]
    for name, entry in fp["dots"].items():
        f_out = fmt[cls[entry["out"]]]
        assert entry["out_frac_bits"] == f_out, name
        for t in entry["terms"]:
            assert t["shift"] == t["coef_frac_bits"] + fmt[cls[t["signal"]]] - f_out, (name, t)
            if "accumulator" in entry:  # the normal form: coef = K 2^32 + R, |K| < 2^31, shift 32
                assert t["shift"] == 32 and -(2**31) <= (t["coef"] + 2**31) >> 32 < 2**31, (name, t)
            else:
                assert fp["word_min"] <= t["coef"] <= fp["word_max"], (name, t)


@pytest.mark.parametrize("which", ["dsg", "dsg24"])
def test_fast_dots_equal_the_literal_rule(which, request):
    """The compiled dots the step calls, and ev(env), against dot_reference on random and extreme words."""
    typed = request.getfixturevalue(which).fixed_point
    fp = typed.to_dict()  # the literal rule reads the dots as design.json holds them
    lo, hi = fp["word_min"], fp["word_max"]
    dots = {**BitTrueSmc(typed).dots, **BitTruePid(typed).dots}
    assert set(dots) == set(fp["dots"])
    rng = random.Random(11)
    extremes = [lo, hi, 0, -1, 1, lo + 1, hi - 1]
    for name, dot in dots.items():
        entry = fp["dots"][name]
        assert dot.fast and dot.call is not None, name
        for i in range(1000):
            env = {}
            for p in dot.params:
                if fp["signal_class"][p] == "code":
                    env[p] = rng.choice([0, 65535, rng.randrange(65536)])
                else:
                    env[p] = rng.choice(extremes) if i % 3 == 0 else rng.randint(lo, hi)
            want = dot_reference(entry, env)
            assert dot.call(*(env[p] for p in dot.params)) == want, (name, env)
            assert dot.ev(env) == want, (name, env)


def test_a_dot_that_can_saturate_follows_the_document_order():
    """add64 saturates each partial sum: MAX then MIN gives -1, where exact arithmetic gives 0."""
    big = 2**31 - 1
    entry = {"out": "q", "out_frac_bits": 0, "out_word_bits": 32, "bias": 0,
             "terms": [{"signal": "a", "coef": 2**30, "shift": -40}, {"signal": "b", "coef": -(2**30), "shift": -40}]}
    dot = Dot("synthetic", entry, ("a", "b"))
    assert not dot.fast
    assert dot.ev({"a": big, "b": big}) == -1
    assert dot.call(big, big) == -1
    with pytest.raises(ValueError):
        Dot("synthetic", entry, ("a",))  # reads b, which it is not given
    entry2 = dict(entry, bias=-7, clamp=[-3, 3])
    assert Dot("synthetic", entry2).ev({"a": big, "b": big}) == -3
    entry3 = {"out": "q", "out_frac_bits": 0, "out_word_bits": 24, "bias": 2**40,
              "terms": [{"signal": "a", "coef": -1, "shift": 0}]}
    assert Dot("synthetic", entry3).ev({"a": 5}) == 2**23 - 1


def _with_dots(fp: FixedPoint, **dots) -> FixedPoint:
    """A copy of the typed section with dots replaced (a dot None: removed), past the loader's
    checks (dataclasses.replace checks nothing): the bit-true model's own checks must catch it."""
    kept = {name: dot for name, dot in {**fp.dots, **dots}.items() if dot is not None}
    return dataclasses.replace(fp, dots=FrozenDict(kept))


def test_construction_rejects_numbers_the_document_does_not_allow(dsg):
    fp = dsg.fixed_point
    with pytest.raises(ValueError, match="sliding"):
        BitTrueSmc(_with_dots(fp, sliding=dataclasses.replace(fp.dots["sliding"], clamp=(-5, 5))))
    extra = Term(signal="w", coef=1, coef_frac_bits=0, shift=0, value=1.0)
    with pytest.raises(ValueError, match="law"):
        BitTrueSmc(_with_dots(fp, law=dataclasses.replace(fp.dots["law"], terms=(*fp.dots["law"].terms, extra))))
    with pytest.raises(ValueError, match="pid_out"):
        BitTruePid(_with_dots(fp, pid_out=None))
    with pytest.raises(ValueError):
        BitTrueSmc(fp).step(70000, 0, 0, 0, 0)


# ------------------------------------------------------------------------------ closed loop

@pytest.mark.parametrize("law", ["smc", "pid"])
def test_closed_loop_rms_within_2_percent_of_float(law, dsg, short_table2, float_runs):
    fixed = run_closed_loop(short_table2, BitTrueController(dsg, law), progress=False)
    rms_fixed = metrics(fixed, dsg)["rms_um"]
    rms_float = metrics(float_runs[law], dsg)["rms_um"]
    print(f"{law}: RMS fixed {rms_fixed:.6f} um, float {rms_float:.6f} um, "
          f"ratio - 1 = {rms_fixed / rms_float - 1:+.2e}")
    assert abs(rms_fixed / rms_float - 1) <= 0.02  # the requirement (issue 4)
    # Regression: measured -7.7e-6 (SMC) and -3.4e-7 (PID); 1e-4 leaves 13x over the SMC's for
    # other machines, and a position ADC reading one code off (5e-4) fails it, far inside 2 %.
    assert abs(rms_fixed / rms_float - 1) <= 1e-4


def test_controller_converts_its_words_back(dsg):
    f = dsg.fixed_point.formats
    ctl = BitTrueController(dsg, "smc")
    ctl.step(30000, 20000, 5e-6, 1e-5, 0.01)
    assert ctl.u == ctl.model.u * 2.0 ** -f["force"]
    assert ctl.s == ctl.model.S * 2.0 ** -f["sliding"]
    assert ctl.p_est == ctl.model.d * 2.0 ** -f["force"]
    pid = BitTrueController(dsg, "pid")
    pid.step(30000, 20000, 5e-6, 0.0, 0.0)
    assert pid.s == pid.model.pid_I * 2.0 ** -f["integral"] and pid.p_est == 0.0
    assert pid.u == pid.model.pid_u * 2.0 ** -f["force"]
    with pytest.raises(ValueError):
        BitTrueController(dsg, "lqr")


# ------------------------------------------------------------------------------ shadow runs
#
# The recorded stream of the float SMC's closed-loop run is replayed into the float SmcFloat
# and the bit-true SMC. Replayed, the loop through the plant is open: the SMC with perturbation
# estimation then has a slow internal mode along which u and p_est (= d^) move together
# (u contains -d^, and d^ + u(k-1) is all the observer's prediction sees), and only the plant
# closes it. The fixed first-order force filter has a dead band (its state rounds each sample,
# by < 1 LSB for its two terms, so fe sits up to 1 LSB / (1 - alpha) ~ 80 LSB from the float
# one, and with a mean offset of its own), and that persistent offset drives the mode:
# free-running, u drifts apart roughly linearly in time (several 1e-2 N in 2 s) while u + p_est
# agrees to < 1e-4 N. A free-running bound of 1e-3 N on u, or DAC codes within 1, therefore
# cannot hold for the SMC; they are checked where they are meaningful: per step, with the float
# state re-loaded from the fixed state before each sample (test_shadow_per_step).

def _stress_reference(run):
    """The recorded codes, with the force code jumping by +15000 every other 50 samples and a
    5 Hz, 25 um reference around 12 um that leaves the stroke on both sides (saturation)."""
    t = run["time"]
    w = 2 * np.pi * 5.0
    force = run["force_code"].copy()
    force[(np.arange(len(t)) // 50) % 2 == 1] += 15000
    xd, vd, ad = 12e-6 + 25e-6 * np.sin(w * t), 25e-6 * w * np.cos(w * t), -25e-6 * w * w * np.sin(w * t)
    return list(zip(run["pos_code"].tolist(), np.clip(force, 0, 65535).tolist(), xd.tolist(), vd.tolist(), ad.tolist()))


def _lsb_errors(f, m, fmt, law):
    """|fixed - float| of each state word after one step, in LSB of its format."""
    q = lambda word, klass: word * 2.0 ** -fmt[klass]  # noqa: E731
    err = lambda word, real, klass: abs(q(word, klass) - real) / 2.0 ** -fmt[klass]  # noqa: E731
    if law == "smc":
        s = f.observer.s
        # the fixed step's update has predicted the next sample; the float law predicts there
        pred = np.asarray(f.observer.Ad) @ s + np.asarray(f.observer.Bd) * (f.u_prev - f.fe)
        return {"x": err(m.x, s[0], "position"), "v": err(m.v, s[1], "velocity"), "d": err(m.d, s[2], "force"),
                "fe": err(m.fe, f.fe, "force"), "xp": err(m.xp, pred[0], "position"),
                "vp": err(m.vp, pred[1], "velocity"), "dp": err(m.dp, pred[2], "force"),
                "S": err(m.S, f.s, "sliding")}
    return {"pid_e_prev": err(m.pid_e_prev, f.e_prev, "position"), "pid_D": err(m.pid_D, f.deriv, "velocity"),
            "pid_I": err(m.pid_I, f.integral, "integral")}


def _load_float_state(f, m, fmt: dict, law: str) -> None:
    """Put the bit-true state (as reals) into the float law (its internals, for this test)."""
    q = lambda word, klass: word * 2.0 ** -fmt[klass]  # noqa: E731
    if law == "smc":
        f.first = bool(m.first)
        f.observer.s = [q(m.x, "position"), q(m.v, "velocity"), q(m.d, "force")]
        f.observer.fe_prev = q(m.fe, "force")  # the force held over the interval
        f.fe, f.u_prev, f.s = q(m.fe, "force"), q(m.u_prev, "force"), q(m.S, "sliding")
    else:
        f.e_prev = None if m.first else q(m.pid_e_prev, "position")
        f.deriv, f.integral = q(m.pid_D, "velocity"), q(m.pid_I, "integral")
    f.compensator.z = [q(z, "normalised") for z in m.z]


@pytest.mark.parametrize("law", ["smc", "pid"])
@pytest.mark.parametrize("stream", ["recorded", "stress"])
def test_shadow_per_step(law, stream, dsg, float_runs):
    """One step from the same state, for every sample of a stream: |u_fixed - u_float| <= 21 LSB
    of the force format (1e-5 N at 2^-21 N, 2e-5 N at 2^-20 N) and <= the design's own bound
    fixed_point.quantisation.u_N when it states one (and u_prev = k x_app, which follows u),
    every other state word within 4 LSB of the float one, and every DAC code equal to the float's
    except where `code_reason` gives the reason: the float code below code_min at the
    voltage limit, or the float's unrounded code within the one-step bound B (`code_bound`) of
    a rounding boundary (B < 1/2, so such codes differ by 1).

    What one step can differ by: the law's 9 rounded terms (<= 4.5 LSB of u), the one-step
    roundings of x^, v^, d^, fe, S, r carried through the law's coefficients (a few LSB more)
    and the coefficients' quantisation (~1e-9 relative on terms of a few N): ~10 LSB, 21 leaves
    a margin of 2 (measured: <= 5.3 LSB). Each state word is a dot or a sum of
    at most four rounded terms plus inputs already within ~1 LSB: <= 4 LSB (measured <= 2.3), but
    the PID's D, which takes (1 - alpha)/Ts times e's error (about 5 LSB of velocity per LSB of
    position for the robust PID's formats): <= 1 + 1.5 that gain (measured 6.5 against 8.7).
    The code: x_app = u / k moves ~3e-11 m, ~0.05 DAC code, so codes differ only where the float
    code sits at a rounding boundary (B, the design's bound, is 0.27 codes for the SMC; measured
    distances are below 0.05). The stress stream (force steps of 15000 codes, a reference
    beyond the stroke: the command saturates) exercises the observer's use of fe and the
    anti-windup decisions, which the free-running comparison cannot isolate.
    """
    fmt = dsg.fixed_point.formats
    run = float_runs[law]
    stream_in = inputs_of(run) if stream == "recorded" else _stress_reference(run)[:6_000]
    f = SmcFloat(dsg) if law == "smc" else PidFloat(dsg)
    b = BitTrueController(dsg, law)
    f.reset(), b.reset()
    du, dcode, worst = [], [], {}
    bound, consts, unexplained = code_bound(dsg, law), dsg.fixed_point.constants, []
    reasons, boundary = dict.fromkeys(EXPLAINED, 0), 0.0
    assert bound < 0.5
    for k, args in enumerate(stream_in):
        if k:
            _load_float_state(f, b.model, fmt, law)
        code_f, code_b = f.step(*args), b.step(*args)
        why, distance = code_reason(code_b, code_f, float_code(f, dsg), bound, consts)
        if why in reasons:
            reasons[why] += 1
            boundary = max(boundary, distance) if why == "rounding boundary" else boundary
        else:
            unexplained.append(f"step {k}: {why}")
        du.append(max(abs(b.u - f.u), abs(b.model.u_prev - f.u_prev * 2.0 ** fmt["force"]) * 2.0 ** -fmt["force"])
                  if law == "smc" else b.u - f.u)
        dcode.append(code_b - code_f)
        for name, e in _lsb_errors(f, b.model, fmt, law).items():
            worst[name] = max(worst.get(name, 0.0), e)
    du, dcode = np.abs(du), np.abs(dcode)
    print(f"{law} per step ({stream}): max |du| = {du.max():.3g} N ({du.max() / 2.0 ** -fmt['force']:.2f} LSB), rms {np.sqrt(np.mean(du**2)):.3g} N, "
          f"codes differing by 1: {np.mean(dcode == 1):.3%}, by more: {np.mean(dcode > 1):.3%}; "
          f"worst state error (LSB): " + ", ".join(f"{n} {v:.2f}" for n, v in worst.items()))
    print(f"  codes: {reasons} (bound B = {bound:.3f} codes, largest distance to the boundary {boundary:.3f})")
    lsb_u = 2.0 ** -fmt["force"]
    assert du.max() <= 21 * lsb_u
    if law == "smc":  # the design's own one-step bound
        assert du.max() <= dsg.fixed_point.quantisation["u_N"]
    assert not unexplained, f"{len(unexplained)} codes differ without a reason: " + "; ".join(unexplained[:3])
    limits = dict.fromkeys(worst, 4.0)
    if law == "pid":  # D takes (1 - alpha)/Ts (e - e_prev): e's 1.5 LSB (code map, subtraction) in LSB of velocity
        ts, alpha = dsg.sample_time_s, math.exp(-2 * math.pi * dsg.pid.derivative_filter_Hz * dsg.sample_time_s)
        gain = (1 - alpha) / ts * 2.0 ** (fmt["velocity"] - fmt["position"])
        limits["pid_D"] = 1.0 + 1.5 * gain
    assert all(worst[n] <= limits[n] for n in worst), (worst, limits)


class _FeOffsetSmc(SmcFloat):
    """The float SMC with its filtered contact force held `offset` N away (after the first sample)."""

    offset = 0.0

    def step(self, *args):
        if not self.first:
            self.fe += self.offset * (1 - self.force_alpha)  # the filter then settles at fe + offset
        return super().step(*args)


def test_shadow_smc_free_running(dsg, float_runs):
    """Free-running replay: the drift lies along the (u, p_est) mode and is the filter's dead band's.

    Asserted: |fe_fixed - fe_float| <= delta = 1 LSB / (1 - alpha) (the dead band of the fixed
    filter); |(u + p_est)_fixed - (u + p_est)_float| <= 1e-3 N; and |du| no larger than the
    float law's own drift with fe held a constant +-delta off (the worst dead-band offset).
    """
    fmt = dsg.fixed_point.formats
    lsb_f = 2.0 ** -fmt["force"]
    alpha = math.exp(-2 * math.pi * dsg.smc.force_filter_Hz * dsg.sample_time_s)
    delta = lsb_f / (1 - alpha)
    stream = inputs_of(float_runs["smc"])
    f, b = SmcFloat(dsg), BitTrueController(dsg, "smc")
    f.reset(), b.reset()
    du, dsum, dfe, dcode = [], [], [], []
    for args in stream:
        code_f, code_b = f.step(*args), b.step(*args)
        du.append(b.u - f.u)
        dsum.append((b.u + b.p_est) - (f.u + f.p_est))
        dfe.append(b.model.fe * lsb_f - f.fe)
        dcode.append(code_b - code_f)
    drift = 0.0  # the law is linear away from its clamps: -delta drifts by as much the other way
    ref, off = SmcFloat(dsg), _FeOffsetSmc(dsg)
    off.offset = delta
    ref.reset(), off.reset()
    for args in stream:
        ref.step(*args), off.step(*args)
        drift = max(drift, abs(off.u - ref.u))
    du, dsum, dcode = np.abs(du), np.abs(dsum), np.abs(dcode)
    print(f"SMC free-running: max |du| = {du.max():.3g} N (at {np.argmax(du) * 1e-4:.3f} s), "
          f"max |d(u + p_est)| = {dsum.max():.3g} N, fe: max {np.max(np.abs(dfe)):.3g} N, mean "
          f"{np.mean(dfe):+.3g} N (dead band {delta:.3g} N, float drift at +-delta {drift:.3g} N), "
          f"codes within 1: {np.mean(dcode <= 1):.2%}, max code difference {dcode.max()}")
    assert np.max(np.abs(dfe)) <= delta
    assert dsum.max() <= 1e-3
    assert du.max() <= drift


def test_shadow_pid_free_running(dsg, float_runs):
    """The PID has no such mode: free-running |du| <= 1e-4 N, and every DAC code equal to the
    float's except where `code_reason` gives the reason.

    Its integral sums Ts e with e rounded (<= 1/2 LSB of position = 1.1e-13 m, the same for a
    repeated code): k ki Ts N LSB/2 = 3e5 * 635 * 1e-4 * 2e4 * 1.1e-13 = 4.3e-5 N after 2 s at
    worst, plus a few LSB of u (4.8e-7 N) per step.

    Codes: the states drift apart, so the one-step bound does not hold; instead, at each step the
    compensator's input has differed from the float's by at most dx = the largest
    (|u_fixed - u_float| + pid_applied's own error) / k + 1/2 LSB (the clamp limits' rounding) so
    far, which moves the unrounded code by at most compensator_gain * dx (a play's state carries
    the largest error of its input so far), plus the one-step bound for the compensator's own
    roundings (`running_code_bound`). Measured: about 0.25 codes at most, and the codes that differ
    sit within 0.06 of a boundary; 2.9 % of them differ, all by 1.
    """
    fp = dsg.fixed_point
    k, f_u, consts = dsg.stage.k, fp.formats["force"], fp.constants
    applied = dot_bound(fp.dots["pid_applied"], {}, fp) + 0.5 * 2.0 ** -fp.formats["position"] * k
    step_bound = code_bound(dsg, "pid")
    f, b = PidFloat(dsg), BitTrueController(dsg, "pid")
    f.reset(), b.reset()
    du, dx, bounds, reasons, unexplained = [], 0.0, [], dict.fromkeys(EXPLAINED, 0), []
    for i, args in enumerate(inputs_of(float_runs["pid"])):
        code_f, code_b = f.step(*args), b.step(*args)
        du.append(abs(b.model.pid_u * 2.0 ** -f_u - f.u))
        dx = max(dx, (du[-1] + applied) / k * (1 + 1e-12))  # (and a margin for the doubles' roundings)
        bounds.append(running_code_bound(fp, step_bound, dx))
        why, _ = code_reason(code_b, code_f, float_code(f, dsg), bounds[-1], consts)
        if why in reasons:
            reasons[why] += 1
        else:
            unexplained.append(f"step {i}: {why}")
    du = np.array(du)
    print(f"PID free-running: max |du| = {du.max():.3g} N, codes: {reasons} (bound up to {max(bounds):.3f} codes)")
    assert du.max() <= 1e-4
    assert max(bounds) < 0.5  # so a code that differs differs by 1
    assert not unexplained, f"{len(unexplained)} codes differ without a reason: " + "; ".join(unexplained[:3])


# ------------------------------------------------------------------------------ literal transcription

class Literal:
    """docs/fixed-point.md transcribed line by line with the slow helpers (dot_reference, sub,
    add, clamp): the reference for the optimised step (inline saturations, compiled dots)."""

    def __init__(self, fp: dict, law: str):
        self.fp, self.law, self.W = fp, law, fp["word_bits"]
        self.c = fp["constants"]
        self.reset()

    def reset(self):
        n = len(self.c["play_r"])
        names = (["x", "v", "d", "fe", "u_prev", "S", "u", "xp", "vp", "dp"] if self.law == "smc"
                 else ["pid_e_prev", "pid_D", "pid_I", "pid_u"])
        self.st = {"first": 1, **{k: 0 for k in names}, "z": [0] * n}
        self.names = names
        self.wraps = 0

    def words(self):
        return [self.st["first"], *(self.st[k] for k in self.names), *self.st["z"]]

    def dot(self, name, **values):
        return dot_reference(self.fp["dots"][name], values)

    def sub(self, a, b):
        if self.fp.get("subtraction") == "wrap":
            return self._wrap(a - b)
        return sub(a, b, self.W)

    def add(self, a, b):
        if self.fp.get("subtraction") == "wrap":
            return self._wrap(a + b)
        return add(a, b, self.W)

    def _wrap(self, x):
        y = ((x + 2**31) % 2**32) - 2**31
        self.wraps += y != x  # a subtraction outside the word: the design's proof would be wrong
        return y

    def references(self, xd, vd, ad):
        limits = self.fp.get("reference_clamp")
        if limits is None:
            return xd, vd, ad
        return tuple(clamp(value, *limits[key]) for value, key in zip((xd, vd, ad), ("xd", "vd", "ad")))

    def compensator(self, x_app):
        c, st = self.c, self.st
        yn = self.dot("comp_in", x_app=x_app)
        dz = {}
        # the branch is the declared side (the real threshold's sign), not the quantised threshold's
        sides = self.fp.get("deadzone_side") or [(r > 0) - (r < 0) for r in self.fp["constants_real"]["deadzone_d"]]
        for j, (dj, side) in enumerate(zip(c["deadzone_d"], sides)):
            dz[f"dz{j}"] = (max(self.sub(yn, dj), 0) if side > 0 else min(self.sub(yn, dj), 0) if side < 0 else yn)
        g = self.dot("comp_deadzone", **dz)
        for i, r in enumerate(c["play_r"]):
            st["z"][i] = max(self.sub(g, r), min(self.add(g, r), st["z"][i]))
        un = self.dot("comp_out", **{f"z{i}": z for i, z in enumerate(st["z"])})
        return self.dot("dac", un=un)

    def step(self, pos_code, force_code, xd, vd, ad):
        return (self.smc if self.law == "smc" else self.pid)(pos_code, force_code, xd, vd, ad)

    def smc(self, pos_code, force_code, xd, vd, ad):
        st, c = self.st, self.c
        xd, vd, ad = self.references(xd, vd, ad)
        y = self.dot("pos_adc", pos_code=pos_code)
        fe_raw = self.dot("force_adc", force_code=force_code)
        if st["first"]:
            st["fe"] = fe_raw
            st["xp"], st["vp"] = y, 0
            st["dp"] = self.dot("obs_init_d", y=y, fe_raw=fe_raw)
            st["u_prev"], st["first"] = 0, 0
        else:
            st["fe"] = self.dot("force_filter", fe=st["fe"], fe_raw=fe_raw)
        innov = self.sub(y, st["xp"])
        st["x"] = self.dot("obs_correct_x", xp=st["xp"], innov=innov)
        st["v"] = self.dot("obs_correct_v", vp=st["vp"], innov=innov)
        st["d"] = self.dot("obs_correct_d", dp=st["dp"], innov=innov)
        wa = self.sub(st["u_prev"], st["fe"])
        a = self.dot("obs_accel", x=st["x"], v=st["v"], d=st["d"], wa=wa)
        e, de, dde = self.sub(st["x"], xd), self.sub(st["v"], vd), self.sub(a, ad)
        s_new = self.dot("sliding", S=st["S"], dde=dde, de=de, e=e, fe=st["fe"])
        r = self.dot("ratio", S_new=s_new)
        u = self.dot("law", v=st["v"], x=st["x"], fe=st["fe"], d=st["d"], ad=ad, de=de, e=e, S_new=s_new, r=r)
        direction = -1 if u < c["u_min"] else 1 if u > c["u_max"] else 0
        x_app = self.dot("command", u=u)
        if not ((direction < 0 and s_new > st["S"]) or (direction > 0 and s_new < st["S"])):
            st["S"] = s_new
        st["u"] = u
        st["u_prev"] = self.dot("applied", x_app=x_app)
        code = self.compensator(x_app)
        # the update: the prediction for the next sample, the force held over the interval
        w = self.sub(st["u_prev"], st["fe"])
        old = dict(x=st["x"], v=st["v"], d=st["d"], w=w)
        st["xp"], st["vp"], st["dp"] = (self.dot(f"obs_predict_{n}", **old) for n in "xvd")
        return code

    def pid(self, pos_code, force_code, xd, vd, ad):
        st, c = self.st, self.c
        xd, vd, ad = self.references(xd, vd, ad)
        y = self.dot("pos_adc", pos_code=pos_code)
        pid_e = self.sub(xd, y)
        if st["first"]:
            st["pid_e_prev"], st["first"] = pid_e, 0
        pid_de = self.sub(pid_e, st["pid_e_prev"])
        st["pid_e_prev"] = pid_e
        st["pid_D"] = self.dot("pid_deriv", pid_D=st["pid_D"], pid_de=pid_de)
        i_new = self.dot("pid_integral", pid_I=st["pid_I"], pid_e=pid_e)
        x_cmd = self.dot("pid_out", xd=xd, pid_e=pid_e, pid_I_new=i_new, pid_D=st["pid_D"])
        direction = -1 if x_cmd < c["x_app_min"] else 1 if x_cmd > c["x_app_max"] else 0
        x_app = clamp(x_cmd, c["x_app_min"], c["x_app_max"])
        if not ((direction > 0 and pid_e > 0) or (direction < 0 and pid_e < 0)):
            st["pid_I"] = i_new
        st["pid_u"] = self.dot("pid_applied", pid_x_cmd=x_cmd)
        return self.compensator(x_app)


@pytest.mark.parametrize("which", ["dsg", "dsg24"])
@pytest.mark.parametrize("law", ["smc", "pid"])
def test_model_equals_the_literal_transcription(which, law, request, float_runs):
    """Bit for bit, on the recorded stream and on extreme random inputs (saturating every sub)."""
    dsg_w = request.getfixturevalue(which)
    typed = dsg_w.fixed_point
    fp = typed.to_dict()  # the literal rules read design.json's content
    fast = BitTrueSmc(typed) if law == "smc" else BitTruePid(typed)
    ref = Literal(fp, law)
    fmt, W = fp["formats"], fp["word_bits"]
    recorded = [(p, f, to_q(xd, fmt["position"], W), to_q(vd, fmt["velocity"], W), to_q(ad, fmt["acceleration"], W))
                for p, f, xd, vd, ad in inputs_of(float_runs[law])[:1000]]
    stress = _stress_inputs(random.Random(99), 4_000, fp["word_min"], fp["word_max"])
    for k, args in enumerate(recorded + stress):
        if k == len(recorded):
            fast.reset(), ref.reset()
        assert fast.step(*args) == ref.step(*args), (k, args)
        assert fast.words() == ref.words(), (k, args)


@pytest.mark.parametrize("which", ["dsg", "dsg24"])
@pytest.mark.parametrize("law", ["smc", "pid"])
def test_model_equals_the_literal_transcription_from_extreme_states(which, law, request):
    """One step from states at the word limits, where every sub/add and clamp saturates."""
    typed = request.getfixturevalue(which).fixed_point
    fp = typed.to_dict()  # the literal rules read design.json's content
    lo, hi = fp["word_min"], fp["word_max"]
    fast = BitTrueSmc(typed) if law == "smc" else BitTruePid(typed)
    ref = Literal(fp, law)
    rng = random.Random(5)
    pick = lambda: rng.choice((lo, hi, 0, lo + 1, hi - 1, rng.randint(lo, hi), rng.randint(-1000, 1000)))  # noqa: E731
    for _ in range(1500):
        state = {k: pick() for k in ref.names}
        z = [pick() for _ in fast.z]
        for obj in (fast, ref):
            obj.reset()
        ref.st.update(state, first=0, z=list(z))
        for k, v in state.items():
            setattr(fast, k, v)
        fast.first, fast.z = 0, list(z)
        args = (rng.choice((0, 65535, rng.randrange(65536))), rng.choice((0, 65535, rng.randrange(65536))),
                pick(), pick(), pick())
        assert fast.step(*args) == ref.step(*args), (state, z, args)
        assert fast.words() == ref.words(), (state, z, args)


@pytest.mark.parametrize("which", ["dsg", "dsg24"])
@pytest.mark.parametrize("law", ["smc", "pid"])
def test_no_proven_word_wraps_from_init(which, law, request, float_runs, monkeypatch):
    """The 32-bit accumulators and the wrapping subtractions are chosen only where the design
    proves the value inside the word, so from init, on the recorded stream and on extreme random
    inputs (codes at their ends, references anywhere in the word: the step clamps them),
    wrap32 never changes a value. From states at the 32-bit word's ends, outside the declared
    ranges and reached by no input, it does: the count is not vacuous."""
    import sim.verification.bittrue as bt

    typed = request.getfixturevalue(which).fixed_point
    fp = typed.to_dict()  # the literal rules read design.json's content
    wrapped = []
    exact = bt.wrap32

    def counting(x):
        y = exact(x)
        if y != x:
            wrapped.append(x)
        return y

    monkeypatch.setattr(bt, "wrap32", counting)  # dot_reference's 32-bit accumulators
    ref = Literal(fp, law)
    fmt, W = fp["formats"], fp["word_bits"]
    recorded = [(p, f, to_q(xd, fmt["position"], W), to_q(vd, fmt["velocity"], W), to_q(ad, fmt["acceleration"], W))
                for p, f, xd, vd, ad in inputs_of(float_runs[law])[:2000]]
    for k, args in enumerate(recorded + _stress_inputs(random.Random(7), 4_000, fp["word_min"], fp["word_max"])):
        if k == len(recorded):
            ref.reset()
        ref.step(*args)
    assert wrapped == [] and ref.wraps == 0, (len(wrapped), ref.wraps)
    if W < 32:
        return  # 24-bit words leave 8 bits of int32 above them: no state in the word makes a sum wrap
    rng = random.Random(11)
    lo, hi = fp["word_min"], fp["word_max"]
    for _ in range(300):  # states at the word's ends: outside every declared range
        ref.reset()
        ref.st.update({key: rng.choice((lo, hi)) for key in ref.names}, first=0)
        ref.step(rng.randrange(65536), rng.randrange(65536), rng.randint(lo, hi), rng.randint(lo, hi), rng.randint(lo, hi))
    assert len(wrapped) + ref.wraps > 0


# ------------------------------------------------------------------------------ words

@pytest.mark.parametrize("cls, fixed", [(BitTrueSmc, 11), (BitTruePid, 5)])
def test_words_layout_first_flag_and_reset(cls, fixed, dsg):
    fp = dsg.fixed_point
    n = len(fp.constants.play_r)
    m = cls(fp)
    assert m.words() == [1] + [0] * (fixed - 1 + n)
    xd = to_q(8e-6, fp.formats["position"], fp.word_bits)
    m.step(30000, 20000, xd, 0, 0)
    w = m.words()
    assert len(w) == fixed + n and w[0] == 0
    assert any(w[1:])
    assert w[fixed:] == m.z
    if cls is BitTrueSmc:
        assert w[1:fixed] == [m.x, m.v, m.d, m.fe, m.u_prev, m.S, m.u, m.xp, m.vp, m.dp]
        assert m.p_est == m.d and m.s == m.S
    else:
        assert w[1:fixed] == [m.pid_e_prev, m.pid_D, m.pid_I, m.pid_u]
        assert m.p_est == 0 and m.s == m.pid_I and m.u == m.pid_u
    m.step(31000, 20000, xd, 0, 0)
    assert m.words()[0] == 0
    m.reset()
    assert m.words() == [1] + [0] * (fixed - 1 + n)


def first_step_errors(m, dsg, pos_code, force_code):
    """After m's first SMC step from rest at (pos_code, force_code): x^ - y, v^ and fe - fe_raw
    in words, and d^ - (k y + fe) in force LSBs, exactly (docs/fixed-point.md's init)."""
    fp = dsg.fixed_point
    y = dot_reference(fp.dots["pos_adc"], {"pos_code": pos_code})
    fe = dot_reference(fp.dots["force_adc"], {"force_code": force_code})
    m.step(pos_code, force_code, 0, 0, 0)
    f_x, f_f = fp.formats["position"], fp.formats["force"]
    d_real = Fraction(dsg.stage.k) * Fraction(y, 2**f_x) + Fraction(fe, 2**f_f)
    return m.x - y, m.v, m.fe - fe, float(m.d - d_real * 2**f_f)


# The first step's innovation is 0, so x^ = y, v^ = 0 and fe = fe_raw exactly, and d^ is the
# dot obs_init_d: one rounding (its k y term; fe's coefficient is 1, and k = 3e5 N/m is exact in
# its Q11 coefficient) of at most half a force LSB. Measured: 0, 0, 0 and 0.06 to 0.09 LSB.
FIRST_STEP_CODES = [(32000, 20000), (0, 0), (65535, 65535), (12345, 54321), (65535, 0), (0, 65535)]


@pytest.mark.parametrize("pos_code, force_code", FIRST_STEP_CODES)
def test_first_step_starts_the_observer_at_the_measurement(dsg, pos_code, force_code):
    """After the first SMC step from rest at y, fe: x^ = y, v^ = 0, d^ = k y + fe (doc's init)."""
    dx, v, dfe, dd = first_step_errors(BitTrueSmc(dsg.fixed_point), dsg, pos_code, force_code)
    assert (dx, v, dfe) == (0, 0, 0)
    assert abs(dd) <= 0.5


def test_an_init_one_lsb_off_is_seen(dsg):
    """obs_init_d one force LSB high (the old bound, 1e-3 N, let about 1,000 LSB through)."""
    m = BitTrueSmc(dsg.fixed_point)
    init_d = m._obs_init_d
    m._obs_init_d = lambda y, fe_raw: init_d(y, fe_raw) + 1
    dx, v, dfe, dd = first_step_errors(m, dsg, 32000, 20000)
    assert (dx, v, dfe) == (0, 0, 0) and abs(dd) > 0.5


# ------------------------------------------------------------------------------ robustness

def _stress_inputs(rng: random.Random, n: int, wlo: int, whi: int):
    """Codes over 0..65535 with runs of the extremes and jumps between them; references over the word."""
    codes = []
    while len(codes) < n:
        kind = rng.randrange(5)
        run = rng.randrange(1, 400)
        if kind == 0:
            codes += [(rng.randrange(65536), rng.randrange(65536)) for _ in range(run)]
        elif kind == 1:
            codes += [(rng.choice((0, 65535)), rng.choice((0, 65535)))] * run
        elif kind == 2:
            codes += [((65535, 0) if i % 2 else (0, 65535)) for i in range(run)]
        elif kind == 3:
            c = rng.randrange(65536)
            codes += [(min(max(c + rng.randint(-3, 3), 0), 65535), rng.randrange(65536)) for _ in range(run)]
        else:
            codes += [(rng.choice((0, 65535, rng.randrange(65536))), rng.choice((0, 65535)))] * run
    refs = []
    extremes = (wlo, whi, 0)
    while len(refs) < n:
        run = rng.randrange(1, 300)
        if rng.random() < 0.3:
            refs += [tuple(rng.choice(extremes) for _ in range(3))] * run
        else:
            refs += [tuple(rng.randint(wlo, whi) for _ in range(3)) for _ in range(run)]
    return [(p, f, *r) for (p, f), r in zip(codes[:n], refs[:n])]


@pytest.mark.parametrize("which, law, n", [("dsg", "smc", 100_000), ("dsg", "pid", 100_000),
                                           ("dsg24", "smc", 20_000), ("dsg24", "pid", 20_000)])
def test_random_steps_stay_in_range(which, law, n, request):
    fp = request.getfixturevalue(which).fixed_point
    wlo, whi = fp.word_min, fp.word_max
    cmin, cmax = fp.constants.code_min, fp.constants.code_max
    m = BitTrueSmc(fp) if law == "smc" else BitTruePid(fp)
    n_z = len(fp.constants.play_r)
    bad_code = bad_word = 0
    for i, args in enumerate(_stress_inputs(random.Random(1234 + n), n, wlo, whi)):
        if i % 25_000 == 24_999:
            m.reset()
        code = m.step(*args)
        if not (cmin <= code <= cmax and isinstance(code, int)):
            bad_code += 1
        w = m.words()
        if not (w[0] in (0, 1) and wlo <= min(w[1:]) and max(w[1:]) <= whi and len(m.z) == n_z):
            bad_word += 1
        if not (wlo <= m.u <= whi and wlo <= m.s <= whi and wlo <= m.p_est <= whi):
            bad_word += 1
    assert bad_code == 0 and bad_word == 0
