"""The calibration fields' limits from the proofs (issue 29, step 1: design/calibration_limits.py,
its independent recomputation sim/verification/proof_limits.py, and the A2L that carries them).

The must-show: a field at its limit (and one LSB inside it) runs wrap-free on the extreme
stream, and one LSB outside it the wrap check finds a wrap, for a sample of fields including
the observer's and the law's dots. The wrap check is the bit-true model's own arithmetic
(`dot_reference` with its `wrap32` counted, the literal subtraction of docs/fixed-point.md)
at the corners of the box the proofs assume (each operand's interval), and the literal step of
tests/test_bittrue.py from init over codes at their ends and references anywhere in the word.
"""
import copy
import random

import pytest

import sim.verification.bittrue as bt
import sim.verification.proof_limits as checker
from codegen.a2l import ImageAddresses, render_a2l
from codegen.generate import parameters
from design.calibration_limits import block_failures, limits
from design.errors import FixedPointError
from design.typed import Design
from sim.verification.proof_limits import broken, field_range, locate
from tests.test_bittrue import Literal, _stress_inputs

# (law, field, the operation whose wrap stops it on both sides): a dot by name, a subtraction
# ("sub", a, b) with b a signal or ("deadzone_d", j), or a play ("play", i): g - r_i, g + r_i.
SAMPLE = [
    ("smc", "law_k2", "law"), ("smc", "law_bias", "law"),
    ("smc", "obs_accel_k1", "obs_accel"), ("smc", "obs_accel_k2", "obs_accel"),
    ("smc", "obs_accel_bias", ("sub", "a", "ad")),
    ("smc", "sliding_bias", "sliding"), ("smc", "comp_out_bias", "comp_out"), ("smc", "dac_bias", "dac"),
    ("smc", "deadzone_d3", ("sub", "yn", ("deadzone_d", 3))), ("smc", "comp_deadzone_bias", ("play", 9)),
    ("pid", "pid_out_bias", "pid_out"), ("pid", "pid_integral_bias", "pid_integral"),
    ("pid", "play_r9", ("play", 9)),
]


@pytest.fixture(scope="module")
def fp(default_design):
    return default_design.to_dict()["fixed_point"]


@pytest.fixture(scope="module")
def names(default_design):
    params = parameters(default_design)
    return {law: [p.name for p in params["compensator"]] + [p.name for p in params[law]] for law in ("smc", "pid")}


@pytest.fixture(scope="module")
def design_limits(default_design, names):
    return {law: limits(default_design, law, names[law]) for law in ("smc", "pid")}


def moved(fp: dict, field: str, value: int) -> dict:
    """A copy of fp with one field at `value`."""
    out = copy.deepcopy(fp)
    locate(out, field)[1](value)
    return out


class WrapCount:
    """bittrue.wrap32, counting the values it changes (a 32-bit sum outside the word)."""

    def __init__(self):
        self.wrapped = 0

    def __call__(self, x):
        y = ((x + 2**31) & 0xFFFFFFFF) - 2**31
        self.wrapped += y != x
        return y


def corner_wraps(fp: dict, law: str, op, monkeypatch) -> int:
    """How many of the operation's extreme corners wrap, in the bit-true arithmetic, over the
    box of its operands' intervals (as the proofs take them, with fp's numbers)."""
    box, _ = broken(copy.deepcopy(fp), law)
    count = WrapCount()
    monkeypatch.setattr(bt, "wrap32", count)
    if isinstance(op, str):  # a dot: each term's operand at the end that pushes the sum out
        dot = fp["dots"][op]
        for sign in (1, -1):
            values = {t["signal"]: box[t["signal"]][1 if t["coef"] * sign > 0 else 0] for t in dot["terms"]}
            bt.dot_reference(dot, values)
        return count.wrapped
    if op[0] == "play":  # max(sub(g, r), min(add(g, r), z)): sub(g, r) and add(g, r)
        r, (g_lo, g_hi) = fp["constants"]["play_r"][op[1]], box["g"]
        corners = (g_lo - r, g_hi - r, g_lo + r, g_hi + r)
    else:
        _, a, b = op
        b_iv = (fp["constants"][b[0]][b[1]],) * 2 if isinstance(b, tuple) else box[b]
        corners = (box[a][1] - b_iv[0], box[a][0] - b_iv[1])
    for x in corners:
        count(x)  # sub and add at W = 32 are wrap32 of the exact result (docs/fixed-point.md, Operations)
    return count.wrapped


def stream_wraps(fp: dict, law: str, monkeypatch, steps: int = 3000) -> int:
    """Wraps of the literal step (tests/test_bittrue.py) from init over the extreme stream."""
    count = WrapCount()
    monkeypatch.setattr(bt, "wrap32", count)
    ref = Literal(fp, law)
    for args in _stress_inputs(random.Random(3), steps, fp["word_min"], fp["word_max"]):
        ref.step(*args)
    return count.wrapped + ref.wraps


@pytest.mark.parametrize("law, field, op", SAMPLE, ids=[f"{law}.{field}" for law, field, _ in SAMPLE])
def test_one_lsb_inside_is_wrap_free_and_one_lsb_outside_wraps(law, field, op, fp, design_limits, monkeypatch):
    limit = design_limits[law][field]
    assert not limit.read_only and limit.lower < limit.value < limit.upper
    for end, inward in ((limit.upper, -1), (limit.lower, +1)):
        for inside in (end, end + inward):  # at the limit, and one LSB inside it
            assert corner_wraps(moved(fp, field, inside), law, op, monkeypatch) == 0, (field, inside)
        assert stream_wraps(moved(fp, field, end), law, monkeypatch) == 0, (field, end)
        assert corner_wraps(moved(fp, field, end - inward), law, op, monkeypatch) > 0, (field, end - inward)


def test_the_recursions_are_read_only_and_the_law_is_not(design_limits):
    smc, pid = design_limits["smc"], design_limits["pid"]
    for name, limit in {**smc, **pid}.items():
        recursion = name.startswith(("obs_correct_", "obs_predict_", "force_filter_", "pid_deriv_"))
        if recursion:
            assert limit.read_only and limit.lower == limit.value, name
            assert "recursion" in limit.below
    assert not smc["law_k2"].read_only and not smc["obs_accel_k1"].read_only
    # the position ADC's offset: the observer's bound was proven for the ADC's range
    assert smc["pos_adc_bias"].read_only and "innov" in smc["pos_adc_bias"].above
    # no proof reads the anti-windup thresholds: the whole word
    assert (smc["u_min"].lower, smc["u_min"].upper) == (-(2**31), 2**31 - 1)
    assert "the field's word" in smc["u_min"].above


def test_the_checker_recomputes_every_limit_and_catches_a_wrong_rule(fp, names, design_limits, monkeypatch):
    """Every field of both blocks: the checker's route gives the same raw range. Seeded: a
    checker that forgot that the DAC code is a uint16 allows dac_hi beyond 65535, and the two
    routes part."""
    for law in ("smc", "pid"):
        work = copy.deepcopy(fp)
        values, failing = broken(work, law)
        assert failing == []
        for name in names[law]:
            assert field_range(work, law, name, values) == (design_limits[law][name].lower,
                                                            design_limits[law][name].upper), name
    assert design_limits["smc"]["dac_hi"].upper == 65535 and "uint16" in design_limits["smc"]["dac_hi"].above
    monkeypatch.setattr(checker, "UINT16", (0, 2**31 - 1))
    work = copy.deepcopy(fp)
    assert field_range(work, "smc", "dac_hi", broken(work, "smc")[0])[1] > 65535


def test_a_design_whose_own_numbers_break_a_proof_is_refused(default_design, names):
    bad = default_design.to_dict()
    bad["fixed_point"]["dots"]["law"]["bias"] = 2**31 - 1  # the law's 32-bit sum then wraps with the design's own values
    with pytest.raises(FixedPointError, match="law: its 32-bit sum wraps"):
        limits(Design.from_dict(bad), "smc", names["smc"])
    with pytest.raises(FixedPointError, match="no field"):
        limits(default_design, "smc", ["no_such_field"])


def test_the_a2l_states_the_limits_their_reasons_and_read_only(default_design, design_limits):
    sizes = {law: 4 * (len(parameters(default_design)["compensator"]) + len(parameters(default_design)[law]))
             for law in ("smc", "pid")}
    addresses = ImageAddresses("seeded.elf", {"pzc_smc_params": (0x1000, sizes["smc"]),
                                              "pzc_pid_params": (0x2000, sizes["pid"]),
                                              "pzc_stage": (0x3000, 4 * 40), "pzc_dac_code": (0x4000, 2)})
    text = render_a2l(default_design, addresses)
    assert "What the limits do NOT guarantee: two or more fields moved together" in text
    law_k2 = design_limits["smc"]["law_k2"]
    f = next(p.frac_bits for p in parameters(default_design)["smc"] if p.name == "law_k2")
    block = text.split("/begin CHARACTERISTIC pzc_smc_params.law_k2 ")[1].split("/end CHARACTERISTIC")[0]
    assert f" {law_k2.lower * 2.0**-f!r} {law_k2.upper * 2.0**-f!r}\n" in block
    assert "law: its 32-bit sum wraps" in block and "READ_ONLY" not in block
    observer = text.split("/begin CHARACTERISTIC pzc_smc_params.obs_correct_x_r1 ")[1].split("/end CHARACTERISTIC")[0]
    assert "READ_ONLY" in observer


def test_two_fields_each_inside_its_limit_can_break_a_proof_together(default_design, design_limits):
    """What the A2L's header warns of: law_k2 and law_bias each at its upper limit keep every
    proof alone, but together the law's 32-bit sum wraps; block_failures checks a whole page."""
    k2, bias = design_limits["smc"]["law_k2"], design_limits["smc"]["law_bias"]
    assert block_failures(default_design, "smc", {"law_k2": k2.upper}) == []
    assert block_failures(default_design, "smc", {"law_bias": bias.upper}) == []
    assert "law: its 32-bit sum wraps" in block_failures(default_design, "smc", {"law_k2": k2.upper,
                                                                                 "law_bias": bias.upper})
    assert block_failures(default_design, "smc", {"law_k2": k2.value + 1, "law_bias": bias.value + 1000}) == []
    assert "recursion" in block_failures(default_design, "smc", {"obs_correct_x_r1": 1})[0]
