"""Independent coefficients (issue 11): the integer coefficients, their fractional bits and shifts
are derived here from the float design (stage m, b, k, Ts, the observer matrices, the gains, the
PI inverse table, the converters), with the rules of docs/fixed-point.md, and compared with
the committed firmware_c/generated/pzc_params.h and with design.json["fixed_point"]["dots"].

Both the C and the bit-true model read design.json["fixed_point"]; if the numbers in it were
wrong, they would agree with each other and with nothing else. Nothing here reads the design's
coefficients, shifts or term values: only the class formats (`formats`, and the word size) of
the fixed-point section, or of the committed header's comment.

The rules (docs/fixed-point.md "Numbers", design/fixed_point.py "the primitive"):
- the normal form, for a dot whose every coefficient it holds: f_c = 32 + f_out - f_s, so the
  shift is 32, and q = floor(c 2^f_c + 1/2), which must be non-zero with a whole part
  K = floor((q + 2^31) / 2^32) inside int32 (R = q - K 2^32 is then a 32-bit word);
- otherwise the general form: a real coefficient c of a term s -> out gets as many fractional bits f_c as fit in the word,
  the quantised value being floor(c 2^f_c + 1/2) (round half up) and |q| <= word_max, but no
  more than keep the shift at most 62 (f_c <= 62 + f_out - f_s);
- shift = f_c + f_s - f_out; a term whose real coefficient is exactly 0 is left out;
- a bias or a constant of class k is floor(value 2^f_k + 1/2).
Each is computed in exact rational arithmetic from the double.
"""
import math
import re
from fractions import Fraction

import numpy as np
import pytest
import scipy.linalg

from sim.loop.plant_design import design_from_spec
from sim.plant.identification import identify_plant_record
from tests.conftest import GENERATED
from tests.test_bitexact import saturating_design

# Each signal's class, as the document names them (the State and step sections).
CLASS = {
    **dict.fromkeys(["pos_code", "force_code", "code"], "code"),
    **dict.fromkeys(["y", "x", "xp", "innov", "xd", "e", "x_app", "pid_e", "pid_de", "pid_x_cmd"], "position"),
    **dict.fromkeys(["v", "vp", "vd", "de", "pid_D"], "velocity"),
    **dict.fromkeys(["a", "ad", "dde"], "acceleration"),
    **dict.fromkeys(["fe_raw", "fe", "d", "dp", "w", "wa", "u", "u_prev", "pid_u"], "force"),
    **dict.fromkeys(["S", "S_new"], "sliding"),
    "r": "ratio",
    **dict.fromkeys(["pid_I", "pid_I_new"], "integral"),
    **dict.fromkeys(["yn", "g"], "normalised"),
    "un": "voltage_normalised",
}


def klass(signal: str) -> str:
    if re.fullmatch(r"(dz|z)\d+", signal):
        return "normalised"
    return CLASS[signal]


def round_half_up(x: Fraction) -> int:
    return math.floor(x + Fraction(1, 2))


def coefficient(value: float, f_signal: int, f_out: int, word_bits: int) -> tuple[int, int, int]:
    """(q, f_c, shift) of one real coefficient, by the rules above."""
    v, hi = Fraction(value), 2 ** (word_bits - 1) - 1
    _, e = math.frexp(abs(value))  # |value| = m 2^e, 1/2 <= m < 1
    f = word_bits + 1 - e  # |value| 2^f >= 2^word_bits: does not fit; go down from here
    while abs(round_half_up(v * 2**f)) > hi:
        f -= 1
    f = min(f, 62 + f_out - f_signal)
    return round_half_up(v * 2**f), f, f + f_signal - f_out


def normal_coefficient(value: float, f_signal: int, f_out: int) -> tuple[int, int, int] | None:
    """(q, f_c, 32) of the normal form, or None where it cannot hold the coefficient."""
    f = 32 + f_out - f_signal
    q = round_half_up(Fraction(value) * Fraction(2) ** f)
    whole = (q + 2**31) // 2**32
    return (q, f, 32) if q != 0 and -(2**31) <= whole < 2**31 else None


def dot_coefficients(terms, formats: dict, f_out: int, word_bits: int) -> list[tuple]:
    """[(signal, q, f_c, shift)] of a dot's non-zero terms: all in the normal form if it holds them all."""
    terms = [(value, sig) for value, sig in terms if value != 0.0]
    normal = [normal_coefficient(value, formats[klass(sig)], f_out) for value, sig in terms]
    if all(normal):
        return [(sig, *n) for (_, sig), n in zip(terms, normal)]
    return [(sig, *coefficient(value, formats[klass(sig)], f_out, word_bits)) for value, sig in terms]


def real_dots(dsg: dict) -> dict:
    """{dot: (out, bias, [(real coefficient, signal)], clamp or None)} from the float design alone."""
    st, imp, g, obs, pid = dsg["stage"], dsg["impedance"], dsg["smc"], dsg["observer"], dsg["pid"]
    m, b, k, ts = st["m"], st["b"], st["k"], dsg["sample_time_s"]
    mb, bb, kb = imp["mb"], imp["bb"], imp["kb"]
    conv, pm = dsg["converters"], dsg["pi_model"]
    inv = pm["inverse"]
    pos, force, dac = conv["position_adc"], conv["force_adc"], conv["dac"]
    lsb = lambda c: (c["max"] - c["min"]) / 2 ** c["bits"]  # noqa: E731
    ad, bd, L = obs["Ad"], obs["Bd"], obs["L"]
    x_lo, x_hi = dsg["compensator"]["displacement_min_m"], dsg["compensator"]["displacement_max_m"]
    alpha_f = math.exp(-2 * math.pi * g["force_filter_Hz"] * ts)
    alpha_d = math.exp(-2 * math.pi * pid["derivative_filter_Hz"] * ts)
    code_of = lambda volts: (volts / conv["amplifier_gain"] - dac["min"]) / lsb(dac)  # noqa: E731
    code_min = max(0, math.ceil(code_of(conv["voltage_min_V"]) - 1e-9))
    code_max = min(2 ** dac["bits"] - 1, math.floor(code_of(conv["voltage_max_V"]) + 1e-9))
    s_max = g["sliding_limit"]  # S is held to its declared range, sliding_limit_phi boundary layers
    i_max = (x_hi - x_lo) / pid["ki_per_s"]  # the integral's range: ki I spans the stroke
    dots = {
        # converters: code -> SI
        "pos_adc": ("y", pos["min"], [(lsb(pos), "pos_code")], None),
        "force_adc": ("fe_raw", force["min"], [(lsb(force), "force_code")], None),
        # load-cell low-pass, first-order, corner force_filter_Hz
        "force_filter": ("fe", 0.0, [(alpha_f, "fe"), (1 - alpha_f, "fe_raw")], None),
        # at rest at the first sample, d = m a + b v + k x + Fe - u_prev = k y + Fe
        "obs_init_d": ("d", 0.0, [(k, "y"), (1.0, "fe_raw")], None),
        # a^ = (w + d^ - b v^ - k x^) / m
        "obs_accel": ("a", 0.0, [(-k / m, "x"), (-b / m, "v"), (1.0 / m, "d"), (1.0 / m, "wa")], None),
        # S(k) = S(k-1) + Ts (mb dde + bb de + kb e + Fe) / mb
        "sliding": ("S_new", 0.0, [(1.0, "S"), (ts, "dde"), (ts * bb / mb, "de"), (ts * kb / mb, "e"), (ts / mb, "fe")],
                    (-s_max, s_max)),
        "ratio": ("r", 0.0, [(1.0 / g["phi"], "S_new")], (-1.0, 1.0)),
        # u = b v + k x + Fe - d + m xd'' - (m/mb)(bb de + kb e + Fe) - lambda S - gamma sat(S/phi)
        "law": ("u", 0.0, [(b, "v"), (k, "x"), (1 - m / mb, "fe"), (-1.0, "d"), (m, "ad"), (-(m / mb) * bb, "de"),
                           (-(m / mb) * kb, "e"), (-g["lambda"], "S_new"), (-g["gamma"], "r")], None),
        "command": ("x_app", 0.0, [(1.0 / k, "u")], (x_lo, x_hi)),
        "applied": ("u_prev", 0.0, [(k, "x_app")], None),
        # PID: filtered derivative, integral, output in displacement
        "pid_deriv": ("pid_D", 0.0, [(alpha_d, "pid_D"), ((1 - alpha_d) / ts, "pid_de")], None),
        "pid_integral": ("pid_I_new", 0.0, [(1.0, "pid_I"), (ts, "pid_e")], (-i_max, i_max)),
        "pid_out": ("pid_x_cmd", 0.0, [(1.0, "xd"), (pid["kp"], "pid_e"), (pid["ki_per_s"], "pid_I_new"),
                                       (pid["kd_s"], "pid_D")], None),
        "pid_applied": ("pid_u", 0.0, [(k, "pid_x_cmd")], None),
        # compensator: normalised output, inverse dead zone, inverse plays, DAC code
        "comp_in": ("yn", -pm["output"]["offset"] / pm["output"]["scale"], [(1.0 / pm["output"]["scale"], "x_app")], None),
        "comp_deadzone": ("g", -pm["play_offset"], [(s, f"dz{j}") for j, s in enumerate(inv["deadzone"]["s"])], None),
        "comp_out": ("un", 0.0, [(w, f"z{i}") for i, w in enumerate(inv["play"]["w"])], None),
        "dac": ("code", round(code_of(pm["input"]["offset"])),
                [(pm["input"]["scale"] / (conv["amplifier_gain"] * lsb(dac)), "un")], (code_min, code_max)),
    }
    for j, name in enumerate("xvd"):  # ZOH prediction with w = u_prev - fe_prev, then the correction
        dots[f"obs_predict_{name}"] = (name + "p", 0.0, [(ad[j][0], "x"), (ad[j][1], "v"), (ad[j][2], "d"), (bd[j], "w")], None)
        dots[f"obs_correct_{name}"] = (name, 0.0, [(1.0, name + "p"), (L[j], "innov")], None)
    return dots


def derive(dsg: dict, formats: dict, word_bits: int) -> dict:
    """Every dot's integers: {dot: {"f_out", "bias", "terms": [(signal, q, f_c, shift)], "clamp"}}."""
    out = {}
    for name, (sig_out, bias, terms, clamp) in real_dots(dsg).items():
        f_out = formats[klass(sig_out)]
        rows = dot_coefficients(terms, formats, f_out, word_bits)
        out[name] = {"f_out": f_out, "bias": round_half_up(Fraction(bias) * 2**f_out), "terms": rows,
                     "clamp": None if clamp is None else [round_half_up(Fraction(c) * 2**f_out) for c in clamp]}
    return out


def derive_tables(dsg: dict, formats: dict) -> dict:
    f = formats["normalised"]
    inv = dsg["pi_model"]["inverse"]
    return {"play_r": [round_half_up(Fraction(r) * 2**f) for r in inv["play"]["r"]],
            "deadzone_d": [round_half_up(Fraction(d) * 2**f) for d in inv["deadzone"]["d"]]}


# ------------------------------------------------------------------------------ the float design


@pytest.fixture(scope="module")
def float_design(default_spec, plant_model):
    """The default design without its fixed-point section: nothing to copy from (design.json's
    content: the derivation here reads the file's numbers, independently of the typed classes)."""
    dsg = design_from_spec(default_spec, plant_model, fixed_point=False)
    assert dsg.fixed_point is None
    return dsg.to_dict()


def test_observer_matrices_follow_from_the_stage(float_design):
    """The observer matrices the derivation reads are the ZOH model of m, b, k at Ts (with the
    lumped disturbance d as a constant state), and L places the estimator's poles at exp(p Ts)."""
    st, obs, ts = float_design["stage"], float_design["observer"], float_design["sample_time_s"]
    m, b, k = st["m"], st["b"], st["k"]
    a = np.array([[0.0, 1.0, 0.0], [-k / m, -b / m, 1.0 / m], [0.0, 0.0, 0.0]])
    big = np.zeros((4, 4))
    big[:3, :3], big[1, 3] = a, 1.0 / m
    zoh = scipy.linalg.expm(big * ts)
    np.testing.assert_allclose(obs["Ad"], zoh[:3, :3], rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(obs["Bd"], zoh[:3, 3], rtol=1e-9, atol=1e-20)
    a_e = (np.eye(3) - np.outer(obs["L"], [1.0, 0.0, 0.0])) @ np.array(obs["Ad"])
    poles = np.exp(np.array([complex(re_, im) for re_, im in obs["poles_s"]]) * ts)
    assert np.allclose(np.sort_complex(np.linalg.eigvals(a_e)), np.sort_complex(poles), rtol=1e-6)


def test_coefficient_rule_on_hand_cases():
    assert coefficient(1.0, 10, 10, 32) == (2**30, 30, 30)   # 2^31 would not fit
    assert coefficient(-1.0, 10, 10, 32) == (-(2**30), 30, 30)
    assert coefficient(0.75, 0, 0, 32) == (1610612736, 31, 31)
    assert coefficient(3e5, 42, 20, 32) == (1228800000, 12, 34)
    assert coefficient(1e-4, 22, 29, 32) == (1759218604, 44, 37)  # 1e-4 * 2^44 = 1759218604.4
    assert coefficient(2.0**-40, 0, 0, 32) == (2**22, 62, 62)    # capped at 62, not 70: the shift stays <= 62
    assert coefficient(1.0, 0, 0, 24) == (2**22, 22, 22)
    assert normal_coefficient(1.0, 10, 10) == (2**32, 32, 32)             # K = 1, R = 0: the identity
    assert normal_coefficient(0.75, 0, 0) == (3 * 2**30, 32, 32)          # K = 1, R = -2^30
    assert normal_coefficient(3e5, 42, 20) == (307200000, 10, 32)         # exact: K = 0, R = 3e5 * 2^10
    assert normal_coefficient(2.0**-40, 0, 0) is None                    # 2^-8 at 2^-32 rounds to 0
    assert normal_coefficient(2.0**31, 0, 0) is None                      # K = 2^31: beyond int32


# ------------------------------------------------------------------------------ the committed header


def parse_params(text: str) -> dict:
    """{dot: {"out", "f_out", "terms": [(signal, q or None, f_c or None, |shift| or None)], "start"/"bias", "clamp"}}
    from pzc_params.h: a term without a macro is an exact 1.0 added without a multiply."""
    dots, current = {}, None
    for line in text.splitlines():
        head = re.match(r"/\* (\w+): (\w+) \((\w+), (-?\d+) fractional bits\)", line)
        if head:
            current = dots[head[1]] = {"out": head[2], "f_out": int(head[4]), "terms": [], "clamp": [None, None]}
            continue
        if line.startswith("/* Limits"):
            current = None
        if current is None:
            continue
        if mo := re.match(r"#define PZC_\w+_START \(\(uint64_t\)(\d+)u\)", line):
            current["start"] = int(mo[1])
        elif mo := re.match(r"#define PZC_\w+_BIAS (.*) /\*", line):
            current["bias"] = c_literal(mo[1])
        elif mo := re.match(r"#define PZC_\w+_C(\d+) (.*) /\* x (\w+): \S+ in Q(-?\d+)\.(-?\d+) \*/", line):
            current["terms"].append([mo[3], c_literal(mo[2]), int(mo[5]), None])
        elif mo := re.match(r"#define PZC_\w+_SH(\d+) (\d+)u", line):
            current["terms"][-1][3] = int(mo[2])
        elif mo := re.match(r"/\* x (\w+): exactly 1\.0, added without a multiply \*/", line):
            current["terms"].append([mo[1], None, None, None])
        elif mo := re.match(r"/\* x (\w+): \S+ = \((-?\d+) \* 2\^32 \+ (-?\d+)\) \* 2\^-(-?\d+) \*/", line):
            # a normal-form term: Q = K 2^32 + R at 2^-f_c, shift 32; K and R macros checked below
            current["terms"].append([mo[1], int(mo[2]) * 2**32 + int(mo[3]), int(mo[4]), 32])
            current.setdefault("split", []).append((int(mo[2]), int(mo[3])))
        elif mo := re.match(r"#define PZC_\w+_([KR])(\d+) (.*)$", line):
            current.setdefault("macros", {})[(mo[1], int(mo[2]))] = c_literal(mo[3])
        elif mo := re.match(r"/\* the identity of (\w+): a copy, no constant \*/", line):
            current["terms"].append([mo[1], None, None, None])
            current["bias"] = 0
        elif mo := re.match(r"#define PZC_\w+_(LO|HI) (.*) /\*", line):
            current["clamp"][mo[1] == "HI"] = c_literal(mo[2])
    return dots


def c_literal(text: str) -> int:
    """((int32_t)N), ((int64_t)NLL) or (((int32_t)N) - 1) as an int."""
    nums = re.findall(r"\)(-?\d+)(?:LL)?\)", text)
    value = int(nums[0])
    return value - 1 if re.search(r"\)\s*-\s*1\)$", text) else value


def parse_constants(text: str) -> dict:
    defines = dict(re.findall(r"#define (PZC_\w+) (\(\(+int32_t\).*?\)) /\*", text))
    return {name: c_literal(lit) for name, lit in defines.items()}


def committed_formats(text: str) -> tuple[dict, int]:
    line = re.search(r"Signal formats \(fractional bits\): (.*)\.\n", text)[1]
    word = int(re.search(r"Word: (\d+) bits", text)[1])
    return {name: int(f) for name, f in (item.split() for item in line.split(", "))}, word


def test_committed_params_are_the_coefficients_of_the_float_design(float_design):
    """Every literal of the committed pzc_params.h (coefficient, its Q format, shift, bias or
    modular start, clamp, the play and dead-zone tables, the limits), derived from the float
    default design and the header's own formats line."""
    check_header((GENERATED / "pzc_params.h").read_text(), (GENERATED / "pzc_controller.c").read_text(), float_design)


def check_header(text: str, source: str, float_design: dict) -> None:
    """pzc_params.h `text` and pzc_controller.c `source` against the derivation."""
    formats, word = committed_formats(text)
    derived = derive(float_design, formats, word)
    committed = parse_params(text)
    assert set(committed) == set(derived)
    checked = 0
    for name, want in derived.items():
        got = committed[name]
        assert got["f_out"] == want["f_out"], name
        assert [t[0] for t in got["terms"]] == [t[0] for t in want["terms"]], name
        for (sig, q, f_c, shift), (_, c_q, c_f, c_sh) in zip(want["terms"], got["terms"]):
            if c_q is None:  # written as an exact 1.0: the derivation must say 1.0 in the output's format
                assert q == 2**f_c and shift == f_c, (name, sig, q, f_c, shift)
                continue
            assert (c_q, c_f, c_sh) == (q, f_c, abs(shift)), (name, sig, (c_q, c_f, c_sh), (q, f_c, shift))
            checked += 1
        for i, (whole, resid) in enumerate(got.get("split", [])):  # each K, R macro is the comment's
            macros = got.get("macros", {})
            assert -(2**31) <= resid < 2**31, (name, i, resid)
            assert macros.get(("K", i), whole) == whole and (("K", i) in macros) == (whole not in (0, 1, -1)), (name, i)
            assert macros.get(("R", i), 0) == resid and (("R", i) in macros) == (resid != 0), (name, i)
        # the sign of each shift: a left shift is written as such in the source
        for i, (sig, q, f_c, shift) in enumerate(want["terms"]):
            if shift < 0:
                block = re.search(rf"/\* {name} -> \w+ \*/\n(.*?)\n[^\n]*\(acc\);", source, re.S)[1]
                assert f"pzc_lshift_sat_s64(pzc_mul_s32_s32(PZC_{name.upper()}_C{i}," in block, (name, sig)
        if "start" in got:  # modular: START = bias - sum over the multiplied terms of 2^(62 - shift), mod 2^64
            multiplied = [sh for (sig, q, f_c, sh), c in zip(want["terms"], got["terms"]) if c[1] is not None]
            assert got["start"] == (want["bias"] - sum(2 ** (62 - sh) for sh in multiplied)) % 2**64, name
        else:
            assert got["bias"] == want["bias"], name
        assert got["clamp"] == (want["clamp"] or [None, None]), name
    assert checked >= 45  # all but the exact 1.0 terms carry a literal (or a K, R comment)

    consts = parse_constants(text)
    tables = derive_tables(float_design, formats)
    inv = float_design["pi_model"]["inverse"]
    # a threshold of 0 has no constant: the play is the identity, the feature yn itself
    assert [consts.get(f"PZC_PLAY_R{i}", 0) for i in range(len(inv["play"]["r"]))] == tables["play_r"]
    assert all((f"PZC_PLAY_R{i}" in consts) == (r != 0) for i, r in enumerate(tables["play_r"]))
    assert [consts.get(f"PZC_DEADZONE_D{j}", 0) for j in range(len(inv["deadzone"]["d"]))] == tables["deadzone_d"]
    comp, k = float_design["compensator"], float_design["stage"]["k"]
    q = lambda value, klass_: round_half_up(Fraction(value) * 2 ** formats[klass_])  # noqa: E731
    assert consts["PZC_X_APP_MIN"] == q(comp["displacement_min_m"], "position")
    assert consts["PZC_X_APP_MAX"] == q(comp["displacement_max_m"], "position")
    assert consts["PZC_U_MIN"] == q(k * comp["displacement_min_m"], "force")
    assert consts["PZC_U_MAX"] == q(k * comp["displacement_max_m"], "force")
    assert consts["PZC_SLIDING_MAX"] == q(float_design["smc"]["sliding_limit"], "sliding")
    assert consts["PZC_RATIO_ONE"] == q(1.0, "ratio")
    assert [consts["PZC_CODE_MIN"], consts["PZC_CODE_MAX"]] == derived["dac"]["clamp"]


# ------------------------------------------------------------------------------ designs


def _designs(default_design, spec, pi_model):
    """(label, design.json's content) of each design."""
    yield "default", default_design.to_dict()
    yield "24_bit_words", design_from_spec(spec.replace(fixed_point={"word_bits": 24, "simulation_s": 0.0}), pi_model).to_dict()
    ts200 = spec.replace(hysteresis_model={"orders": "fixed", "play_operators": 1}, sampling={"sample_time_s": 2e-4},
                         fixed_point={"simulation_s": 0.0})
    yield "1_play_Ts_200us", design_from_spec(ts200, identify_plant_record(ts200)).to_dict()
    # the constructed design of tests/test_bitexact.py whose sliding dot shifts left and saturates
    yield "saturating_sliding", saturating_design(spec, pi_model).to_dict()


def test_design_dots_are_the_coefficients_of_the_float_design(default_design, default_spec, plant_model):
    """The dots of design.json (default, 24-bit words, 1 play at Ts = 200 us, and a design with
    left shifts), term by term, against the derivation from each design's float part and formats."""
    for label, dsg in _designs(default_design, default_spec, plant_model):
        fp = dsg["fixed_point"]
        float_part = {key: value for key, value in dsg.items() if key != "fixed_point"}
        derived = derive(float_part, fp["formats"], fp["word_bits"])
        assert set(derived) == set(fp["dots"]), label
        for name, want in derived.items():
            dot = fp["dots"][name]
            got = [(t["signal"], t["coef"], t["coef_frac_bits"], t["shift"]) for t in dot["terms"]]
            assert got == want["terms"], (label, name, got, want["terms"])
            assert (dot["out_frac_bits"], dot["bias"], dot.get("clamp")) == (want["f_out"], want["bias"], want["clamp"]), (label, name)
        tables = derive_tables(float_part, fp["formats"])
        assert fp["constants"]["play_r"] == tables["play_r"] and fp["constants"]["deadzone_d"] == tables["deadzone_d"], label
