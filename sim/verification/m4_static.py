"""Static path bounds of Cortex-M code: the shortest and longest instruction count of one call.

The control-flow graph is read from `arm-none-eabi-objdump -d` of a linked ELF, one node per
instruction: fall-through, branch targets (b, b<cond>, cbz, cbnz), returns (bx lr, pop/ldm
with pc, ldr pc from the stack) and calls (bl, whose callee's bounds are spliced in). Every
instruction counts once, an instruction of an IT block too (the core issues it whether its
condition holds or not). Code whose graph has a loop, recursion or an indirect branch (bx to
another register, blx, tbb/tbh, other writes to pc) has no bounds: StaticBoundsError.
"""
from __future__ import annotations

import re
import subprocess
from dataclasses import dataclass, replace
from pathlib import Path

OBJDUMP = "arm-none-eabi-objdump"


CONDITIONS = {"eq", "ne", "cs", "hs", "cc", "lo", "mi", "pl", "vs", "vc", "hi", "ls", "ge", "lt", "gt", "le", "al"}
LINE = re.compile(r"^\s*([0-9a-f]+):\t(\S+)(?:\t([^@;]*))?")
TARGET = re.compile(r"([0-9a-f]+) <")
RETURN = -1  # successor marker: the frame returns


class StaticBoundsError(ValueError):
    """Code without static path bounds: a loop, recursion or an indirect branch."""


@dataclass(frozen=True)
class Insn:
    """One disassembled instruction: successors in the frame, and the function it calls."""

    addr: int
    text: str
    succs: tuple[int, ...]
    call: int | None = None
    unsupported: str = ""
    it_covers: int = 0     # an IT instruction: how many instructions its block holds
    in_it: bool = False    # inside an IT block (reached only through its IT instruction)


def disassemble(elf: Path) -> dict[int, Insn]:
    """Address -> instruction of every instruction objdump decodes in the ELF.

    Parameters
    ----------
    elf : path
        A Cortex-M ELF.

    Returns
    -------
    dict
        Each instruction with its successors (fall-through, branch target, RETURN) and its
        call target (bl); indirect jumps and calls are marked unsupported.
    """
    listing = subprocess.run([OBJDUMP, "-d", "--no-show-raw-insn", str(elf)],
                             check=True, capture_output=True, text=True).stdout
    rows = [(int(m[1], 16), m[2], (m[3] or "").strip()) for m in map(LINE.match, listing.splitlines()) if m]
    insns, it_left = {}, 0
    for k, (addr, mnemonic, ops) in enumerate(rows):
        nxt = rows[k + 1][0] if k + 1 < len(rows) else None
        in_it = it_left > 0
        it_left -= in_it
        base = mnemonic.split(".")[0]
        covers = len(base) - 1 if re.fullmatch(r"it[te]{0,3}", base) else 0
        it_left += covers
        if in_it and base[-2:] in CONDITIONS:
            base = base[:-2]
        insn = _classify(addr, base, ops, nxt, in_it, f"{mnemonic} {ops}")
        insns[addr] = replace(insn, it_covers=covers, in_it=in_it)
    return insns


def _classify(addr: int, base: str, ops: str, nxt: int | None, conditional: bool, text: str) -> Insn:
    target = TARGET.search(ops)
    after = () if nxt is None else (nxt,)
    if base == "b" or (base[:1] == "b" and base[1:] in CONDITIONS):
        taken = (int(target[1], 16),)
        return Insn(addr, text, taken + after if (conditional or base != "b") else taken)
    if base in ("cbz", "cbnz"):
        return Insn(addr, text, (int(target[1], 16), *after))
    if base == "bl" and target:
        return Insn(addr, text, after, call=int(target[1], 16))
    returns = ((base == "bx" and ops == "lr")
               or (base in ("pop", "ldmia", "ldm") and "pc" in ops and (base == "pop" or ops.startswith("sp!")))
               or (base == "ldr" and re.fullmatch(r"pc,\[sp\],#\d+", ops.replace(" ", "")) is not None))
    if returns:
        return Insn(addr, text, (RETURN, *after) if conditional else (RETURN,))
    indirect = (base in ("bx", "blx", "bl", "tbb", "tbh")  # bx to another register, blx, bl without a target
                or (base in ("pop", "ldm", "ldmia") and "pc" in ops)
                or (ops.startswith("pc") and not base.startswith(("cmp", "cmn", "tst", "teq", "str"))))
    if indirect:
        return Insn(addr, text, (), unsupported=f"indirect branch at {addr:#x}: {text}")
    return Insn(addr, text, after)


def static_bounds(insns: dict[int, Insn], entry: int) -> tuple[int, int]:
    """Shortest and longest path, in instructions, from `entry` to its return, callees included.

    Parameters
    ----------
    insns : dict
        From `disassemble`.
    entry : int
        Address of the function.

    Returns
    -------
    tuple of int
        (shortest, longest) instruction counts of one call.

    Raises
    ------
    StaticBoundsError
        The code reached has a loop, recursion or an indirect branch.
    """
    return _Bounds(insns).of(entry, ())


class _Bounds:
    """Per-instruction (shortest, longest) paths to the frame's return, memoised."""

    def __init__(self, insns: dict[int, Insn]):
        self.insns, self.dist, self.calls = insns, {}, {}

    def of(self, entry: int, active: tuple[int, ...]) -> tuple[int, int]:
        if entry in active:
            raise StaticBoundsError(f"recursion through {entry:#x}")
        if entry not in self.calls:
            self._walk(entry, (*active, entry))
            self.calls[entry] = self.dist[entry]
        return self.calls[entry]

    def _insn(self, addr: int) -> Insn:
        if addr not in self.insns:
            raise StaticBoundsError(f"branch to {addr:#x}, not an instruction")
        insn = self.insns[addr]
        if insn.unsupported:
            raise StaticBoundsError(insn.unsupported)
        return insn

    def _walk(self, entry: int, active: tuple[int, ...]) -> None:
        """Depth first from `entry`; each instruction is finished after all its successors."""
        if entry in self.dist:
            return
        on_path = {entry}
        stack = [(entry, iter(self._insn(entry).succs))]
        while stack:
            addr, succs = stack[-1]
            for s in succs:
                if s == RETURN or s in self.dist:
                    continue
                if s in on_path:
                    raise StaticBoundsError(f"loop: {s:#x} ({self.insns[s].text}) is reached again from {addr:#x}")
                on_path.add(s)
                stack.append((s, iter(self._insn(s).succs)))
                break
            else:
                stack.pop()
                on_path.discard(addr)
                self.dist[addr] = self._finish(self.insns[addr], active)

    def _finish(self, insn: Insn, active: tuple[int, ...]) -> tuple[int, int]:
        lo = hi = 1
        if insn.call is not None:
            c_lo, c_hi = self.of(insn.call, active)
            lo, hi = lo + c_lo, hi + c_hi
        tails = [(0, 0) if s == RETURN else self.dist[s] for s in insn.succs]
        return lo + min(t[0] for t in tails), hi + max(t[1] for t in tails)
