"""Fixed-point design: Q formats from range analysis, integer coefficients, error bound.

The integer step that the firmware and the bit-true model compute is specified in
docs/fixed-point.md; this module chooses its numbers. Notation: a signal of class c is stored
as an integer q with value q * 2^-f_c (format Q(W-1-f_c).f_c in a W-bit word).

The one primitive is the product sum ("dot"):

    out = sat_W( bias + sum_i shift_round(c_i * s_i, sh_i) )       [then an optional clamp]

c_i is a W-bit coefficient with its own format f_i (as many fractional bits as fit), s_i a
W-bit signal, the product exact in 64 bits, sh_i = f_i + f_s - f_out. shift_round rounds half
up (sh > 0) or shifts left with saturation (sh < 0); the sum saturates in 64 bits; sat_W
clamps to the W-bit range. Every narrowing therefore has one rounding rule and one saturation
rule, and each term errs by at most half an output LSB.

Range analysis (worst case): converter and reference ranges are intervals; the observer's
states are bounded by the l1 norms of its impulse responses (it is linear and stable); every
dot's output interval follows from its terms' intervals, and must lie inside the output's
declared interval if it has one; S and the PID integral are clamped to declared ranges. A dot
that reads its own output (the force filter, the PID derivative) is a recursion: its declared
interval must be invariant (one step from it stays inside it), and is declared at the smallest
invariant interval (first_order_invariant). A second-order recursion (a notch, a biquad) has
no invariant box in general; second_order_invariant bounds it over every step (its l1 bound),
the tool a notch block will use. Every signal's interval must lie inside its class's
range. Each class's format is chosen for its largest worst-case magnitude times `range_margin`.
Ranges seen in a float simulation (given as data: sim/loop/ranges.py measures them) are
recorded beside them and must lie inside.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from design.errors import FixedPointError
from design.numerics import ceil_log2, exp, floor_log2, matmul
from design.signal_flow import Block, Constant, StateWord, flow_table
from design.typed import Design, typed_design

MAX_SHIFT = 62
# The unit of each class of the loop (the physical value of a word is word * 2^-f in it); a
# block's own class states its unit when it is added (`FixedDesigner.add_class`).
CLASS_UNITS = {"position": "m", "velocity": "m/s", "acceleration": "m/s^2", "sliding": "m/s", "ratio": "1",
               "integral": "m s", "code": "code", "force": "N", "normalised": "1", "voltage_normalised": "1"}
PRODUCT_SHIFT = 32  # every product term: a 32 x 32 -> high-32 multiply with rounding (SMMLAR)


def word_limits(word_bits: int) -> tuple[int, int]:
    """Smallest and largest integer of a signed word.

    Parameters
    ----------
    word_bits : int
        Word length W (bits).

    Returns
    -------
    tuple of int
        (-2**(W-1), 2**(W-1) - 1).
    """
    return -(1 << (word_bits - 1)), (1 << (word_bits - 1)) - 1


def format_for(bound: float, word_bits: int, margin: float, name: str) -> int:
    """Fractional bits f so that +-bound*margin fits in a W-bit word: 2^(W-1-f) >= bound*margin,
    and so that +-bound itself is representable: bound <= (2^(W-1) - 1) 2^-f (which only binds
    at a margin near 1, for a bound of exactly a power of two, e.g. the ratio class's 1.0).

    Parameters
    ----------
    bound : float
        Largest magnitude of the class (its SI unit: m, m/s, N, ...).
    word_bits : int
        Word length W (bits).
    margin : float
        Headroom factor on `bound` (>= 1).
    name : str
        What the format is for, named in the FixedPointError.

    Returns
    -------
    int
        Fractional bits f (negative when bound * margin exceeds 2^(W-1)).
    """
    if not math.isfinite(bound) or bound < 0:
        raise FixedPointError(f"{name}: range {bound!r} is not a finite magnitude")
    exact = max(bound, 1e-300)
    bound = max(bound * margin, 1e-300)
    f = (word_bits - 1) - ceil_log2(bound)
    if -MAX_SHIFT < f < MAX_SHIFT and exact * 2.0**f > (1 << (word_bits - 1)) - 1:
        f -= 1
    if not -MAX_SHIFT < f < MAX_SHIFT:
        raise FixedPointError(f"{name}: range +-{bound:.3g} needs {f} fractional bits, outside +-{MAX_SHIFT}")
    return f


def quantise(value: float, f: int, word_bits: int, name: str) -> int:
    """A real value as a W-bit integer at 2^-f, rounded half up; FixedPointError if it does not fit.

    Parameters
    ----------
    value : float
        Real value (SI unit of its signal).
    f : int
        Fractional bits.
    word_bits : int
        Word length W (bits).
    name : str
        What the value is, named in the FixedPointError.

    Returns
    -------
    int
        floor(value * 2^f + 1/2), inside the W-bit word.
    """
    lo, hi = word_limits(word_bits)
    q = math.floor(value * 2.0**f + 0.5)
    if not lo <= q <= hi:
        raise FixedPointError(f"{name}: {value:.6g} at 2^-{f} is {q}, outside the {word_bits}-bit word")
    return q


REL_TOL = 1e-12  # interval comparisons: relative to the largest end involved (float rounding)


def _inside(inner: tuple[float, float], outer: tuple[float, float]) -> bool:
    tol = REL_TOL * max(map(abs, (*inner, *outer)))
    return outer[0] - tol <= inner[0] and inner[1] <= outer[1] + tol


def _fmt(iv: tuple[float, float]) -> str:
    return f"[{iv[0]:.4g}, {iv[1]:.4g}]"


def first_order_invariant(a: float, drive: tuple[float, float]) -> tuple[float, float] | None:
    """The smallest interval invariant under y <- a y + s with s anywhere in drive = [L, H].

    For 0 <= a < 1 it is [L, H] / (1 - a); for -1 < a < 0, [L + a H, H + a L] / (1 - a^2)
    (symmetric drives: sum_i |b_i| max|s_i| / (1 - |a|) either way). It is tight: the drive held
    at H (a >= 0) or alternating H, L (a < 0) takes y to its upper end, and no interval that
    misses it is invariant. None when |a| >= 1 (no bounded interval is invariant).

    Parameters
    ----------
    a : float
        Coefficient of the recursion (dimensionless).
    drive : tuple of float
        (L, H), the range of the drive s (unit of y).

    Returns
    -------
    tuple of float or None
        (low, high) of the invariant interval (unit of y), None when |a| >= 1.
    """
    lo, hi = drive
    if not abs(a) < 1:
        return None
    if a >= 0:
        return lo / (1 - a), hi / (1 - a)
    return (lo + a * hi) / (1 - a * a), (hi + a * lo) / (1 - a * a)


SECOND_ORDER_TAIL = 1e-9  # second_order_invariant sums |h| until its tail's bound is below this fraction
SECOND_ORDER_TERMS = 10**7  # ... and refuses a decay slower than this many terms


def _impulse_l1(a1: float, a2: float) -> tuple[float, float]:
    """(sum_{t <= T} |h(t)|, a bound on sum_{t > T} |h(t)|) of h = 1/(1 - a1 z^-1 - a2 z^-2),
    the recursion stable (second_order_invariant proves the bound)."""
    h = [1.0, a1]
    m, q = 1, max(abs(a1) + abs(a2), 1.0)  # ||M^1||_inf
    while q > 0.5:  # the first m with ||M^m||_inf <= 1/2, M^m read off h
        if m >= SECOND_ORDER_TERMS:
            raise FixedPointError(f"second-order recursion ({a1:.6g}, {a2:.6g}): its impulse response decays too slowly")
        h.append(a1 * h[-1] + a2 * h[-2])
        m += 1
        q = max(abs(h[m]) + abs(a2 * h[m - 1]), abs(h[m - 1]) + abs(a2 * h[m - 2]))
    total, end = sum(abs(v) for v in h), m
    while True:
        window = sum(max(abs(h[i]), abs(h[i - 1])) for i in range(end - m + 1, end + 1))
        tail = q / (1 - q) * window
        if tail <= SECOND_ORDER_TAIL * total or end >= SECOND_ORDER_TERMS:
            return total, tail
        for _ in range(m):
            h.append(a1 * h[-1] + a2 * h[-2])
            total += abs(h[-1])
        end += m


def second_order_invariant(a1: float, a2: float, drive: tuple[float, float],
                           start: float | None = None) -> tuple[float, float] | None:
    """The interval J that y(k) = a1 y(k-1) + a2 y(k-2) + s(k), s(k) anywhere in drive = [L, H],
    never leaves, at every step: [c Sh - r S|h|, c Sh + r S|h|], c = (L + H)/2, r = (H - L)/2,
    Sh = 1 / (1 - a1 - a2) and S|h| the sum and the l1 norm of the impulse response h of
    1/(1 - a1 z^-1 - a2 z^-2).

    The proof is in docs/fixed-point.md ("How the ranges are chosen", second-order recursions):
    the pairs (y(k-1), y(k-2)) reachable from the infinite past form an invariant set whose values
    close to J, tight (the drive c +- r sign(h) approaches its ends). The box J x J is in general
    not invariant under one step, so a dot declared at J is a bound over every step
    (`FixedDesigner.dot` with `bound`). S|h| is summed up to a T and its tail bounded through the
    first power m of the companion matrix with q = ||M^m||_inf <= 1/2 (read off h), until the tail
    is below SECOND_ORDER_TAIL (1e-9) of the sum: J is sound and at most that much wider than
    tight. Plain Python floats in a loop (machine-independent). `start` joins the drive, not J: a
    start y(-1) = y(-2) = y0 is the response to the drive held at y0 (1 - a1 - a2) before it.

    Parameters
    ----------
    a1, a2 : float
        Coefficients of the recursion (dimensionless). Stable: both roots of z^2 - a1 z - a2
        inside the unit circle, i.e. |a2| < 1 and |a1| < 1 - a2.
    drive : tuple of float
        (L, H), the range of the drive s (unit of y).
    start : float, optional
        The value y(-1) = y(-2) the recursion starts from (unit of y); None for a start in X
        (rest when 0 is in [L, H]).

    Returns
    -------
    tuple of float or None
        (low, high) of J (unit of y), None when the recursion is not stable (no bounded
        interval holds every trajectory).
    """
    a1, a2 = float(a1), float(a2)
    if not (abs(a2) < 1 and abs(a1) < 1 - a2):
        return None
    lo, hi = drive
    if start is not None:
        lo, hi = min(lo, start * (1 - a1 - a2)), max(hi, start * (1 - a1 - a2))
    partial, tail = _impulse_l1(a1, a2)
    centre, radius = 0.5 * (lo + hi) / (1 - a1 - a2), 0.5 * (hi - lo) * (partial + tail)
    return centre - radius, centre + radius

class FixedDesigner:
    """Builds the formats and the dots, keeping track of worst-case intervals.

    Every interval it holds is checked against its class's range (class bound times the margin)
    when it is set. A dot whose output was declared beforehand must compute an interval inside
    the declared one; for a dot that reads its own output (a recursion such as a first-order
    filter) that is the invariance of the declared interval, and the message names the
    invariant interval when the recursion is first order. `recursions` records each one.
    """

    def __init__(self, word_bits: int, margin: float, simulated: dict[str, float] | None = None):
        self.word_bits, self.margin = word_bits, margin
        self.simulated = simulated or {}
        self.formats: dict[str, int] = {}
        self.bounds: dict[str, float] = {}
        self.dots: dict[str, dict] = {}
        self.signal_class: dict[str, str] = {}
        self.intervals: dict[str, tuple[float, float]] = {}
        self.recursions: list[dict] = []
        self.units: dict[str, str] = {}
        self.blocks: list[Block] = []

    # -- classes and signals
    def add_class(self, name: str, bound: float, frac_bits: int | None = None, unit: str | None = None) -> None:
        """A class's range: the worst case, or the simulated range times the margin if larger.

        Parameters
        ----------
        name : str
            Class name (position, velocity, force, ...).
        bound : float
            Worst-case largest magnitude of the class (its SI unit: m, m/s, m/s^2, N, ...).
        frac_bits : int, optional
            Fractional bits to use instead of choosing them (0 for converter codes).
        unit : str, optional
            The class's unit (default: the loop's class of that name, `CLASS_UNITS`).
        """
        if unit is None and name not in CLASS_UNITS:
            raise FixedPointError(f"class {name}: no unit (give add_class its unit)")
        self.units[name] = CLASS_UNITS[name] if unit is None else unit
        bound = float(max(bound, self.simulated.get(name, 0.0) * self.margin))
        self.bounds[name] = bound
        self.formats[name] = format_for(bound, self.word_bits, self.margin, f"class {name}") if frac_bits is None else frac_bits

    def class_range(self, signal: str) -> float:
        """Largest magnitude a signal of this class may take: its bound times the margin
        (converter codes: the bound itself, they are integers in 32 bits).

        Parameters
        ----------
        signal : str
            Signal name (already declared with `signal`).

        Returns
        -------
        float
            Largest magnitude (SI unit of the class; codes for class `code`).
        """
        klass = self.signal_class[signal]
        return self.bounds[klass] * (1 if klass == "code" else self.margin)

    def _set_interval(self, name: str, interval: tuple[float, float], what: str | None = None) -> None:
        lo, hi = float(interval[0]), float(interval[1])
        if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
            raise FixedPointError(f"{what or name}: interval [{lo!r}, {hi!r}] of {name} is not a finite interval")
        bound = self.class_range(name)
        if max(abs(lo), abs(hi)) > bound * (1 + REL_TOL):
            raise FixedPointError(f"{what or name}: interval {_fmt((lo, hi))}" + ("" if what is None else f" of {name}")
                                  + f" exceeds its class {self.signal_class[name]} (+-{bound:.4g})")
        self.intervals[name] = (lo, hi)

    def signal(self, name: str, klass: str, interval: tuple[float, float] | None = None) -> None:
        """Declare a signal's class; its interval is given, or set later by the dot computing it.

        Parameters
        ----------
        name : str
            Signal name.
        klass : str
            Its class (added with `add_class`).
        interval : tuple of float, optional
            (low, high) in the class's SI unit; checked against the class range.
        """
        self.signal_class[name] = klass
        if interval is not None:
            self._set_interval(name, interval)

    def sub(self, out: str, a: str, b: str) -> None:
        """out = sub(a, b): the declared interval of out must hold a - b; b may name the signal
        whose earlier value a state holds (fe for fe_prev, pid_e for pid_e_prev).

        Parameters
        ----------
        out : str
            Signal that holds the difference; its interval is set here unless declared.
        a, b : str
            Minuend and subtrahend signals (intervals already set).
        """
        (a_lo, a_hi), (b_lo, b_hi) = self.intervals[a], self.intervals[b]
        diff = (a_lo - b_hi, a_hi - b_lo)
        if out not in self.intervals:
            self._set_interval(out, diff, f"{out} = {a} - {b}")
        elif not _inside(diff, self.intervals[out]):
            raise FixedPointError(f"{out} = {a} - {b}: {_fmt(diff)} is outside its declared interval "
                                  f"{_fmt(self.intervals[out])}")

    def assign(self, state: str, value: str) -> None:
        """A state word takes a signal's value (S = S_new): the signal must stay inside the
        state's declared interval, which is then invariant.

        Parameters
        ----------
        state : str
            State signal, with a declared interval.
        value : str
            Signal whose value the state takes.
        """
        if not _inside(self.intervals[value], self.intervals[state]):
            raise FixedPointError(f"{state} = {value}: {_fmt(self.intervals[value])} is outside the declared interval "
                                  f"{_fmt(self.intervals[state])} of {state}")

    def require(self, name: str, interval: tuple[float, float], what: str) -> None:
        """The declared interval of name must hold interval (what: the reason, for the message).

        Parameters
        ----------
        name : str
            Signal with a declared interval.
        interval : tuple of float
            (low, high) it must hold (SI unit of the signal).
        what : str
            Why, named in the FixedPointError.
        """
        if not _inside(interval, self.intervals[name]):
            raise FixedPointError(f"{what}: {_fmt(interval)} is outside the declared interval "
                                  f"{_fmt(self.intervals[name])} of {name}")

    def f(self, signal: str) -> int:
        """Fractional bits of a signal's class.

        Parameters
        ----------
        signal : str
            Signal name (already declared).

        Returns
        -------
        int
            Fractional bits f: the signal's value is q * 2^-f.
        """
        return self.formats[self.signal_class[signal]]

    def block(self, laws: tuple[str, ...], name: str, function: str = "output", *, inputs: tuple[str, ...] = (),
              outputs: tuple[str, ...] = (), dots: tuple[str, ...] = (), state: tuple[StateWord, ...] = (),
              calibration: tuple[Constant, ...] = ()) -> None:
        """Declare a block of the signal-flow table (`design.signal_flow`), in step order.

        Parameters
        ----------
        laws, name, function, inputs, outputs, dots, state, calibration
            The fields of `design.signal_flow.Block` (its signals, and each state word's
            signal, declared here already; each constant's class added).
        """
        for signal in (*inputs, *outputs, *(w.signal for w in state if w.signal is not None)):
            if signal not in self.signal_class:
                raise FixedPointError(f"block {name}: signal {signal!r} is not declared")
        for constant in calibration:
            if constant.klass not in self.formats:
                raise FixedPointError(f"block {name}: constant {constant.name}'s class {constant.klass!r} has no format")
        self.blocks.append(Block(tuple(laws), name, function, tuple(inputs), tuple(outputs), tuple(dots),
                                 tuple(state), tuple(calibration)))

    # -- the primitive
    def coefficient(self, value: float, f_signal: int, f_out: int, name: str, s_max: float = 0.0) -> tuple[int, int, int]:
        """(integer, fractional bits, shift) of one coefficient, in the normal form.

        Every product has shift PRODUCT_SHIFT (32): the coefficient's fractional bits are
        f_c = 32 + f_out - f_signal, so the term is one 32 x 32 -> high-32 multiply with rounding
        (docs/fixed-point.md). The integer q may be wider than the word: it is split as
        q = K 2^32 + R with R a 32-bit word, and |K| < 2^31 (K times the signal, plus the high
        word of R times the signal, in the firmware). The quantisation is then always fine (an
        error below a quarter of an output LSB over the signal's whole word); it is still
        checked: 1e-6 relative, or an error below one output LSB over the signal's range.

        Parameters
        ----------
        value : float
            Real coefficient (out's SI unit per the signal's).
        f_signal, f_out : int
            Fractional bits of the signal and of the output.
        name : str
            What the coefficient is, named in the FixedPointError.
        s_max : float
            Largest |signal| (its SI unit), for the precision test.

        Returns
        -------
        tuple of int
            (q, f_c, shift): value ~ q * 2^-f_c, shift = f_c + f_signal - f_out = 32.
        """
        f_c = PRODUCT_SHIFT + f_out - f_signal
        q = math.floor(math.ldexp(value, f_c) + 0.5)
        whole = (q + (1 << (PRODUCT_SHIFT - 1))) >> PRODUCT_SHIFT  # K: the residual R lies in [-2^31, 2^31)
        if q == 0 or not -(1 << 31) <= whole < (1 << 31):
            raise FixedPointError(f"{name}: coefficient {value:.6g} cannot be represented at 2^-{f_c} "
                                  f"(a {'zero' if q == 0 else 'whole part beyond 32 bits'})")
        error = abs(math.ldexp(q, -f_c) - value)
        if error > 1e-6 * abs(value) and error * s_max > 2.0**-f_out:
            raise FixedPointError(f"{name}: coefficient {value:.6g} is represented to only "
                                  f"{error / abs(value):.2g} relative")
        return q, f_c, PRODUCT_SHIFT

    def general_coefficient(self, value: float, f_signal: int, f_out: int, name: str, s_max: float = 0.0) -> tuple[int, int, int]:
        """(integer, fractional bits, shift) of one coefficient in the general form: a word with
        as many fractional bits as fit, for a dot that the normal form cannot hold (a
        coefficient whose whole part K needs more than 32 bits).

        Its quantisation must be fine: 1e-6 relative, or an error below one output LSB over the
        signal's whole range (a negligible term may be coarse).

        Parameters
        ----------
        value : float
            Real coefficient (out's SI unit per the signal's).
        f_signal, f_out : int
            Fractional bits of the signal and of the output.
        name : str
            What the coefficient is, named in the FixedPointError.
        s_max : float
            Largest |signal| (its SI unit), for the precision test.

        Returns
        -------
        tuple of int
            (q, f_c, shift): value ~ q * 2^-f_c, shift = f_c + f_signal - f_out.
        """
        lo, hi = word_limits(self.word_bits)
        f_c = floor_log2(hi / abs(value))
        f_c = min(f_c, MAX_SHIFT + f_out - f_signal)  # the product's shift must stay within 62
        q = math.floor(value * 2.0**f_c + 0.5)
        while not lo <= q <= hi:  # rounding up to 2^(W-1): one bit less
            f_c -= 1
            q = math.floor(value * 2.0**f_c + 0.5)
        shift = f_c + f_signal - f_out
        if q == 0 or abs(shift) > MAX_SHIFT:
            raise FixedPointError(f"{name}: coefficient {value:.6g} cannot be represented with shift {shift}")
        error = abs(q / 2.0**f_c - value)
        if error > 1e-6 * abs(value) and error * s_max > 2.0**-f_out:
            raise FixedPointError(f"{name}: coefficient {value:.6g} is represented to only "
                                  f"{abs(q / 2.0**f_c - value) / abs(value):.2g} relative")
        return q, f_c, shift

    def _normal_fits(self, value: float, f_signal: int, f_out: int) -> bool:
        """Whether the normal form can hold a coefficient (see `coefficient`)."""
        try:
            self.coefficient(value, f_signal, f_out, "", 0.0)
        except FixedPointError:
            return False
        return True

    def accumulator(self, rows: list[dict], bias: int, one_step: tuple[float, float], f_out: int, word: int) -> int:
        """32 when the dot's integer sum is proven inside its output word, else 64.

        The sum's integer image is bounded by the real one-step interval (before any clamp)
        times 2^f_out, plus per term its coefficient's quantisation over the signal's range and
        one LSB for its rounding, plus one for the bias; a slack of 2^-8 of the word covers the
        rounding drift of the recursions and the observer (docs/fixed-point.md, "How the ranges
        are chosen"). Then the sum may be taken modulo 2^32 and never needs a saturation.

        Parameters
        ----------
        rows : list of dict
            The dot's terms (signal, coef, coef_frac_bits, value).
        bias : int
            The integer bias (output LSBs).
        one_step : tuple of float
            The dot's real interval before the clamp (out's SI unit).
        f_out : int
            The output's fractional bits.
        word : int
            The output word, bit.

        Returns
        -------
        int
            32 or 64 (bit).
        """
        top = (1 << (word - 1)) - 1
        bound = max(map(abs, one_step)) * 2.0**f_out + 1.0
        for row in rows:
            s_max = max(map(abs, self.intervals[row["signal"]]))
            bound += abs(math.ldexp(row["coef"], -row["coef_frac_bits"]) - row["value"]) * s_max * 2.0**f_out + 1.0
        fits = bound + 2.0 ** (word - 1 - 8) <= top and abs(bias) <= top
        return 32 if fits else 64

    def dot(self, name: str, out: str, terms: list[tuple[float, str]], bias: float = 0.0,
            clamp: tuple[float, float] | None = None, bound: tuple[float, float] | None = None) -> None:
        """Record a dot into the (already classed) signal `out` and check its interval.

        The interval is computed from the terms' intervals (one step). It must fit the class of
        out; if out has a declared interval, the computed one (after the clamp) must lie inside
        it. When out is among the terms (a recursion), that is the invariance of the declared
        interval. `bound`: out's interval is proven over every step by other means (the
        observer's l1 bound, see observer_bounds), and replaces the one-step interval.

        Parameters
        ----------
        name : str
            Name of the dot (the key in `dots`).
        out : str
            Output signal, already classed.
        terms : list of (float, str)
            (real coefficient, input signal) pairs, in the order the sum takes them; exact zeros
            are dropped.
        bias : float
            Constant added (out's SI unit).
        clamp : tuple of float, optional
            (low, high) the output is clamped to after the sum (out's SI unit).
        bound : tuple of float, optional
            (low, high) interval of out proven over every step by other means (out's SI unit).
        """
        f_out = self.f(out)
        rows, normal, one_step, a_self, drive = self._terms(name, out, terms, bias)
        recursive = any(row["signal"] == out for row in rows)
        lo, hi = one_step if clamp is None else (max(one_step[0], clamp[0]), min(one_step[1], clamp[1]))
        declared = self._checked(name, out, (lo, hi), clamp is not None, bound is None, a_self if recursive else None, drive)
        word = 32 if self.signal_class[out] == "code" else self.word_bits
        bias_q = int(math.floor(bias * 2.0**f_out + 0.5))
        entry = {"out": out, "out_frac_bits": f_out, "out_word_bits": word,
                 "bias": bias_q, "bias_value": bias, "terms": rows, "interval": [lo, hi]}
        # The 64-bit sum is exact for any 32-bit inputs (no partial sum can overflow int64).
        if normal and abs(bias_q) + sum(((abs(r["coef"]) << 31) >> PRODUCT_SHIFT) + 1 for r in rows) >= 1 << 63:
            raise FixedPointError(f"{name}: the 64-bit sum could overflow for some 32-bit inputs")
        if clamp is not None:
            entry["clamp"] = [self.q(out, clamp[0]), self.q(out, clamp[1])]
            entry["clamp_value"] = [float(clamp[0]), float(clamp[1])]
        if normal:
            entry["accumulator"] = self.accumulator(rows, bias_q, one_step, f_out, word)
        self.dots[name] = entry
        if recursive:
            invariant = first_order_invariant(a_self, drive)
            self._record_recursion(name, out, "one step from the declared interval stays inside", declared, one_step,
                                   None if clamp is None else [float(c) for c in clamp], invariant)
        elif bound is not None and declared is not None:
            self._record_recursion(name, out, "bound over every step, proven outside the dot",
                                   (float(bound[0]), float(bound[1])), one_step, None, None)
        if bound is not None:
            self._set_interval(out, bound, name)
        elif declared is None or clamp is not None:
            self._set_interval(out, (lo, hi), name)

    def _record_recursion(self, name: str, out: str, check: str, declared, one_step, clamp, invariant) -> None:
        """One entry of `recursions`: the dot, its check, and its intervals as lists."""
        self.recursions.append({"dot": name, "out": out, "check": check, "declared": list(declared),
                                "one_step": list(one_step), "clamp": clamp,
                                "invariant": None if invariant is None else list(invariant)})

    def _terms(self, name: str, out: str, terms: list[tuple[float, str]], bias: float):
        """A dot's rows (exact zeros dropped), whether they take the normal form, its one-step
        interval, and as a recursion out = a_self out + drive: a_self and the drive's interval."""
        f_out = self.f(out)
        rows, lo, hi = [], bias, bias
        a_self, d_lo, d_hi = 0.0, bias, bias
        terms = [(value, signal) for value, signal in terms if value != 0.0]
        normal = all(self._normal_fits(value, self.f(signal), f_out) for value, signal in terms)
        choose = self.coefficient if normal else self.general_coefficient
        for value, signal in terms:
            q, f_c, shift = choose(value, self.f(signal), f_out, f"{name}: {signal}",
                                   max(map(abs, self.intervals[signal])))
            rows.append({"signal": signal, "coef": q, "coef_frac_bits": f_c, "shift": shift, "value": value})
            s_lo, s_hi = self.intervals[signal]
            lo += min(value * s_lo, value * s_hi)
            hi += max(value * s_lo, value * s_hi)
            if signal == out:
                a_self += value
            else:
                d_lo += min(value * s_lo, value * s_hi)
                d_hi += max(value * s_lo, value * s_hi)
        return rows, normal, (lo, hi), a_self, (d_lo, d_hi)

    def _checked(self, name: str, out: str, computed, clamped: bool, one_step_check: bool, a_self: float | None, drive):
        """out's declared interval (None if none), once the dot's computed interval is checked:
        inside out's class (unless clamped) and, for a one-step check, inside the declared one
        (a_self: the coefficient on out of a recursion, None otherwise)."""
        bound_out = self.class_range(out)
        if max(map(abs, computed)) > bound_out * (1 + REL_TOL) and not clamped:
            raise FixedPointError(f"{name}: worst-case range [{computed[0]:.4g}, {computed[1]:.4g}] of {out} exceeds its class "
                                  f"{self.signal_class[out]} (+-{bound_out:.4g})")
        declared = self.intervals.get(out)
        if a_self is not None and declared is None:
            raise FixedPointError(f"{name}: reads its own output {out}, which has no declared interval")
        if declared is not None and one_step_check and not _inside(computed, declared):
            self._refuse(name, out, declared, computed, a_self, drive)
        return declared

    @staticmethod
    def _refuse(name: str, out: str, declared, computed, a_self: float | None, drive) -> None:
        """The FixedPointError of a dot whose interval leaves its declared one (a_self: the
        coefficient on out of a recursion, None otherwise), naming the invariant interval."""
        if a_self is None:
            raise FixedPointError(f"{name}: computes {_fmt(computed)} for {out}, outside its declared interval {_fmt(declared)}")
        invariant = first_order_invariant(a_self, drive)
        hint = (f"the invariant interval of {out} = {a_self:.6g} {out} + {_fmt(drive)} is {_fmt(invariant)}"
                if invariant is not None else f"no bounded invariant interval exists (coefficient {a_self:.6g} on {out})")
        raise FixedPointError(f"{name}: {out} is not invariant: one step from its declared interval {_fmt(declared)} "
                              f"reaches {_fmt(computed)}; {hint}")

    def q(self, signal: str, value: float) -> int:
        """A real value as an integer in a signal's format (a 32-bit word for codes).

        Parameters
        ----------
        signal : str
            Signal name (already declared).
        value : float
            Real value (SI unit of the signal).

        Returns
        -------
        int
            floor(value * 2^f + 1/2); FixedPointError outside the word.
        """
        word = 32 if self.signal_class[signal] == "code" else self.word_bits
        return quantise(value, self.f(signal), word, signal)


def observer_bounds(obs: dict, y_bound: float, w_bound: float, init_bound: np.ndarray, steps: int = 20000) -> np.ndarray:
    """Worst-case |x^|, |v^|, |d^| from |y| <= y_bound, |w| <= w_bound and the initial state.

    s(k) = A_e s(k-1) + (I - L C) Bd w(k-1) + L y(k): sup |s_j| <= sum_t |(A_e^t L)_j| y_bound
    + sum_t |(A_e^t (I - L C) Bd)_j| w_bound + max_t |A_e^t| init_bound (the l1 norms).

    Parameters
    ----------
    obs : dict
        The observer (design.json's `observer`: `Ad`, `Bd`, `L`).
    y_bound : float
        Largest |y|, measured position (m).
    w_bound : float
        Largest |w| = |u(k-1) - Fe(k-1)| (N).
    init_bound : numpy.ndarray
        Largest |x^|, |v^|, |d^| of the first step's state (m, m/s, N).
    steps : int
        Impulse-response terms summed (the response must have decayed below 1e-9 by then).

    Returns
    -------
    numpy.ndarray
        Bounds on |x^| (m), |v^| (m/s), |d^| (N) at every step.
    """
    ad, bd, L = np.array(obs["Ad"]), np.array(obs["Bd"]), np.array(obs["L"])
    c = np.array([1.0, 0.0, 0.0])
    a_e = matmul(np.eye(3) - np.outer(L, c), ad)
    b_w = matmul(np.eye(3) - np.outer(L, c), bd)
    h_y, h_w = L.copy(), b_w.copy()
    power = np.eye(3)
    l1_y, l1_w = np.zeros(3), np.zeros(3)
    init = np.abs(init_bound).astype(float)
    for _ in range(steps):
        l1_y += np.abs(h_y)
        l1_w += np.abs(h_w)
        init = np.maximum(init, matmul(np.abs(power), np.abs(init_bound)))
        h_y, h_w, power = matmul(a_e, h_y), matmul(a_e, h_w), matmul(a_e, power)
    if np.max(np.abs(power)) > 1e-9:
        raise FixedPointError("observer impulse response has not decayed: is the observer stable?")
    return l1_y * y_bound + l1_w * w_bound + init


def _hull(*intervals: tuple[float, float]) -> tuple[float, float]:
    """The smallest interval holding all of `intervals`."""
    return min(iv[0] for iv in intervals), max(iv[1] for iv in intervals)


def _sym(bound: float) -> tuple[float, float]:
    """The interval [-bound, bound]."""
    return -bound, bound


def _largest(interval: tuple[float, float]) -> float:
    """The largest magnitude in an interval."""
    return max(map(abs, interval))


def _lsb(converter) -> float:
    """One code's step of a converter (`design.typed.ConverterSpec`), in its unit (m, N, V)."""
    return (converter.max - converter.min) / 2 ** converter.bits


@dataclass(frozen=True)
class InputRanges:
    """Worst-case ranges of the converters, the references and the force filter (SI units).

    Attributes
    ----------
    y, fe_raw : tuple of float
        Position ADC's (m) and force ADC's (N) ranges.
    xd : tuple of float
        Reference position's range (m).
    vd_max, ad_max : float
        Largest |reference velocity| (m/s) and |reference acceleration| (m/s^2).
    x_app : tuple of float
        The compensator's displacement range, the commanded displacement's clamp (m).
    u_prev_max, w_max : float
        Largest |u_prev| = k max|x_app| and |w| = |u_prev - fe| (N).
    alpha_f : float
        Pole of the force filter fe = alpha_f fe + (1 - alpha_f) fe_raw (dimensionless).
    fe : tuple of float
        The filtered force's declared interval (N): the filter's invariant interval joined with
        its first value fe = fe_raw.
    """
    y: tuple[float, float]
    fe_raw: tuple[float, float]
    xd: tuple[float, float]
    vd_max: float
    ad_max: float
    x_app: tuple[float, float]
    u_prev_max: float
    w_max: float
    alpha_f: float
    fe: tuple[float, float]


def input_ranges(d: Design) -> InputRanges:
    """The converters', the references' and the force filter's worst-case ranges.

    Parameters
    ----------
    d : design.typed.Design
        The float design (SI units).

    Returns
    -------
    InputRanges
        Intervals and magnitudes in SI units (m, m/s, m/s^2, N).
    """
    conv, rng = d.converters, d.ranges
    x_app = (d.compensator.displacement_min_m, d.compensator.displacement_max_m)
    fe_raw = (conv.force_adc.min, conv.force_adc.max)
    u_prev_max = d.stage.k * max(abs(x_app[0]), abs(x_app[1]))
    # The force filter, declared at its invariant interval (first_order_invariant) joined with
    # its first value (fe = fe_raw), so that the dot's one step stays inside.
    alpha_f = exp(-2 * math.pi * d.smc.force_filter_Hz * d.sample_time_s)
    fe = _hull(fe_raw, first_order_invariant(alpha_f, ((1 - alpha_f) * fe_raw[0], (1 - alpha_f) * fe_raw[1])))
    return InputRanges(y=(conv.position_adc.min, conv.position_adc.max), fe_raw=fe_raw,
                       xd=(rng.position_min_m, rng.position_max_m), vd_max=rng.velocity_max_m_per_s,
                       ad_max=rng.acceleration_max_m_per_s2, x_app=x_app, u_prev_max=u_prev_max,
                       w_max=u_prev_max + _largest(fe_raw), alpha_f=alpha_f, fe=fe)


@dataclass(frozen=True)
class ObserverRanges:
    """Worst-case magnitudes of the observer's signals (observer_bounds; SI units).

    Attributes
    ----------
    x, v, d : float
        Largest |x^| (m), |v^| (m/s), |d^| (N) at every step.
    xp, vp, dp : float
        Largest |prediction| of each (m, m/s, N).
    a : float
        Largest |a^|, the estimated acceleration (m/s^2).
    """
    x: float
    v: float
    d: float
    xp: float
    vp: float
    dp: float
    a: float


def observer_ranges(d: Design, inputs: InputRanges) -> ObserverRanges:
    """The observer's l1 bounds from the position's and the force's worst cases.

    Parameters
    ----------
    d : design.typed.Design
        The float design (its observer's Ad, Bd, L, Cz, Dz; stage stiffness k in N/m).
    inputs : InputRanges
        The converters' ranges and |w|'s bound (SI units).

    Returns
    -------
    ObserverRanges
        Magnitudes in m, m/s, m/s^2 and N.
    """
    obs, y_max, w_max = d.observer, _largest(inputs.y), inputs.w_max
    init = np.array([y_max, 0.0, d.stage.k * y_max + _largest(inputs.fe_raw)])
    sx, sv, sd = observer_bounds({"Ad": obs.Ad, "Bd": obs.Bd, "L": obs.L}, y_max, w_max, init)
    xp, vp, dp = matmul(np.abs(np.array(obs.Ad)), [sx, sv, sd]) + np.abs(np.array(obs.Bd)) * w_max
    a = float(matmul(np.abs(np.array(obs.Cz)[2]), [sx, sv, sd]) + abs(np.array(obs.Dz)[2]) * w_max)
    return ObserverRanges(x=sx, v=sv, d=sd, xp=xp, vp=vp, dp=dp, a=a)


@dataclass(frozen=True)
class PidRanges:
    """Worst-case ranges of the PID law's signals (SI units).

    Attributes
    ----------
    e : tuple of float
        pid_e = xd - y (m).
    de_max : float
        Largest |pid_e(k) - pid_e(k-1)| (m).
    alpha_d : float
        Pole of the derivative filter D = alpha_d D + c_d de (dimensionless).
    c_d : float
        Its input gain (1 - alpha_d) / Ts (1/s).
    D : tuple of float
        The derivative's declared interval (m/s): the filter's invariant interval joined with 0.
    i_max : float
        The integral's clamp (m s).
    cmd_max : float
        Largest |x_cmd| = |xd + kp e + ki I + kd D| (m).
    """
    e: tuple[float, float]
    de_max: float
    alpha_d: float
    c_d: float
    D: tuple[float, float]
    i_max: float
    cmd_max: float


def pid_ranges(d: Design, inputs: InputRanges) -> PidRanges:
    """The PID's worst-case ranges: e = xd - y, so e(k) - e(k-1) spans (xd_hi - xd_lo) + (y_hi -
    y_lo), and D = alpha_d D + (1 - alpha_d)/Ts de is bounded by max|de| / Ts (its invariant
    interval, with D = 0 at first).

    Parameters
    ----------
    d : design.typed.Design
        The float design (PID gains, sample time in s, the displacement range in m).
    inputs : InputRanges
        The position ADC's and the reference's ranges (m).

    Returns
    -------
    PidRanges
        Intervals and magnitudes in m, m/s and m s.
    """
    pid, ts, (x_lo, x_hi) = d.pid, d.sample_time_s, inputs.x_app
    i_max = (x_hi - x_lo) / pid.ki_per_s if pid.ki_per_s > 0 else 1e-6
    alpha_d = exp(-2 * math.pi * pid.derivative_filter_Hz * ts)
    e = (inputs.xd[0] - inputs.y[1], inputs.xd[1] - inputs.y[0])
    de_max = e[1] - e[0]
    c_d = (1 - alpha_d) / ts
    D = _hull((0.0, 0.0), first_order_invariant(alpha_d, (-c_d * de_max, c_d * de_max)))
    # The command x_cmd = xd + kp e + ki I + kd D (class position, and k x_cmd of class force):
    # its worst case sizes the classes too, so a derivative gain cannot overflow them.
    cmd_max = _largest(inputs.xd) + pid.kp * _largest(e) + pid.ki_per_s * i_max + pid.kd_s * _largest(D)
    return PidRanges(e=e, de_max=de_max, alpha_d=alpha_d, c_d=c_d, D=D, i_max=i_max, cmd_max=cmd_max)


def add_loop_classes(fx: FixedDesigner, d: Design, inputs: InputRanges, est: ObserverRanges, pid: PidRanges) -> None:
    """The loop's classes, each sized for its largest worst-case magnitude.

    Force holds the measurement, the observer's d^, u_prev and the SMC law's output u (the sum
    of its terms' bounds) and the PID's k x_cmd.

    Parameters
    ----------
    fx : FixedDesigner
        The designer the classes are added to.
    d : design.typed.Design
        The float design (stage m in kg, b in N s/m, k in N/m; impedance; SMC gains).
    inputs, est, pid : InputRanges, ObserverRanges, PidRanges
        The worst-case ranges (SI units).
    """
    m, b, k = d.stage.m, d.stage.b, d.stage.k
    imp, smc, x_lo, x_hi = d.impedance, d.smc, *inputs.x_app
    y_max, xd_max = _largest(inputs.y), _largest(inputs.xd)
    fx.add_class("position", max(y_max, xd_max, est.xp, est.x, y_max + est.xp, est.x + xd_max, abs(x_lo), abs(x_hi),
                                 _largest(pid.e), pid.de_max, pid.cmd_max))
    fx.add_class("velocity", max(est.v, est.vp, est.v + inputs.vd_max, _largest(pid.D)))
    fx.add_class("acceleration", max(est.a, est.a + inputs.ad_max))
    fx.add_class("sliding", smc.sliding_limit)
    fx.add_class("ratio", 1.0)
    fx.add_class("integral", pid.i_max)
    fx.add_class("code", 2.0 ** 16, frac_bits=0)  # converter codes: integers, always held in 32 bits
    law_terms = [b * est.v, k * est.x, abs(1 - m / imp.mb) * _largest(inputs.fe_raw), est.d, m * inputs.ad_max,
                 (m / imp.mb) * imp.bb * (est.v + inputs.vd_max), (m / imp.mb) * imp.kb * (est.x + xd_max),
                 smc.lambda_ * smc.sliding_limit, smc.gamma]
    fx.add_class("force", max(_largest(inputs.fe_raw), est.d, est.dp, inputs.w_max, inputs.u_prev_max, sum(law_terms),
                              k * pid.cmd_max))


def declare_loop_signals(fx: FixedDesigner, d: Design, inputs: InputRanges, est: ObserverRanges) -> None:
    """Declare the SMC loop's signals with their classes and, where known beforehand, intervals.

    Parameters
    ----------
    fx : FixedDesigner
        The designer, its classes added (`add_loop_classes`).
    d : design.typed.Design
        The float design (converter bits, sliding limit in m/s).
    inputs, est : InputRanges, ObserverRanges
        The worst-case ranges (SI units).
    """
    conv, s_max, xd_max = d.converters, d.smc.sliding_limit, _largest(inputs.xd)
    for name, klass, iv in [
            ("pos_code", "code", (0, 2 ** conv.position_adc.bits - 1)), ("force_code", "code", (0, 2 ** conv.force_adc.bits - 1)),
            ("xd", "position", inputs.xd), ("vd", "velocity", _sym(inputs.vd_max)), ("ad", "acceleration", _sym(inputs.ad_max)),
            ("y", "position", inputs.y), ("fe_raw", "force", inputs.fe_raw), ("fe", "force", inputs.fe),
            ("w", "force", _sym(inputs.w_max)), ("wa", "force", _sym(inputs.w_max)), ("u_prev", "force", _sym(inputs.u_prev_max)),
            ("x", "position", _sym(est.x)), ("v", "velocity", _sym(est.v)), ("d", "force", _sym(est.d)),
            ("xp", "position", _sym(est.xp)), ("vp", "velocity", _sym(est.vp)), ("dp", "force", _sym(est.dp)),
            ("innov", "position", _sym(_largest(inputs.y) + est.xp)), ("a", "acceleration", _sym(est.a)),
            ("e", "position", _sym(est.x + xd_max)), ("de", "velocity", _sym(est.v + inputs.vd_max)),
            ("dde", "acceleration", _sym(est.a + inputs.ad_max)), ("S", "sliding", _sym(s_max)),
            ("r", "ratio", (-1.0, 1.0)), ("x_app", "position", inputs.x_app)]:
        fx.signal(name, klass, iv)
    for name, klass in [("S_new", "sliding"), ("u", "force")]:
        fx.signal(name, klass)


def converter_dots(fx: FixedDesigner, d: Design, inputs: InputRanges) -> None:
    """The ADCs' scaling and the force filter (a recursion: checked invariant).

    Parameters
    ----------
    fx : FixedDesigner
        The designer, the loop's signals declared.
    d : design.typed.Design
        The float design (converters: m and N per code).
    inputs : InputRanges
        The force filter's pole (dimensionless).
    """
    pos_adc, force_adc, alpha_f = d.converters.position_adc, d.converters.force_adc, inputs.alpha_f
    fx.dot("pos_adc", "y", [(_lsb(pos_adc), "pos_code")], bias=pos_adc.min)
    fx.dot("force_adc", "fe_raw", [(_lsb(force_adc), "force_code")], bias=force_adc.min)
    fx.dot("force_filter", "fe", [(alpha_f, "fe"), (1 - alpha_f, "fe_raw")])  # a recursion: checked invariant
    fx.require("fe", fx.intervals["fe_raw"], "fe = fe_raw (first step)")
    fx.block(("smc",), "measure", inputs=("pos_code", "force_code"), outputs=("y", "fe_raw", "fe"),
             dots=("pos_adc", "force_adc", "obs_init_d", "force_filter"),
             state=(StateWord("first", None, "1 until the first step (then the observer starts at the measurement)", reset=1),
                    StateWord("fe", "fe", "low-passed contact force, held over the interval")))
    fx.block(("pid",), "measure", inputs=("pos_code",), outputs=("y",), dots=("pos_adc",))


def observer_dots(fx: FixedDesigner, d: Design, est: ObserverRanges) -> None:
    """The observer's first state, prediction, correction and acceleration output.

    Both laws read the position the same way. The states are a recursion through predict and
    correct. A box is invariant under one step of it only if the spectral radius of |A_e| is
    below 1, which it need not be (1.08 for the default design), so the states are declared at
    their l1 bound (observer_bounds), which holds at every step of every trajectory from the
    first step's state; each correction's one-step interval (wider) is only checked against its
    class.

    Parameters
    ----------
    fx : FixedDesigner
        The designer, the converters' dots recorded (`converter_dots`).
    d : design.typed.Design
        The float design (observer matrices; stage stiffness k in N/m).
    est : ObserverRanges
        The states' l1 bounds (m, m/s, N).
    """
    obs = d.observer
    ad_m, bd_v, cz, dz = np.array(obs.Ad), np.array(obs.Bd), np.array(obs.Cz), np.array(obs.Dz)
    fx.dot("obs_init_d", "d", [(d.stage.k, "y"), (1.0, "fe_raw")])
    fx.sub("w", "u_prev", "fe")  # w = sub(u_prev, fe) in the update, after the output
    for j, (out, state) in enumerate((("xp", "x"), ("vp", "v"), ("dp", "d"))):
        fx.dot(f"obs_predict_{state}", out, [(ad_m[j, 0], "x"), (ad_m[j, 1], "v"), (ad_m[j, 2], "d"), (bd_v[j], "w")])
    # The first sample's prediction is the state at rest (docs/fixed-point.md, SMC step).
    fx.require("xp", fx.intervals["y"], "xp = y (first step)")
    fx.require("dp", tuple(fx.dots["obs_init_d"]["interval"]), "dp = obs_init_d (first step)")
    fx.sub("innov", "y", "xp")
    for j, (out, pred) in enumerate((("x", "xp"), ("v", "vp"), ("d", "dp"))):
        fx.dot(f"obs_correct_{out}", out, [(1.0, pred), (obs.L[j], "innov")], bound=_sym((est.x, est.v, est.d)[j]))
    fx.sub("wa", "u_prev", "fe")
    fx.dot("obs_accel", "a", [(cz[2, 0], "x"), (cz[2, 1], "v"), (cz[2, 2], "d"), (dz[2], "wa")])
    fx.block(("smc",), "observer", inputs=("y", "xp", "vp", "dp", "u_prev", "fe"), outputs=("x", "v", "d", "a"),
             dots=("obs_correct_x", "obs_correct_v", "obs_correct_d", "obs_accel"),
             state=(StateWord("x", "x", "observer: position estimate"), StateWord("v", "v", "observer: velocity estimate"),
                    StateWord("d", "d", "observer: lumped disturbance estimate = P_est")))
    fx.block(("smc",), "observer_predict", "update", inputs=("x", "v", "d", "u_prev", "fe"), outputs=("xp", "vp", "dp"),
             dots=("obs_predict_x", "obs_predict_v", "obs_predict_d"),
             state=tuple(StateWord(w, w, f"observer: {what} predicted for the next sample")
                         for w, what in (("xp", "position"), ("vp", "velocity"), ("dp", "disturbance"))))


def smc_dots(fx: FixedDesigner, d: Design, inputs: InputRanges) -> None:
    """The SMC law: tracking errors, sliding variable, switching ratio, force, command.

    Parameters
    ----------
    fx : FixedDesigner
        The designer, the observer's dots recorded (`observer_dots`).
    d : design.typed.Design
        The float design (stage and impedance in kg, N s/m, N/m; SMC gains; Ts in s).
    inputs : InputRanges
        The commanded displacement's clamp (m).
    """
    m, b, k, ts = d.stage.m, d.stage.b, d.stage.k, d.sample_time_s
    mb, bb, kb, smc = d.impedance.mb, d.impedance.bb, d.impedance.kb, d.smc
    for out, minuend, subtrahend in (("e", "x", "xd"), ("de", "v", "vd"), ("dde", "a", "ad")):
        fx.sub(out, minuend, subtrahend)
    fx.dot("sliding", "S_new", [(1.0, "S"), (ts, "dde"), (ts * bb / mb, "de"), (ts * kb / mb, "e"), (ts / mb, "fe")],
           clamp=_sym(smc.sliding_limit))
    fx.assign("S", "S_new")
    fx.dot("ratio", "r", [(1.0 / smc.phi, "S_new")], clamp=(-1.0, 1.0))
    fx.dot("law", "u", [(b, "v"), (k, "x"), (1 - m / mb, "fe"), (-1.0, "d"), (m, "ad"), (-(m / mb) * bb, "de"),
                        (-(m / mb) * kb, "e"), (-smc.lambda_, "S_new"), (-smc.gamma, "r")])
    # x_cmd = u / k clamped to the actuator's range; the clamp direction is read off u itself.
    fx.dot("command", "x_app", [(1.0 / k, "u")], clamp=inputs.x_app)
    fx.dot("applied", "u_prev", [(k, "x_app")])  # u_prev is declared: checked inside
    fx.block(("smc",), "law", inputs=("x", "v", "d", "a", "fe", "xd", "vd", "ad"), outputs=("x_app", "u_prev"),
             dots=("sliding", "ratio", "law", "command", "applied"),
             calibration=(Constant("u_min", "force", "u below it is a saturation (anti-windup)"),
                          Constant("u_max", "force", "u above it is a saturation (anti-windup)")),
             state=(StateWord("u_prev", "u_prev", "force asked of the actuator by the last output"),
                    StateWord("S", "S", "sliding variable", "sliding_max", clamped=True),
                    StateWord("u", "u", "force command of the last output")))


def pid_dots(fx: FixedDesigner, d: Design, pid: PidRanges) -> None:
    """The PID law: error, its difference, the filtered derivative (a recursion: checked
    invariant), the clamped integral and the command.

    Parameters
    ----------
    fx : FixedDesigner
        The designer, the position and reference signals declared.
    d : design.typed.Design
        The float design (PID gains; Ts in s; stage stiffness k in N/m).
    pid : PidRanges
        The PID's worst-case ranges (m, m/s, m s).
    """
    gains, ts = d.pid, d.sample_time_s
    fx.signal("pid_e", "position")
    fx.sub("pid_e", "xd", "y")
    fx.signal("pid_de", "position")
    fx.sub("pid_de", "pid_e", "pid_e")  # pid_e - pid_e_prev, the previous sample's pid_e (0 at first)
    fx.signal("pid_D", "velocity", pid.D)
    fx.signal("pid_I", "integral", _sym(pid.i_max))
    fx.signal("pid_I_new", "integral")
    fx.dot("pid_deriv", "pid_D", [(pid.alpha_d, "pid_D"), (pid.c_d, "pid_de")])  # a recursion: checked invariant
    fx.dot("pid_integral", "pid_I_new", [(1.0, "pid_I"), (ts, "pid_e")], clamp=_sym(pid.i_max))
    fx.assign("pid_I", "pid_I_new")
    fx.signal("pid_x_cmd", "position")
    fx.dot("pid_out", "pid_x_cmd", [(1.0, "xd"), (gains.kp, "pid_e"), (gains.ki_per_s, "pid_I_new"), (gains.kd_s, "pid_D")])
    fx.signal("pid_u", "force")
    fx.dot("pid_applied", "pid_u", [(d.stage.k, "pid_x_cmd")])
    fx.block(("pid",), "pid", inputs=("xd", "y"), outputs=("pid_x_cmd", "pid_u"),
             dots=("pid_deriv", "pid_integral", "pid_out", "pid_applied"),
             calibration=(Constant("x_app_min", "position", "the lowest displacement command"),
                          Constant("x_app_max", "position", "the highest displacement command")),
             state=(StateWord("first", None, "1 until the first step", reset=1),
                    StateWord("e_prev", "pid_e", "last position error"),
                    StateWord("D", "pid_D", "filtered derivative of the error"),
                    StateWord("I", "pid_I", "integral of the error", "integral_max", clamped=True),
                    StateWord("u", "pid_u", "k times the last displacement command")))


def notch_dots(fx: FixedDesigner, d: Design, x_app: tuple[float, float]) -> None:
    """The notch on the displacement command (docs/laws.md, 5; docs/fixed-point.md, Notch), in
    direct form I: notch_y = b0 x_app + b1 notch_x1 + b2 notch_x2 - a1 notch_y1 - a2 notch_y2,
    then the command to the compensator x_app = clamp(notch_y) to the displacement range.

    A second-order recursion: its output is declared at `second_order_invariant`'s bound over
    every step, with the drive b0 x_app + b1 x1 + b2 x2 over the command's interval (each past
    input taken anywhere in it: sound, and looser than the notch's own l1 norm), from rest. Its
    class `notch` (m) is sized for the dot's one-step interval from that bound.

    Parameters
    ----------
    fx : FixedDesigner
        The designer, the law's x_app declared.
    d : design.typed.Design
        The float design (its `notch`: b, a, dimensionless).
    x_app : tuple of float
        The displacement command's range (m).
    """
    (b0, b1, b2), (a1, a2) = d.notch.b, d.notch.a
    past = _hull(x_app, (0.0, 0.0))  # the past inputs, 0 at rest
    drive = (sum(min(b * past[0], b * past[1]) for b in (b0, b1, b2)),
             sum(max(b * past[0], b * past[1]) for b in (b0, b1, b2)))
    bound = second_order_invariant(-a1, -a2, drive, start=0.0)
    if bound is None:
        raise FixedPointError(f"notch: the recursion ({-a1:.6g}, {-a2:.6g}) is not stable")
    one_step = (abs(a1) + abs(a2)) * _largest(bound) + _largest(drive)
    fx.add_class("notch", max(one_step, _largest(bound)), unit="m")
    for name, klass, iv in (("notch_x1", "position", past), ("notch_x2", "position", past),
                            ("notch_y1", "notch", bound), ("notch_y2", "notch", bound), ("notch_y", "notch", bound)):
        fx.signal(name, klass, iv)
    fx.dot("notch", "notch_y", [(b0, "x_app"), (b1, "notch_x1"), (b2, "notch_x2"), (-a1, "notch_y1"), (-a2, "notch_y2")],
           bound=bound)
    for state, value in (("notch_x2", "notch_x1"), ("notch_x1", "x_app"), ("notch_y2", "notch_y1"), ("notch_y1", "notch_y")):
        fx.assign(state, value)
    fx.dot("notch_limit", "x_app", [(1.0, "notch_y")], clamp=x_app)
    fx.block(("smc", "pid"), "notch", inputs=("x_app",), outputs=("x_app",), dots=("notch", "notch_limit"),
             state=(StateWord("notch_x1", "notch_x1", "notch: the command one sample ago"),
                    StateWord("notch_x2", "notch_x2", "notch: the command two samples ago"),
                    StateWord("notch_y1", "notch_y1", "notch: its output one sample ago"),
                    StateWord("notch_y2", "notch_y2", "notch: its output two samples ago")))


@dataclass(frozen=True)
class CompensatorRanges:
    """What the compensator's design leaves for the constants (PI model's inverse table).

    Attributes
    ----------
    play_r, deadzone_d : numpy.ndarray
        The inverse's play radii and dead-zone thresholds (normalised units).
    play_state_max : float
        Largest |z_i| of a play state (normalised units).
    code_min, code_max : int
        The DAC code clamp: the spec's voltage range, inside the DAC's codes.
    """
    play_r: np.ndarray
    deadzone_d: np.ndarray
    play_state_max: float
    code_min: int
    code_max: int


def compensator_dots(fx: FixedDesigner, d: Design, x_app: tuple[float, float]) -> CompensatorRanges:
    """The compensator Gamma^-1: target displacement -> dead zones -> plays -> DAC code.

    Its input is clamped, so yn, the dead-zone features, g and the play states are bounded;
    also checked: g +- r' and yn - d' stay inside the word, which lets the firmware skip those
    saturations (docs/fixed-point.md).

    Parameters
    ----------
    fx : FixedDesigner
        The designer, the commanded displacement x_app declared.
    d : design.typed.Design
        The float design (its PI model's inverse table; converters: DAC in V, amplifier in V/V).
    x_app : tuple of float
        The commanded displacement's range (m).

    Returns
    -------
    CompensatorRanges
        The inverse's thresholds, the play states' bound and the DAC code clamp.
    """
    pm, conv = d.pi_model, d.converters
    out_off, out_scale = pm["output"]["offset"], pm["output"]["scale"]
    yn_lo, yn_hi = sorted(((x_app[0] - out_off) / out_scale, (x_app[1] - out_off) / out_scale))
    d_inv, s_inv = np.array(pm["inverse"]["deadzone"]["d"]), np.array(pm["inverse"]["deadzone"]["s"])
    r_inv, w_inv = np.array(pm["inverse"]["play"]["r"]), np.array(pm["inverse"]["play"]["w"])
    yn_max = max(abs(yn_lo), abs(yn_hi))
    feat_max = yn_max + float(np.max(np.abs(d_inv)))
    g_max = abs(pm["play_offset"]) + float(np.sum(np.abs(s_inv))) * feat_max
    z_max = g_max + float(np.max(r_inv))
    fx.add_class("normalised", max(yn_max, feat_max, g_max, z_max, g_max + float(np.max(r_inv))))
    fx.add_class("voltage_normalised", float(np.sum(np.abs(w_inv))) * z_max)
    fx.signal("yn", "normalised", (yn_lo, yn_hi))
    for j in range(len(d_inv)):
        fx.signal(f"dz{j}", "normalised", _sym(feat_max))
    fx.signal("g", "normalised")
    for i in range(len(r_inv)):
        fx.signal(f"z{i}", "normalised", _sym(z_max))
    fx.signal("un", "voltage_normalised")
    fx.signal("code", "code")
    fx.dot("comp_in", "yn", [(1.0 / out_scale, "x_app")], bias=-out_off / out_scale)
    for j, d_j in enumerate(d_inv):  # dz_j = max(yn - d_j, 0), min(yn - d_j, 0) or yn
        fx.require(f"dz{j}", _hull((0.0, 0.0), (yn_lo - d_j, yn_hi - d_j)), f"dead zone {j}")
    fx.dot("comp_deadzone", "g", [(s_inv[j], f"dz{j}") for j in range(len(d_inv))], bias=-pm["play_offset"])
    for i, r_i in enumerate(r_inv):  # z_i = max(g - r_i, min(g + r_i, z_i)) from 0: an invariant interval
        g_iv = fx.intervals["g"]
        fx.require(f"z{i}", _hull((0.0, 0.0), (g_iv[0] - r_i, g_iv[1] + r_i)), f"play {i}")
    fx.dot("comp_out", "un", [(w_inv[i], f"z{i}") for i in range(len(r_inv))])
    code_of = lambda volts: (volts / conv.amplifier_gain - conv.dac.min) / _lsb(conv.dac)  # noqa: E731
    code_min = max(0, math.ceil(code_of(conv.voltage_min_V) - 1e-9))
    code_max = min(2 ** conv.dac.bits - 1, math.floor(code_of(conv.voltage_max_V) + 1e-9))
    fx.dot("dac", "code", [(pm["input"]["scale"] / (conv.amplifier_gain * _lsb(conv.dac)), "un")],
           bias=round(code_of(pm["input"]["offset"])), clamp=(code_min, code_max))
    _compensator_block(fx, len(r_inv))
    word_real = 2.0 ** (fx.word_bits - 1 - fx.formats["normalised"])
    g_lo, g_hi = fx.dots["comp_deadzone"]["interval"]
    if max(abs(g_lo), abs(g_hi)) + float(np.max(r_inv)) >= word_real or feat_max >= word_real:
        raise FixedPointError("compensator: g +- r' or yn - d' could leave the word; widen the normalised class")
    return CompensatorRanges(play_r=r_inv, deadzone_d=d_inv, play_state_max=z_max, code_min=code_min, code_max=code_max)


def _compensator_block(fx: FixedDesigner, n_plays: int) -> None:
    """The compensator's entry in the signal-flow table, in both laws: its dots, thresholds and plays."""
    fx.block(("smc", "pid"), "compensator", "compensator", inputs=("x_app",), outputs=("code",),
             dots=("comp_in", "comp_deadzone", "comp_out", "dac"),
             calibration=(Constant("play_r", "normalised", "the threshold r'_{i} of play {i}"),
                          Constant("deadzone_d", "normalised", "the threshold d'_{i} of dead-zone feature {i}")),
             state=tuple(StateWord(f"z[{i}]", f"z{i}", f"compensator: play state {i}", "play_state_max")
                         for i in range(n_plays)))


def loop_constants(fx: FixedDesigner, d: Design, inputs: InputRanges, pid: PidRanges,
                   comp: CompensatorRanges) -> tuple[dict, dict]:
    """The clamps and thresholds the firmware reads, as integers and as real values.

    Parameters
    ----------
    fx : FixedDesigner
        The designer, every dot recorded.
    d : design.typed.Design
        The float design (stage stiffness k in N/m, sliding limit in m/s).
    inputs, pid, comp : InputRanges, PidRanges, CompensatorRanges
        The displacement clamp (m), the integral's clamp (m s), the compensator's constants.

    Returns
    -------
    tuple of dict
        (`constants`: integers in each signal's format; `constants_real`: the same in SI
        units, codes as floats).
    """
    (x_lo, x_hi), k, s_max, r_inv, d_inv = inputs.x_app, d.stage.k, d.smc.sliding_limit, comp.play_r, comp.deadzone_d
    constants = {
        "x_app_min": fx.q("x_app", x_lo), "x_app_max": fx.q("x_app", x_hi),
        "u_min": fx.q("u", k * x_lo), "u_max": fx.q("u", k * x_hi),
        "sliding_max": fx.q("S", s_max), "ratio_one": fx.q("r", 1.0),
        "integral_max": fx.q("pid_I", pid.i_max), "code_min": comp.code_min, "code_max": comp.code_max,
        "play_state_max": fx.q("z0", comp.play_state_max) if len(r_inv) else 0,
        "play_r": [fx.q("g", float(r)) for r in r_inv],
        "deadzone_d": [fx.q("yn", float(thr)) for thr in d_inv],
    }
    constants_real = {
        "x_app_min": x_lo, "x_app_max": x_hi, "u_min": k * x_lo, "u_max": k * x_hi,
        "sliding_max": s_max, "ratio_one": 1.0, "integral_max": pid.i_max,
        "code_min": float(comp.code_min), "code_max": float(comp.code_max),
        "play_r": [float(r) for r in r_inv], "deadzone_d": [float(thr) for thr in d_inv],
        "play_state_max": comp.play_state_max,
    }
    return constants, constants_real


def fixed_point_section(fx: FixedDesigner, d: Design, inputs: InputRanges, pid: PidRanges, comp: CompensatorRanges,
                        simulated: dict[str, float] | None) -> dict:
    """Assemble design.json's `fixed_point` section from the finished designer.

    Parameters
    ----------
    fx : FixedDesigner
        The designer, every class, signal and dot recorded.
    d : design.typed.Design
        The float design (converters, for the DAC's volts per code).
    inputs, pid, comp : InputRanges, PidRanges, CompensatorRanges
        The worst-case ranges and the compensator's constants (SI units).
    simulated : dict of str to float or None
        Largest magnitude of each class in a float run (SI unit of the class).

    Returns
    -------
    dict
        The section (see `design_fixed_point`).
    """
    W, margin = fx.word_bits, fx.margin
    constants, constants_real = loop_constants(fx, d, inputs, pid, comp)
    word_lo, word_hi = word_limits(W)
    result = {
        "word_bits": W, "word_min": word_lo, "word_max": word_hi, "range_margin": margin,
        "formats": fx.formats, "class_bounds": fx.bounds, "signal_class": fx.signal_class, "class_units": fx.units,
        # each inverse dead-zone feature's branch (docs/fixed-point.md, Compensator): the sign of
        # its real threshold, kept when a small threshold quantises to 0
        "deadzone_side": [int(np.sign(thr)) for thr in comp.deadzone_d],
        "dots": fx.dots, "signal_flow": flow_table(fx.blocks, fx.signal_class, fx.formats, constants,
                                                   (word_lo, word_hi), fx.dots),
        "constants": constants, "constants_real": constants_real,
        "rounding": "round half up: every product term is floor(coef * s / 2^32 + 1/2)",
        "saturation": (f"the references are clamped to their declared ranges; every subtraction and every dot with a "
                       f"32-bit accumulator is proven inside the word [{word_lo}, {word_hi}] and taken modulo 2^32; a dot "
                       f"with a 64-bit accumulator is clamped (its clamp, or the word)"),
        # at W = 32 a subtraction's wrap is the word's; below, sat_W keeps a word in its W bits
        "subtraction": "wrap" if W == 32 else "saturate",
        "reference_clamp": {"xd": [fx.q("xd", inputs.xd[0]), fx.q("xd", inputs.xd[1])],
                            "vd": [fx.q("vd", -inputs.vd_max), fx.q("vd", inputs.vd_max)],
                            "ad": [fx.q("ad", -inputs.ad_max), fx.q("ad", inputs.ad_max)]},
    }
    result["intervals"] = {name: list(iv) for name, iv in fx.intervals.items()}
    result["recursions"] = fx.recursions
    result["quantisation"] = one_step_bounds(result, fx.intervals, _lsb(d.converters.dac) * d.converters.amplifier_gain)
    result["quantisation"]["definition"] = (
        "largest |fixed - float| after one SMC step from the same state and inputs (references unquantised)")
    if simulated:
        # Recorded beside the worst case; a simulated range above it would mean the worst-case
        # analysis missed something, so the design stops rather than trust either.
        result["simulated_max"] = simulated
        worst = {c: fx.bounds[c] for c in simulated if c in fx.bounds}
        result["worst_case_vs_simulated"] = {c: float(worst[c] / max(simulated[c], 1e-300)) for c in worst}
        outside = {c: (simulated[c], worst[c]) for c in worst if simulated[c] * margin > worst[c] * (1 + 1e-12)}
        if outside:
            raise FixedPointError(f"simulated ranges (x margin) exceed the worst-case ranges: {outside}")
    return result


def design_fixed_point(design: Design, spec_fixed, simulated: dict[str, float] | None = None) -> dict:
    """The `fixed_point` section of design.json for both laws.

    One function per block, in the order the firmware's step takes them, over the typed design
    and one FixedDesigner: the worst-case ranges (input_ranges, observer_ranges, pid_ranges),
    the classes and signals, then the dots of the converters, the observer, the SMC law, the
    PID law and the compensator, and the section's assembly.

    Parameters
    ----------
    design : Design
        The float design (`design.pipeline.build_design`'s sections before `fixed_point`), SI
        units.
    spec_fixed : design.spec.FixedPoint
        Word length (`word_bits`) and headroom factor (`range_margin`).
    simulated : dict of str to float, optional
        Largest magnitude of each class in a float run (SI unit of the class), e.g. from
        `sim.loop.ranges.simulated_ranges`.

    Returns
    -------
    dict
        The section: fractional bits per class (`formats`), the dots with their integer
        coefficients and shifts, integer `constants` (and their real values), the worst-case
        `intervals` (SI), the recursions' checks and the one-step `quantisation` bound.
    """
    d = typed_design(design)
    inputs = input_ranges(d)
    est, pid = observer_ranges(d, inputs), pid_ranges(d, inputs)
    fx = FixedDesigner(spec_fixed.word_bits, spec_fixed.range_margin, simulated)
    add_loop_classes(fx, d, inputs, est, pid)
    declare_loop_signals(fx, d, inputs, est)
    converter_dots(fx, d, inputs)
    observer_dots(fx, d, est)
    smc_dots(fx, d, inputs)
    pid_dots(fx, d, pid)
    if d.notch is not None:
        notch_dots(fx, d, inputs.x_app)
    comp = compensator_dots(fx, d, inputs.x_app)
    return fixed_point_section(fx, d, inputs, pid, comp, simulated)


def _dot_error(dot: dict, errors: dict[str, float], intervals: dict[str, tuple[float, float]], f_out: int) -> float:
    """Bound on |fixed - real| of one dot's output, from its inputs' error bounds.

    Each term: |c| err(s) from the input, |c_q - c| max|s| from the coefficient, and half an
    output LSB from its rounding (none when the term is exact: shift <= 0).
    """
    lsb = 2.0**-f_out
    err = abs(dot["bias"] * lsb - dot.get("bias_value", dot["bias"] * lsb))
    for t in dot["terms"]:
        coef_q = t["coef"] * 2.0 ** -t["coef_frac_bits"]
        s_max = max(map(abs, intervals[t["signal"]]))
        err += abs(t["value"]) * errors.get(t["signal"], 0.0) + abs(coef_q - t["value"]) * s_max
        err += 0.5 * lsb if t["shift"] > 0 else 0.0
    return err


def one_step_bounds(fp: dict, intervals: dict[str, tuple[float, float]], volts_per_code: float) -> dict[str, float]:
    """Worst-case |fixed - float| after one SMC step from the same state and inputs.

    The float step starts from the fixed step's state (exactly representable) and takes the
    references unquantised, so the bound covers the references' rounding, every coefficient's
    quantisation and every rounding of the step; clamps, dead zones and plays do not enlarge
    an error (they are 1-Lipschitz). Units: SI of each signal.

    Parameters
    ----------
    fp : dict
        The fixed_point section (`formats`, `signal_class`, `dots`).
    intervals : dict of str to tuple of float
        Worst-case interval of each signal (SI unit of the signal).
    volts_per_code : float
        Piezo voltage of one DAC code, DAC LSB times the amplifier gain (V).

    Returns
    -------
    dict
        Bounds: `u_N` force command (N), `x_app_m` commanded displacement (m), `voltage_V`
        piezo voltage before the DAC's rounding (V), `code` in DAC codes (its rounding included).
    """
    f = {name: fp["formats"][klass] for name, klass in fp["signal_class"].items()}
    half = {name: 0.5 * 2.0**-f[name] for name in ("xd", "vd", "ad")}
    err: dict[str, float] = dict(half)
    dots = fp["dots"]

    def run(name):
        dot = dots[name]
        err[dot["out"]] = _dot_error(dot, err, intervals, dot["out_frac_bits"])

    for name in ("pos_adc", "force_adc", "force_filter"):
        run(name)
    err["w"] = 0.0  # from state words only
    for name in ("obs_predict_x", "obs_predict_v", "obs_predict_d"):
        run(name)
    err["innov"] = err["y"] + err["xp"]
    for name in ("obs_correct_x", "obs_correct_v", "obs_correct_d"):
        run(name)
    err["wa"] = err["fe"]
    run("obs_accel")
    err["e"], err["de"], err["dde"] = err["x"] + err["xd"], err["v"] + err["vd"], err["a"] + err["ad"]
    err["S"] = 0.0
    err.update(notch_x1=0.0, notch_x2=0.0, notch_y1=0.0, notch_y2=0.0)  # the notch's past words: state, exact
    for name in (n for n in ("sliding", "ratio", "law", "command", "notch", "notch_limit", "comp_in") if n in dots):
        run(name)
    for key in list(intervals):
        if key.startswith("dz"):
            err[key] = err["yn"]
    run("comp_deadzone")
    for key in list(intervals):
        if key.startswith("z") and key[1:].isdigit():
            err[key] = err["g"]
    run("comp_out")
    run("dac")
    before_rounding = err["code"] - 0.5  # the dac dot's own rounding, counted as a code below
    return {"u_N": float(err["u"]), "x_app_m": float(err["x_app"]), "voltage_V": float(before_rounding * volts_per_code),
            "code": math.floor(before_rounding) + 1}
