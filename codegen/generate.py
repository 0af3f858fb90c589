"""design.json -> C99 sources, through the Jinja2 templates in codegen/templates/.

Three flavours from the same templates: `fixed` (the Q-format integer step of
docs/fixed-point.md), `double` (the same law in double precision, for targets with a double FPU)
and `float` (the same law in single precision, one float32 operation per operation of
docs/fixed-point.md's "float32 flavour" order, for cores with a single-precision FPU).
Everything is rendered in memory and checked before a single file is written, so a bad design
leaves no C behind. The output depends only on the design: same design, same bytes.
"""
from __future__ import annotations

import math
import textwrap
from dataclasses import dataclass
from pathlib import Path

import jinja2
import numpy as np

from design.certificate_text import certificate_paragraph
from design.errors import CodegenError
from design.typed import Design, Dot, typed_design

TEMPLATES = Path(__file__).parent / "templates"
FLAVOURS = ("fixed", "double", "float")
# File suffix and C prefix (pzc{suffix}_*) of each flavour.
SUFFIX = {"fixed": "", "double": "_f64", "float": "_f32"}
# The C type, its literals and its name in comments, of the floating flavours.
REAL = {"double": {"real_t": "double", "real_zero": "0.0", "real_half": "0.5", "real_name": "double",
                   "ieee": "IEEE 754 binary64"},
        "float": {"real_t": "float", "real_zero": "0.0f", "real_half": "0.5f", "real_name": "float",
                  "ieee": "IEEE 754 binary32"}}


def c_int(value: int, bits: int = 32) -> str:
    """A C literal of a signed integer that never needs an out-of-range constant."""
    value = int(value)
    ctype = "int32_t" if bits == 32 else "int64_t"
    if value == -(2 ** (bits - 1)):
        return f"((({ctype}){value + 1}) - 1)"
    suffix = "" if bits == 32 else "LL"
    return f"(({ctype}){value}{suffix})"


def c_double(value: float) -> str:
    return repr(float(value)) if math.isfinite(value) else "0.0"


def float32_value(value: float) -> float:
    """A design real rounded once to float32 (numpy, round to nearest even), as a Python float.

    Parameters
    ----------
    value : float
        The design's real value (SI units, or a plain number).

    Returns
    -------
    float
        The nearest float32, exactly (0.0 for a value that is not finite, as `c_double`).
    """
    return float(np.float32(value)) if math.isfinite(value) else 0.0


def c_float(value: float) -> str:
    """A C99 hexadecimal float literal with the `f` suffix: the float32 `float32_value(value)` exactly.

    Parameters
    ----------
    value : float
        The design's real value.

    Returns
    -------
    str
        E.g. "0x1.99999ap-4f": the literal's value is the float32, so the compiler does no rounding.
    """
    mantissa, exponent = float32_value(value).hex().split("p")
    mantissa = mantissa.rstrip("0").rstrip(".") if "." in mantissa else mantissa
    return f"{mantissa}p{exponent}f"


def q_comment(value: float, frac_bits: int, word_bits: int) -> str:
    return f"{value:.9g} in Q{word_bits - 1 - frac_bits}.{frac_bits}"


def _typed(design: Design) -> Design:
    """The typed design of codegen's entry points, with its `fixed_point` section.

    Raises DesignError for a design without its `fixed_point` section (a float-only design),
    TypeError for anything but a `Design` (`design.typed.typed_design`).
    """
    return typed_design(design, fixed_point_required=True)


def validate(design: Design) -> Design:
    """Refuse designs that cannot give correct C; return the typed design.

    The typed loader (`Design.from_dict`, at the file boundary) has refused missing or unknown
    fields, wrong types, numbers outside their word (coefficients, int64 biases, int32 constants,
    shifts in -62..62), bad clamps, a PI model that is not invertible and tables whose length
    disagrees with the PI inverse, each as a DesignError naming the field. Codegen's own checks, which the loader does
    not make, raise CodegenError: the dead-zone branches (`deadzone_sides`).
    """
    design = _typed(design)
    deadzone_sides(design)  # raises on an inconsistent branch
    return design


def deadzone_sides(design: Design) -> list[int]:
    """The branch of each inverse dead-zone feature (docs/fixed-point.md, Compensator): +1 for
    max(sub(yn, d'_j), 0), -1 for min(sub(yn, d'_j), 0), 0 for yn itself.

    One declared fact for the firmware and the bit-true model: `fixed_point.deadzone_side`, or,
    in a design that does not carry it, the sign of the real threshold
    `fixed_point.constants_real.deadzone_d[j]`. Not the sign of the quantised threshold: a
    small threshold that rounds to 0 is still a one-sided feature (the float model's meaning).
    Checked against the quantised thresholds (a side's threshold may round to 0, never across
    it) and against the PI inverse table the float compensator reads. The typed loader has
    already checked each side is -1, 0 or +1 and that every list has one entry per feature.
    """
    design = _typed(design)
    fp = design.fixed_point
    real_inv = design.pi_model["inverse"]["deadzone"]["d"]  # pi_model is a plain dict (its own schema)
    if fp.deadzone_side is not None:
        where, sides = "fixed_point.deadzone_side", fp.deadzone_side
    else:
        where = "fixed_point.constants_real.deadzone_d (sign)"
        sides = tuple((v > 0) - (v < 0) for v in fp.constants_real.deadzone_d)
    for j, (side, q, real) in enumerate(zip(sides, fp.constants.deadzone_d, real_inv)):
        if (side == 0 and q != 0) or side * q < 0:
            raise CodegenError(f"{where}[{j}] = {side:+d} but fixed_point.constants.deadzone_d[{j}] is {q!r}")
        if side != (real > 0) - (real < 0):
            raise CodegenError(f"{where}[{j}] = {side:+d} disagrees with pi_model.inverse.deadzone.d[{j}] = {real!r}")
    return [int(side) for side in sides]


def _modular_form(dot: Dot) -> dict:
    """Whether a dot may be summed modulo 2^64 (pzc_term_u64) and the start value if so.

    Allowed when every shift is in 0..62 and |bias| + sum_i (2^(62 - sh_i) + 1) < 2^63: every
    signal and coefficient is a 32-bit word, so |rounded term| <= 2^(62 - sh_i), and the true
    sum cannot overflow int64 for any input; the 64-bit saturation then never acts, and the
    cheaper modular sum gives the same bits.
    """
    shifts = [t.shift for t in dot.terms]
    if any(not 0 <= sh <= 62 for sh in shifts):
        return {"modular": False}
    # A term 1.0 * s in the output's own format is s itself: added without a multiply.
    identity = [t.coef == 2 ** t.coef_frac_bits and t.shift == t.coef_frac_bits for t in dot.terms]
    bound = abs(dot.bias) + sum(2**31 if ident else 2 ** (62 - sh) + 1 for sh, ident in zip(shifts, identity))
    if bound >= 2**63:
        return {"modular": False}
    start = (dot.bias - sum(2 ** (62 - sh) for sh, ident in zip(shifts, identity) if not ident)) % 2**64
    return {"modular": True, "start_u64": start, "identity": identity}


def split_coefficient(coef: int) -> tuple[int, int]:
    """(K, R) with coef = K 2^32 + R and R in [-2^31, 2^31): a normal-form term is
    K * s + floor(R * s / 2^32 + 1/2), which is floor(coef * s / 2^32 + 1/2) exactly."""
    whole = (int(coef) + (1 << 31)) >> 32
    return whole, int(coef) - (whole << 32)


def _normal_form(name: str, dot: Dot) -> dict:
    """The template fields of a normal-form dot (docs/fixed-point.md): each term's K and R and
    their macros, and whether the dot is the identity of one signal (written as a copy)."""
    terms = []
    for i, t in enumerate(dot.terms):
        whole, resid = split_coefficient(t.coef)
        terms.append({"whole": whole, "resid": resid, "k_macro": f"PZC_{name.upper()}_K{i}",
                      "r_macro": f"PZC_{name.upper()}_R{i}", "k_field": f"{name}_k{i}", "r_field": f"{name}_r{i}"})
    identity = (len(terms) == 1 and terms[0]["whole"] == 1 and terms[0]["resid"] == 0 and dot.bias == 0
                and dot.clamp is None)
    return {"normal": True, "modular": False, "identity_dot": identity, "normal_terms": terms}


@dataclass(frozen=True)
class Parameter:
    """One field of the calibration block (docs/fixed-point.md, "Calibration block").

    Attributes
    ----------
    name : str
        The C field name, e.g. ``obs_predict_x_r0``.
    macro : str
        The pzc_params*.h macro holding the design's value (the block's initialiser).
    value : int or float
        The design's value: the raw word (fixed flavour) or the real number (double and float
        flavours; the float block holds it rounded once to float32).
    frac_bits : int or None
        Fixed flavour: the physical value is ``value * 2**-frac_bits`` in `unit`; None for double.
    unit : str
        The physical unit of the value.
    description : str
        What the value is, in words.
    """

    name: str
    macro: str
    value: int | float
    frac_bits: int | None
    unit: str
    description: str


def _coefficient_unit(out_unit: str, in_unit: str) -> str:
    if out_unit == in_unit:
        return "1"
    if in_unit == "1":
        return out_unit
    return f"{out_unit}/({in_unit})" if ("/" in in_unit or " " in in_unit) else f"{out_unit}/{in_unit}"


def _dot_parameters(name: str, dot: Dot, fp, flavour: str) -> list[Parameter]:
    """The tunable constants of one dot, as the templates read them: a normal-form dot's bias,
    its K (unless 0 or +-1, folded to nothing, an add or a subtract) and R (unless 0), and its
    clamp; every constant of a double-flavour dot. An identity dot and a general-form dot (the
    fallback of docs/fixed-point.md, whose shifts and modular start are one structure) have none."""
    unit_of = lambda signal: fp.class_units[fp.signal_class[signal]]  # noqa: E731
    out_unit = unit_of(dot.out)
    macro = f"PZC_{name.upper()}"
    fixed = flavour == "fixed"
    if fixed and (dot.accumulator is None or _normal_form(name, dot)["identity_dot"]):
        return []
    params = [Parameter(f"{name}_bias", f"{macro}_BIAS", dot.bias if fixed else dot.bias_value,
                        dot.out_frac_bits if fixed else None, out_unit, f"{name}: the constant term of {dot.out}")]
    for i, t in enumerate(dot.terms):
        unit = _coefficient_unit(out_unit, unit_of(t.signal))
        what = f"{name}: the coefficient of {t.signal} in {dot.out}"
        if not fixed:
            params.append(Parameter(f"{name}_c{i}", f"{macro}_C{i}", t.value, None, unit, what))
            continue
        whole, resid = split_coefficient(t.coef)
        if whole not in (-1, 0, 1):
            params.append(Parameter(f"{name}_k{i}", f"{macro}_K{i}", whole, t.coef_frac_bits - 32, unit,
                                    f"{what}, its whole part K (Q = K 2^32 + R)"))
        if resid != 0:
            params.append(Parameter(f"{name}_r{i}", f"{macro}_R{i}", resid, t.coef_frac_bits, unit,
                                    f"{what}, its residual R (Q = K 2^32 + R)"))
    if dot.clamp is not None:
        for side, raw, real in (("lo", dot.clamp[0], dot.clamp_value[0]), ("hi", dot.clamp[1], dot.clamp_value[1])):
            params.append(Parameter(f"{name}_{side}", f"{macro}_{side.upper()}", raw if fixed else real,
                                    dot.out_frac_bits if fixed else None, out_unit,
                                    f"{name}: the {'lower' if side == 'lo' else 'upper'} clamp of {dot.out}"))
    return params


def _constant_parameters(constant, design: Design, sides: list[int], flavour: str) -> list[Parameter]:
    """The fields of one calibration constant a block reads (`FlowConstant`): one for a scalar,
    one per entry of a list, except the entries the step folds away: a dead-zone feature of side
    0 (it is yn itself), and in the fixed flavour a play of threshold 0 (the identity)."""
    fp, fixed = design.fixed_point, flavour == "fixed"
    value = getattr(fp.constants if fixed else fp.constants_real, constant.name)
    frac, unit = fp.formats[constant.klass] if fixed else None, fp.class_units[constant.klass]
    if not isinstance(value, tuple):
        return [Parameter(constant.name, f"PZC_{constant.name.upper()}", value, frac, unit, constant.description)]
    out = []
    for i, entry in enumerate(value):
        folded = (constant.name == "deadzone_d" and sides[i] == 0) or (
            constant.name == "play_r" and fixed and fp.constants.play_r[i] == 0)
        if not folded:
            out.append(Parameter(f"{constant.name}{i}", f"PZC_{constant.name.upper()}{i}", entry, frac, unit,
                                 constant.description.format(i=i)))
    return out


def _block_parameters(design: Design, law: str, functions: tuple[str, ...], flavour: str) -> list[Parameter]:
    """The fields of a law's blocks run by `functions`: every dot's (in step order), then the
    blocks' other constants (in step order)."""
    fp, sides = design.fixed_point, deadzone_sides(design)
    blocks = [b for b in fp.signal_flow[law].blocks if b.function in functions]
    params = [p for b in blocks for name in b.dots for p in _dot_parameters(name, fp.dots[name], fp, flavour)]
    return params + [p for b in blocks for c in b.calibration for p in _constant_parameters(c, design, sides, flavour)]


def parameters(design: Design, flavour: str = "fixed") -> dict[str, list[Parameter]]:
    """The calibration block's fields, in struct order: what pzc_controller*.h declares in
    pzc_compensator_params_t, pzc_smc_params_t and pzc_pid_params_t (after their `comp` member),
    read off the signal-flow table (`fixed_point.signal_flow`).

    Parameters
    ----------
    design : Design
        The typed design.
    flavour : str
        "fixed" (raw words), "double" or "float" (real values).

    Returns
    -------
    dict of str to list of Parameter
        ``{"compensator": [...], "smc": [...], "pid": [...]}``.
    """
    design = _typed(design)
    fp = design.fixed_point
    fixed = flavour == "fixed"

    def limit(key, klass, what):
        value = getattr(fp.constants if fixed else fp.constants_real, key)
        return Parameter(key, f"PZC_{key.upper()}", value, fp.formats[klass] if fixed else None,
                         fp.class_units[klass], what)

    comp = _block_parameters(design, "smc", ("compensator",), flavour)
    if not fixed:
        comp += [limit("code_min", "code", "the lowest DAC code"), limit("code_max", "code", "the highest DAC code")]
    smc = _block_parameters(design, "smc", ("output", "update"), flavour)
    pid = _block_parameters(design, "pid", ("output",), flavour)
    if fp.reference_clamp is not None:
        prefix = "PZC" + SUFFIX[flavour].upper()
        ranges = _reference_real(design)
        for ref, klass in (("xd", "position"), ("vd", "velocity"), ("ad", "acceleration")):
            for k, side in enumerate(("min", "max")):
                p = Parameter(f"{ref}_{side}", f"{prefix}_{ref.upper()}_{side.upper()}",
                              fp.reference_clamp[ref][k] if fixed else ranges[ref][k],
                              fp.formats[klass] if fixed else None, fp.class_units[klass],
                              f"the {'lower' if k == 0 else 'upper'} end of {ref}'s declared range")
                smc.append(p)
                if ref == "xd":
                    pid.append(p)
    return {"compensator": comp, "smc": smc, "pid": pid}


def _environment() -> jinja2.Environment:
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(str(TEMPLATES)), undefined=jinja2.StrictUndefined,
                             keep_trailing_newline=True, trim_blocks=True, lstrip_blocks=True)
    env.filters["c_int"] = c_int
    env.filters["c_int64"] = lambda v: c_int(v, 64)
    env.filters["c_double"] = c_double
    env.filters["c_real"] = c_double  # the floating flavours' constants; render() sets c_float for "float"
    return env


def _dot_entry(name: str, dot: Dot, word: int) -> dict:
    """A dot as the templates read it: its fields (pairs as lists, as in design.json; an absent
    optional field absent, for `is defined`), its terms with their macros and comments, and
    its summation form (`_modular_form`)."""
    terms = [{"signal": t.signal, "coef": t.coef, "coef_frac_bits": t.coef_frac_bits, "shift": t.shift,
              "value": t.value, "macro": f"PZC_{name.upper()}_C{i}", "shift_macro": f"PZC_{name.upper()}_SH{i}",
              "c_field": f"{name}_c{i}",
              "comment": q_comment(t.value, t.coef_frac_bits, word)}
             for i, t in enumerate(dot.terms)]
    entry = {"out": dot.out, "out_frac_bits": dot.out_frac_bits, "out_word_bits": dot.out_word_bits,
             "bias": dot.bias, "bias_value": dot.bias_value, "terms": terms}
    for key in ("interval", "clamp", "clamp_value"):
        value = getattr(dot, key)
        if value is not None:
            entry[key] = list(value)
    if dot.accumulator is not None:
        entry["accumulator"] = dot.accumulator
        form = _normal_form(name, dot)
        for term, split in zip(terms, form["normal_terms"]):
            term.update(split)
    else:
        form = {"normal": False, **_modular_form(dot)}
    return {**entry, "name": name, "macro": f"PZC_{name.upper()}", "field": name, **form}


def context(design: Design, flavour: str) -> dict:
    """The templates' variables, built from the typed design.

    `design`, `fp` and `consts` are the typed `Design`, `FixedPoint` and `Constants` (Jinja
    reads their attributes; `consts[key]` falls back to the attribute); `dots` are plain dicts
    (`_dot_entry`).
    """
    design = _typed(design)
    fp = design.fixed_point
    inv = design.pi_model["inverse"]  # pi_model is a plain dict (its own schema)
    word = fp.word_bits
    n_play, n_deadzone = len(fp.constants.play_r), len(fp.constants.deadzone_d)  # = the inverse's (checked)
    return {
        "design": design, "fp": fp, "dots": {name: _dot_entry(name, dot, word) for name, dot in fp.dots.items()},
        "consts": fp.constants, "flavour": flavour,
        "word_bits": word, "n_play": n_play, "n_deadzone": n_deadzone,
        "formats": fp.formats, "signal_class": fp.signal_class,
        "deadzone_side": deadzone_sides(design), "play_r_real": list(inv["play"]["r"]),
        "dz_args": {f"dz{j}": f"dz{j}" for j in range(n_deadzone)},
        "z_args": {f"z{i}": f"z[{i}]" for i in range(n_play)},
        "wrap_subtraction": fp.subtraction == "wrap", "reference_clamp": fp.reference_clamp,
        "reference_real": _reference_real(design) if fp.reference_clamp is not None else None,
        "params": parameters(design, flavour),
        "smc_output_dots": fp.signal_flow["smc"].dots("output"), "pid_dots": fp.signal_flow["pid"].dots("output"),
        "compensator_dots": fp.signal_flow["smc"].dots("compensator"), "update_dots": fp.signal_flow["smc"].dots("update"),
        "flow": {law: _flow_entry(fp.signal_flow[law], fp) for law in fp.signal_flow}, "needs_narrow": _needs_narrow(fp), "acc_kinds": lambda names: _accumulator_kinds(fp, names),
        "certificate_lines": textwrap.wrap(certificate_paragraph(design.certificate), 94, break_on_hyphens=False),
    }


def _flow_entry(flow, fp) -> dict:
    """A law's state words as the templates read them (`LawFlow`, export order): `words` (after
    `first`: member, index, class, unit, description, and the range's C literals), `scalars`
    (the struct's members before the plays' array) and `head`, the export list's C lines."""
    words = []
    for w in flow.words[1:]:
        words.append({"name": w.name, "index": w.index, "signal": w.signal, "klass": w.klass,
                      "unit": fp.class_units[w.klass], "description": w.description, "clamped": w.clamped,
                      "reset": w.reset, "reset_real": w.reset * 2.0 ** -w.frac_bits,
                      "lo": c_int(w.range[0]), "hi": c_int(w.range[1]),
                      "array": "[" in w.name})
    scalars = [w for w in words if not w["array"]]
    items = ["state->first", *(f"state->{w['name']}" for w in scalars)]
    lines = [items[:5]] + [items[i:i + 6] for i in range(5, len(items), 6)]  # the export list, 5 then 6 a line
    return {"first": flow.words[0], "words": words, "scalars": scalars, "n_head": len(items),
            "head": [", ".join(line) for line in lines]}


def _reference_real(design: Design) -> dict[str, tuple[float, float]]:
    """The references' declared ranges (m, m/s, m/s^2): the clamp of the double flavour."""
    r = design.ranges
    return {"xd": (r.position_min_m, r.position_max_m), "vd": (-r.velocity_max_m_per_s, r.velocity_max_m_per_s),
            "ad": (-r.acceleration_max_m_per_s2, r.acceleration_max_m_per_s2)}


def _needs_narrow(fp) -> bool:
    """Whether the fixed step narrows to a word below 32 bits (`narrow`, PZC_WORD_MIN/MAX): the
    saturating subtractions, and the sums without a clamp into such a word."""
    if fp.subtraction != "wrap":
        return True
    return any(dot.out_word_bits < 32 and (dot.accumulator is None or dot.clamp is None) for dot in fp.dots.values())


def _accumulator_kinds(fp, names) -> dict[str, bool]:
    """Which accumulators the dots `names` use: a32 (int32_t acc32, the normal form's 32-bit
    sum), a64 (int64_t acc) and u64 (uint64_t accu, the general form's modular sum)."""
    kinds = {"a32": False, "a64": False, "u64": False}
    for name in names:
        dot = fp.dots[name]
        if dot.accumulator is not None:
            if not _normal_form(name, dot)["identity_dot"]:
                kinds["a32" if dot.accumulator == 32 else "a64"] = True
        else:
            kinds["a64"] = True
            kinds["u64"] = kinds["u64"] or _modular_form(dot)["modular"]
    return kinds


def render(design: Design, flavour: str = "fixed") -> dict[str, str]:
    """{file name: text} of one flavour; raises before anything is written.

    `design` is the typed `Design`.
    DesignError for a design the typed loader refuses (naming the field), CodegenError for
    one codegen refuses (`validate`) or a flavour it does not know.
    """
    if flavour not in FLAVOURS:
        raise CodegenError(f"flavour must be one of {FLAVOURS}, got {flavour!r}")
    design = validate(design)
    env = _environment()
    ctx = context(design, flavour)
    suffix = SUFFIX[flavour]
    ctx["suffix"] = suffix
    ctx.update(REAL.get(flavour, REAL["double"]))  # the fixed flavour reads none of them
    env.filters["c_real"] = c_float if flavour == "float" else c_double
    files = {}
    for template, name in (("pzc_controller.h.j2", f"pzc_controller{suffix}.h"),
                           ("pzc_params.h.j2", f"pzc_params{suffix}.h"),
                           ("pzc_controller.c.j2", f"pzc_controller{suffix}.c")):
        files[name] = env.get_template(template).render(**ctx, file_name=name)
    return files


def generate(design: Design, out_dir: str | Path, flavours=FLAVOURS) -> list[Path]:
    """Render every flavour, then write them all (nothing is written if any fails).

    `design` is the typed `Design`.
    """
    design = _typed(design)
    rendered = {}
    for flavour in flavours:
        rendered.update(render(design, flavour))
    return write_files(rendered, out_dir)


def write_files(files: dict[str, str], out_dir: str | Path) -> list[Path]:
    """Write rendered {name: text} into out_dir (created if needed), in name order."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, text in sorted(files.items()):
        path = out / name
        path.write_text(text)
        paths.append(path)
    return paths
