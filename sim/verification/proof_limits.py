"""The calibration fields' proof limits, recomputed for the A2L checker by a route of its own.

The A2L's limits (codegen/a2l.py, from design/calibration_limits.py) claim: with one field at
any raw value inside them and every other field at the design's, every proof of
docs/fixed-point.md still holds (the A2L's header comment lists them). This module recomputes
that range from design.json and docs/fixed-point.md alone, written apart from
design/calibration_limits.py: the step is a table of operations (`SMC_STEP`, `PID_STEP`,
`COMPENSATOR`) read by one interpreter; each term is evaluated the firmware's way, K s +
floor(R s / 2^32 + 1/2) with Q = K 2^32 + R (design/ rounds Q s once); the search gallops out
from the design's value (1, 2, 4, ... LSBs) and then halves (design/ halves the whole field's
word). The rules it checks, per operation, over the integer intervals of its operands:

- a dot with a 32-bit accumulator: bias + sum of the terms' extremes inside its output word;
  a normal-form dot: |bias| + sum_i (|Q_i| 2^31 >> 32) + 1 < 2^63 (its 64-bit sum);
- sub/add (innov, w, wa, e, de, dde, pid_e, pid_de, yn - d_j, g -+ r_i) inside the W-bit word;
- a clamp's ends in order, the DAC clamp inside [0, 65535];
- the recursions (design.json `recursions`, and the observer's predictions, which close the
  observer's loop through the correction) keep their proven intervals (design.json
  `intervals`, rounded outward to LSBs) and their own coefficients: the inputs they read that
  are not themselves proven intervals keep the interval they have with the design's values;
  obs_init_d, the first prediction of dp, stays inside dp's interval.

A clamped output is its clamp; the plays' states are hull(0, g - |r_i|, g + |r_i|); the state
u_prev is hull(0, applied(x_app)); S and pid_I are hull(0, their clamp).
"""
from __future__ import annotations

import math

WORD32 = (-(2**31), 2**31 - 1)
UINT16 = (0, 2**16 - 1)

# One law's step (docs/fixed-point.md, "SMC step"), the compensator and the notch following it:
# (kind, output, operands). "dot": operands are unused (the dot's terms name them).
SMC_STEP = (
    ("dot", "y", "pos_adc"), ("dot", "fe_raw", "force_adc"), ("first_dp", None, "obs_init_d"),
    ("dot", "fe", "force_filter"), ("clamp_of", "x_app", "command"), ("state_of", "u_prev", "applied"),
    ("sub", "innov", ("y", "xp")), ("dot", "x", "obs_correct_x"), ("dot", "v", "obs_correct_v"),
    ("dot", "d", "obs_correct_d"), ("sub", "wa", ("u_prev", "fe")), ("dot", "a", "obs_accel"),
    ("sub", "e", ("x", "xd")), ("sub", "de", ("v", "vd")), ("sub", "dde", ("a", "ad")),
    ("held_clamp", "S", "sliding"), ("dot", "S_new", "sliding"), ("dot", "r", "ratio"), ("dot", "u", "law"),
    ("dot", "x_app", "command"), ("notch", None, None), ("compensator", None, None),
    ("sub", "w", ("u_prev", "fe")), ("dot", "xp", "obs_predict_x"), ("dot", "vp", "obs_predict_v"),
    ("dot", "dp", "obs_predict_d"))
PID_STEP = (
    ("dot", "y", "pos_adc"), ("sub", "pid_e", ("xd", "y")), ("sub", "pid_de", ("pid_e", "pid_e")),
    ("dot", "pid_D", "pid_deriv"), ("held_clamp", "pid_I", "pid_integral"), ("dot", "pid_I_new", "pid_integral"),
    ("dot", "pid_x_cmd", "pid_out"), ("limits", "x_app", ("x_app_min", "x_app_max")),
    ("dot", "pid_u", "pid_applied"), ("notch", None, None), ("compensator", None, None))


def _term(q: int, lo: int, hi: int) -> tuple[int, int]:
    """The term's integer range over s in [lo, hi], the firmware's way (K s + SMMLAR of R)."""
    k = (q + 2**31) // 2**32
    r = q - k * 2**32
    ends = [k * s + ((r * s + 2**31) >> 32) for s in (lo, hi)]
    return min(ends), max(ends)


class Step:
    """One evaluation of a law's operations over integer intervals (`broken` lists the rules
    that fail)."""

    def __init__(self, fp: dict, design_values: dict | None):
        self.fp, self.design_values = fp, design_values
        self.word = (fp["word_min"], fp["word_max"])
        self.recursive = {r["dot"] for r in fp["recursions"]} | {n for n in fp["dots"] if n.startswith("obs_predict_")}
        f = {s: fp["formats"][c] for s, c in fp["signal_class"].items()}
        self.proven = {fp["dots"][n]["out"]: self.lsb(fp["intervals"][fp["dots"][n]["out"]], f[fp["dots"][n]["out"]])
                       for n in self.recursive}
        if "notch" in fp["dots"]:
            self.proven["notch_y1"] = self.proven["notch_y2"] = self.proven["notch_y"]
        self.at = dict(self.proven)
        self.broken: list[str] = []
        for code in ("pos_code", "force_code"):
            self.at[code] = self.lsb(fp["intervals"][code], 0)
        clamp = fp.get("reference_clamp")
        for ref in ("xd", "vd", "ad"):
            pair = clamp[ref] if clamp else self.lsb(fp["intervals"][ref], f[ref])
            if pair[0] > pair[1]:
                self.broken.append(f"{ref}: clamp ends out of order")
            self.at[ref] = (pair[0], pair[1])

    @staticmethod
    def lsb(interval, f: int) -> tuple[int, int]:
        return math.floor(interval[0] * 2.0**f), math.ceil(interval[1] * 2.0**f)

    def within(self, iv, bounds, why: str) -> None:
        if not bounds[0] <= iv[0] <= iv[1] <= bounds[1]:
            self.broken.append(why)

    def evaluate(self, name: str) -> tuple[int, int]:
        dot = self.fp["dots"][name]
        bits = dot["out_word_bits"]
        out_word = (-(2 ** (bits - 1)), 2 ** (bits - 1) - 1)
        total = [dot["bias"], dot["bias"]]
        for t in dot["terms"]:
            lo, hi = self.at[t["signal"]]
            if "accumulator" in dot:
                a, b = _term(t["coef"], lo, hi)
            else:  # the general form: shift_round(coef * s, shift), either direction
                sh = t["shift"]
                ends = [((t["coef"] * s + 2 ** (sh - 1)) >> sh) if sh > 0 else t["coef"] * s * 2**-sh for s in (lo, hi)]
                a, b = min(ends), max(ends)
            total[0] += a
            total[1] += b
        if "accumulator" in dot:
            if abs(dot["bias"]) + sum(((abs(t["coef"]) << 31) >> 32) + 1 for t in dot["terms"]) >= 2**63:
                self.broken.append(f"{name}: 64-bit sum")
            if dot["accumulator"] == 32 and not out_word[0] <= total[0] <= total[1] <= out_word[1]:
                self.broken.append(f"{name}: 32-bit sum")
        if name in self.recursive:
            for t in dot["terms"]:
                s = t["signal"]
                if s not in self.proven and self.design_values is not None:
                    self.within(self.at[s], self.design_values[s], f"{name}: input {s} beyond its proven interval")
            return self.proven[dot["out"]]
        if dot.get("clamp") is not None:
            lo, hi = dot["clamp"]
            if lo > hi:
                self.broken.append(f"{name}: clamp ends out of order")
            return lo, hi
        return max(total[0], out_word[0]), min(total[1], out_word[1])

    def difference(self, out: str, a, b, sign: int = -1) -> tuple[int, int]:
        iv = (a[0] - b[1], a[1] - b[0]) if sign < 0 else (a[0] + b[0], a[1] + b[1])
        self.within(iv, self.word, f"{out}: sub/add leaves the word")
        return max(iv[0], self.word[0]), min(iv[1], self.word[1])

    def run(self, ops) -> None:
        fp = self.fp
        for kind, out, arg in ops:
            if kind == "dot":
                self.at[out] = self.evaluate(arg)
            elif kind == "sub":
                self.at[out] = self.difference(out, self.at[arg[0]], self.at[arg[1]])
            elif kind == "first_dp":
                self.within(self.evaluate(arg), self.proven["dp"], "obs_init_d: first prediction beyond dp")
            elif kind == "clamp_of":
                self.at[out] = tuple(fp["dots"][arg]["clamp"])
            elif kind == "state_of":
                lo, hi = self.evaluate(arg)
                self.at[out] = (min(lo, 0), max(hi, 0))
            elif kind == "held_clamp":
                lo, hi = fp["dots"][arg]["clamp"]
                self.at[out] = (min(lo, 0), max(hi, 0))
            elif kind == "limits":
                lo, hi = (fp["constants"][k] for k in arg)
                if lo > hi:
                    self.broken.append(f"{out}: limits out of order")
                self.at[out] = (lo, hi)
            elif kind == "notch" and "notch" in fp["dots"]:
                self.at["notch_x1"] = self.at["notch_x2"] = (min(self.at["x_app"][0], 0), max(self.at["x_app"][1], 0))
                self.at["notch_y"] = self.evaluate("notch")
                self.at["x_app"] = self.evaluate("notch_limit")
            elif kind == "compensator":
                self.compensator()

    def compensator(self) -> None:
        fp, c = self.fp, self.fp["constants"]
        sides = fp.get("deadzone_side") or [(r > 0) - (r < 0) for r in fp["constants_real"]["deadzone_d"]]
        self.at["yn"] = self.evaluate("comp_in")
        for j, side in enumerate(sides):
            if side == 0:
                self.at[f"dz{j}"] = self.at["yn"]
                continue
            lo, hi = self.difference(f"dz{j}", self.at["yn"], (c["deadzone_d"][j],) * 2)
            self.at[f"dz{j}"] = (max(lo, 0), max(hi, 0)) if side > 0 else (min(lo, 0), min(hi, 0))
        self.at["g"] = self.evaluate("comp_deadzone")
        for i, r in enumerate(c["play_r"]):
            down = self.difference(f"z{i}", self.at["g"], (r, r))
            up = self.difference(f"z{i}", self.at["g"], (r, r), +1)
            self.at[f"z{i}"] = (min(0, down[0], up[0]), max(0, down[1], up[1]))
        self.at["un"] = self.evaluate("comp_out")
        self.at["code"] = self.evaluate("dac")
        self.within(self.at["code"], UINT16, "dac: code beyond a uint16")


def broken(fp: dict, law: str, design_values: dict | None = None) -> tuple[dict, list[str]]:
    """(the operands' intervals, the rules that fail) of one law's step for the numbers in `fp`.

    Parameters
    ----------
    fp : dict
        design.json's fixed_point, possibly with one field changed.
    law : str
        "smc" or "pid".
    design_values : dict, optional
        The intervals this function gives for the design's own values (the recursions' inputs
        must stay inside them).

    Returns
    -------
    tuple
        (signal -> (lo, hi) in LSBs, list of str).
    """
    step = Step(fp, design_values)
    step.run(SMC_STEP if law == "smc" else PID_STEP)
    return step.at, step.broken


def locate(fp: dict, field: str):
    """(getter, setter, raw domain) of a field in `fp`, from its C name; None if no field."""
    word, c = (fp["word_min"], fp["word_max"]), fp["constants"]
    if field in ("u_min", "u_max", "x_app_min", "x_app_max"):
        return (lambda: c[field]), (lambda v: c.__setitem__(field, v)), word
    for key in ("play_r", "deadzone_d"):
        if field.startswith(key) and field[len(key):].isdigit():
            i = int(field[len(key):])
            return (lambda: c[key][i]), (lambda v: c[key].__setitem__(i, v)), word
    if fp.get("reference_clamp") and field[:3] in ("xd_", "vd_", "ad_") and field[3:] in ("min", "max"):
        pair, k = fp["reference_clamp"][field[:2]], 0 if field[3:] == "min" else 1
        return (lambda: pair[k]), (lambda v: pair.__setitem__(k, v)), word
    for name in sorted(fp["dots"], key=len, reverse=True):
        if not field.startswith(name + "_"):
            continue
        dot, part = fp["dots"][name], field[len(name) + 1:]
        if part == "bias":
            return (lambda: dot["bias"]), (lambda v: dot.__setitem__("bias", v)), WORD32
        if part in ("lo", "hi"):
            k = 0 if part == "lo" else 1
            return (lambda: dot["clamp"][k]), (lambda v: dot["clamp"].__setitem__(k, v)), word
        term = dot["terms"][int(part[1:])]
        k_part = (term["coef"] + 2**31) // 2**32
        r_part = term["coef"] - k_part * 2**32
        if part[0] == "k":
            return (lambda: k_part), (lambda v: term.__setitem__("coef", v * 2**32 + r_part)), WORD32
        return (lambda: r_part), (lambda v: term.__setitem__("coef", k_part * 2**32 + v)), WORD32
    return None


def field_range(fp: dict, law: str, field: str, design_values: dict) -> tuple[int, int]:
    """The raw range of one field with every rule holding (module docstring); `fp` is restored.

    Parameters
    ----------
    fp : dict
        design.json's fixed_point (a copy the caller lets this function change and restore).
    law : str
        "smc" or "pid".
    field : str
        The field's C name.
    design_values : dict
        `broken(fp, law)[0]` for the design's values.

    Returns
    -------
    tuple of int
        (lowest, highest) raw value.
    """
    where = locate(fp, field)
    if where is None:
        raise KeyError(field)
    get, put, (word_lo, word_hi) = where
    start = get()
    owner = next((n for n in sorted(fp["dots"], key=len, reverse=True) if field.startswith(n + "_")), None)
    if owner is not None and (owner in {r["dot"] for r in fp["recursions"]} or owner.startswith("obs_predict_")):
        return start, start

    def holds(v: int) -> bool:
        put(v)
        ok = not broken(fp, law, design_values)[1]
        put(start)
        return ok

    def reach(sign: int) -> int:
        good, step = start, 1
        while True:
            trial = start + sign * step
            if not word_lo <= trial <= word_hi:
                edge = word_hi if sign > 0 else word_lo
                if holds(edge):
                    return edge
                bad = edge
                break
            if not holds(trial):
                bad = trial
                break
            good, step = trial, step * 2
        while abs(bad - good) > 1:
            mid = (good + bad) // 2
            good, bad = (mid, bad) if holds(mid) else (good, mid)
        return good

    return reach(-1), reach(+1)
