"""The firmware's state words over a closed-loop run, by replaying the run's inputs (compiled).

`sim.loop.fast_loop.run_firmware_loop` records every input it fed the firmware (the ADC codes;
the references, which it converts to Q words). The firmware step is a function of its state and
those inputs alone, so stepping a fresh state with the same inputs repeats the run's firmware
exactly (the DAC codes are compared, every step) and, after each step, reads the state words
(`pzc_<law>_export_words`), without any change to the compiled closed loop itself.

A state word is at its clamp when it sits at a limit the firmware saturates or clamps it to: any
word (but `first`) at the word's saturation limits (`word_min`, `word_max`), and a word the step
clamps (the signal-flow table's `clamped` words: the SMC's `S` at +-`sliding_max`, the PID's
integral at +-`integral_max`) at its declared range (docs/fixed-point.md).
"""
from __future__ import annotations

import ctypes

import numpy as np
from numba import njit

from design.typed import Design, typed_design


def state_word_limits(design: Design, law: str, n_words: int) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
    """The names of a law's exported state words and the clamp each one can sit at.

    Parameters
    ----------
    design : Design
        The design (its fixed_point section).
    law : str
        "smc" or "pid".
    n_words : int
        How many words the firmware exports: the signal-flow table's (`fixed_point.signal_flow`),
        checked.

    Returns
    -------
    names : tuple of str
        The words in export order, from the signal-flow table (`z0`, `z1`, ... for the
        compensator's plays).
    low, high : numpy.ndarray of int64
        Per word, its lower and upper clamp (integer LSBs); `first` gets limits it never reaches.
    """
    fp = typed_design(design, fixed_point_required=True).fixed_point
    words = fp.signal_flow[law].words
    if len(words) != n_words:
        raise ValueError(f"the {law} firmware exports {n_words} state words, its design's signal-flow table has {len(words)}")
    names = tuple(w.name.replace("[", "").replace("]", "") for w in words)
    low = np.array([w.range[0] if w.clamped else fp.word_min for w in words], dtype=np.int64)
    high = np.array([w.range[1] if w.clamped else fp.word_max for w in words], dtype=np.int64)
    low[0], high[0] = np.iinfo(np.int64).min, np.iinfo(np.int64).max
    return names, low, high


def clamped_steps(run: dict, controller, design: Design, limits=None) -> tuple[int, dict[str, int]]:
    """Steps of a fixed-point firmware run with any state word at its clamp, and which words.

    Parameters
    ----------
    run : dict
        A `run_firmware_loop` run of `controller` (its pos_code, force_code, xd, vd, ad, dac_code).
    controller : FirmwareController
        The fixed-flavour firmware adapter that ran it (its library and law; its state is left alone).
    design : Design
        The design it ran.
    limits : callable, optional
        Takes (names, low, high) and returns the (low, high) to count against instead of the
        design's clamps (a test counts against tighter ones).

    Returns
    -------
    steps : int
        Samples after which at least one state word was at its clamp.
    per_word : dict of str to int
        Samples at the clamp, per word that reached it.
    """
    if controller.flavour != "fixed":
        raise ValueError("clamped_steps replays the fixed-point firmware only")
    design = typed_design(design, fixed_point_required=True)
    fp, law, lib = design.fixed_point, controller.law, controller.fw.lib
    state = controller.fw.state(law, "fixed")
    getattr(lib, f"pzc_{law}_reset")(state)
    probe = (ctypes.c_int32 * 256)()
    n_words = getattr(lib, f"pzc_{law}_export_words")(state, probe, 256)
    names, low, high = state_word_limits(design, law, n_words)
    if limits is not None:
        low, high = (np.asarray(a, dtype=np.int64) for a in limits(names, low, high))
    step_t = ctypes.CFUNCTYPE(ctypes.c_uint16, ctypes.c_uint64, ctypes.c_uint16, ctypes.c_uint16,
                              ctypes.c_int32, ctypes.c_int32, ctypes.c_int32)
    export_t = ctypes.CFUNCTYPE(ctypes.c_uint32, ctypes.c_uint64, ctypes.c_uint64, ctypes.c_uint32)
    step = step_t(ctypes.cast(getattr(lib, f"pzc_{law}_step"), ctypes.c_void_p).value)
    export = export_t(ctypes.cast(getattr(lib, f"pzc_{law}_export_words"), ctypes.c_void_p).value)
    replay = _compile(step, export)
    f = fp.formats
    refs = [np.clip(np.floor(run[key] * 2.0 ** f[c] + 0.5), fp.word_min, fp.word_max).astype(np.int64)
            for key, c in (("xd", "position"), ("vd", "velocity"), ("ad", "acceleration"))]
    words = np.zeros(n_words, dtype=np.int32)
    hits = np.zeros(n_words, dtype=np.int64)
    count, mismatch = replay(ctypes.cast(state, ctypes.c_void_p).value, words.ctypes.data, words,
                             np.asarray(run["pos_code"], dtype=np.int64), np.asarray(run["force_code"], dtype=np.int64),
                             *refs, np.asarray(run["dac_code"], dtype=np.int64), low, high, hits)
    if mismatch >= 0:
        raise RuntimeError(f"replaying the {law} firmware gave another DAC code at step {mismatch} than the run: "
                           "the run was not this firmware's")
    return int(count), {name: int(h) for name, h in zip(names, hits) if h}


_CACHE: dict = {}


def _compile(step, export):
    """A numba replay loop bound to these C entry points (numba freezes ctypes functions at compile time)."""
    key = (ctypes.cast(step, ctypes.c_void_p).value, ctypes.cast(export, ctypes.c_void_p).value)
    if key in _CACHE:
        return _CACHE[key][0]

    @njit
    def replay(state_addr, words_addr, words, pos, force, xd, vd, ad, dac, low, high, hits):
        count, mismatch = 0, -1
        n_words = words.shape[0]
        for k in range(pos.shape[0]):
            code = step(state_addr, pos[k], force[k], xd[k], vd[k], ad[k])
            if code != dac[k] and mismatch < 0:
                mismatch = k
            export(state_addr, words_addr, n_words)
            any_hit = False
            for i in range(n_words):
                if words[i] <= low[i] or words[i] >= high[i]:
                    hits[i] += 1
                    any_hit = True
            if any_hit:
                count += 1
        return count, mismatch

    _CACHE[key] = (replay, step, export)  # keep the ctypes objects alive
    return replay
