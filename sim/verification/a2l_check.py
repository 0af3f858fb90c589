"""An independent check of an A2L file against the linked ELF's DWARF and the design.

    python -m sim.verification.a2l_check pzc_controller.a2l --elf image.elf --design design.json

The A2L is parsed with pya2l (its ASAP2 grammar, not ours); every CHARACTERISTIC and MEASUREMENT
is then checked against what the image and the design say, each from its own source:

- address: the object's address is its symbol's (`.symtab`) plus the member's
  `DW_AT_data_member_location` in the DWARF (nested structs and arrays walked), and its
  SYMBOL_LINK names that symbol and that offset;
- datatype: the A2L datatype (a CHARACTERISTIC's through its RECORD_LAYOUT) has the byte size
  and signedness of the member's DWARF base type;
- conversion: a COMPU_METHOD physical = raw * 2^-f (LINEAR a = 2^-f, b = 0, or the same
  RAT_FUNC), f found from design.json by docs/fixed-point.md's rules (a term's Q = K 2^32 + R
  with coef_frac_bits: K has f - 32, R has f; a bias or clamp is in the dot's output format; a
  limit or threshold in its signal's class);
- limits: a MEASUREMENT's are its raw word's range times 2^-f; a CHARACTERISTIC's are the raw
  range within which every proof of the step holds with that field moved alone, recomputed
  here (sim/verification/proof_limits.py) and times 2^-f, and it is READ_ONLY exactly when that
  range is the design's value alone;
- value: the word the ELF holds at the member's address is the design's (the image is of it);
- coverage: every member of the blocks and of the state (but `first` and the block pointers)
  has exactly one object; the memory segment is the calibration section; the EPK is the design id,
  and the image holds it at ADDR_EPK;
- pages: when the image has a working page (`pzc_working`), it is the second memory segment,
  its every member at the offset from its start that the reference block's member has from the
  section's, and the CALIBRATION_METHOD "InCircuit2" handle is the state's `next` pointer (its
  DWARF address and size) and the section.

Nothing here comes from codegen: not the names of the fields' formats, not the layout rule. It
returns findings; an empty list is a pass.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import re
import sys
from dataclasses import dataclass
from pathlib import Path

from elftools.dwarf.enums import ENUM_DW_ATE
from elftools.elf.elffile import ELFFile
from pya2l.parser import A2lError, A2lParser

from design.errors import PzcError, run_cli
from sim.verification.proof_limits import broken, field_range

BLOCK_SYMBOLS = ("pzc_smc_params", "pzc_pid_params")
WORKING = "pzc_working"  # the working page: {smc, pid}, the reference page's blocks in RAM
SECTION = ".pzc_calibration"
INT32 = (-(2**31), 2**31 - 1)
# ASAP2 datatypes: (bytes, signed or float).
DATATYPES = {"UBYTE": (1, "unsigned"), "SBYTE": (1, "signed"), "UWORD": (2, "unsigned"), "SWORD": (2, "signed"),
             "ULONG": (4, "unsigned"), "SLONG": (4, "signed"), "A_UINT64": (8, "unsigned"), "A_INT64": (8, "signed"),
             "FLOAT32_IEEE": (4, "float"), "FLOAT64_IEEE": (8, "float")}
ATE_NAMES = {value: name for name, value in ENUM_DW_ATE.items()}
ENCODINGS = {"DW_ATE_signed": "signed", "DW_ATE_signed_char": "signed", "DW_ATE_unsigned": "unsigned",
             "DW_ATE_unsigned_char": "unsigned", "DW_ATE_boolean": "unsigned", "DW_ATE_float": "float"}


@dataclass(frozen=True)
class Finding:
    """One disagreement: the A2L object, which check failed, and what each side says.

    Attributes
    ----------
    name : str
        The A2L object (a CHARACTERISTIC's or MEASUREMENT's name, or the module's part).
    check : str
        address, symbol_link, datatype, conversion, limits, read_only, value, coverage, segment, epk,
        byte_order.
    message : str
        Both sides, in words.
    """

    name: str
    check: str
    message: str

    def __str__(self) -> str:
        return f"{self.name}: {self.check}: {self.message}"


@dataclass(frozen=True)
class Member:
    """A leaf of a variable's DWARF type: offset from the variable, byte size, encoding."""

    offset: int
    size: int
    encoding: str  # signed, unsigned, float, pointer


def _strip(die):
    """Follow typedefs and qualifiers to the type itself."""
    while die.tag in ("DW_TAG_typedef", "DW_TAG_const_type", "DW_TAG_volatile_type", "DW_TAG_restrict_type"):
        die = die.get_DIE_from_attribute("DW_AT_type")
    return die


def _leaves(die, path: str, offset: int, out: dict) -> None:
    die = _strip(die)
    if die.tag == "DW_TAG_structure_type":
        for child in die.iter_children():
            if child.tag != "DW_TAG_member":
                continue
            location = child.attributes["DW_AT_data_member_location"].value
            if not isinstance(location, int):
                raise ValueError(f"{path}.{child.attributes['DW_AT_name'].value.decode()}: member location is "
                                 "a DWARF expression, not a constant")
            _leaves(child.get_DIE_from_attribute("DW_AT_type"), f"{path}.{child.attributes['DW_AT_name'].value.decode()}",
                    offset + location, out)
    elif die.tag == "DW_TAG_array_type":
        element = die.get_DIE_from_attribute("DW_AT_type")
        size = _byte_size(element)
        for i in range(_count(die)):
            _leaves(element, f"{path}[{i}]", offset + i * size, out)
    elif die.tag == "DW_TAG_pointer_type":
        out[path] = Member(offset, die.attributes["DW_AT_byte_size"].value, "pointer")
    elif die.tag == "DW_TAG_base_type":
        encoding = ENCODINGS.get(ATE_NAMES.get(die.attributes["DW_AT_encoding"].value), "other")
        out[path] = Member(offset, die.attributes["DW_AT_byte_size"].value, encoding)
    else:
        out[path] = Member(offset, _byte_size(die), die.tag)


def _count(array) -> int:
    """Elements of a one-dimensional DWARF array type (DW_AT_count or DW_AT_upper_bound + 1)."""
    subrange = next(c for c in array.iter_children() if c.tag == "DW_TAG_subrange_type")
    if "DW_AT_count" in subrange.attributes:
        return subrange.attributes["DW_AT_count"].value
    return subrange.attributes["DW_AT_upper_bound"].value + 1


def _byte_size(die) -> int:
    die = _strip(die)
    if "DW_AT_byte_size" in die.attributes:
        return die.attributes["DW_AT_byte_size"].value
    if die.tag == "DW_TAG_array_type":
        return _count(die) * _byte_size(die.get_DIE_from_attribute("DW_AT_type"))
    raise ValueError(f"no byte size for {die.tag}")


@dataclass
class Image:
    """What the checker reads from the ELF: symbols, the members of the variables asked for
    (from DWARF), the calibration section and the byte order."""

    symbols: dict          # name -> address
    members: dict          # variable name -> {path: Member}
    section: tuple | None  # (address, size, bytes) of .pzc_calibration
    little_endian: bool
    loaded: tuple = ()     # (address, bytes) of every section the image loads with contents

    def read(self, address: int, size: int) -> bytes | None:
        """`size` bytes of the image at `address`, or None outside its loaded sections."""
        for start, data in self.loaded:
            if start <= address and address + size <= start + len(data):
                return data[address - start:address - start + size]
        return None

    def word(self, address: int, size: int, signed: bool) -> int | None:
        """The initial value at `address` in the calibration section, or None outside it."""
        if self.section is None:
            return None
        start, length, data = self.section
        if not start <= address <= start + length - size:
            return None
        return int.from_bytes(data[address - start:address - start + size], "little" if self.little_endian else "big",
                              signed=signed)


def read_image(elf_path: str | Path, variables) -> Image:
    """Symbols, DWARF members of `variables`, the calibration section of a linked ELF.

    Parameters
    ----------
    elf_path : str or Path
        Linked with -g.
    variables : iterable of str
        The variables whose DWARF types to flatten (paths like ``pzc_stage.z[3]``).

    Returns
    -------
    Image
    """
    wanted = set(variables)
    with open(elf_path, "rb") as f:
        elf = ELFFile(f)
        symtab = elf.get_section_by_name(".symtab")
        symbols = {s.name: int(s["st_value"]) for s in symtab.iter_symbols()
                   if s.name and s["st_shndx"] != "SHN_UNDEF" and s["st_info"]["type"] == "STT_OBJECT"}
        members = {}
        if elf.has_dwarf_info():
            for cu in elf.get_dwarf_info().iter_CUs():
                for die in cu.get_top_DIE().iter_children():
                    if die.tag != "DW_TAG_variable" or "DW_AT_name" not in die.attributes:
                        continue
                    name = die.attributes["DW_AT_name"].value.decode()
                    if name in wanted and name not in members and "DW_AT_type" in die.attributes:
                        leaves = {}
                        _leaves(die.get_DIE_from_attribute("DW_AT_type"), name, 0, leaves)
                        members[name] = leaves
        sec = elf.get_section_by_name(SECTION)
        section = (int(sec["sh_addr"]), int(sec["sh_size"]), sec.data()) if sec is not None else None
        loaded = tuple((int(s["sh_addr"]), s.data()) for s in elf.iter_sections()
                       if s["sh_type"] == "SHT_PROGBITS" and s["sh_flags"] & 0x2)  # SHF_ALLOC
        return Image(symbols, members, section, elf.little_endian, loaded)


def design_id(design: dict) -> str:
    """sha256 of the design's canonical JSON (sorted keys), first 16 hex digits."""
    return hashlib.sha256(json.dumps(design, sort_keys=True, default=str).encode()).hexdigest()[:16]


def field_format(fp: dict, field: str) -> tuple[int, tuple[int, int], int]:
    """(fractional bits, raw range, design value) of a calibration-block field, from design.json.

    docs/fixed-point.md: a normal-form term's Q = K 2^32 + R (R in [-2^31, 2^31)) with
    coef_frac_bits f stands for Q 2^-f, so K's LSB is 2^(32-f) and R's 2^-f; a dot's bias and
    clamp are in its output's format; play_r, deadzone_d are class normalised; u_min/max, x_app
    and the references' ends are in the class of the signal they bound. K, R and a bias are
    int32 words; a value of a signal class lies in the W-bit word.

    Parameters
    ----------
    fp : dict
        design.json's fixed_point.
    field : str
        The C field name (the last part of the object's name).

    Returns
    -------
    tuple
        (frac_bits, (raw_min, raw_max), raw value in the design).

    Raises
    ------
    KeyError
        A field these rules do not know.
    """
    word = (fp["word_min"], fp["word_max"])
    f, c, sc = fp["formats"], fp["constants"], fp["signal_class"]
    m = re.fullmatch(r"(play_r|deadzone_d)(\d+)", field)
    if m:
        return f["normalised"], word, c[m[1]][int(m[2])]
    if field in ("u_min", "u_max", "x_app_min", "x_app_max"):
        return f[sc[field.rsplit("_", 1)[0]]], word, c[field]
    m = re.fullmatch(r"(xd|vd|ad)_(min|max)", field)
    if m and fp.get("reference_clamp"):
        return f[sc[m[1]]], word, fp["reference_clamp"][m[1]][0 if m[2] == "min" else 1]
    for dot_name in sorted(fp["dots"], key=len, reverse=True):
        m = re.fullmatch(re.escape(dot_name) + r"_(bias|lo|hi|k\d+|r\d+)", field)
        if not m:
            continue
        dot = fp["dots"][dot_name]
        if m[1] == "bias":
            return dot["out_frac_bits"], INT32, dot["bias"]
        if m[1] in ("lo", "hi"):
            return dot["out_frac_bits"], word, dot["clamp"][0 if m[1] == "lo" else 1]
        term = dot["terms"][int(m[1][1:])]
        whole = (term["coef"] + 2**31) // 2**32  # R in [-2^31, 2^31)
        if m[1][0] == "k":
            return term["coef_frac_bits"] - 32, INT32, whole
        return term["coef_frac_bits"], INT32, term["coef"] - whole * 2**32
    raise KeyError(field)


_RANGES: dict = {}  # (design id, law, field) -> raw range: the same design is checked many times


def proof_range(design: dict, law: str, field: str) -> tuple[int, int]:
    """The raw range of a field of `law`'s block within which every proof holds (proof_limits),
    remembered per design id.

    Parameters
    ----------
    design : dict
        design.json's dict.
    law : str
        "smc" (pzc_smc_params) or "pid" (pzc_pid_params).
    field : str
        The field's C name.

    Returns
    -------
    tuple of int
        (lowest, highest) raw value.
    """
    key = (design_id(design), law, field)
    if key not in _RANGES:
        fp = json.loads(json.dumps(design["fixed_point"]))  # a copy the search may change
        values, failing = broken(fp, law)
        if failing:
            raise PzcError(f"the design's own {law} step breaks {failing[0]}")
        _RANGES[key] = field_range(fp, law, field, values)
    return _RANGES[key]


def signal_format(fp: dict, member: str) -> int:
    """Fractional bits of a state member (``x``, ``z[3]``): its signal's class (signal_class)."""
    m = re.fullmatch(r"z\[(\d+)\]", member)
    return fp["formats"][fp["signal_class"][f"z{m[1]}" if m else member]]


def _split(name: str) -> tuple[str, str]:
    """'pzc_smc_params.comp.play_r1' -> ('pzc_smc_params', 'comp.play_r1'); 'pzc_dac_code' -> (it, '')."""
    m = re.match(r"[A-Za-z_][A-Za-z0-9_]*", name)
    return m[0], name[m.end():].lstrip(".")


def _factor(compu) -> tuple[float, float] | None:
    """(a, b) of physical = a raw + b, from LINEAR, RAT_FUNC (a linear one) or IDENTICAL."""
    kind = compu.ConversionType
    if kind == "IDENTICAL":
        return 1.0, 0.0
    if kind == "LINEAR":
        return compu.COEFFS_LINEAR.A.Value, compu.COEFFS_LINEAR.B.Value
    if kind == "RAT_FUNC":  # raw = (a p^2 + b p + c) / (d p^2 + e p + f)
        k = compu.COEFFS
        if k.A.Value == 0 and k.D.Value == 0 and k.E.Value == 0 and k.B.Value != 0:
            return k.F.Value / k.B.Value, -k.C.Value / k.B.Value
    return None


def parse(text: str):
    """The A2L's MODULE as pya2l parses it (A2lError on a syntax error)."""
    with A2lParser() as parser:
        tree = parser.tree_from_a2l(text.encode(), enforce_version_check=True)
    return tree.PROJECT.MODULE[0]


def check(a2l_text: str, elf_path: str | Path, design: dict, state_symbol: str = "pzc_stage",
          code_symbol: str = "pzc_dac_code") -> list[Finding]:
    """Every CHARACTERISTIC and MEASUREMENT of the A2L against the ELF's DWARF and the design.

    Parameters
    ----------
    a2l_text : str
        The A2L file's text.
    elf_path : str or Path
        The image it describes, linked with -g.
    design : dict
        design.json's dict, which the image was built from.
    state_symbol, code_symbol : str
        The SMC state instance and the last-DAC-code variable the MEASUREMENTs should cover.

    Returns
    -------
    list of Finding
        Empty when everything agrees.
    """
    fp = design["fixed_point"]
    module = parse(a2l_text)
    image = read_image(elf_path, (*BLOCK_SYMBOLS, state_symbol, code_symbol, WORKING))
    findings: list[Finding] = []
    add = lambda name, what, message: findings.append(Finding(name, what, message))  # noqa: E731
    compu = {c.Name.Value: c for c in module.COMPU_METHOD}
    layouts = {r.Name.Value: r for r in module.RECORD_LAYOUT}

    def common(name, address, link, datatype, conversion, lower, upper, expect_bits, raw_range, why="the raw range"):
        """The checks a CHARACTERISTIC and a MEASUREMENT share; (member, its ELF address), or None."""
        symbol, path = _split(name)
        member = image.members.get(symbol, {}).get(name)
        if symbol not in image.symbols or member is None:
            add(name, "coverage", f"no variable {name} in the ELF's symbols and DWARF")
            return None
        expected = image.symbols[symbol] + member.offset
        if address != expected:
            add(name, "address", f"A2L 0x{address:X}, ELF 0x{expected:X} ({symbol} 0x{image.symbols[symbol]:X} "
                                 f"+ DWARF offset {member.offset})")
        if link is None or link.SymbolName.Value != symbol or link.Offset.Value != member.offset:
            got = "none" if link is None else f"{link.SymbolName.Value!r} + {link.Offset.Value}"
            add(name, "symbol_link", f"A2L {got}, ELF {symbol!r} + {member.offset}")
        size, kind = DATATYPES.get(datatype, (None, None))
        if (size, kind) != (member.size, member.encoding):
            add(name, "datatype", f"A2L {datatype} ({size} bytes, {kind}), DWARF {member.size} bytes, {member.encoding}")
        method = compu.get(conversion)
        factor = _factor(method) if method is not None else None
        want = 2.0**-expect_bits
        if method is None:  # pya2l does not resolve references: a dangling name parses
            add(name, "conversion", f"A2L names COMPU_METHOD {conversion}, which the file does not define")
        elif factor != (want, 0.0):
            add(name, "conversion", f"A2L {conversion} gives (a, b) = {factor}, the design's format is "
                                    f"2^-{expect_bits} = {want!r}, b = 0")
        limits = (raw_range[0] * want, raw_range[1] * want)
        if (lower, upper) != limits:
            add(name, "limits", f"A2L [{lower!r}, {upper!r}], {why} {list(raw_range)} * 2^-{expect_bits} "
                                f"is [{limits[0]!r}, {limits[1]!r}]")
        return member, expected

    seen = set()
    for c in module.CHARACTERISTIC:
        name = c.Name.Value
        seen.add(name)
        if c.Type != "VALUE":
            add(name, "datatype", f"A2L type {c.Type}, expected VALUE")
        layout = layouts.get(c.Deposit.Value)
        datatype = layout.FNC_VALUES.DataType.Value if layout is not None else f"(no RECORD_LAYOUT {c.Deposit.Value})"
        _, path = _split(name)
        try:
            bits, raw_range, value = field_format(fp, path.rsplit(".", 1)[-1])
        except KeyError:
            add(name, "coverage", f"{path} is no field the design's rules know")
            continue
        link = c.SYMBOL_LINK if not c.SYMBOL_LINK.is_none else None
        symbol = _split(name)[0]
        law = "smc" if symbol == "pzc_smc_params" else "pid"
        proven = proof_range(design, law, path.rsplit(".", 1)[-1]) if symbol in BLOCK_SYMBOLS else raw_range
        found = common(name, c.Address.Value, link, datatype, c.Conversion.Value, c.LowerLimit.Value,
                       c.UpperLimit.Value, bits, proven, "the range every proof holds in")
        if (proven[0] == proven[1]) != (not c.READ_ONLY.is_none):
            add(name, "read_only", f"A2L {'READ_ONLY' if not c.READ_ONLY.is_none else 'writable'}, but the proofs "
                                   f"{'let it not move' if proven[0] == proven[1] else f'allow {list(proven)}'}")
        if found is not None:  # the image's word, at the member's own address: is the image of this design?
            member, address = found
            held = image.word(address, member.size, member.encoding == "signed")
            if held != value:
                add(name, "value", f"the ELF holds {held} at 0x{address:X}, the design's word is {value}")
    for m in module.MEASUREMENT:
        name = m.Name.Value
        seen.add(name)
        symbol, path = _split(name)
        if symbol == code_symbol and not path:
            bits, raw_range = 0, (0, 2**16 - 1)
        else:
            try:
                bits, raw_range = signal_format(fp, path), (fp["word_min"], fp["word_max"])
            except KeyError:
                add(name, "coverage", f"{path} is no signal of the design")
                continue
        address = m.ECU_ADDRESS.Address.Value if not m.ECU_ADDRESS.is_none else None
        link = m.SYMBOL_LINK if not m.SYMBOL_LINK.is_none else None
        common(name, address, link, m.DataType.Value, m.Conversion.Value, m.LowerLimit.Value, m.UpperLimit.Value,
               bits, raw_range)
    # Coverage: every member of the blocks and the state has an object (not `first` nor the block pointer).
    for symbol in (*BLOCK_SYMBOLS, state_symbol, code_symbol):
        if symbol not in image.members:
            add(symbol, "coverage", f"no DWARF variable {symbol} in {Path(elf_path).name}")
            continue
        for path, member in image.members[symbol].items():
            if path == f"{state_symbol}.first" or member.encoding == "pointer":
                continue
            if path not in seen:
                add(path, "coverage", f"the ELF's {path} (offset {member.offset}) has no A2L object")
    # The module: calibration segment, EPK, byte order.
    segments = [s for s in module.MOD_PAR.MEMORY_SEGMENT]
    if image.section is None:
        add("MOD_PAR", "segment", f"the ELF has no {SECTION} section")
    else:
        expected = [image.section[:2]] + ([(image.symbols[WORKING], _extent(image.members[WORKING]))]
                                          if WORKING in image.members else [])
        if [(s.Address.Value, s.Size.Value) for s in segments] != expected:
            add("MOD_PAR", "segment", f"A2L segments {[(hex(s.Address.Value), s.Size.Value) for s in segments]}, "
                                      f"ELF {[(hex(a), n) for a, n in expected]} ({SECTION}, then {WORKING} if any)")
        if WORKING in image.members:
            _check_pages(module, image, state_symbol, add)
    epk = module.MOD_PAR.EPK.Identifier.Value
    if epk != design_id(design):
        add("MOD_PAR", "epk", f"A2L EPK {epk!r}, design id {design_id(design)!r}")
    for where in module.MOD_PAR.ADDR_EPK:  # the image holds the id there, as a C string
        held = image.read(where.Address.Value, len(epk) + 1)
        if held != epk.encode() + b"\0":
            add("MOD_PAR", "epk", f"ADDR_EPK 0x{where.Address.Value:X} holds {held!r}, the A2L's EPK is {epk!r}")
    order = module.MOD_COMMON.BYTE_ORDER.ByteOrder
    if order != ("MSB_LAST" if image.little_endian else "MSB_FIRST"):
        add("MOD_COMMON", "byte_order", f"A2L {order}, the ELF is {'little' if image.little_endian else 'big'}-endian")
    return findings


def _extent(members: dict) -> int:
    """Bytes from a variable's start to the end of its last member."""
    return max(m.offset + m.size for m in members.values())


def _check_pages(module, image: Image, state_symbol: str, add) -> None:
    """The working page mirrors the reference page, and the InCircuit2 handle is the state's
    page pointer and the section (module docstring, pages)."""
    start = image.section[0]
    for path, member in image.members[WORKING].items():
        law, rest = path.split(".", 2)[1:]
        reference = f"pzc_{law}_params.{rest}"
        held = image.members.get(f"pzc_{law}_params", {}).get(reference)
        if held is None or image.symbols[f"pzc_{law}_params"] + held.offset - start != member.offset:
            add(path, "pages", f"the working page's {path} (offset {member.offset}) is not at {reference}'s offset "
                               "in the reference page")
    pointer = image.members.get(state_symbol, {}).get(f"{state_symbol}.next")
    if pointer is None:
        add("MOD_PAR", "pages", f"the ELF's {state_symbol} has no member next (the page pointer)")
        return
    want = [image.symbols[state_symbol] + pointer.offset, pointer.size, pointer.size, *image.section[:2]]
    methods = [(m.Method.Value, [h.Value for h in handle.Handle]) for m in module.MOD_PAR.CALIBRATION_METHOD
               for handle in m.CALIBRATION_HANDLE]
    if methods != [("InCircuit2", want)]:
        add("MOD_PAR", "pages", f"A2L calibration methods {methods}, the ELF's page pointer and section give "
                                f"[('InCircuit2', {want})]")


def main(argv=None, prog: str = "python -m sim.verification.a2l_check") -> int:
    """The command line (module docstring): prints the findings.

    Parameters
    ----------
    argv : list of str, optional
        Arguments (default: sys.argv[1:]).
    prog : str
        The program's name in usage and error lines (`<prog>: error: ...`, design.errors.run_cli).

    Returns
    -------
    int
        0 if nothing was found, 1 on findings, 2 on an unreadable or unparsable file.
    """
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n")[0])
    parser.add_argument("a2l")
    parser.add_argument("--elf", required=True)
    parser.add_argument("--design", required=True)
    parser.add_argument("--state-symbol", default="pzc_stage")
    parser.add_argument("--code-symbol", default="pzc_dac_code")
    args = parser.parse_args(argv)
    return run_cli(prog, lambda: _check_command(args))


def _check_command(args) -> int:
    try:
        findings = check(Path(args.a2l).read_text(), args.elf, json.loads(Path(args.design).read_text()),
                         args.state_symbol, args.code_symbol)
    except A2lError as err:
        raise PzcError(f"{args.a2l} does not parse: {err}") from None
    except OSError as err:
        raise PzcError(f"{err.filename}: cannot read: {err.strerror}") from None
    for finding in findings:
        print(finding)
    print(f"{args.a2l}: {len(findings)} finding(s)")
    return 1 if findings else 0


if __name__ == "__main__":
    sys.exit(main())
