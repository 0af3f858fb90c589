"""How far each calibration field may move with every proof of the step still holding.

The A2L's LOWER_LIMIT and UPPER_LIMIT of a field (codegen/a2l.py) are the range computed here,
**one field moving at a time**, the others at the design's values. Inside it, these proofs of
docs/fixed-point.md still hold, re-derived in exact integers for the field's new value:

- no wrap: every 32-bit-accumulator dot's exact sum, and every subtraction and addition (`sub`,
  `add`: the observer's innovation, the tracking errors, the dead zones and the plays), stays
  inside its word, for every input in its interval;
- the 64-bit sum: a normal-form dot's exact sum fits 64 bits for any 32-bit inputs;
- the range analysis: the recursions' bounds over every step (the observer's l1 bound, the force
  filter's and the PID derivative's invariant intervals, the notch's bound) were proven for the
  design's coefficients and for the intervals of their inputs, so a recursion's own fields do
  not move (READ_ONLY), and every other field may move only while each input of a recursion
  (the innovation, w, fe_raw, pid_de, the notch's commands) keeps the interval it has with the
  design's values; the observer's first prediction (obs_init_d) stays inside dp's interval;
- the clamps: every clamp's lower end at most its upper end (the references' too), and the DAC
  code inside the DAC's codes (it is stored as a uint16).

The intervals are integers (LSBs): an input code's range, a reference's clamp, a recursion's
proven interval (design.json `intervals`, rounded outward), a clamped output's clamp, a play
state's hull(0, g -+ |r|), and every other value computed from its operands, each term rounded
as the step rounds it. What the limits do **not** guarantee: two fields moved together (each
limit assumes the others at the design's values), nor that the controller still meets its
specification (the certificate's margins, the tracking): they keep the firmware's arithmetic
sound, nothing more. A new observer bandwidth or filter pole is a new design (issue 29, step 2).

The checker (sim/verification/proof_limits.py) recomputes the limits by its own route.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

from design.errors import DesignError, FixedPointError
from design.typed import Design

INT32 = (-(1 << 31), (1 << 31) - 1)
INT64_TOP = 1 << 63
DAC_CODES = (0, (1 << 16) - 1)  # the DAC code is stored as a uint16 (docs/fixed-point.md, Inputs and outputs)
LAWS = ("smc", "pid")


@dataclass(frozen=True)
class FieldLimit:
    """The raw range of one calibration field within which every proof still holds.

    Attributes
    ----------
    name : str
        The C field name (``law_k3``, ``comp.play_r1`` is ``play_r1`` here).
    value : int
        The design's raw word.
    lower, upper : int
        The lowest and highest raw word the proofs allow (LSBs of the field's format).
    below, above : str
        What stops the field one LSB beyond each end (a proof, or the field's word).
    """
    name: str
    value: int
    lower: int
    upper: int
    below: str
    above: str

    @property
    def read_only(self) -> bool:
        """True when no proof lets the field move."""
        return self.lower == self.upper


@dataclass
class _Dot:
    out: str
    bias: int
    terms: list  # [signal, coef, shift]
    clamp: list | None
    accumulator: int | None
    word: int


@dataclass
class _Numbers:
    """The integers the step reads (a mutable copy: one field is set at a time)."""
    word: tuple[int, int]
    subtraction: str
    dots: dict
    play_r: list
    deadzone_d: list
    sides: list
    scalars: dict  # u_min, u_max, x_app_min, x_app_max
    refs: dict | None  # xd, vd, ad -> [lo, hi]
    premises: dict  # signal -> (lo, hi) LSBs: a recursion's proven interval or an input's range
    recursion_dots: frozenset
    notch: bool


def _outward(interval, frac_bits: int) -> tuple[int, int]:
    """A real interval in LSBs, rounded outward (a power-of-two scaling is exact)."""
    return math.floor(math.ldexp(interval[0], frac_bits)), math.ceil(math.ldexp(interval[1], frac_bits))


def _on_a_cycle(dots: dict, states: set[str]) -> set[str]:
    """The dots whose output reaches one of their own terms through state words: a dot writes a
    state word that another dot reads next (the observer's correction and prediction, a
    first-order filter reading its own output). A signal name reused down the step (x_app
    before and after the notch) is no state, so it closes no cycle."""
    readers = {}
    for name, dot in dots.items():
        for t in dot.terms:
            readers.setdefault(t[0], []).append(name)
    found = set()
    for name, dot in dots.items():
        inputs, seen = {t[0] for t in dot.terms}, set()
        frontier = [dot.out] if dot.out in states else []
        while frontier:
            signal = frontier.pop()
            if signal in inputs:
                found.add(name)
                break
            for reader in readers.get(signal, ()):
                if reader not in seen and dots[reader].out in states:
                    seen.add(reader)
                    frontier.append(dots[reader].out)
    return found


def numbers(design: Design) -> _Numbers:
    """The step's integers and the proven intervals of the recursions, from the design.

    Parameters
    ----------
    design : Design
        The typed design, with its fixed-point section.

    Returns
    -------
    _Numbers
        A mutable copy, for `limits` and `analyse`.
    """
    fp = design.fixed_point
    if fp is None:
        raise DesignError("fixed_point: missing field (a float-only design has no calibration limits)")
    dots = {name: _Dot(d.out, int(d.bias), [[t.signal, int(t.coef), int(t.shift)] for t in d.terms],
                       None if d.clamp is None else [int(d.clamp[0]), int(d.clamp[1])],
                       None if d.accumulator is None else int(d.accumulator), int(d.out_word_bits))
            for name, d in fp.dots.items()}
    states = {w.signal for flow in fp.signal_flow.values() for b in flow.blocks for w in b.state if w.signal}
    recursion_dots = frozenset({r["dot"] for r in fp.recursions} | _on_a_cycle(dots, states))
    f = {name: fp.formats[klass] for name, klass in fp.signal_class.items()}
    premises = {dots[name].out: _outward(fp.intervals[dots[name].out], f[dots[name].out]) for name in recursion_dots}
    if "notch" in dots:  # its past outputs are copies of notch_y
        premises["notch_y1"] = premises["notch_y2"] = premises["notch_y"]
    for code in ("pos_code", "force_code"):
        premises[code] = _outward(fp.intervals[code], 0)
    for ref in ("xd", "vd", "ad"):
        premises[ref] = _outward(fp.intervals[ref], f[ref])
    c = fp.constants
    sides = list(fp.deadzone_side) if fp.deadzone_side is not None else [
        (r > 0) - (r < 0) for r in fp.constants_real.deadzone_d]
    refs = None if fp.reference_clamp is None else {k: [int(v[0]), int(v[1])] for k, v in fp.reference_clamp.items()}
    return _Numbers((int(fp.word_min), int(fp.word_max)), fp.subtraction or "saturate", dots,
                    [int(r) for r in c.play_r], [int(d) for d in c.deadzone_d], sides,
                    {"u_min": int(c.u_min), "u_max": int(c.u_max), "x_app_min": int(c.x_app_min),
                     "x_app_max": int(c.x_app_max)}, refs, premises, recursion_dots, "notch" in dots)


def _shift_round(x: int, sh: int) -> int:
    if sh > 0:
        return (x + (1 << (sh - 1))) >> sh
    return x << -sh


def _hull(*ivs) -> tuple[int, int]:
    return min(iv[0] for iv in ivs), max(iv[1] for iv in ivs)


class _Analysis:
    """One pass of the integer interval analysis of a law's step; `failures` lists the proofs
    that do not hold (empty: all hold)."""

    def __init__(self, n: _Numbers, law: str, baseline: dict | None):
        self.n, self.law, self.baseline = n, law, baseline
        self.iv: dict[str, tuple[int, int]] = {}
        self.failures: list[str] = []

    def fail(self, what: str) -> None:
        self.failures.append(what)

    def inside(self, iv, word, what: str) -> None:
        if iv[0] < word[0] or iv[1] > word[1]:
            self.fail(what)

    def dot(self, name: str) -> tuple[int, int]:
        """The dot's output interval (its clamp when it has one), checking its sums."""
        d, n = self.n.dots[name], self.n
        lo = hi = d.bias
        for signal, coef, shift in d.terms:
            s_lo, s_hi = self.iv[signal]
            a, b = _shift_round(coef * s_lo, shift), _shift_round(coef * s_hi, shift)
            lo, hi = lo + min(a, b), hi + max(a, b)
        out_word = (-(1 << (d.word - 1)), (1 << (d.word - 1)) - 1)
        if d.accumulator is not None:
            worst = abs(d.bias) + sum(((abs(coef) << 31) >> 32) + 1 for _, coef, _ in d.terms)
            if worst >= INT64_TOP:
                self.fail(f"{name}: the 64-bit sum could overflow")
            if d.accumulator == 32:
                self.inside((lo, hi), out_word, f"{name}: its 32-bit sum wraps")
        if d.clamp is not None:
            if d.clamp[0] > d.clamp[1]:
                self.fail(f"{name}: its clamp's lower end is above its upper end")
            out = (d.clamp[0], d.clamp[1])
        else:
            out = (min(max(lo, out_word[0]), out_word[1]), min(max(hi, out_word[0]), out_word[1]))
        if name in n.recursion_dots:
            out = n.premises[d.out]
            self.keep_recursion_inputs(name)
        return out

    def keep_recursion_inputs(self, name: str) -> None:
        for signal, _, _ in self.n.dots[name].terms:
            if signal in self.n.premises or self.baseline is None:
                continue
            base = self.baseline[signal]
            if self.iv[signal][0] < base[0] or self.iv[signal][1] > base[1]:
                self.fail(f"{name}: its input {signal} leaves the interval its bound was proven for")

    def sub(self, out: str, a: tuple[int, int], b: tuple[int, int], sign: int = -1) -> tuple[int, int]:
        """a - b (sign -1) or a + b (sign +1), checked inside the word."""
        iv = (a[0] - b[1], a[1] - b[0]) if sign < 0 else (a[0] + b[0], a[1] + b[1])
        what = "subtraction" if sign < 0 else "addition"
        self.inside(iv, self.n.word, f"{out}: the {what} {'wraps' if self.n.subtraction == 'wrap' else 'saturates'}")
        return min(max(iv[0], self.n.word[0]), self.n.word[1]), min(max(iv[1], self.n.word[0]), self.n.word[1])

    def set(self, signal: str, iv) -> None:
        self.iv[signal] = (int(iv[0]), int(iv[1]))

    def references(self) -> None:
        n = self.n
        for ref in ("xd", "vd", "ad"):
            if n.refs is None:
                self.set(ref, n.premises[ref])
                continue
            lo, hi = n.refs[ref]
            if lo > hi:
                self.fail(f"{ref}: its clamp's lower end is above its upper end")
            self.set(ref, (lo, hi))
        for code in ("pos_code", "force_code"):
            self.set(code, n.premises[code])
        for signal, iv in n.premises.items():
            if signal not in self.iv:
                self.set(signal, iv)

    def smc(self) -> None:
        self.references()
        self.set("y", self.dot("pos_adc"))
        self.set("fe_raw", self.dot("force_adc"))
        first_dp = self.dot("obs_init_d")
        dp = self.n.premises["dp"]
        if first_dp[0] < dp[0] or first_dp[1] > dp[1]:
            self.fail("obs_init_d: the first prediction leaves dp's interval")
        self.set("fe", self.dot("force_filter"))
        self.set("x_app", self.n.dots["command"].clamp)  # a clamped output lies in its clamp
        self.set("u_prev", _hull((0, 0), self.dot("applied")))
        self.set("innov", self.sub("innov", self.iv["y"], self.iv["xp"]))
        for s in "xvd":
            self.set(s, self.dot(f"obs_correct_{s}"))
        self.set("wa", self.sub("wa", self.iv["u_prev"], self.iv["fe"]))
        self.set("a", self.dot("obs_accel"))
        for out, a, b in (("e", "x", "xd"), ("de", "v", "vd"), ("dde", "a", "ad")):
            self.set(out, self.sub(out, self.iv[a], self.iv[b]))
        self.set("S", _hull((0, 0), self.n.dots["sliding"].clamp))
        self.set("S_new", self.dot("sliding"))
        self.set("r", self.dot("ratio"))
        self.set("u", self.dot("law"))
        self.set("x_app", self.dot("command"))
        self.after_law()
        self.set("w", self.sub("w", self.iv["u_prev"], self.iv["fe"]))
        for s in "xvd":
            self.dot(f"obs_predict_{s}")

    def pid(self) -> None:
        self.references()
        self.set("y", self.dot("pos_adc"))
        self.set("pid_e", self.sub("pid_e", self.iv["xd"], self.iv["y"]))
        self.set("pid_de", self.sub("pid_de", self.iv["pid_e"], self.iv["pid_e"]))
        self.set("pid_D", self.dot("pid_deriv"))
        self.set("pid_I", _hull((0, 0), self.n.dots["pid_integral"].clamp))
        self.set("pid_I_new", self.dot("pid_integral"))
        self.set("pid_x_cmd", self.dot("pid_out"))
        lo, hi = self.n.scalars["x_app_min"], self.n.scalars["x_app_max"]
        if lo > hi:
            self.fail("x_app: the PID's command limits are crossed")
        self.set("x_app", (lo, hi))
        self.dot("pid_applied")
        self.after_law()

    def after_law(self) -> None:
        """The notch (when the design has one) and the compensator, on x_app."""
        if self.n.notch:
            for past in ("notch_x1", "notch_x2"):
                self.set(past, _hull((0, 0), self.iv["x_app"]))
            self.set("notch_y", self.dot("notch"))
            self.set("x_app", self.dot("notch_limit"))
        self.compensator()

    def compensator(self) -> None:
        n = self.n
        self.set("yn", self.dot("comp_in"))
        for j, (d_j, side) in enumerate(zip(n.deadzone_d, n.sides)):
            if side == 0:
                self.set(f"dz{j}", self.iv["yn"])
                continue
            t = self.sub(f"dz{j}", self.iv["yn"], (d_j, d_j))
            self.set(f"dz{j}", (max(t[0], 0), max(t[1], 0)) if side > 0 else (min(t[0], 0), min(t[1], 0)))
        self.set("g", self.dot("comp_deadzone"))
        for i, r in enumerate(n.play_r):
            low = self.sub(f"z{i}", self.iv["g"], (r, r))
            high = self.sub(f"z{i}", self.iv["g"], (r, r), +1)
            self.set(f"z{i}", _hull((0, 0), low, high))
        self.set("un", self.dot("comp_out"))
        code = self.dot("dac")
        if code[0] < DAC_CODES[0] or code[1] > DAC_CODES[1]:
            self.fail("dac: the code leaves the DAC's codes (a uint16)")
        self.set("code", code)


def analyse(n: _Numbers, law: str, baseline: dict | None = None) -> tuple[dict, list[str]]:
    """The integer intervals of a law's step and the proofs that fail (module docstring).

    Parameters
    ----------
    n : _Numbers
        From `numbers`, possibly with one field moved.
    law : str
        "smc" or "pid".
    baseline : dict, optional
        The intervals with the design's values (this function's first result for them): each
        input of a recursion must stay inside its baseline interval. None: not checked.

    Returns
    -------
    tuple
        (signal -> (lo, hi) in LSBs, list of the failing proofs in words).
    """
    run = _Analysis(n, law, baseline)
    (run.smc if law == "smc" else run.pid)()
    return run.iv, run.failures


def _setter(n: _Numbers, name: str) -> tuple[int, tuple[int, int], Callable[[int], None]] | None:
    """(value, raw domain, set) of a field by its C name, or None for a name of no field."""
    if name in n.scalars:
        return n.scalars[name], n.word, lambda v: n.scalars.__setitem__(name, v)
    for key in ("play_r", "deadzone_d"):
        if name.startswith(key) and name[len(key):].isdigit():
            table, i = getattr(n, key), int(name[len(key):])
            return table[i], n.word, lambda v: table.__setitem__(i, v)
    for ref in ("xd", "vd", "ad"):
        for k, side in enumerate(("min", "max")):
            if name == f"{ref}_{side}" and n.refs is not None:
                pair = n.refs[ref]
                return pair[k], n.word, lambda v: pair.__setitem__(k, v)
    for dot_name in sorted(n.dots, key=len, reverse=True):
        if not name.startswith(dot_name + "_"):
            continue
        part, d = name[len(dot_name) + 1:], n.dots[dot_name]
        if part == "bias":
            return d.bias, INT32, lambda v: setattr(d, "bias", v)
        if part in ("lo", "hi") and d.clamp is not None:
            k = 0 if part == "lo" else 1
            return d.clamp[k], n.word, lambda v: d.clamp.__setitem__(k, v)
        if part[:1] in ("k", "r") and part[1:].isdigit() and int(part[1:]) < len(d.terms):
            term = d.terms[int(part[1:])]
            whole = (term[1] + (1 << 31)) >> 32
            resid = term[1] - (whole << 32)
            if part[0] == "k":
                return whole, INT32, lambda v: term.__setitem__(1, (v << 32) + resid)
            return resid, INT32, lambda v: term.__setitem__(1, (whole << 32) + v)
    return None


def _dot_of(n: _Numbers, name: str) -> str | None:
    for dot_name in sorted(n.dots, key=len, reverse=True):
        if name.startswith(dot_name + "_"):
            return dot_name
    return None


def field_limit(n: _Numbers, law: str, name: str, baseline: dict) -> FieldLimit:
    """The range of one field, the others at the design's values (`n` is left as it was).

    Parameters
    ----------
    n : _Numbers
        From `numbers`.
    law : str
        The law whose step reads the field ("smc" or "pid").
    name : str
        The field's C name (the last part of its A2L name).
    baseline : dict
        `analyse(n, law)[0]` with the design's values.

    Returns
    -------
    FieldLimit

    Raises
    ------
    FixedPointError
        A name that is no field of the design, or a design whose own values fail a proof.
    """
    found = _setter(n, name)
    if found is None:
        raise FixedPointError(f"calibration limits: {name} is no field of the design's {law} block")
    value, domain, put = found
    dot = _dot_of(n, name) if name not in n.scalars else None
    if dot in n.recursion_dots:
        why = f"{dot} is a recursion whose bound over every step is proven for the design's coefficients"
        return FieldLimit(name, value, value, value, why, why)

    def failures(v: int) -> list[str]:
        put(v)
        try:
            return analyse(n, law, baseline)[1]
        finally:
            put(value)

    if failures(value):
        raise FixedPointError(f"calibration limits: the design's own {name} fails {failures(value)[0]}")

    def end(direction: int) -> tuple[int, str]:
        edge = domain[1] if direction > 0 else domain[0]
        stop = failures(edge)
        if not stop:
            return edge, "the field's word"
        good, bad = value, edge
        while abs(bad - good) > 1:
            mid = (good + bad) // 2
            if failures(mid):
                bad = mid
            else:
                good = mid
        return good, failures(bad)[0]

    (lower, below), (upper, above) = end(-1), end(+1)
    return FieldLimit(name, value, lower, upper, below, above)


def limits(design: Design, law: str, names) -> dict[str, FieldLimit]:
    """Every named field's range for one law's block (module docstring).

    Parameters
    ----------
    design : Design
        The typed design.
    law : str
        "smc" or "pid" (the compensator's fields of that law's block included).
    names : iterable of str
        The fields' C names.

    Returns
    -------
    dict of str to FieldLimit
        In the order of `names`.
    """
    n = numbers(design)
    baseline, fails = analyse(n, law)
    if fails:
        raise FixedPointError(f"calibration limits: the design's {law} step fails {fails[0]}")
    return {name: field_limit(n, law, name, baseline) for name in names}


def block_failures(design: Design, law: str, values: dict[str, int]) -> list[str]:
    """The proofs a whole new page breaks: every named field at its new raw value together
    (the case the per-field limits do not cover), checked as `limits` checks one field.

    Parameters
    ----------
    design : Design or dict
        The design whose structure the page has.
    law : str
        "smc" or "pid": the block the page is of.
    values : dict of str to int
        Field C name -> new raw word; fields not named keep the design's value.

    Returns
    -------
    list of str
        The failing proofs, in words (empty: the page keeps every proof, and may be selected).

    Raises
    ------
    FixedPointError
        A name that is no field of the block.
    """
    n = numbers(design)
    baseline, _ = analyse(n, law)
    for name, value in values.items():
        found = _setter(n, name)
        if found is None:
            raise FixedPointError(f"calibration limits: {name} is no field of the design's {law} block")
        dot = _dot_of(n, name) if name not in n.scalars else None
        if dot in n.recursion_dots and int(value) != found[0]:
            return [f"{name}: {dot} is a recursion whose bound is proven for the design's coefficients"]
        found[2](int(value))
    return analyse(n, law, baseline)[1]
