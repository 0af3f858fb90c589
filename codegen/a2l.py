"""design.json + a linked ELF -> ASAM MCD-2 MC (A2L) description of the calibration blocks.

    python -m codegen.a2l design.json --elf image.elf -o pzc_controller.a2l
                          [--state-symbol pzc_stage] [--code-symbol pzc_dac_code]

The A2L (ASAP2 1.71, templates/pzc_controller.a2l.j2) describes, for a calibration tool
(ControlDesk, INCA, CANape):

- one CHARACTERISTIC (VALUE, SLONG) per field of the calibration blocks `pzc_smc_params` and
  `pzc_pid_params` (`generate.parameters`, struct order), named by its C access path, e.g.
  `pzc_smc_params.comp.play_r1`, with its address, a `SYMBOL_LINK` to the block's symbol and the
  field's offset (so a tool can re-read the addresses from the user's own ELF), as limits the
  range within which every proof of the step still holds, one field moving at a time
  (`design.calibration_limits`: no wrap, the 64-bit sums, the recursions' bounds, the clamps),
  READ_ONLY for a field no proof lets move, and a COMPU_METHOD per Q format: LINEAR, physical =
  raw * 2^-f;
- one MEASUREMENT per state word of an SMC state instance but `first` (the signal-flow table's
  words, `fixed_point.signal_flow.smc`: x, v, d = P_est, fe, u_prev, S, u, xp, vp, dp, each z[i]
  and any other block's, in their signal classes' formats, docs/fixed-point.md) and the last DAC
  code (UWORD, identity), at the addresses of the image's state and code symbols;
- the calibration section (`.pzc_calibration`) as a MEMORY_SEGMENT, and the design id (the
  start of the sha256 of design.json's canonical JSON, as the package's files carry it) as the
  EPK, so that a tool tells this design's image from another's;
- when the image has a working page (symbol `pzc_working`: both blocks in RAM, at the offsets
  they have in the section), the two-page scheme the ASAP2 way: the section is the reference
  page, `pzc_working` a second MEMORY_SEGMENT (the working page), and a CALIBRATION_METHOD
  "InCircuit2" whose CALIBRATION_HANDLE names the pointer the step reads its page through (the
  state's `next`, which `pzc_smc_select` sets) and the reference page it points into.

Rendering and reading the ELF are two steps: `read_addresses` takes the few numbers the text
needs from the ELF (symbol addresses from `.symtab`, the section header), `render_a2l` makes the
text from the design and those numbers alone. So the text is a pure function of its inputs
(same design and addresses, same bytes), can be rendered for an image one does not have (a
tool's own map file, a test's seeded fault), and member offsets come from the struct layout rule
(every field and state word is an int32_t, so member i is at 4 i), never from the ELF's DWARF:
the checker (sim/verification/a2l_check.py) reads the DWARF, and is an independent check of
both the rule and the addresses.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import math
import re
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from elftools.common.exceptions import ELFError
from elftools.elf.elffile import ELFFile

from codegen.fmu import _version
from codegen.generate import _environment, _typed, parameters
from design.calibration_limits import limits as proof_limits
from design.errors import CodegenError, run_cli
from design.pipeline import read_design
from design.typed import Design

ASAP2_VERSION = (1, 71)
CALIBRATION_SECTION = ".pzc_calibration"
BLOCKS = {"pzc_smc_params": "smc", "pzc_pid_params": "pid"}  # block symbol -> parameters() key
WORD_BYTES = 4  # every block field and state word is an int32_t


@dataclass(frozen=True)
class ImageAddresses:
    """What the A2L needs from a linked image: addresses of the symbols and the calibration section.

    Attributes
    ----------
    image : str
        The ELF's file name, for the A2L's comments.
    symbols : mapping of str to (int, int)
        Symbol name -> (address, size in bytes): the two blocks, the state and the code symbol.
    state_symbol, code_symbol : str
        The SMC state instance and the last-DAC-code variable the MEASUREMENTs describe.
    section_address, section_size : int
        The calibration section's address and size (its section header).
    little_endian : bool
        The image's byte order (MOD_COMMON BYTE_ORDER).
    epk_address : int or None
        Where the image holds the design id as a string (symbol `pzc_epk`, ADDR_EPK), if it does.
    working_address, working_size : int or None, int
        The working page (symbol `pzc_working`), if the image has one.
    pointer_bytes : int
        A pointer's size on the target (the ELF's class: 4 for ELF32).
    """

    image: str
    symbols: Mapping[str, tuple[int, int]]
    state_symbol: str = "pzc_stage"
    code_symbol: str = "pzc_dac_code"
    section_address: int = 0
    section_size: int = 0
    little_endian: bool = True
    epk_address: int | None = None
    working_address: int | None = None
    working_size: int = 0
    pointer_bytes: int = 4


EPK_SYMBOL = "pzc_epk"  # optional: a char array holding the design id (the reference image has it)
WORKING_SYMBOL = "pzc_working"  # optional: the working page, a copy of both blocks in RAM


def read_addresses(elf_path: str | Path, state_symbol: str = "pzc_stage", code_symbol: str = "pzc_dac_code") -> ImageAddresses:
    """Read the addresses the A2L needs from a linked ELF (its `.symtab` and section headers).

    Parameters
    ----------
    elf_path : str or Path
        The linked image (e.g. the reference Cortex-M4 image, or the user's own).
    state_symbol : str
        The `pzc_smc_state_t` instance whose signals become MEASUREMENTs.
    code_symbol : str
        The `uint16_t` holding the last DAC code.

    Returns
    -------
    ImageAddresses

    Raises
    ------
    CodegenError
        The file is missing or not an ELF, has no symbol table or no `.pzc_calibration`
        section, or lacks one of the symbols (named, with the ELF).
    """
    path = Path(elf_path)
    wanted = (*BLOCKS, state_symbol, code_symbol)
    try:
        with path.open("rb") as f:
            elf = ELFFile(f)
            symtab = elf.get_section_by_name(".symtab")
            if symtab is None:
                raise CodegenError(f"{path} has no symbol table (.symtab): link it without -s/--strip-all")
            symbols = {}
            for name in wanted:
                found = [s for s in (symtab.get_symbol_by_name(name) or []) if s["st_shndx"] != "SHN_UNDEF"]
                if not found:
                    raise CodegenError(f"symbol {name} is not defined in {path}")
                symbols[name] = (int(found[0]["st_value"]), int(found[0]["st_size"]))
            section = elf.get_section_by_name(CALIBRATION_SECTION)
            if section is None:
                raise CodegenError(f"{path} has no {CALIBRATION_SECTION} section: link with a script that keeps it "
                                   "(firmware_c/targets/cortex-m4/mps2_an386.ld)")
            epk, working = ([s for s in (symtab.get_symbol_by_name(name) or []) if s["st_shndx"] != "SHN_UNDEF"]
                            for name in (EPK_SYMBOL, WORKING_SYMBOL))
            return ImageAddresses(path.name, symbols, state_symbol, code_symbol, int(section["sh_addr"]),
                                  int(section["sh_size"]), elf.little_endian, int(epk[0]["st_value"]) if epk else None,
                                  int(working[0]["st_value"]) if working else None,
                                  int(working[0]["st_size"]) if working else 0, elf.elfclass // 8)
    except FileNotFoundError:
        raise CodegenError(f"no ELF file {path}") from None
    except ELFError as err:
        raise CodegenError(f"{path} is not an ELF file: {err}") from None


def design_id(design: Design) -> str:
    """The design id: the first 16 hex digits of the sha256 of design.json's canonical JSON, the
    id the package's files carry (codegen/package.py; tests/test_a2l.py checks they agree).

    Parameters
    ----------
    design : Design
        The typed design; the id is of its design.json content (`Design.to_dict`).

    Returns
    -------
    str
    """
    return hashlib.sha256(json.dumps(design.to_dict(), sort_keys=True, default=str).encode()).hexdigest()[:16]


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "_", text).strip("_") or "1"


def _a2l_string(text: str) -> str:
    """A string literal's content: no double quotes or backslashes (A2L escapes them awkwardly)."""
    return text.replace("\\", "/").replace('"', "'")


def _a2l_comment(text: str) -> str:
    """Text safe inside a /* */ comment."""
    return text.replace("*/", "* /")


def _conversion(frac_bits: int, unit: str) -> dict:
    """A COMPU_METHOD: LINEAR, physical = raw * 2^-frac_bits (+ 0), in `unit`."""
    decimals = max(0, math.ceil(frac_bits * math.log10(2)))  # enough to show one LSB
    name = f"CM_F{'m' if frac_bits < 0 else ''}{abs(frac_bits)}_{_slug(unit)}"
    return {"name": name, "frac_bits": frac_bits, "unit": unit, "factor": repr(2.0**-frac_bits),
            "format": f"%{decimals + 12}.{decimals}", "what": f"raw * 2^{-frac_bits} {unit}"}


def _limits(frac_bits: int, lo: int, hi: int) -> tuple[str, str]:
    return repr(lo * 2.0**-frac_bits), repr(hi * 2.0**-frac_bits)


def characteristics(design: Design, addresses: ImageAddresses) -> list[dict]:
    """The CHARACTERISTICs of both blocks, in struct order (offset = field index * 4).

    Parameters
    ----------
    design : Design
        The typed design the image was built from.
    addresses : ImageAddresses
        From `read_addresses`.

    Returns
    -------
    list of dict
        name, symbol, offset, address, value (the design's raw word), description, unit,
        conversion (a `_conversion` dict), lower, upper (physical), read_only, and `limit` (the
        `design.calibration_limits.FieldLimit`: raw ends and the proof that stops each).

    Raises
    ------
    CodegenError
        A block symbol whose size is not the design's block (the ELF is of another design).
    """
    typed = _typed(design)
    fp = typed.fixed_point
    params = parameters(typed, "fixed")
    out = []
    for symbol, law in BLOCKS.items():
        fields = [(f"comp.{p.name}", p) for p in params["compensator"]] + [(p.name, p) for p in params[law]]
        address, size = addresses.symbols[symbol]
        if size != WORD_BYTES * len(fields):
            raise CodegenError(f"{symbol} in {addresses.image} is {size} bytes, but the design's block has "
                               f"{len(fields)} int32 fields ({WORD_BYTES * len(fields)} bytes): the image is not of this design")
        ranges = proof_limits(typed, law, [p.name for _, p in fields])
        for index, (path, p) in enumerate(fields):
            limit = ranges[p.name]
            lower, upper = _limits(p.frac_bits, limit.lower, limit.upper)
            out.append({"name": f"{symbol}.{path}", "symbol": symbol, "offset": WORD_BYTES * index,
                        "address": address + WORD_BYTES * index, "value": int(p.value),
                        "description": _a2l_string(p.description), "unit": p.unit,
                        "conversion": _conversion(p.frac_bits, p.unit), "lower": lower, "upper": upper,
                        "read_only": limit.read_only, "limit": limit,
                        "below": _a2l_comment(limit.below), "above": _a2l_comment(limit.above)})
    return out


def measurements(design: Design, addresses: ImageAddresses) -> list[dict]:
    """The MEASUREMENTs: the SMC state's words after `first`, from the signal-flow table (offset =
    word index * 4: the struct's members are its words in export order), and the last DAC code.

    Parameters
    ----------
    design : Design
        The typed design the image was built from.
    addresses : ImageAddresses
        From `read_addresses`.

    Returns
    -------
    list of dict
        name, symbol, offset, address, datatype, description, unit, conversion, lower, upper.
    """
    fp = _typed(design).fixed_point
    state, _ = addresses.symbols[addresses.state_symbol]
    out = []
    for word in fp.signal_flow["smc"].words[1:]:  # word 0 is `first`
        unit = fp.class_units[word.klass]
        lower, upper = _limits(word.frac_bits, fp.word_min, fp.word_max)
        out.append({"name": f"{addresses.state_symbol}.{word.name}", "symbol": addresses.state_symbol,
                    "offset": WORD_BYTES * word.index, "address": state + WORD_BYTES * word.index, "datatype": "SLONG",
                    "description": f"{word.description} ({word.klass})", "unit": unit,
                    "conversion": _conversion(word.frac_bits, unit), "lower": lower, "upper": upper})
    code, _ = addresses.symbols[addresses.code_symbol]
    out.append({"name": addresses.code_symbol, "symbol": addresses.code_symbol, "offset": 0, "address": code,
                "datatype": "UWORD", "description": "the last DAC code (offset binary)", "unit": "code",
                "conversion": {"name": "CM_IDENTICAL", "identical": True, "unit": "code", "format": "%5.0",
                               "what": "the raw code"}, "lower": "0", "upper": "65535"})
    return out


def render_a2l(design: Design, addresses: ImageAddresses) -> str:
    """The A2L text from the design and the image's addresses (no file is read).

    Parameters
    ----------
    design : Design
        The typed design the image was built from (the id is of its design.json content).
    addresses : ImageAddresses
        From `read_addresses`, or made by hand for an image one has only the map of.

    Returns
    -------
    str
        ASAP2 1.71 text.
    """
    chars = characteristics(design, addresses)
    meas = measurements(design, addresses)
    conversions, taken = {}, {}  # (frac_bits, unit) -> the method; name -> its key
    for item in (*chars, *meas):
        cm = item["conversion"]
        key = (cm.get("frac_bits"), cm["unit"], cm.get("identical", False))
        if key not in conversions:
            base, n = cm["name"], 1
            while cm["name"] in taken:  # two units with one slug (m/s^2, m s^2): a suffix
                n += 1
                cm["name"] = f"{base}_{n}"
            taken[cm["name"]] = key
            conversions[key] = cm
        item["conversion"] = conversions[key]
    groups = {symbol: [c["name"] for c in chars if c["symbol"] == symbol] for symbol in BLOCKS}
    return _environment().get_template("pzc_controller.a2l.j2").render(
        version=ASAP2_VERSION, design_id=design_id(design), tool_version=_version(), addresses=addresses,
        section=CALIBRATION_SECTION, characteristics=chars, measurements=meas,
        conversions=sorted(conversions.values(), key=lambda c: c["name"]), groups=groups,
        page_pointer=_page_pointer(design, addresses))


def _page_pointer(design, addresses: ImageAddresses) -> int:
    """The address of the SMC state's `next` (the page its step reads): after the state's int32
    words (the signal-flow table's, `first` and the plays included), then the pointer `params`."""
    state, _ = addresses.symbols[addresses.state_symbol]
    words = _typed(design).fixed_point.signal_flow["smc"].n_words
    return state + WORD_BYTES * words + addresses.pointer_bytes


def write_a2l(design: Design, elf_path: str | Path, out: str | Path, state_symbol: str = "pzc_stage",
              code_symbol: str = "pzc_dac_code") -> Path:
    """Read the ELF's addresses, render, write `out`; nothing is written on an error.

    Parameters
    ----------
    design : Design
        The typed design the image was built from.
    elf_path : str or Path
        The linked image.
    out : str or Path
        The A2L file to write.
    state_symbol, code_symbol : str
        As `read_addresses`.

    Returns
    -------
    Path
        `out`.
    """
    text = render_a2l(design, read_addresses(elf_path, state_symbol, code_symbol))
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    return out


def main(argv=None, prog: str = "python -m codegen.a2l") -> int:
    """The command line (module docstring).

    Parameters
    ----------
    argv : list of str, optional
        Arguments (default: sys.argv[1:]).
    prog : str
        The program's name in usage and error lines (`<prog>: error: ...`).

    Returns
    -------
    int
        0 on success, 2 on an error (printed, naming the file, field or symbol).
    """
    parser = argparse.ArgumentParser(prog=prog, description="design.json + linked ELF -> A2L")
    parser.add_argument("design", help="design JSON the image was built from")
    parser.add_argument("--elf", required=True, help="linked ELF image holding pzc_smc_params and pzc_pid_params")
    parser.add_argument("-o", "--out", required=True, help="A2L file to write")
    parser.add_argument("--state-symbol", default="pzc_stage", help="the pzc_smc_state_t instance (default pzc_stage)")
    parser.add_argument("--code-symbol", default="pzc_dac_code", help="the uint16_t last DAC code (default pzc_dac_code)")
    args = parser.parse_args(argv)
    return run_cli(prog, lambda: print(write_a2l(read_design(args.design), args.elf, args.out, args.state_symbol,
                                                 args.code_symbol)))


if __name__ == "__main__":
    sys.exit(main())
