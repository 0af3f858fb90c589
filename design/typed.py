"""A typed design: design.json as frozen dataclasses, checked field by field as they are built.

`Design.from_dict(d)` (or `load_design(path)`) builds one frozen dataclass per section of
design.json and checks every value on the way: a missing field, an unknown field, a wrong type
(an int is a fine float; a bool is never a number), a list of the wrong length, a non-finite
number or a value outside its physical domain raises `DesignError` naming the full field path:

    design.json: smc.lambda: expected a finite number, got 'x'
    build/design.json: fixed_point.dots.law.terms[0].shift: missing field

`to_dict()` gives the JSON-ready dict back, keys in the order the designer writes them
(`design/pipeline.py`, `design/fixed_point.py`), so that for a design the designer wrote
`Design.from_dict(d).to_dict() == d` holds key order included and `write_design` writes the same
bytes. Numbers are kept exactly as read (an int stays an int, a float a float).

Spelling: a JSON key is the attribute of the same name, except the Python keyword `lambda`:
`Smc.lambda_` (PEP 8's trailing underscore) holds the JSON key "lambda".

Typed are the fields the consumers read (codegen, the bit-true model, the loops, the report).
Kept as plain dicts or lists, checked only for presence and container type, are the sections
whose content is open-ended or a report nobody computes with: `pi_model` (its own schema; it is
checked by `PIModel.from_dict`, which is its validator), `observer.report`, and in
`fixed_point` the reports `intervals`, `recursions`, `quantisation`, `simulated_max` and
`worst_case_vs_simulated`, and the `certificate`. Those dicts are copies owned by the Design, but a frozen dataclass
cannot stop mutation inside them; every typed list is a tuple and every typed mapping a
read-only `FrozenDict`.

Units are SI throughout, as in design.json; each class's docstring gives its fields' units.
Objects built directly (`Stage(m=..., b=..., k=...)`) are not checked: build them from a dict.
"""
# ruff: noqa: RUF009  (the field defaults are _field(...), which returns dataclasses.field(...))
from __future__ import annotations

import copy
import json
import math
import numbers
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, ClassVar

from design.errors import DesignError, ModelError
from design.pi_model import PIModel

# The design file's schema string; the same as design.pipeline.SCHEMA (a test keeps them equal;
# it is repeated here so that pipeline may import this module without an import cycle).
SCHEMA = "piezo-fw/design/1"
GAIN_SETS = ("table1", "tuned", "stage")  # design.spec.GAIN_SETS
PID_GAIN_SETS = ("robust", "nominal", "stage")  # design.spec.PID_GAIN_SETS (a test keeps them equal)
OBSERVER_PATTERNS = ("butterworth", "spread")  # design.observer.PATTERNS (a test keeps them equal)
OBSERVER_STATES = ("x", "v", "d")
OBSERVER_OUTPUTS = ("x", "v", "a", "d")
NORMAL_SHIFT = 32  # design.fixed_point.PRODUCT_SHIFT: the shift of every term of a normal-form dot
MAX_SHIFT = 62  # design.fixed_point.MAX_SHIFT: |shift| of a product, |fractional bits| of a format
INT32 = (-(2**31), 2**31 - 1)
INT64 = (-(2**63), 2**63 - 1)

Check = Callable[[Any, str], Any]


class FrozenDict(Mapping):
    """A read-only mapping (insertion order kept) for the typed name -> value sections."""

    __slots__ = ("_data",)

    def __init__(self, items: Mapping | None = None):
        self._data = dict(items or {})

    def __getitem__(self, key):
        return self._data[key]

    def __iter__(self) -> Iterator:
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)

    def __repr__(self) -> str:
        return f"FrozenDict({self._data!r})"


# -- value checks: each is (value, path) -> the value to store, or raises DesignError ---------

def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _unit(unit: str) -> str:
    return f" ({unit})" if unit else ""


def _is_real(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _is_int(value: Any) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


_DOMAINS: dict[str | None, tuple[Callable[[float], bool] | None, str]] = {
    None: (None, ""),
    "pos": (lambda v: v > 0, "> 0"),
    "nonneg": (lambda v: v >= 0, ">= 0"),
    "ge1": (lambda v: v >= 1, ">= 1"),
}


def _number(domain: str | None = None, unit: str = "") -> Check:
    """A finite real number (an int is fine, a bool is not), optionally in a domain."""
    test, text = _DOMAINS[domain]

    def check(value, path):
        if not _is_real(value) or not math.isfinite(value):
            raise DesignError(f"{path}: expected a finite number, got {_show(value)}")
        if test is not None and not test(value):
            raise DesignError(f"{path}: expected a number {text}{_unit(unit)}, got {value!r}")
        return value
    return check


def _integer(lo: int | None = None, hi: int | None = None, unit: str = "") -> Check:
    """An integer (not a bool, not a float such as 16.0), optionally in lo..hi."""
    def check(value, path):
        if not _is_int(value):
            raise DesignError(f"{path}: expected an integer, got {_show(value)}")
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            raise DesignError(f"{path}: expected an integer in {lo}..{hi}{_unit(unit)}, got {value!r}")
        return value
    return check


def _string(choices: tuple[str, ...] | None = None) -> Check:
    def check(value, path):
        if not isinstance(value, str):
            raise DesignError(f"{path}: expected a string, got {_show(value)}")
        if choices is not None and value not in choices:
            raise DesignError(f"{path}: expected one of {', '.join(map(repr, choices))}, got {value!r}")
        return value
    return check


def _exact(expected: Any) -> Check:
    """Exactly this value (a schema string, a fixed list of names)."""
    def check(value, path):
        if type(value) is not type(expected) or value != expected:
            raise DesignError(f"{path}: expected {expected!r}, got {_show(value)}")
        return tuple(value) if isinstance(value, list) else value
    return check


def _vector(item: Check, length: int | None = None, what: str = "numbers", min_length: int = 0) -> Check:
    """A list (stored as a tuple) whose entries pass `item`, of `length` entries if given."""
    size = "" if length is None else f"{length} "

    def check(value, path):
        if not isinstance(value, (list, tuple)):
            raise DesignError(f"{path}: expected a list of {size}{what}, got {_show(value)}")
        if (length is not None and len(value) != length) or len(value) < min_length:
            need = size or f"at least {min_length} "
            raise DesignError(f"{path}: expected a list of {need}{what}, got {len(value)} entries")
        return tuple(item(v, f"{path}[{i}]") for i, v in enumerate(value))
    return check


def _matrix(rows: int, cols: int) -> Check:
    return _vector(_vector(_number(), cols), rows, f"rows of {cols} numbers")


def _ordered_pair(item: Check, what: str = "numbers") -> Check:
    """[lo, hi] with lo <= hi."""
    pair = _vector(item, 2, what)

    def check(value, path):
        lo, hi = pair(value, path)
        if not lo <= hi:
            raise DesignError(f"{path}: expected [lo, hi] with lo <= hi, got {_show(list(value))}")
        return lo, hi
    return check


def _mapping(item: Check) -> Check:
    """An object name -> value (stored as a FrozenDict), every value passing `item`."""
    def check(value, path):
        if not isinstance(value, Mapping):
            raise DesignError(f"{path}: expected an object, got {_show(value)}")
        return FrozenDict({key: item(v, f"{path}.{key}") for key, v in value.items()})
    return check


def _open_object(value, path):
    """An open-ended object: present and an object; kept as a plain dict (a copy)."""
    if not isinstance(value, dict):
        raise DesignError(f"{path}: expected an object, got {_show(value)}")
    return copy.deepcopy(value)


def _open_list(value, path):
    """An open-ended list: present and a list; kept as a plain list (a copy)."""
    if not isinstance(value, list):
        raise DesignError(f"{path}: expected a list, got {_show(value)}")
    return copy.deepcopy(value)


def _section(cls: type[_Section]) -> Check:
    return lambda value, path: cls.from_dict(value, path)


def _field(check: Check, unit: str = "", key: str | None = None, optional: bool = False):
    """A dataclass field with its check, unit, JSON key (if not its name) and optionality."""
    meta = {"check": check, "unit": unit, "key": key, "optional": optional}
    return field(default=None, metadata=meta) if optional else field(metadata=meta)


def _plain(value: Any) -> Any:
    """A stored value back in JSON-ready form (sections to dicts, tuples to lists)."""
    if isinstance(value, _Section):
        return value.to_dict()
    if isinstance(value, FrozenDict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    if isinstance(value, (dict, list)):
        return copy.deepcopy(value)
    return value


class _Section:
    """Shared from_dict/to_dict of the section dataclasses, driven by the fields' metadata."""

    WHERE: ClassVar[str] = ""  # the section's path in design.json: the default `where`

    @staticmethod
    def _child(where: str, key: str) -> str:
        return f"{where}.{key}" if where else key

    @classmethod
    def from_dict(cls, d: Mapping, where: str | None = None):
        """Build the section from its design.json object, checking every field.

        Parameters
        ----------
        d : mapping
            The section's object as read from design.json. Numbers in SI units (s, m, m/s,
            m/s^2, kg, N, N/m, N s/m, V, Hz; fractional bits and word sizes in bits), as listed
            in each class's Attributes.
        where : str, optional
            The section's path, used as the prefix of every field path in an error message
            (default: the class's own path in design.json, e.g. "smc" or "converters.dac").

        Returns
        -------
        _Section
            The frozen section (an instance of the class it is called on). Numbers are stored
            as given (an int stays an int), lists as tuples, typed name -> value objects as
            `FrozenDict`.

        Raises
        ------
        DesignError
            A missing or unknown field, a wrong type, a list of the wrong length, a non-finite
            number or a value outside its domain; the message names the full field path.
        """
        where = cls.WHERE if where is None else where
        if not isinstance(d, Mapping):
            raise DesignError(f"{where}: expected an object, got {_show(d)}")
        by_key = {f.metadata["key"] or f.name: f for f in fields(cls)}
        for key in d:
            if key not in by_key:
                raise DesignError(f"{cls._child(where, str(key))}: unknown field "
                                  f"(known: {', '.join(by_key)})")
        values = {}
        for key, f in by_key.items():
            path = cls._child(where, key)
            if key not in d:
                if f.metadata["optional"]:
                    continue
                raise DesignError(f"{path}: missing field")
            values[f.name] = f.metadata["check"](d[key], path)
        built = cls(**values)
        built._check(where)
        return built

    def _check(self, where: str) -> None:
        """Checks across fields, once every field is built (a subclass's hook)."""

    def to_dict(self) -> dict:
        """The section as design.json holds it.

        Returns
        -------
        dict
            JSON-ready: plain dicts and lists, keys in the designer's order, numbers as stored
            (SI units, see the class's Attributes); optional fields that are absent (None) are
            left out. A fresh copy: changing it does not change the section.
        """
        out = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if value is None and f.metadata["optional"]:
                continue
            out[f.metadata["key"] or f.name] = _plain(value)
        return out


def _order(where: str, lo_name: str, lo: float, hi_name: str, hi: float, strict: bool = True) -> None:
    if not (lo < hi if strict else lo <= hi):
        raise DesignError(f"{where}.{hi_name}: expected a number {'above' if strict else 'at least'} "
                          f"{where.rsplit(': ', 1)[-1]}.{lo_name} = {lo!r}, got {hi!r}")


# -- the float design ----------------------------------------------------------------------

@dataclass(frozen=True, kw_only=True)
class Stage(_Section):
    """The stage model the laws are designed on (the spec's [stage], paper Table 1 by default).

    Attributes
    ----------
    m : float
        Moving mass, kg (> 0).
    b : float
        Viscous coefficient, N s/m (>= 0).
    k : float
        Stiffness, N/m (> 0).
    mass_factor, damping_factor, stiffness_factor : float or None
        Present when the laws are designed on a model other than the spec's [stage]
        (`tuned.model_*_factor`): m, b and k above are then the spec's values times these.
    """
    WHERE: ClassVar[str] = "stage"
    m: float = _field(_number("pos", "kg"), "kg")
    b: float = _field(_number("nonneg", "N s/m"), "N s/m")
    k: float = _field(_number("pos", "N/m"), "N/m")
    mass_factor: float | None = _field(_number("pos"), optional=True)
    damping_factor: float | None = _field(_number("nonneg"), optional=True)
    stiffness_factor: float | None = _field(_number("pos"), optional=True)


@dataclass(frozen=True, kw_only=True)
class Table1Impedance(_Section):
    """The Table 1 target impedance's damping and its facts (kept beside a retuned bb).

    Attributes
    ----------
    bb : float
        Target damping, N s/m (>= 0).
    natural_frequency_Hz : float
        sqrt(kb / mb) / 2 pi, Hz (> 0).
    damping_ratio : float
        bb / (2 sqrt(kb mb)), dimensionless (>= 0).
    warnings : tuple of str
        The designer's warnings (a lightly damped target).
    """
    WHERE: ClassVar[str] = "impedance.table1"
    bb: float = _field(_number("nonneg", "N s/m"), "N s/m")
    natural_frequency_Hz: float = _field(_number("pos", "Hz"), "Hz")
    damping_ratio: float = _field(_number("nonneg"))
    warnings: tuple[str, ...] = _field(_vector(_string(), what="strings"))


@dataclass(frozen=True, kw_only=True)
class Impedance(_Section):
    """The target impedance mb x'' + bb x' + kb x = -Fe and its facts (`design.laws.impedance_facts`).

    Attributes
    ----------
    mb : float
        Target mass, kg (> 0).
    bb : float
        Target damping in use (Table 1 or tuned), N s/m (>= 0).
    kb : float
        Target stiffness, N/m (> 0).
    natural_frequency_Hz : float
        Hz (> 0).
    damping_ratio : float
        Dimensionless (>= 0).
    warnings : tuple of str
        The designer's warnings.
    table1 : Table1Impedance
        The same facts at Table 1's bb.
    """
    WHERE: ClassVar[str] = "impedance"
    mb: float = _field(_number("pos", "kg"), "kg")
    bb: float = _field(_number("nonneg", "N s/m"), "N s/m")
    kb: float = _field(_number("pos", "N/m"), "N/m")
    natural_frequency_Hz: float = _field(_number("pos", "Hz"), "Hz")
    damping_ratio: float = _field(_number("nonneg"))
    warnings: tuple[str, ...] = _field(_vector(_string(), what="strings"))
    table1: Table1Impedance = _field(_section(Table1Impedance))


@dataclass(frozen=True, kw_only=True)
class Smc(_Section):
    """The sliding-mode law's gains. The JSON key "lambda" is the attribute `lambda_`.

    Attributes
    ----------
    gain_set : str
        "table1", "tuned" or "stage" (design/scaling.py).
    lambda_ : float
        Linear sliding gain lambda, N s/m (>= 0); JSON key "lambda".
    gamma : float
        Switching gain, N (>= 0).
    phi : float
        Boundary layer of sat(S / phi), m/s (> 0).
    force_filter_Hz : float
        Corner of the load-cell low-pass filter, Hz (> 0).
    sliding_limit : float
        |S| clamp, m/s (> 0).
    """
    WHERE: ClassVar[str] = "smc"
    gain_set: str = _field(_string(GAIN_SETS))
    lambda_: float = _field(_number("nonneg", "N s/m"), "N s/m", key="lambda")
    gamma: float = _field(_number("nonneg", "N"), "N")
    phi: float = _field(_number("pos", "m/s"), "m/s")
    force_filter_Hz: float = _field(_number("pos", "Hz"), "Hz")
    sliding_limit: float = _field(_number("pos", "m/s"), "m/s")


@dataclass(frozen=True, kw_only=True)
class Observer(_Section):
    """The current-estimator observer of [x, v, d] (`design.observer.ObserverDesign.to_dict`).

    Attributes
    ----------
    form : str
        "current".
    states : tuple of str
        ("x", "v", "d").
    outputs : tuple of str
        ("x", "v", "a", "d").
    m, b, k : float
        The stage model it was designed on: kg (> 0), N s/m (>= 0), N/m (> 0).
    Ts : float
        Sample time, s (> 0).
    omega_o : float
        Bandwidth, rad/s (> 0).
    pattern : str
        "butterworth" or "spread".
    poles_s : tuple of 3 (re, im)
        Continuous target poles, rad/s.
    Ad : 3x3 tuple
        ZOH state matrix (x in m, v in m/s, d in N).
    Bd : 3 tuple
        ZOH input vector (input w in N).
    C : 3 tuple
        Output row (y = x, m).
    L : 3 tuple
        Correction gains: dimensionless, 1/s, N/m.
    Cz : 4x3 tuple
        Outputs [x, v, a, d] from the state.
    Dz : 4 tuple
        Outputs' feedthrough of u(k-1) - Fe(k).
    bandwidth_Hz : float
        omega_o / 2 pi, Hz (> 0).
    report : dict
        Eigenvalues, Lyapunov certificate, noise gains (`observer_report`): a plain dict.
    noise_std_at_sensor_noise : FrozenDict of float
        Std of each estimate at the spec's position noise: m, m/s, m/s^2, N (>= 0).
    """
    WHERE: ClassVar[str] = "observer"
    form: str = _field(_exact("current"))
    states: tuple[str, ...] = _field(_exact(list(OBSERVER_STATES)))
    outputs: tuple[str, ...] = _field(_exact(list(OBSERVER_OUTPUTS)))
    m: float = _field(_number("pos", "kg"), "kg")
    b: float = _field(_number("nonneg", "N s/m"), "N s/m")
    k: float = _field(_number("pos", "N/m"), "N/m")
    Ts: float = _field(_number("pos", "s"), "s")
    omega_o: float = _field(_number("pos", "rad/s"), "rad/s")
    pattern: str = _field(_string(OBSERVER_PATTERNS))
    poles_s: tuple[tuple[float, float], ...] = _field(_vector(_vector(_number(), 2), 3, "[re, im] pairs"), "rad/s")
    Ad: tuple[tuple[float, ...], ...] = _field(_matrix(3, 3))
    Bd: tuple[float, ...] = _field(_vector(_number(), 3))
    C: tuple[float, ...] = _field(_vector(_number(), 3))
    L: tuple[float, ...] = _field(_vector(_number(), 3))
    Cz: tuple[tuple[float, ...], ...] = _field(_matrix(4, 3))
    Dz: tuple[float, ...] = _field(_vector(_number(), 4))
    bandwidth_Hz: float = _field(_number("pos", "Hz"), "Hz")
    report: dict = _field(_open_object)
    noise_std_at_sensor_noise: Mapping[str, float] = _field(_mapping(_number("nonneg")))


@dataclass(frozen=True, kw_only=True)
class Pid(_Section):
    """The PID law's gains (its output is a displacement).

    Attributes
    ----------
    gain_set : str or None
        "robust" or "nominal" (design.spec.PID_GAIN_SETS); optional (designs written before the
        nominal set was kept have none, and their gains are the nominal ones).
    kp : float
        Proportional gain, m/m (>= 0).
    ki_per_s : float
        Integral gain, 1/s (>= 0).
    kd_s : float
        Derivative gain, s (>= 0).
    derivative_filter_Hz : float
        Corner of the derivative filter, Hz (> 0).
    """
    WHERE: ClassVar[str] = "pid"
    gain_set: str | None = _field(_string(PID_GAIN_SETS), optional=True)
    kp: float = _field(_number("nonneg"))
    ki_per_s: float = _field(_number("nonneg", "1/s"), "1/s")
    kd_s: float = _field(_number("nonneg", "s"), "s")
    derivative_filter_Hz: float = _field(_number("pos", "Hz"), "Hz")


@dataclass(frozen=True, kw_only=True)
class Compensator(_Section):
    """The displacement range the compensator Gamma^-1 is asked for.

    Attributes
    ----------
    displacement_min_m, displacement_max_m : float
        Displacements at the lowest and highest voltage on the loading curves, m (min < max).
    """
    WHERE: ClassVar[str] = "compensator"
    displacement_min_m: float = _field(_number(None, "m"), "m")
    displacement_max_m: float = _field(_number(None, "m"), "m")

    def _check(self, where):
        _order(where, "displacement_min_m", self.displacement_min_m, "displacement_max_m", self.displacement_max_m)


@dataclass(frozen=True, kw_only=True)
class ConverterSpec(_Section):
    """One converter: `bits` codes, offset binary, code 0 at `min`, full scale 2^bits at `max`.

    Attributes
    ----------
    bits : int
        Resolution, bit (1..32).
    min, max : float
        Value at code 0 and at code 2^bits (not reached), min < max: V for the DAC, m for the
        position ADC, N for the force ADC.
    """
    WHERE: ClassVar[str] = "converter"
    bits: int = _field(_integer(1, 32, "bit"), "bit")
    min: float = _field(_number())
    max: float = _field(_number())

    def _check(self, where):
        _order(where, "min", self.min, "max", self.max)


@dataclass(frozen=True, kw_only=True)
class Converters(_Section):
    """The signal chain: DAC, amplifier, position and force ADCs.

    Attributes
    ----------
    dac : ConverterSpec
        V.
    amplifier_gain : float
        V/V (> 0).
    voltage_min_V, voltage_max_V : float
        Piezo voltage range the controller may ask for, V (min < max).
    position_adc : ConverterSpec
        m.
    force_adc : ConverterSpec
        N.
    """
    WHERE: ClassVar[str] = "converters"
    dac: ConverterSpec = _field(_section(ConverterSpec), "V")
    amplifier_gain: float = _field(_number("pos", "V/V"), "V/V")
    voltage_min_V: float = _field(_number(None, "V"), "V")
    voltage_max_V: float = _field(_number(None, "V"), "V")
    position_adc: ConverterSpec = _field(_section(ConverterSpec), "m")
    force_adc: ConverterSpec = _field(_section(ConverterSpec), "N")

    def _check(self, where):
        _order(where, "voltage_min_V", self.voltage_min_V, "voltage_max_V", self.voltage_max_V)


@dataclass(frozen=True, kw_only=True)
class Ranges(_Section):
    """The references' declared ranges.

    Attributes
    ----------
    position_min_m, position_max_m : float
        Reference position range, m (min < max).
    velocity_max_m_per_s : float
        Largest |reference velocity|, m/s (> 0).
    acceleration_max_m_per_s2 : float
        Largest |reference acceleration|, m/s^2 (> 0).
    """
    WHERE: ClassVar[str] = "ranges"
    position_min_m: float = _field(_number(None, "m"), "m")
    position_max_m: float = _field(_number(None, "m"), "m")
    velocity_max_m_per_s: float = _field(_number("pos", "m/s"), "m/s")
    acceleration_max_m_per_s2: float = _field(_number("pos", "m/s^2"), "m/s^2")

    def _check(self, where):
        _order(where, "position_min_m", self.position_min_m, "position_max_m", self.position_max_m)


@dataclass(frozen=True, kw_only=True)
class Notch(_Section):
    """The notch on the displacement command (`design.laws.notch_coefficients`; docs/laws.md, 5).

    Attributes
    ----------
    centre_Hz : float
        Centre frequency, Hz (> 0).
    q : float
        Quality factor (> 0).
    depth_dB : float
        Attenuation at the centre, dB (> 0).
    b : (float, float, float)
        Numerator b0, b1, b2 of H(z) (dimensionless).
    a : (float, float)
        Denominator a1, a2 of H(z) = B(z) / (1 + a1 z^-1 + a2 z^-2); stable (both poles inside
        the unit circle).
    """
    WHERE: ClassVar[str] = "notch"
    centre_Hz: float = _field(_number("pos", "Hz"), "Hz")
    q: float = _field(_number("pos"))
    depth_dB: float = _field(_number("pos", "dB"), "dB")
    b: tuple[float, float, float] = _field(_vector(_number(), 3))
    a: tuple[float, float] = _field(_vector(_number(), 2))

    def _check(self, where):
        a1, a2 = self.a
        if not (abs(a2) < 1 and abs(a1) < 1 + a2):
            raise DesignError(f"{where}.a: the recursion {list(self.a)} is not stable (a pole on or outside the unit circle)")


# -- the fixed-point design ----------------------------------------------------------------

@dataclass(frozen=True, kw_only=True)
class Term(_Section):
    """One product of a dot: shift_round(coef * signal, shift) (docs/fixed-point.md).

    Attributes
    ----------
    signal : str
        The input signal's name (a key of `FixedPoint.signal_class`).
    coef : int
        The integer coefficient, inside the design's word (checked by FixedPoint).
    coef_frac_bits : int
        Its fractional bits: value ~ coef * 2^-coef_frac_bits.
    shift : int
        Right shift of the 64-bit product, bit (-62..62; < 0 shifts left).
    value : float
        The real coefficient, in the output's unit per the signal's unit.
    """
    WHERE: ClassVar[str] = "term"
    signal: str = _field(_string())
    coef: int = _field(_integer())
    coef_frac_bits: int = _field(_integer(), "bit")
    shift: int = _field(_integer(-MAX_SHIFT, MAX_SHIFT, "bit"), "bit")
    value: float = _field(_number())


@dataclass(frozen=True, kw_only=True)
class Dot(_Section):
    """One product sum: out = sat_W(bias + sum_i terms_i), then an optional clamp.

    Attributes
    ----------
    out : str
        The output signal's name.
    out_frac_bits : int
        Its format's fractional bits, bit (the format of its class).
    out_word_bits : int
        Its word, bit (8..32; converter codes are held in 32).
    bias : int
        The integer bias, in output LSBs (fits int64).
    bias_value : float
        The real bias, in the output's unit.
    terms : tuple of Term
        At least one.
    interval : (float, float), optional
        The output's worst-case interval after the clamp, output's unit (lo <= hi).
    clamp : (int, int), optional
        [lo, hi] in output LSBs, lo <= hi, inside the output's word; with `clamp_value`.
    clamp_value : (float, float), optional
        The clamp's real bounds, output's unit (lo <= hi).
    accumulator : int, optional
        32 or 64, bit: the normal form (docs/fixed-point.md), every term's shift 32. 32: the sum
        is taken modulo 2^32 (the design proves it inside the word); 64: the exact sum, then the
        clamp or the word's saturation. Absent: the general form (64-bit saturating sums).
    """
    WHERE: ClassVar[str] = "dot"
    out: str = _field(_string())
    out_frac_bits: int = _field(_integer(-MAX_SHIFT, MAX_SHIFT, "bit"), "bit")
    out_word_bits: int = _field(_integer(8, 32, "bit"), "bit")
    bias: int = _field(_integer(*INT64))
    bias_value: float = _field(_number())
    terms: tuple[Term, ...] = _field(_vector(_section(Term), what="terms", min_length=1))
    interval: tuple[float, float] | None = _field(_ordered_pair(_number()), optional=True)
    clamp: tuple[int, int] | None = _field(_ordered_pair(_integer(), "integers"), optional=True)
    clamp_value: tuple[float, float] | None = _field(_ordered_pair(_number()), optional=True)
    accumulator: int | None = _field(_integer(32, 64, "bit"), "bit", optional=True)

    def _check(self, where):
        if self.accumulator is not None:
            if self.accumulator not in (32, 64):
                raise DesignError(f"{where}.accumulator: expected 32 or 64 (bit), got {self.accumulator!r}")
            for i, term in enumerate(self.terms):
                if term.shift != NORMAL_SHIFT:
                    raise DesignError(f"{where}.terms[{i}].shift: a dot with an accumulator has every shift "
                                      f"{NORMAL_SHIFT}, got {term.shift!r}")
        if (self.clamp is None) != (self.clamp_value is None):
            have, lack = ("clamp", "clamp_value") if self.clamp is not None else ("clamp_value", "clamp")
            raise DesignError(f"{where}.{lack}: missing field (a dot with {have} states both clamp and clamp_value)")
        if self.clamp is not None:
            lo, hi = -(1 << (self.out_word_bits - 1)), (1 << (self.out_word_bits - 1)) - 1
            for i, c in enumerate(self.clamp):
                if not lo <= c <= hi:
                    raise DesignError(f"{where}.clamp[{i}]: expected an integer in the {self.out_word_bits}-bit "
                                      f"output word {lo}..{hi}, got {c!r}")


@dataclass(frozen=True, kw_only=True)
class FlowWord(_Section):
    """One state word of a block of the signal-flow table (`design.signal_flow`).

    Attributes
    ----------
    name : str
        The C member of the law's state struct (`z[3]` for an array element).
    index : int
        Its place in the export order (`export_words`, the vector files), 0 for `first`.
    signal : str or None
        The signal whose class it has (None for the `first` flag).
    klass : str
        That class ("flag" for `first`); JSON key "class".
    frac_bits : int
        The class's fractional bits, bit (0 for the flag).
    range : (int, int)
        Its declared range, LSBs: what the step keeps it in (by its clamp, or as proven).
    clamped : bool
        Whether the step clamps the word to `range`.
    reset : int
        Its value after init and reset, LSBs.
    description : str
        What it holds, in words.
    """
    WHERE: ClassVar[str] = "word"
    name: str = _field(_string())
    index: int = _field(_integer(0))
    signal: str | None = _field(lambda v, path: None if v is None else _string()(v, path))
    klass: str = _field(_string(), key="class")
    frac_bits: int = _field(_integer(-(MAX_SHIFT - 1), MAX_SHIFT - 1, "bit"), "bit")
    range: tuple[int, int] = _field(_ordered_pair(_integer(), "integers"))
    clamped: bool = _field(lambda v, path: v if isinstance(v, bool) else _bad(path, "true or false", v))
    reset: int = _field(_integer())
    description: str = _field(_string())

    def _check(self, where):
        if not self.range[0] <= self.reset <= self.range[1]:
            raise DesignError(f"{where}.reset: expected an integer in the range {list(self.range)}, got {self.reset!r}")


def _bad(path: str, expected: str, value) -> Any:
    raise DesignError(f"{path}: expected {expected}, got {_show(value)}")


@dataclass(frozen=True, kw_only=True)
class FlowConstant(_Section):
    """A calibration constant a block reads besides its dots' fields.

    Attributes
    ----------
    name : str
        The `constants` key (a list is one field per entry).
    klass : str
        The class whose format and unit it has; JSON key "class".
    description : str
        What it is, in words (`{i}`: the entry's index of a list).
    """
    WHERE: ClassVar[str] = "constant"
    name: str = _field(_string())
    klass: str = _field(_string(), key="class")
    description: str = _field(_string())


@dataclass(frozen=True, kw_only=True)
class FlowBlock(_Section):
    """One block of a law's step in the signal-flow table (`design.signal_flow`).

    Attributes
    ----------
    name : str
        The block's name.
    function : str
        The firmware function that evaluates it: "output", "compensator" or "update".
    inputs, outputs : tuple of str
        The signals it reads and writes.
    dots : tuple of str
        Its dots in evaluation order (keys of `FixedPoint.dots`).
    calibration : tuple of FlowConstant
        The `constants` it reads besides its dots' fields.
    state : tuple of FlowWord
        The state words it keeps.
    """
    WHERE: ClassVar[str] = "block"
    name: str = _field(_string())
    function: str = _field(_string(("output", "compensator", "update")))
    inputs: tuple[str, ...] = _field(_vector(_string(), what="signal names"))
    outputs: tuple[str, ...] = _field(_vector(_string(), what="signal names"))
    dots: tuple[str, ...] = _field(_vector(_string(), what="dot names"))
    calibration: tuple[FlowConstant, ...] = _field(_vector(_section(FlowConstant), what="constants"))
    state: tuple[FlowWord, ...] = _field(_vector(_section(FlowWord), what="state words"))


@dataclass(frozen=True, kw_only=True)
class LawFlow(_Section):
    """A law's signal-flow table: its blocks in step order and its number of state words.

    Attributes
    ----------
    n_words : int
        State words, `first` included (what `export_words` writes).
    blocks : tuple of FlowBlock
        In step order.
    """
    WHERE: ClassVar[str] = "law"
    n_words: int = _field(_integer(1))
    blocks: tuple[FlowBlock, ...] = _field(_vector(_section(FlowBlock), what="blocks", min_length=1))

    def _check(self, where):
        indices = sorted(w.index for w in self.words)
        if indices != list(range(self.n_words)):
            raise DesignError(f"{where}: the state words' indices are {indices}, expected 0..{self.n_words - 1} once each")
        if self.words[0].name != "first" or self.words[0].signal is not None:
            raise DesignError(f"{where}: state word 0 must be the flag `first`, got {self.words[0].name!r}")

    @property
    def words(self) -> tuple[FlowWord, ...]:
        """The state words of every block, in export order (by index)."""
        return tuple(sorted((w for b in self.blocks for w in b.state), key=lambda w: w.index))

    def dots(self, function: str) -> tuple[str, ...]:
        """The dots the firmware function `function` evaluates, in order.

        Parameters
        ----------
        function : str
            "output", "compensator" or "update".

        Returns
        -------
        tuple of str
            Dot names (keys of `FixedPoint.dots`).
        """
        return tuple(name for b in self.blocks if b.function == function for name in b.dots)


def _ints32(what: str = "integers") -> Check:
    return _vector(_integer(*INT32), what=what)


@dataclass(frozen=True, kw_only=True)
class Constants(_Section):
    """The firmware's integer constants, each in its signal's format (int32).

    Attributes
    ----------
    x_app_min, x_app_max : int
        Actuator displacement clamp, LSBs of class position (min <= max).
    u_min, u_max : int
        k * x_app_min, k * x_app_max, LSBs of class force (min <= max).
    sliding_max : int
        |S| clamp, LSBs of class sliding.
    ratio_one : int
        1.0 in class ratio.
    integral_max : int
        |PID integral| clamp, LSBs of class integral.
    code_min, code_max : int
        DAC code clamp, codes (min <= max).
    play_state_max : int
        |inverse play state| bound, LSBs of class normalised.
    play_r : tuple of int
        Inverse play thresholds, one per play operator, class normalised.
    deadzone_d : tuple of int
        Inverse dead-zone thresholds, one per feature, class normalised.
    """
    WHERE: ClassVar[str] = "fixed_point.constants"
    x_app_min: int = _field(_integer(*INT32))
    x_app_max: int = _field(_integer(*INT32))
    u_min: int = _field(_integer(*INT32))
    u_max: int = _field(_integer(*INT32))
    sliding_max: int = _field(_integer(*INT32))
    ratio_one: int = _field(_integer(*INT32))
    integral_max: int = _field(_integer(*INT32))
    code_min: int = _field(_integer(*INT32))
    code_max: int = _field(_integer(*INT32))
    play_state_max: int = _field(_integer(*INT32))
    play_r: tuple[int, ...] = _field(_ints32())
    deadzone_d: tuple[int, ...] = _field(_ints32())

    def _check(self, where):
        for lo, hi in (("x_app_min", "x_app_max"), ("u_min", "u_max"), ("code_min", "code_max")):
            _order(where, lo, getattr(self, lo), hi, getattr(self, hi), strict=False)


@dataclass(frozen=True, kw_only=True)
class ConstantsReal(_Section):
    """The real values of `Constants`, same names (note: play_state_max comes last here).

    Attributes
    ----------
    x_app_min, x_app_max : float
        m.
    u_min, u_max : float
        N.
    sliding_max : float
        m/s.
    ratio_one : float
        1.0.
    integral_max : float
        m s.
    code_min, code_max : float
        DAC codes.
    play_r, deadzone_d : tuple of float
        Normalised input units.
    play_state_max : float
        Normalised input units.
    """
    WHERE: ClassVar[str] = "fixed_point.constants_real"
    x_app_min: float = _field(_number(None, "m"), "m")
    x_app_max: float = _field(_number(None, "m"), "m")
    u_min: float = _field(_number(None, "N"), "N")
    u_max: float = _field(_number(None, "N"), "N")
    sliding_max: float = _field(_number("nonneg", "m/s"), "m/s")
    ratio_one: float = _field(_number())
    integral_max: float = _field(_number("nonneg", "m s"), "m s")
    code_min: float = _field(_number())
    code_max: float = _field(_number())
    play_r: tuple[float, ...] = _field(_vector(_number()))
    deadzone_d: tuple[float, ...] = _field(_vector(_number()))
    play_state_max: float = _field(_number("nonneg"))

    def _check(self, where):
        for lo, hi in (("x_app_min", "x_app_max"), ("u_min", "u_max"), ("code_min", "code_max")):
            _order(where, lo, getattr(self, lo), hi, getattr(self, hi), strict=False)


@dataclass(frozen=True, kw_only=True)
class FixedPoint(_Section):
    """The fixed-point design (`design.fixed_point.design_fixed_point`).

    Attributes
    ----------
    word_bits : int
        Storage word W, bit (8..32).
    word_min, word_max : int
        -2^(W-1) and 2^(W-1) - 1.
    range_margin : float
        Headroom factor on the worst-case ranges (>= 1).
    formats : FrozenDict of int
        Class -> fractional bits, bit (|f| < 62).
    class_bounds : FrozenDict of float
        Class -> largest worst-case magnitude, in the class's unit (>= 0).
    signal_class : FrozenDict of str
        Signal -> class (a key of `formats`).
    class_units : FrozenDict of str
        Class -> its unit (m, m/s, N, code, 1, ...).
    deadzone_side : tuple of int, optional
        Branch of each inverse dead-zone feature: -1, 0 or +1 (absent in older designs).
    dots : FrozenDict of Dot
        Dot name -> Dot.
    signal_flow : FrozenDict of LawFlow
        "smc" and "pid" -> the law's blocks in step order (`design.signal_flow`).
    constants : Constants
    constants_real : ConstantsReal
    rounding, saturation : str
        The rules, in words.
    intervals : dict
        Signal -> [lo, hi] worst-case interval, signal's unit: a plain dict (a report).
    recursions : list
        The recursions' invariance checks: a plain list (a report).
    quantisation : dict
        One-step |fixed - float| bounds (u_N in N, x_app_m in m, voltage_V in V, code): a plain dict.
    simulated_max : dict, optional
        Class -> largest simulated magnitude (absent without a simulation): a plain dict.
    worst_case_vs_simulated : dict, optional
        Class -> worst case / simulated (absent without a simulation): a plain dict.
    subtraction : str, optional
        'wrap': every sub/add is proven inside the word and taken modulo 2^32; 'saturate' (the
        default when absent): sat_W(a - b).
    reference_clamp : FrozenDict of (int, int), optional
        xd, vd, ad -> [lo, hi] in their formats: the step clamps each reference to it first
        (absent: references are used as given).
    """
    WHERE: ClassVar[str] = "fixed_point"
    word_bits: int = _field(_integer(8, 32, "bit"), "bit")
    word_min: int = _field(_integer())
    word_max: int = _field(_integer())
    range_margin: float = _field(_number("ge1"))
    formats: Mapping[str, int] = _field(_mapping(_integer(-(MAX_SHIFT - 1), MAX_SHIFT - 1, "bit")), "bit")
    class_bounds: Mapping[str, float] = _field(_mapping(_number("nonneg")))
    signal_class: Mapping[str, str] = _field(_mapping(_string()))
    class_units: Mapping[str, str] = _field(_mapping(_string()))
    deadzone_side: tuple[int, ...] | None = _field(_vector(_integer(-1, 1), what="sides (-1, 0 or +1)"), optional=True)
    dots: Mapping[str, Dot] = _field(_mapping(_section(Dot)))
    signal_flow: Mapping[str, LawFlow] = _field(_mapping(_section(LawFlow)))
    constants: Constants = _field(_section(Constants))
    constants_real: ConstantsReal = _field(_section(ConstantsReal))
    rounding: str = _field(_string())
    saturation: str = _field(_string())
    subtraction: str | None = _field(_string(), optional=True)
    reference_clamp: Mapping[str, tuple[int, int]] | None = _field(_mapping(_ordered_pair(_integer(), "integers")),
                                                                   optional=True)
    intervals: dict = _field(_open_object)
    recursions: list = _field(_open_list)
    quantisation: dict = _field(_open_object)
    simulated_max: dict | None = _field(_open_object, optional=True)
    worst_case_vs_simulated: dict | None = _field(_open_object, optional=True)

    def _check(self, where):
        if self.subtraction not in (None, "wrap", "saturate"):
            raise DesignError(f"{where}.subtraction: expected 'wrap' or 'saturate', got {self.subtraction!r}")
        if self.reference_clamp is not None and set(self.reference_clamp) != {"xd", "vd", "ad"}:
            raise DesignError(f"{where}.reference_clamp: expected the keys ad, vd, xd, got {sorted(self.reference_clamp)}")
        if set(self.signal_flow) != {"smc", "pid"}:
            raise DesignError(f"{where}.signal_flow: expected the laws pid, smc, got {sorted(self.signal_flow)}")
        for klass in self.formats:
            if klass not in self.class_units:
                raise DesignError(f"{where}.class_units: class {klass!r} has no unit")
        self._check_flow(where)
        lo, hi = -(1 << (self.word_bits - 1)), (1 << (self.word_bits - 1)) - 1
        for name, value, want in (("word_min", self.word_min, lo), ("word_max", self.word_max, hi)):
            if value != want:
                raise DesignError(f"{where}.{name}: expected {want} for word_bits = {self.word_bits}, got {value!r}")
        for signal, klass in self.signal_class.items():
            if klass not in self.formats:
                raise DesignError(f"{where}.signal_class.{signal}: class {klass!r} has no format in {_tail(where)}.formats")
        for name, dot in self.dots.items():
            path = f"{where}.dots.{name}"
            self._known_signal(f"{path}.out", dot.out, where)
            f_out = self.formats[self.signal_class[dot.out]]
            if dot.out_frac_bits != f_out:
                raise DesignError(f"{path}.out_frac_bits: expected {f_out} (the format of class "
                                  f"{self.signal_class[dot.out]!r}), got {dot.out_frac_bits!r}")
            for i, term in enumerate(dot.terms):
                self._known_signal(f"{path}.terms[{i}].signal", term.signal, where)
                if dot.accumulator is not None:  # q = K 2^32 + R, R a 32-bit word, |K| < 2^31
                    if not -(1 << 62) <= term.coef < (1 << 62):
                        raise DesignError(f"{path}.terms[{i}].coef: expected an integer in -2^62..2^62 - 1 "
                                          f"(a normal-form coefficient), got {term.coef!r}")
                elif not lo <= term.coef <= hi:
                    raise DesignError(f"{path}.terms[{i}].coef: expected an integer in the {self.word_bits}-bit word "
                                      f"{lo}..{hi}, got {term.coef!r}")

    def _check_flow(self, where: str) -> None:
        """Every block's dots exist, its signals have classes, and each word's class and
        format are its signal's."""
        for law, flow in self.signal_flow.items():
            for i, block in enumerate(flow.blocks):
                path = f"{where}.signal_flow.{law}.blocks[{i}]"
                for name in block.dots:
                    if name not in self.dots:
                        raise DesignError(f"{path}.dots: no dot {name!r} in {_tail(where)}.dots")
                for j, constant in enumerate(block.calibration):
                    if constant.klass not in self.formats:
                        raise DesignError(f"{path}.calibration[{j}].class: class {constant.klass!r} has no format")
                for signal in (*block.inputs, *block.outputs):
                    self._known_signal(f"{path}", signal, where)
                for j, word in enumerate(block.state):
                    if word.signal is None:
                        continue
                    self._known_signal(f"{path}.state[{j}].signal", word.signal, where)
                    klass = self.signal_class[word.signal]
                    if (word.klass, word.frac_bits) != (klass, self.formats[klass]):
                        raise DesignError(f"{path}.state[{j}]: class {word.klass!r} at {word.frac_bits} bits, but signal "
                                          f"{word.signal!r} is {klass!r} at {self.formats[klass]} bits")

    def _known_signal(self, path: str, signal: str, where: str) -> None:
        if signal not in self.signal_class:
            raise DesignError(f"{path}: signal {signal!r} has no class in {_tail(where)}.signal_class")


def _tail(where: str) -> str:
    return where.rsplit(": ", 1)[-1]


def _pi_model(value, path):
    """The PI model section: a plain dict, checked by the model's own loader."""
    model = _open_object(value, path)
    if "inverse" not in model:
        raise DesignError(f"{path}.inverse: missing field")
    try:
        PIModel.from_dict(model)
    except ModelError as err:
        raise DesignError(f"{path}: {err}") from None
    return model


# -- the design ----------------------------------------------------------------------------

@dataclass(frozen=True, kw_only=True)
class Design(_Section):
    """design.json, typed.

    Attributes
    ----------
    schema : str
        "piezo-fw/design/1".
    sample_time_s : float
        Controller sample time Ts, s (> 0).
    stage : Stage
    impedance : Impedance
    smc : Smc
    observer : Observer
    pid : Pid
    pi_model : dict
        The identified PI model with its inverse table (design/pi_model.py's schema): a plain
        dict, checked by `PIModel.from_dict`.
    compensator : Compensator
    converters : Converters
    ranges : Ranges
    notch : Notch or None
        The notch on the displacement command; None (absent) unless the spec asks for one.
    fixed_point : FixedPoint or None
        None only for a float-only design (`build_design(..., fixed_point=False)`), which
        `from_dict` accepts with `fixed_point_required=False`.
    derived_from : dict or None
        The digests of the fields `fixed_point` was computed from (design/provenance.py): a
        plain dict, checked by codegen (`design.provenance.check_derived`); None in a
        float-only design.
    certificate : dict or None
        Both laws' margins at every corner of the spec's declared uncertainty
        (design/certify.py; `build_design(..., certify=True)`): a report, kept as a plain dict.
        None for a design built without it.
    """
    WHERE: ClassVar[str] = "design.json"
    schema: str = _field(_exact(SCHEMA))
    sample_time_s: float = _field(_number("pos", "s"), "s")
    stage: Stage = _field(_section(Stage))
    impedance: Impedance = _field(_section(Impedance))
    smc: Smc = _field(_section(Smc))
    observer: Observer = _field(_section(Observer))
    pid: Pid = _field(_section(Pid))
    pi_model: dict = _field(_pi_model)
    compensator: Compensator = _field(_section(Compensator))
    converters: Converters = _field(_section(Converters))
    ranges: Ranges = _field(_section(Ranges))
    notch: Notch | None = _field(_section(Notch), optional=True)
    fixed_point: FixedPoint | None = _field(_section(FixedPoint), optional=True)
    derived_from: dict | None = _field(_open_object, optional=True)
    certificate: dict | None = _field(_open_object, optional=True)

    @staticmethod
    def _child(where: str, key: str) -> str:
        return f"{where}: {key}" if where else key

    @classmethod
    def from_dict(cls, d: Mapping, where: str | None = None, *, fixed_point_required: bool = True) -> Design:
        """Build the typed design from design.json's content, checking every field.

        Parameters
        ----------
        d : mapping
            design.json's content (`build_design`'s result or the parsed file). SI units
            throughout (s, m, m/s, m/s^2, kg, N, N/m, N s/m, V, Hz; bits for formats and
            words), as each section class's Attributes list.
        where : str, optional
            The prefix of every error message, normally the file (default "design.json");
            field paths follow it: "design.json: smc.lambda: ...".
        fixed_point_required : bool
            Refuse a design without its `fixed_point` section (default). False accepts a
            float-only design (`build_design(..., fixed_point=False)`), whose `fixed_point`
            is then None.

        Returns
        -------
        Design
            Frozen; numbers as given, SI units.

        Raises
        ------
        DesignError
            The first missing or unknown field, wrong type, wrong length, non-finite number,
            value out of its domain, or inconsistency (a dot's signal without a class, constants
            whose length disagrees with the PI model's inverse table), with its full path.
        """
        where = cls.WHERE if where is None else where
        if not isinstance(d, Mapping):
            raise DesignError(f"{where}: expected a JSON object, got {_show(d)}")
        design = super().from_dict(d, where)
        if design.fixed_point is None and fixed_point_required:
            raise DesignError(f"{cls._child(where, 'fixed_point')}: missing field")
        return design

    def _check(self, where):
        if self.fixed_point is None:
            return
        inv = self.pi_model["inverse"]
        n_play, n_dz = len(inv["play"]["r"]), len(inv["deadzone"]["d"])
        fp = self.fixed_point
        for path, values, n, what in (
                ("constants.play_r", fp.constants.play_r, n_play, "play operator"),
                ("constants_real.play_r", fp.constants_real.play_r, n_play, "play operator"),
                ("constants.deadzone_d", fp.constants.deadzone_d, n_dz, "inverse dead-zone feature"),
                ("constants_real.deadzone_d", fp.constants_real.deadzone_d, n_dz, "inverse dead-zone feature"),
                ("deadzone_side", fp.deadzone_side, n_dz, "inverse dead-zone feature")):
            if values is not None and len(values) != n:
                raise DesignError(f"{self._child(where, 'fixed_point')}.{path}: expected a list of {n} entries "
                                  f"(one per {what} of pi_model.inverse), got {len(values)} entries")

    def to_dict(self) -> dict:
        """design.json's content.

        Returns
        -------
        dict
            JSON-ready, keys in the designer's order, numbers as stored (SI units): for a
            design the designer wrote, equal to the dict it was built from, key order included,
            so `write_design` writes the same bytes. A fresh copy.
        """
        return super().to_dict()

    @classmethod
    def from_json_file(cls, path: str | Path) -> Design:
        """Read a design file: `load_design(path)`.

        Parameters
        ----------
        path : str or Path
            The design.json (SI units throughout).

        Returns
        -------
        Design
            The typed, checked design.
        """
        return load_design(path)


def load_design(path: str | Path, *, fixed_point_required: bool = True) -> Design:
    """Read a design file and return it typed and checked.

    Parameters
    ----------
    path : str or Path
        A design.json written by `python -m design` / `python -m sim design`
        (`design.pipeline.write_design`). Its numbers are in SI units (s, m, m/s, m/s^2, kg,
        N, N/m, N s/m, V, Hz; bits for formats and words).
    fixed_point_required : bool
        Refuse a file without the `fixed_point` section (default).

    Returns
    -------
    Design
        The typed design; error messages start with the path.

    Raises
    ------
    DesignError
        No such file, unreadable, not valid JSON, a schema other than "piezo-fw/design/1"
        (the same messages as `design.pipeline.read_design`), or any field `Design.from_dict`
        refuses, named as "<path>: <field path>: ...".
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise DesignError(f"{path}: no such design file") from None
    except json.JSONDecodeError as err:
        raise DesignError(f"{path}: not valid JSON: {err}") from None
    except (OSError, UnicodeDecodeError) as err:
        raise DesignError(f"{path}: cannot read the design file: {err}") from None
    if not isinstance(data, dict) or data.get("schema") != SCHEMA:
        raise DesignError(f"{path}: schema is {data.get('schema') if isinstance(data, dict) else None!r}, expected {SCHEMA!r}")
    return Design.from_dict(data, str(path), fixed_point_required=fixed_point_required)


def typed_design(design: Design, *, fixed_point_required: bool = False) -> Design:
    """The typed design a consumer was given, checked: the one form of the design in code.

    design.json's dict exists only at the file boundary (`design.pipeline.read_design`,
    `write_design`, `Design.from_dict`); a consumer (the float laws, the bit-true model,
    codegen, the loops, the report) is given the `Design` and reads its attributes.

    Parameters
    ----------
    design : Design
        The typed design (SI units throughout, see `Design`).
    fixed_point_required : bool
        Refuse a design without its `fixed_point` section. Off by default: the float laws
        also run on a float-only design (the simulated ranges are found before the fixed-point
        formats exist).

    Returns
    -------
    Design
        The same object.

    Raises
    ------
    TypeError
        Anything but a `Design` (design.json's dict included: read the file with `read_design`,
        or type a dict once with `Design.from_dict`).
    DesignError
        A missing `fixed_point` when it is required.
    """
    if not isinstance(design, Design):
        raise TypeError(f"expected a typed design (design.typed.Design), got {type(design).__name__}: "
                        "type design.json's content once, with design.pipeline.read_design or Design.from_dict")
    if design.fixed_point is None and fixed_point_required:
        raise DesignError(f"{Design.WHERE}: fixed_point: missing field")
    return design
