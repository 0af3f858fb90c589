"""design.json -> C99 sources, through the Jinja2 templates in codegen/templates/.

Two flavours from the same templates: `fixed` (the Q-format integer step of
docs/fixed-point.md) and `double` (the same law in double precision, for targets with an FPU).
Everything is rendered in memory and checked before a single file is written, so a bad design
leaves no C behind. The output depends only on the design: same design, same bytes.
"""
from __future__ import annotations

import math
from pathlib import Path

import jinja2

from design.errors import CodegenError, ModelError
from design.pi_model import PIModel

TEMPLATES = Path(__file__).parent / "templates"
FLAVOURS = ("fixed", "double")
INT64_MAX = 2**63 - 1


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


def q_comment(value: float, frac_bits: int, word_bits: int) -> str:
    return f"{value:.9g} in Q{word_bits - 1 - frac_bits}.{frac_bits}"


def _require(design: dict, path: str):
    node = design
    for key in path.split("."):
        if not isinstance(node, dict) or key not in node:
            raise CodegenError(f"design is missing '{path}'")
        node = node[key]
    return node


def validate(design: dict) -> None:
    """Refuse designs that cannot give correct C: missing fields, overflowing numbers, bad PI tables."""
    for path in ("schema", "sample_time_s", "stage.k", "smc.phi", "observer.Ad", "pi_model", "converters.dac.bits",
                 "fixed_point.word_bits", "fixed_point.dots", "fixed_point.constants", "fixed_point.formats"):
        _require(design, path)
    try:
        PIModel.from_dict(design["pi_model"])
    except ModelError as err:
        raise CodegenError(f"pi_model: {err}") from None
    fp = design["fixed_point"]
    word = fp["word_bits"]
    if not isinstance(word, int) or not 8 <= word <= 32:
        raise CodegenError(f"fixed_point.word_bits must be an integer in 8..32, got {word!r}")
    lo, hi = -(2 ** (word - 1)), 2 ** (word - 1) - 1
    for name, dot in fp["dots"].items():
        for key in ("out", "bias", "terms", "out_word_bits"):
            if key not in dot:
                raise CodegenError(f"fixed_point.dots.{name} is missing '{key}'")
        if not isinstance(dot["bias"], int) or abs(dot["bias"]) > INT64_MAX:
            raise CodegenError(f"fixed_point.dots.{name}.bias {dot['bias']!r} does not fit int64")
        for i, term in enumerate(dot["terms"]):
            where = f"fixed_point.dots.{name}.terms[{i}]"
            coef, shift = term.get("coef"), term.get("shift")
            if not isinstance(coef, int) or not lo <= coef <= hi:
                raise CodegenError(f"{where}.coef {coef!r} does not fit the {word}-bit word")
            if not isinstance(shift, int) or not -62 <= shift <= 62:
                raise CodegenError(f"{where}.shift {shift!r} is outside -62..62: the product would overflow int64")
        if "clamp" in dot and not (isinstance(dot["clamp"], list) and len(dot["clamp"]) == 2 and dot["clamp"][0] <= dot["clamp"][1]):
            raise CodegenError(f"fixed_point.dots.{name}.clamp must be [lo, hi] with lo <= hi")
    n_play = len(design["pi_model"]["inverse"]["play"]["r"])
    deadzone_sides(design)  # raises on an undeclared or inconsistent branch
    consts = fp["constants"]
    if len(consts.get("play_r", [])) != n_play:
        raise CodegenError(f"fixed_point.constants.play_r must have {n_play} entries (one per play operator)")
    for key, value in consts.items():
        values = value if isinstance(value, list) else [value]
        if any(not isinstance(v, int) or abs(v) > 2**31 for v in values):
            raise CodegenError(f"fixed_point.constants.{key} {value!r} does not fit int32")


def deadzone_sides(design: dict) -> list[int]:
    """The branch of each inverse dead-zone feature (docs/fixed-point.md, Compensator): +1 for
    max(sub(yn, d'_j), 0), -1 for min(sub(yn, d'_j), 0), 0 for yn itself.

    One declared fact for the firmware and the bit-true model: `fixed_point.deadzone_side`, or,
    in a design that does not carry it, the sign of the real threshold
    `fixed_point.constants_real.deadzone_d[j]`. Not the sign of the quantised threshold: a
    small threshold that rounds to 0 is still a one-sided feature (the float model's meaning).
    Checked against the quantised thresholds (a side's threshold may round to 0, never across
    it) and against the PI inverse table the float compensator reads.
    """
    fp = design["fixed_point"]
    real_inv = design["pi_model"]["inverse"]["deadzone"]["d"]
    if "deadzone_side" in fp:
        where, sides = "fixed_point.deadzone_side", fp["deadzone_side"]
    else:
        real = fp.get("constants_real", {}).get("deadzone_d")
        if not isinstance(real, list) or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in real):
            raise CodegenError("design has neither fixed_point.deadzone_side nor a numeric "
                               "fixed_point.constants_real.deadzone_d: the dead-zone branches are undeclared")
        where, sides = "fixed_point.constants_real.deadzone_d (sign)", [(v > 0) - (v < 0) for v in real]
    quantised = fp["constants"].get("deadzone_d", [])
    if not isinstance(sides, list) or len(sides) != len(real_inv) or len(quantised) != len(real_inv):
        raise CodegenError(f"{where} and fixed_point.constants.deadzone_d must have {len(real_inv)} entries "
                           "(one per inverse dead-zone feature)")
    for j, (side, q, real) in enumerate(zip(sides, quantised, real_inv)):
        if isinstance(side, bool) or side not in (-1, 0, 1):
            raise CodegenError(f"{where}[{j}] is {side!r}; a side is -1, 0 or +1")
        if not isinstance(q, int) or (side == 0 and q != 0) or side * q < 0:
            raise CodegenError(f"{where}[{j}] = {side:+d} but fixed_point.constants.deadzone_d[{j}] is {q!r}")
        if side != (real > 0) - (real < 0):
            raise CodegenError(f"{where}[{j}] = {side:+d} disagrees with pi_model.inverse.deadzone.d[{j}] = {real!r}")
    return [int(side) for side in sides]


def _modular_form(dot: dict) -> dict:
    """Whether a dot may be summed modulo 2^64 (pzc_term_u64) and the start value if so.

    Allowed when every shift is in 0..62 and |bias| + sum_i (2^(62 - sh_i) + 1) < 2^63: every
    signal and coefficient is a 32-bit word, so |rounded term| <= 2^(62 - sh_i), and the true
    sum cannot overflow int64 for any input; the 64-bit saturation then never acts, and the
    cheaper modular sum gives the same bits.
    """
    shifts = [t["shift"] for t in dot["terms"]]
    if any(not 0 <= sh <= 62 for sh in shifts):
        return {"modular": False}
    # A term 1.0 * s in the output's own format is s itself: added without a multiply.
    identity = [t["coef"] == 2 ** t["coef_frac_bits"] and t["shift"] == t["coef_frac_bits"] for t in dot["terms"]]
    bound = abs(dot["bias"]) + sum(2**31 if ident else 2 ** (62 - sh) + 1 for sh, ident in zip(shifts, identity))
    if bound >= 2**63:
        return {"modular": False}
    start = (dot["bias"] - sum(2 ** (62 - sh) for sh, ident in zip(shifts, identity) if not ident)) % 2**64
    return {"modular": True, "start_u64": start, "identity": identity}


def _environment() -> jinja2.Environment:
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(str(TEMPLATES)), undefined=jinja2.StrictUndefined,
                             keep_trailing_newline=True, trim_blocks=True, lstrip_blocks=True)
    env.filters["c_int"] = c_int
    env.filters["c_int64"] = lambda v: c_int(v, 64)
    env.filters["c_double"] = c_double
    return env


def context(design: dict, flavour: str) -> dict:
    fp = design["fixed_point"]
    inv = design["pi_model"]["inverse"]
    word = fp["word_bits"]
    dots = {}
    for name, dot in fp["dots"].items():
        terms = []
        for i, t in enumerate(dot["terms"]):
            terms.append({**t, "macro": f"PZC_{name.upper()}_C{i}", "shift_macro": f"PZC_{name.upper()}_SH{i}",
                          "comment": q_comment(t["value"], t["coef_frac_bits"], word)})
        dots[name] = {**dot, "name": name, "terms": terms, "macro": f"PZC_{name.upper()}", **_modular_form(dot)}
    return {
        "design": design, "fp": fp, "dots": dots, "consts": fp["constants"], "flavour": flavour,
        "word_bits": word, "n_play": len(inv["play"]["r"]), "n_deadzone": len(inv["deadzone"]["d"]),
        "formats": fp["formats"], "signal_class": fp["signal_class"],
        "deadzone_side": deadzone_sides(design), "play_r_real": inv["play"]["r"],
        "dz_args": {f"dz{j}": f"dz{j}" for j in range(len(inv["deadzone"]["d"]))},
        "z_args": {f"z{i}": f"z[{i}]" for i in range(len(inv["play"]["r"]))},
    }


def render(design: dict, flavour: str = "fixed") -> dict[str, str]:
    """{file name: text} of one flavour; raises CodegenError before anything is written."""
    if flavour not in FLAVOURS:
        raise CodegenError(f"flavour must be one of {FLAVOURS}, got {flavour!r}")
    validate(design)
    env = _environment()
    ctx = context(design, flavour)
    suffix = "" if flavour == "fixed" else "_f64"
    ctx["suffix"] = suffix
    files = {}
    for template, name in (("pzc_controller.h.j2", f"pzc_controller{suffix}.h"),
                           ("pzc_params.h.j2", f"pzc_params{suffix}.h"),
                           ("pzc_controller.c.j2", f"pzc_controller{suffix}.c")):
        files[name] = env.get_template(template).render(**ctx, file_name=name)
    return files


def generate(design: dict, out_dir: str | Path, flavours=("fixed", "double")) -> list[Path]:
    """Render every flavour, then write them all (nothing is written if any fails)."""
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
