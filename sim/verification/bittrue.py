"""Bit-true Python model of the fixed-point controller step (docs/fixed-point.md).

Written from the normative page docs/fixed-point.md and the numbers in
design.json["fixed_point"] only, independently of the C templates and of the code that chose
the numbers (design/fixed_point.py). Every value is a Python int; the narrowing rules are the
page's, spelled out with unbounded integers:

    sat_W(x)           min(max(x, -2^(W-1)), 2^(W-1) - 1)
    add64(a, b)        a + b saturated to [-2^63, 2^63 - 1]
    shift_round(x, sh) sh > 0: floor(x / 2^sh + 1/2) = (x + 2^(sh-1)) // 2^sh   (round half up)
                       sh = 0: x
                       sh < 0: x * 2^-sh saturated to 64 bits
    wrap32(x)          x modulo 2^32 as a signed word
    dot, normal form   sum = bias + sum_i shift_round(coef_i * value_i, 32) exactly; out =
                       sat_{out_word_bits}(wrap32(sum)) (accumulator 32) or sat_{out_word_bits}(sum)
                       (64); then the clamp
    dot, general form  acc = bias; acc = add64(acc, shift_round(coef_i * value_i, shift_i)) per
                       term in order; out = sat_{out_word_bits}(acc); then the optional clamp.
    sub(a, b)          wrap32(a - b) when the design's subtraction is "wrap", else sat_W(a - b);
                       the references are clamped first when the design has reference_clamp.

Speed. The per-step path does not call the helpers above one by one: each dot is turned, once,
into tuples of Python ints and a small function compiled from them (see Dot). When the dot's
worst case (every input anywhere in its 32-bit word, every term at its largest) cannot reach
the 64-bit limits, the saturations of add64 and of the left shift can never act, so the sum is
taken without them and `>>` (Python's arithmetic shift, which is floor division by 2^sh)
stands for `// 2^sh`; the final sat_{out} and clamp are one clamp (a clamp of a clamp is a
clamp). Dots whose worst case could saturate keep the literal helper sequence (and count in
`Dot.saturated` the evaluations in which a 64-bit saturation acted). Both paths give
the same integers; tests/test_bittrue.py checks them against `dot_reference` (the literal
rule) on random and extreme inputs.

Inputs are checked, not wrapped: ADC codes must be uint16 and the references must lie in the
W-bit word (`to_q` produces such words from real values). A value outside raises ValueError.
"""
from __future__ import annotations

import math
from fractions import Fraction

from design.errors import DesignError
from design.typed import Design, FixedPoint, typed_design
from design.typed import Dot as DotSpec

INT64_MIN, INT64_MAX = -(1 << 63), (1 << 63) - 1
CODE_MAX = (1 << 16) - 1  # the ADC codes are uint16 (docs/fixed-point.md, Inputs and outputs)


# ---------------------------------------------------------------------------------------------
# Integer helpers, exactly as the document states them


def word_limits(bits: int) -> tuple[int, int]:
    """(word_min, word_max) of a signed `bits`-bit word."""
    return -(1 << (bits - 1)), (1 << (bits - 1)) - 1


def sat(x: int, bits: int) -> int:
    """sat_W: clamp to the signed `bits`-bit word."""
    lo, hi = word_limits(bits)
    return min(max(x, lo), hi)


def sat64(x: int) -> int:
    return min(max(x, INT64_MIN), INT64_MAX)


def add64(a: int, b: int) -> int:
    """a + b saturated to [-2^63, 2^63 - 1]."""
    return sat64(a + b)


def shift_round(x: int, sh: int) -> int:
    """sh > 0: floor(x / 2^sh + 1/2) (round half up); sh = 0: x; sh < 0: x * 2^-sh saturated to 64 bits."""
    if sh > 0:
        return (x + (1 << (sh - 1))) // (1 << sh)  # floor((x + 2^(sh-1)) / 2^sh) = floor(x/2^sh + 1/2)
    if sh == 0:
        return x
    return sat64(x * (1 << -sh))


def wrap32(x: int) -> int:
    """x modulo 2^32, read as a signed 32-bit word (two's complement)."""
    return ((x + (1 << 31)) & 0xFFFFFFFF) - (1 << 31)


def sub(a: int, b: int, bits: int) -> int:
    """sub(a, b) of two signals of one class: sat_W(a - b)."""
    return sat(a - b, bits)


def add(a: int, b: int, bits: int) -> int:
    """add(a, b): sat_W(a + b)."""
    return sat(a + b, bits)


def clamp(x: int, lo: int, hi: int) -> int:
    return min(max(x, lo), hi)


def _dot_parts(entry: DotSpec | dict) -> tuple[int, int, tuple | None, tuple[tuple[int, int, str], ...]]:
    """(bias, out_word_bits, clamp or None, ((coef, shift, signal), ...)) of a dot.

    From a typed `design.typed.Dot` (the document's entries, as the controllers hold them), or
    from a plain dict of at least those keys (a synthetic dot, a test's entry).
    """
    if isinstance(entry, DotSpec):
        return (int(entry.bias), int(entry.out_word_bits), entry.clamp,
                tuple((int(t.coef), int(t.shift), str(t.signal)) for t in entry.terms))
    return (int(entry["bias"]), int(entry["out_word_bits"]), entry.get("clamp"),
            tuple((int(t["coef"]), int(t["shift"]), str(t["signal"])) for t in entry["terms"]))


def _accumulator(entry: DotSpec | dict) -> int | None:
    """32 or 64 for a normal-form dot, None for the general form."""
    acc = entry.accumulator if isinstance(entry, DotSpec) else entry.get("accumulator")
    return None if acc is None else int(acc)


def dot_reference(entry: DotSpec | dict, values: dict[str, int], saturations: list[int] | None = None) -> int:
    """One dot, literally as the document writes it (slow; the reference for the fast path).

    `entry` is a typed dot or its dict. `saturations`, if given, is a list [shift, sum] of
    counters, incremented each time a 64-bit saturation acts: a left-shifted product beyond
    [-2^63, 2^63 - 1] (shift), a partial sum beyond it (sum).
    """
    bias, out_word_bits, clamp_pair, terms = _dot_parts(entry)
    accumulator = _accumulator(entry)
    if accumulator is not None:  # the normal form: the exact sum, then the word or the clamp
        total = bias + sum(shift_round(coef * values[signal], sh) for coef, sh, signal in terms)
        out = sat(wrap32(total) if accumulator == 32 else total, out_word_bits)
        if clamp_pair is not None:
            out = clamp(out, int(clamp_pair[0]), int(clamp_pair[1]))
        return out
    acc = bias
    for coef, sh, signal in terms:
        product = coef * values[signal]
        rounded = shift_round(product, sh)
        if saturations is not None:
            saturations[0] += sh < 0 and rounded != product << -sh
            saturations[1] += sat64(acc + rounded) != acc + rounded
        acc = add64(acc, rounded)
    out = sat(acc, out_word_bits)
    if clamp_pair is not None:
        lo, hi = clamp_pair
        out = clamp(out, int(lo), int(hi))
    return out


def to_q(value: float, frac_bits: int, word_bits: int) -> int:
    """The caller's conversion of a real value to a signal word: floor(value * 2^f + 1/2),
    saturated to the signed `word_bits`-bit word.

    Exact for floats: value * 2^f is formed with ldexp (exact unless it overflows, which
    saturates, or underflows below 2^-1022, where the result is 0 either way) and rounded with
    integers from its exact ratio n / d: q = floor((2n + d) / 2d), so there is no double
    rounding (floor(x + 0.5) in doubles gives 1 for x = 0.49999999999999994). +-inf saturates;
    NaN raises ValueError. Ints and Fractions are converted exactly.
    """
    lo, hi = word_limits(word_bits)
    if isinstance(value, float):
        if math.isnan(value):
            raise ValueError("to_q: NaN has no fixed-point value")
        if math.isinf(value):
            return lo if value < 0 else hi
        try:
            scaled = math.ldexp(value, frac_bits)
        except OverflowError:
            return lo if value < 0 else hi
        if math.isinf(scaled):
            return lo if value < 0 else hi
        n, d = scaled.as_integer_ratio()
        q = (2 * n + d) // (2 * d)
    else:
        exact = Fraction(value) * Fraction(2) ** frac_bits
        q = math.floor(exact + Fraction(1, 2))
    return lo if q < lo else hi if q > hi else q


def from_q(q: int, frac_bits: int) -> float:
    """The real value q * 2^-f of a signal word."""
    return math.ldexp(float(q), -frac_bits)


# ---------------------------------------------------------------------------------------------
# Dots, prepared once


class Dot:
    """One entry of `dots`, prepared once.

    `ev(env)` reads the term signals from a dict. `params` (the dot's arguments in the
    document's order) also gives `call(*values)`: a function compiled from the dot's integers,
    the terms summed in the JSON's order, e.g. for a fast two-term dot

        def call(fe, fe_raw): acc = 0 + ((c0 * fe + h0) >> s0) + ((c1 * fe_raw + h1) >> s1); clamp

    with the numbers written in (`source` keeps the text). Names come only from `params`,
    which the controllers check against the document, and numbers only from int().
    """

    __slots__ = ("name", "entry", "bias", "rterms", "lterms", "lo", "hi", "fast", "signals",
                 "params", "source", "call", "saturated", "accumulator")

    def __init__(self, name: str, entry: DotSpec | dict, params: tuple[str, ...] | None = None):
        self.name, self.entry = name, entry
        self.bias, bits, clamp_pair, terms = _dot_parts(entry)
        self.accumulator = _accumulator(entry)
        w_lo, w_hi = word_limits(bits)
        if clamp_pair is not None:
            c_lo, c_hi = (int(v) for v in clamp_pair)
            if c_lo > c_hi:
                raise DesignError(f"dot {name}: clamp [{c_lo}, {c_hi}] is inverted")
            # clamp(sat(x)) is the clamp to [clamp(w_lo), clamp(w_hi)] (monotone composition).
            self.lo, self.hi = clamp(w_lo, c_lo, c_hi), clamp(w_hi, c_lo, c_hi)
        else:
            self.lo, self.hi = w_lo, w_hi
        rterms, lterms, pieces = [], [], []
        worst = abs(self.bias)
        for coef, sh, sig in terms:
            if self.accumulator is None and not -(1 << 31) <= coef < (1 << 31):
                raise DesignError(f"dot {name}: coefficient {coef} of {sig} is not a 32-bit word "
                                 f"(the document's products are exact in 64 bits only for those)")
            big = abs(coef) << 31  # |coef * value| for any value held in 32 bits
            if sh >= 0:
                half = (1 << (sh - 1)) if sh > 0 else 0
                rterms.append((coef, sh, half, sig))
                worst += (big >> sh) + 1
                pieces.append(f"(({coef} * {sig} + {half}) >> {sh})" if sh else f"{coef} * {sig}")
            else:
                lterms.append((coef, -sh, sig))
                worst += big << -sh
                pieces.append(f"(({coef} * {sig}) << {-sh})")
        self.rterms, self.lterms = tuple(rterms), tuple(lterms)
        self.signals = tuple(sig for _, _, sig in terms)
        # No partial sum, and no left-shifted term, can leave the 64-bit range: saturation
        # inside the dot never acts, and the plain sum is the document's result.
        self.fast = worst <= INT64_MAX
        if self.accumulator is not None and not self.fast:
            raise DesignError(f"dot {name}: a normal-form sum must fit 64 bits for every input (worst {worst})")
        # Evaluations (of a dot that is not fast) in which a left-shifted product / a partial sum saturated.
        self.saturated = {"shift": 0, "sum": 0}
        self.params, self.source, self.call = params, None, None
        if params is not None:
            if not set(self.signals) <= set(params) or not all(p.isidentifier() for p in params):
                raise DesignError(f"dot {name} reads {sorted(set(self.signals) - set(params))}, "
                                 f"which the document does not give it")
            if self.fast:
                wrap = "    acc = ((acc + 2147483648) & 4294967295) - 2147483648\n" if self.accumulator == 32 else ""
                self.source = (f"def call({', '.join(params)}):\n"
                               f"    acc = {' + '.join([str(self.bias), *pieces])}\n" + wrap +
                               f"    return {self.lo} if acc < {self.lo} else {self.hi} if acc > {self.hi} else acc\n")
                scope: dict = {}
                exec(compile(self.source, f"<dot {name}>", "exec"), {"__builtins__": {}}, scope)
                self.call = scope["call"]
            else:
                self.call = lambda *values: self._literal(dict(zip(params, values)))

    def _literal(self, env: dict) -> int:
        """The literal rule, counting the evaluations in which a 64-bit saturation acted."""
        count = [0, 0]
        out = dot_reference(self.entry, env, count)
        self.saturated["shift"] += count[0] > 0
        self.saturated["sum"] += count[1] > 0
        return out

    def ev(self, env: dict) -> int:
        if not self.fast:
            return self._literal(env)
        acc = self.bias
        for c, sh, half, sig in self.rterms:
            acc += (c * env[sig] + half) >> sh
        for c, ls, sig in self.lterms:
            acc += (c * env[sig]) << ls
        if self.accumulator == 32:
            acc = wrap32(acc)
        lo, hi = self.lo, self.hi
        return lo if acc < lo else hi if acc > hi else acc


# What each dot writes and its arguments, in the document's order; checked at construction.
_COMMON_DOTS = {
    "pos_adc": ("y", ("pos_code",)),
    "comp_in": ("yn", ("x_app",)),
    "dac": ("code", ("un",)),
}
_SMC_DOTS = {
    "force_adc": ("fe_raw", ("force_code",)),
    "force_filter": ("fe", ("fe", "fe_raw")),
    "obs_init_d": ("d", ("y", "fe_raw")),
    "obs_predict_x": ("xp", ("x", "v", "d", "w")),
    "obs_predict_v": ("vp", ("x", "v", "d", "w")),
    "obs_predict_d": ("dp", ("x", "v", "d", "w")),
    "obs_correct_x": ("x", ("xp", "innov")),
    "obs_correct_v": ("v", ("vp", "innov")),
    "obs_correct_d": ("d", ("dp", "innov")),
    "obs_accel": ("a", ("x", "v", "d", "wa")),
    "sliding": ("S_new", ("S", "dde", "de", "e", "fe")),
    "ratio": ("r", ("S_new",)),
    "law": ("u", ("v", "x", "fe", "d", "ad", "de", "e", "S_new", "r")),
    "command": ("x_app", ("u",)),
    "applied": ("u_prev", ("x_app",)),
}
# The notch (docs/fixed-point.md, Notch), in both laws when the design has one.
_NOTCH_DOTS = {
    "notch": ("notch_y", ("x_app", "notch_x1", "notch_x2", "notch_y1", "notch_y2")),
    "notch_limit": ("x_app", ("notch_y",)),
}
_PID_DOTS = {
    "pid_deriv": ("pid_D", ("pid_D", "pid_de")),
    "pid_integral": ("pid_I_new", ("pid_I", "pid_e")),
    "pid_out": ("pid_x_cmd", ("xd", "pid_e", "pid_I_new", "pid_D")),
    "pid_applied": ("pid_u", ("pid_x_cmd",)),
}


class _BitTrueBase:
    """Shared: the numbers, the input checks and the compensator (both laws)."""

    LAW_DOTS: dict = {}

    def __init__(self, fixed_point: FixedPoint | Design):
        if isinstance(fixed_point, Design):
            fixed_point = fixed_point.fixed_point  # the whole typed design was passed
        if fixed_point is None:
            raise DesignError("fixed_point: missing field (a float-only design has no bit-true model)")
        if not isinstance(fixed_point, FixedPoint):
            raise TypeError(f"expected the typed fixed_point section (design.typed.FixedPoint) or Design, "
                            f"got {type(fixed_point).__name__}")
        fp = self.fp = fixed_point
        self.W = W = int(fp.word_bits)
        if not 2 <= W <= 32:
            raise DesignError(f"word_bits = {W}: the document allows at most 32 (and a sign bit)")
        self.wmin, self.wmax = word_limits(W)
        if (fp.word_min, fp.word_max) != (self.wmin, self.wmax):
            raise DesignError(f"word_min/word_max {fp.word_min}/{fp.word_max} "
                             f"disagree with word_bits = {W}")
        self.formats, self.signal_class = fp.formats, fp.signal_class
        c = fp.constants
        self.play_r = tuple(int(v) for v in c.play_r)
        self.deadzone_d = tuple(int(v) for v in c.deadzone_d)
        self.code_min, self.code_max = int(c.code_min), int(c.code_max)
        self.x_app_min, self.x_app_max = int(c.x_app_min), int(c.x_app_max)
        self.n_plays = len(self.play_r)
        for name in ("x_app_min", "x_app_max"):
            self._check_word(name, int(getattr(c, name)))
        for i, r in enumerate(self.play_r):
            self._check_word(f"play_r[{i}]", r)
        for j, d in enumerate(self.deadzone_d):
            self._check_word(f"deadzone_d[{j}]", d)
        self.deadzone_side = self._deadzone_sides(fp)
        # sub/add: modulo 2^32 where the design proves each inside the word, else sat_W
        wmin, wmax = self.wmin, self.wmax
        self.narrow = wrap32 if fp.subtraction == "wrap" else (lambda x: wmin if x < wmin else wmax if x > wmax else x)
        rc = fp.reference_clamp
        self.reference_clamp = None if rc is None else tuple(tuple(int(v) for v in rc[k]) for k in ("xd", "vd", "ad"))
        self.has_notch = "notch" in fp.dots
        wanted = {**_COMMON_DOTS, **self.LAW_DOTS, **(_NOTCH_DOTS if self.has_notch else {}),
                  "comp_deadzone": ("g", tuple(f"dz{j}" for j in range(len(self.deadzone_d)))),
                  "comp_out": ("un", tuple(f"z{i}" for i in range(self.n_plays)))}
        self.dots: dict[str, Dot] = {}
        for name, (out, params) in wanted.items():
            if name not in fp.dots:
                raise DesignError(f"fixed_point.dots has no '{name}'")
            entry = fp.dots[name]
            if entry.out != out:
                raise DesignError(f"dot {name} writes '{entry.out}', the document has it write '{out}'")
            word = 32 if self.signal_class.get(out) == "code" else W
            if int(entry.out_word_bits) != word:
                raise DesignError(f"dot {name}: out_word_bits {entry.out_word_bits}, expected {word}")
            self.dots[name] = Dot(name, entry, params)
        self._expect_clamp("command", self.x_app_min, self.x_app_max)
        if self.has_notch:
            self._expect_clamp("notch_limit", self.x_app_min, self.x_app_max)
        self._expect_clamp("dac", self.code_min, self.code_max)
        if not 0 <= self.code_min <= self.code_max <= CODE_MAX:
            raise DesignError(f"code_min/code_max {self.code_min}/{self.code_max} are not uint16 codes")
        self.call = {name: dot.call for name, dot in self.dots.items()}
        self._plays = tuple(enumerate(self.play_r))
        self._deadzones = tuple(zip(self.deadzone_d, self.deadzone_side))
        self.reset()

    def _deadzone_sides(self, fp: FixedPoint) -> tuple[int, ...]:
        """Each dead-zone feature's branch: +1 max(sub(yn, d), 0), -1 min(sub(yn, d), 0), 0 yn.

        Declared by `deadzone_side` (-1, 0, +1 per feature), or else by the sign of the real
        threshold `constants_real.deadzone_d[j]`; never by the quantised threshold, which is 0
        for a small threshold that is still one-sided. A side's threshold may round to 0 but not
        across it.
        """
        sides = fp.deadzone_side
        if sides is None:  # constants_real.deadzone_d is a required field of the typed section
            sides = [(float(v) > 0) - (float(v) < 0) for v in fp.constants_real.deadzone_d]
        sides = tuple(sides)
        if len(sides) != len(self.deadzone_d) or any(type(v) is not int or v not in (-1, 0, 1) for v in sides):
            raise DesignError(f"dead-zone sides {list(sides)}: expected one of -1, 0, +1 per threshold "
                             f"({len(self.deadzone_d)})")
        for j, (side, d) in enumerate(zip(sides, self.deadzone_d)):
            if (side == 0 and d != 0) or side * d < 0:
                raise DesignError(f"dead-zone feature {j}: side {side:+d} but threshold deadzone_d[{j}] = {d}")
        return sides

    def _check_word(self, name: str, value: int) -> None:
        if not self.wmin <= value <= self.wmax:
            raise DesignError(f"constant {name} = {value} is outside the {self.W}-bit word")

    def _expect_clamp(self, dot: str, lo: int, hi: int) -> None:
        got = self.fp.dots[dot].clamp
        if got is None or [int(v) for v in got] != [lo, hi]:
            raise DesignError(f"dot {dot}: clamp {got if got is None else list(got)} differs from the constants [{lo}, {hi}] the document names")

    def _check_inputs(self, pos_code, force_code, xd, vd, ad) -> None:
        if not (0 <= pos_code <= CODE_MAX and 0 <= force_code <= CODE_MAX):
            raise DesignError(f"ADC codes {pos_code}, {force_code} are not uint16")
        lo, hi = self.wmin, self.wmax
        if not (lo <= xd <= hi and lo <= vd <= hi and lo <= ad <= hi):
            raise DesignError(f"references {xd}, {vd}, {ad} are outside the {self.W}-bit word")

    def _references(self, xd: int, vd: int, ad: int) -> tuple[int, int, int]:
        """The references, clamped to their declared ranges when the design says so."""
        if self.reference_clamp is None:
            return xd, vd, ad
        return tuple(clamp(value, lo, hi) for value, (lo, hi) in zip((xd, vd, ad), self.reference_clamp))

    def _reset_notch(self) -> None:
        self.notch = [0, 0, 0, 0]  # notch_x1, notch_x2, notch_y1, notch_y2

    def _notch(self, x_app: int) -> int:
        """The notch on the command (docs/fixed-point.md, Notch): x_app -> the compensator's x_app."""
        if not self.has_notch:
            return x_app
        x1, x2, y1, y2 = self.notch
        y = self.call["notch"](x_app, x1, x2, y1, y2)
        self.notch = [x_app, x1, y, y1]
        return self.call["notch_limit"](y)

    def _compensator(self, x_app: int) -> int:
        """Target displacement (position class) -> DAC code; updates z."""
        narrow, call = self.narrow, self.call
        yn = call["comp_in"](x_app)
        dz = []
        for dzd, side in self._deadzones:
            t = narrow(yn - dzd)  # sub(yn, deadzone_d[j])
            dz.append((t if t > 0 else 0) if side > 0 else (t if t < 0 else 0) if side < 0 else yn)
        g = call["comp_deadzone"](*dz)
        z = self.z
        for i, r in self._plays:
            down = narrow(g - r)  # sub(g, play_r[i])
            up = narrow(g + r)  # add(g, play_r[i])
            zi = z[i]
            zi = up if up < zi else zi  # min(add, z[i])
            z[i] = down if down > zi else zi  # max(sub, .)
        return call["dac"](call["comp_out"](*z))


class BitTrueSmc(_BitTrueBase):
    """The SMC step of docs/fixed-point.md. step(...) -> DAC code; u, s, p_est are ints."""

    LAW_DOTS = _SMC_DOTS

    def __init__(self, fixed_point: FixedPoint | Design):
        super().__init__(fixed_point)
        c = self.fp.constants
        self.u_min, self.u_max = int(c.u_min), int(c.u_max)
        self.sliding_max, self.ratio_one = int(c.sliding_max), int(c.ratio_one)
        for name in ("u_min", "u_max", "sliding_max", "ratio_one"):
            self._check_word(name, int(getattr(c, name)))
        self._expect_clamp("sliding", -self.sliding_max, self.sliding_max)
        self._expect_clamp("ratio", -self.ratio_one, self.ratio_one)
        k = self.call
        (self._pos_adc, self._force_adc, self._force_filter, self._obs_init_d,
         self._predict_x, self._predict_v, self._predict_d, self._correct_x, self._correct_v,
         self._correct_d, self._accel, self._sliding, self._ratio, self._law, self._command,
         self._applied) = (k[n] for n in (
            "pos_adc", "force_adc", "force_filter", "obs_init_d", "obs_predict_x", "obs_predict_v",
            "obs_predict_d", "obs_correct_x", "obs_correct_v", "obs_correct_d", "obs_accel",
            "sliding", "ratio", "law", "command", "applied"))

    def reset(self) -> None:
        self.first = 1
        self.x = self.v = self.d = self.fe = self.u_prev = self.S = self.u = 0
        self.xp = self.vp = self.dp = 0
        self.z = [0] * self.n_plays
        self._reset_notch()

    @property
    def s(self) -> int:
        return self.S

    @property
    def p_est(self) -> int:
        return self.d

    def words(self) -> list[int]:
        """[first, x, v, d, fe, u_prev, S, u, xp, vp, dp, (notch_x1, notch_x2, notch_y1, notch_y2,) z[0], ..., z[n-1]]."""
        return [self.first, self.x, self.v, self.d, self.fe, self.u_prev, self.S, self.u,
                self.xp, self.vp, self.dp, *(self.notch if self.has_notch else ()), *self.z]

    def step(self, pos_code: int, force_code: int, xd_q: int, vd_q: int, ad_q: int) -> int:
        """One SMC step of docs/fixed-point.md on integer words: `output`, then `update`.

        Parameters
        ----------
        pos_code : int
            Position ADC code (uint16).
        force_code : int
            Force ADC code (uint16).
        xd_q : int
            Reference position, a word at the position class's format (m * 2^f).
        vd_q : int
            Reference velocity, at the velocity class's format (m/s * 2^f).
        ad_q : int
            Reference acceleration, at the acceleration class's format (m/s^2 * 2^f).

        Returns
        -------
        int
            DAC code. Sets `u` (force class), `S` (sliding class) and the state words.
        """
        code = self.output(pos_code, force_code, xd_q, vd_q, ad_q)
        self.update()
        return code

    def update(self) -> None:
        """The observer's prediction for the next sample (docs/fixed-point.md, SMC step)."""
        w = self.narrow(self.u_prev - self.fe)  # sub(u_prev, fe): the force held over the interval
        x, v, d = self.x, self.v, self.d
        self.xp = self._predict_x(x, v, d, w)
        self.vp = self._predict_v(x, v, d, w)
        self.dp = self._predict_d(x, v, d, w)

    def output(self, pos_code: int, force_code: int, xd_q: int, vd_q: int, ad_q: int) -> int:
        """The measurements to the DAC code (docs/fixed-point.md, SMC step); arguments as `step`.

        Returns
        -------
        int
            DAC code. Sets `u`, `S`, `u_prev` and the corrected observer words.
        """
        self._check_inputs(pos_code, force_code, xd_q, vd_q, ad_q)
        xd_q, vd_q, ad_q = self._references(xd_q, vd_q, ad_q)
        narrow = self.narrow
        y = self._pos_adc(pos_code)
        fe_raw = self._force_adc(force_code)
        if self.first:  # at rest at the first measurement: that state is this sample's prediction
            fe = fe_raw
            self.xp, self.vp = y, 0
            self.dp = self._obs_init_d(y, fe_raw)
            self.u_prev, self.first = 0, 0
        else:
            fe = self._force_filter(self.fe, fe_raw)  # uses the old fe
        self.fe = fe
        innov = narrow(y - self.xp)
        x = self.x = self._correct_x(self.xp, innov)
        v = self.v = self._correct_v(self.vp, innov)
        d = self.d = self._correct_d(self.dp, innov)
        wa = narrow(self.u_prev - fe)
        a = self._accel(x, v, d, wa)
        e, de, dde = narrow(x - xd_q), narrow(v - vd_q), narrow(a - ad_q)
        S = self.S
        s_new = self._sliding(S, dde, de, e, fe)
        r = self._ratio(s_new)
        u = self.u = self._law(v, x, fe, d, ad_q, de, e, s_new, r)
        direction = -1 if u < self.u_min else 1 if u > self.u_max else 0
        x_app = self._command(u)
        if not ((direction < 0 and s_new > S) or (direction > 0 and s_new < S)):
            self.S = s_new
        self.u_prev = self._applied(x_app)
        return self._compensator(self._notch(x_app))


class BitTruePid(_BitTrueBase):
    """The PID step of docs/fixed-point.md. u = pid_u, s = pid_I, p_est = 0 (ints)."""

    LAW_DOTS = _PID_DOTS

    def __init__(self, fixed_point: FixedPoint | Design):
        super().__init__(fixed_point)
        self.integral_max = int(self.fp.constants.integral_max)
        self._check_word("integral_max", self.integral_max)
        self._expect_clamp("pid_integral", -self.integral_max, self.integral_max)
        k = self.call
        self._pos_adc, self._deriv, self._integral, self._out, self._applied = (
            k["pos_adc"], k["pid_deriv"], k["pid_integral"], k["pid_out"], k["pid_applied"])

    def reset(self) -> None:
        self.first = 1
        self.pid_e_prev = self.pid_D = self.pid_I = self.pid_u = 0
        self.z = [0] * self.n_plays
        self._reset_notch()

    @property
    def u(self) -> int:
        return self.pid_u

    @property
    def s(self) -> int:
        return self.pid_I

    p_est = 0

    def words(self) -> list[int]:
        """[first, pid_e_prev, pid_D, pid_I, pid_u, (notch_x1, notch_x2, notch_y1, notch_y2,) z[0], ..., z[n-1]]."""
        return [self.first, self.pid_e_prev, self.pid_D, self.pid_I, self.pid_u, *(self.notch if self.has_notch else ()),
                *self.z]

    def step(self, pos_code: int, force_code: int, xd_q: int, vd_q: int, ad_q: int) -> int:
        """One PID step of docs/fixed-point.md on integer words.

        Parameters
        ----------
        pos_code : int
            Position ADC code (uint16).
        force_code : int
            Force ADC code (uint16); checked, not used.
        xd_q : int
            Reference position, a word at the position class's format (m * 2^f).
        vd_q, ad_q : int
            Reference velocity and acceleration words; checked, not used.

        Returns
        -------
        int
            DAC code. Sets `pid_u` (force class), `pid_I` (integral class) and the state words.
        """
        self._check_inputs(pos_code, force_code, xd_q, vd_q, ad_q)
        xd_q, vd_q, ad_q = self._references(xd_q, vd_q, ad_q)
        narrow = self.narrow
        y = self._pos_adc(pos_code)
        e = narrow(xd_q - y)  # pid_e = sub(xd, y)
        if self.first:
            self.pid_e_prev, self.first = e, 0
        de = narrow(e - self.pid_e_prev)
        self.pid_e_prev = e
        pid_d = self.pid_D = self._deriv(self.pid_D, de)  # uses the old pid_D
        i_new = self._integral(self.pid_I, e)
        x_cmd = self._out(xd_q, e, i_new, pid_d)
        direction = -1 if x_cmd < self.x_app_min else 1 if x_cmd > self.x_app_max else 0
        x_app = self.x_app_min if x_cmd < self.x_app_min else self.x_app_max if x_cmd > self.x_app_max else x_cmd
        if not ((direction > 0 and e > 0) or (direction < 0 and e < 0)):
            self.pid_I = i_new
        self.pid_u = self._applied(x_cmd)
        return self._compensator(self._notch(x_app))


class BitTrueController:
    """The bit-true step behind the closed-loop harness's interface (sim/loop/closed_loop.py).

    step(pos_code, force_code, xd, vd, ad) takes the reference in SI (m, m/s, m/s^2) and
    converts it with to_q in the position, velocity and acceleration formats; u (N), s and
    p_est (N) are the model's words converted back to floats with their formats (s: class
    'sliding' for the SMC, 'integral' for the PID).
    """

    def __init__(self, design: Design, law: str = "smc"):
        if law not in ("smc", "pid"):
            raise DesignError(f"law must be 'smc' or 'pid', got {law!r}")
        self.design = typed_design(design, fixed_point_required=True)  # the loop checks it against the scenario
        fp = self.design.fixed_point
        self.law = law
        self.model = BitTrueSmc(fp) if law == "smc" else BitTruePid(fp)
        fmt = fp.formats  # the classes the document names for the inputs and outputs
        self.W = int(fp.word_bits)
        self.f_xd, self.f_vd, self.f_ad = (int(fmt[c]) for c in ("position", "velocity", "acceleration"))
        self.f_u = self.f_p = int(fmt["force"])
        self.f_s = int(fmt["sliding" if law == "smc" else "integral"])
        self.reset()

    def reset(self) -> None:
        self.model.reset()
        self.u = self.s = self.p_est = 0.0

    def words(self) -> list[int]:
        return self.model.words()

    def step(self, pos_code: int, force_code: int, xd: float, vd: float, ad: float) -> int:
        """One step of the bit-true model, with the references in SI.

        Parameters
        ----------
        pos_code : int
            Position ADC code (uint16).
        force_code : int
            Force ADC code (uint16).
        xd : float
            Reference position (m).
        vd : float
            Reference velocity (m/s).
        ad : float
            Reference acceleration (m/s^2).

        Returns
        -------
        int
            DAC code. Sets `u` (N), `s` (m/s for the SMC's S, m s for the PID's integral) and
            `p_est` (N).
        """
        W, m = self.W, self.model
        code = m.step(int(pos_code), int(force_code), to_q(float(xd), self.f_xd, W),
                      to_q(float(vd), self.f_vd, W), to_q(float(ad), self.f_ad, W))
        self.u = math.ldexp(float(m.u), -self.f_u)
        self.s = math.ldexp(float(m.s), -self.f_s)
        self.p_est = math.ldexp(float(m.p_est), -self.f_p)
        return code
