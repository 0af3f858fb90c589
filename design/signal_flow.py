"""The signal-flow table: each law's blocks in step order, with their state words.

A block is a stretch of a law's step (docs/fixed-point.md): the signals it reads and writes,
the state words it keeps, the dots it evaluates (by name: their formats, coefficients and
proofs are in `fixed_point.dots` and `fixed_point.recursions`) and the calibration constants
it reads besides its dots' own fields. The fixed-point design declares each block once, beside
its range analysis (`design.fixed_point`, `FixedDesigner.block`), and design.json carries the
table as `fixed_point.signal_flow`. Codegen (the state struct, its word counts and X-macro
tables, `export_words`, the calibration blocks' field order), the A2L file, the firmware replay
and the C harnesses read it; the bit-true models and the float laws do not (they are written
from docs/fixed-point.md and check the firmware built from the table).

The export order of the state words (`index`): `first`, then the words of the first layout
(`LAYOUT`, kept so that vector files, saved FMU states and A2L offsets of the existing words keep
their meaning), then the words of any other block in step order, then the compensator's play
states (an array, always last).
"""
from __future__ import annotations

from dataclasses import dataclass, field

from design.errors import FixedPointError

LAWS = ("smc", "pid")
# Which function of the firmware evaluates a block, in the order the firmware runs them: the
# law's output (pzc_smc_output, pzc_pid_step), the compensator it ends with, the SMC's update.
FUNCTIONS = ("output", "compensator", "update")
LAYOUT = {"smc": ("first", "x", "v", "d", "fe", "u_prev", "S", "u", "xp", "vp", "dp"),
          "pid": ("first", "e_prev", "D", "I", "u")}
ARRAY_LAST = "z"  # the compensator's play states z[i]: the one array of the state, exported last


@dataclass(frozen=True)
class StateWord:
    """One state word as a block declares it (the range is resolved when the table is made).

    Attributes
    ----------
    name : str
        The C member (`z[3]` for an array element).
    signal : str or None
        The signal whose class and format the word has (None for the `first` flag).
    description : str
        What the word holds, in words (the header's comment, the A2L's description).
    limit : str or None
        The `constants` entry (a magnitude, LSBs) the word's declared range is +- of; None: the
        whole word (the flag: [0, 1]).
    clamped : bool
        Whether the step clamps the word to that range (else the range is a proof).
    reset : int
        The word's value after init and reset.
    """
    name: str
    signal: str | None
    description: str
    limit: str | None = None
    clamped: bool = False
    reset: int = 0


@dataclass(frozen=True)
class Constant:
    """A calibration constant a block reads besides its dots' fields (a `constants` entry).

    Attributes
    ----------
    name : str
        The `constants` key (a list, such as `play_r`, is one field per entry).
    klass : str
        The signal class whose format and unit it has.
    description : str
        What it is, in words (`{i}` stands for the entry's index of a list).
    """
    name: str
    klass: str
    description: str


@dataclass(frozen=True)
class Block:
    """One block of one or more laws (see the module docstring).

    Attributes
    ----------
    laws : tuple of str
        The laws whose step runs it ("smc", "pid").
    name : str
        The block's name.
    function : str
        One of FUNCTIONS.
    inputs, outputs : tuple of str
        The signals it reads and writes.
    dots : tuple of str
        Its dots, in the order it evaluates them (keys of `fixed_point.dots`).
    state : tuple of StateWord
        The state words it keeps.
    calibration : tuple of Constant
        The calibration constants it reads besides its dots' fields.
    """
    laws: tuple[str, ...]
    name: str
    function: str
    inputs: tuple[str, ...] = ()
    outputs: tuple[str, ...] = ()
    dots: tuple[str, ...] = ()
    state: tuple[StateWord, ...] = field(default=())
    calibration: tuple[Constant, ...] = ()


def _export_order(law: str, blocks: list[Block]) -> list[str]:
    """The law's state words in export order (module docstring)."""
    words = [w.name for b in blocks for w in b.state]
    array = [w for w in words if w.startswith(ARRAY_LAST + "[")]
    others = [w for w in words if w not in array and w not in LAYOUT[law]]
    missing = [w for w in LAYOUT[law] if w not in words]
    if missing:
        raise FixedPointError(f"signal flow {law}: the state words {missing} of the layout belong to no block")
    return [*LAYOUT[law], *others, *array]


def flow_table(blocks: list[Block], signal_class: dict[str, str], formats: dict[str, int],
               constants: dict, word: tuple[int, int], dots: dict) -> dict:
    """design.json's `fixed_point.signal_flow`: per law, its blocks in step order.

    Parameters
    ----------
    blocks : list of Block
        Every block, in the order the design declared them (the step order within a function).
    signal_class : dict of str to str
        Signal -> class.
    formats : dict of str to int
        Class -> fractional bits (bit).
    constants : dict
        The integer constants (LSBs), for the words' ranges.
    word : tuple of int
        (word_min, word_max) of the design's word.
    dots : dict
        The design's dots, to check that every block's dot exists.

    Returns
    -------
    dict
        {law: {"n_words": int, "blocks": [{"name", "function", "inputs", "outputs", "dots",
        "calibration": [{"name", "class", "description"}], "state": [{"name", "index", "signal", "class", "frac_bits", "range",
        "clamped", "reset", "description"}]}]}}; ranges in LSBs of the word's format.
    """
    table = {}
    for law in LAWS:
        mine = sorted((b for b in blocks if law in b.laws), key=lambda b: FUNCTIONS.index(b.function))
        order = _export_order(law, mine)
        if len(set(order)) != len(order):
            raise FixedPointError(f"signal flow {law}: a state word is declared by two blocks")
        entries = []
        for b in mine:
            for name in b.dots:
                if name not in dots:
                    raise FixedPointError(f"signal flow {law}.{b.name}: no dot {name!r}")
            state = []
            for w in b.state:
                klass = "flag" if w.signal is None else signal_class[w.signal]
                if w.signal is None:
                    lo, hi = 0, 1
                elif w.limit is None:
                    lo, hi = word
                else:
                    lo, hi = -int(constants[w.limit]), int(constants[w.limit])
                state.append({"name": w.name, "index": order.index(w.name), "signal": w.signal, "class": klass,
                              "frac_bits": 0 if w.signal is None else formats[klass], "range": [lo, hi],
                              "clamped": w.clamped, "reset": w.reset, "description": w.description})
            entries.append({"name": b.name, "function": b.function, "inputs": list(b.inputs),
                            "outputs": list(b.outputs), "dots": list(b.dots),
                            "calibration": [{"name": c.name, "class": c.klass, "description": c.description}
                                            for c in b.calibration],
                            "state": state})
        table[law] = {"n_words": len(order), "blocks": entries}
    return table
