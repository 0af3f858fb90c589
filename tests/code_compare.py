"""Comparing a DAC code with the float reference's: when may two codes differ, and by what bound.

A code is floor(x + 1/2) of an unrounded code x. Two computations of x that differ by at most B
give the same code except where x lies within B of a rounding boundary k + 1/2 (and then, for
B < 1/2, codes that differ by 1). Besides, the float reference clamps the voltage and the
firmware the code, which differ at the lower voltage limit (see `code_reason`).
"""
import math

from design.typed import Constants, Design, Dot, FixedPoint


def dot_bound(dot: Dot, err: dict, fp: FixedPoint) -> float:
    """|fixed - real| of one dot's output (before a clamp, which does not enlarge it): per term
    |c| err(s) from the input, |c_q - c| max|s| from the coefficient's quantisation, half an
    output LSB from the rounding (shift > 0), and the bias's quantisation."""
    lsb = 2.0 ** -dot.out_frac_bits
    total = abs(dot.bias * lsb - dot.bias_value)
    for t in dot.terms:
        s_max = max(map(abs, fp.intervals[t.signal]))
        total += abs(t.value) * err.get(t.signal, 0.0) + abs(t.coef * 2.0 ** -t.coef_frac_bits - t.value) * s_max
        total += 0.5 * lsb if t.shift > 0 else 0.0
    return total


def code_bound(dsg: Design, law: str) -> float:
    """B: |unrounded fixed DAC code - unrounded float code| after one step from the same state,
    in codes. SMC: the design's own bound (fixed_point.quantisation.voltage_V, the DAC dot's
    rounding excluded). PID: the same propagation here, from the references' rounding (half an
    LSB) through pos_adc, e = xd - y, pid_deriv, pid_integral, pid_out and the compensator."""
    fp, conv = dsg.fixed_point, dsg.converters
    volts_per_code = conv.amplifier_gain * (conv.dac.max - conv.dac.min) / 2 ** conv.dac.bits
    if law == "smc":
        return fp.quantisation["voltage_V"] / volts_per_code
    dots, err = fp.dots, {"xd": 0.5 * 2.0 ** -fp.formats["position"]}
    err["y"] = dot_bound(dots["pos_adc"], err, fp)
    err["pid_e"] = err["pid_de"] = err["xd"] + err["y"]  # e_prev, D, I and z start equal (loaded)
    for name in ("pid_deriv", "pid_integral", "pid_out"):
        err[dots[name].out] = dot_bound(dots[name], err, fp)
    err["x_app"] = err["pid_x_cmd"]
    err["yn"] = dot_bound(dots["comp_in"], err, fp)
    err.update({f"dz{j}": err["yn"] for j in range(len(fp.constants.deadzone_d))})  # 1-Lipschitz
    err["g"] = dot_bound(dots["comp_deadzone"], err, fp)
    err.update({f"z{i}": err["g"] for i in range(len(fp.constants.play_r))})  # plays: 1-Lipschitz
    err["un"] = dot_bound(dots["comp_out"], err, fp)
    return dot_bound(dots["dac"], err, fp) - 0.5  # the DAC dot's own rounding is the code's


def float_code(f, dsg: Design) -> float:
    """The float law's DAC code before its rounding floor(x + 1/2) (laws.Converters.dac_code)."""
    conv = dsg.converters
    return (f.volts / conv.amplifier_gain - conv.dac.min) / ((conv.dac.max - conv.dac.min) / 2 ** conv.dac.bits)


def code_reason(code_b: int, code_f: int, x_f: float, bound: float, consts: Constants) -> tuple[str, float]:
    """(why the fixed and the float code differ, the float code's distance to a rounding boundary).
    "same", "voltage limit", "rounding boundary", or a message when neither reason explains it.

    1. At the lower voltage limit the two clamps differ: the float clamps the voltage to
       voltage_min_V (-20 V is code 26214.4) and rounds it to 26214, 1.2 mV below the limit; the
       firmware clamps the code to code_min = 26215, the lowest code inside the limits. So the
       float code is compared after the firmware's code clamp.
    2. A rounding boundary: if the unrounded codes are within `bound` of each other, the rounded
       codes can differ only where the float's lies within `bound` of a boundary k + 1/2, and by 1.
    """
    clamped = min(max(code_f, consts.code_min), consts.code_max)
    distance = abs(x_f - math.floor(x_f) - 0.5)
    if code_b == clamped:
        return ("same" if code_b == code_f else "voltage limit"), distance
    if abs(code_b - clamped) == 1 and distance <= bound:
        return "rounding boundary", distance
    return (f"firmware code {code_b}, float reference code {code_f} (clamped {clamped}), unrounded {x_f:.6f}: "
            f"{distance:.3g} from a rounding boundary, beyond the bound {bound:.3g}"), distance


EXPLAINED = ("same", "voltage limit", "rounding boundary")


def compensator_gain(fp: FixedPoint) -> float:
    """Codes per metre of x_app, at most, through the compensator: the product over comp_in,
    comp_deadzone, comp_out and dac of sum |c| (dead zones and plays are 1-Lipschitz, and a play's
    state error is at most the largest error of g so far)."""
    dots = fp.dots
    return math.prod(sum(abs(t.value) for t in dots[name].terms) for name in ("comp_in", "comp_deadzone", "comp_out", "dac"))


def running_code_bound(fp: FixedPoint, step_bound: float, x_app_error: float) -> float:
    """Bound on |x_fixed - x_float| when the two run free: the compensator's inputs have differed
    by at most `x_app_error` (m, the largest so far, as its play states carry the past), plus the
    one-step bound (which holds the compensator's own roundings)."""
    return compensator_gain(fp) * x_app_error + step_bound
