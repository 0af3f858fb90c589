"""pzc_smc_output / pzc_smc_update (issue 15): the step split at the DAC write.

The output takes the measurements to the DAC code; the update, after the write, makes the
observer's prediction. Checked on the committed firmware against the bit-true model's own
split (`BitTrueSmc.output`, `.update`), word for word at the split point, and against the
one-call step; the double flavour's halves against its step, bit for bit.
"""
import ctypes
import zlib

import numpy as np

from sim.verification.bittrue import BitTrueSmc, from_q
from sim.verification.vectors import random_extreme_records

STEPS = 3000


def _bind(lib, prefix: str, ref):
    output = getattr(lib, f"{prefix}_smc_output")
    output.argtypes = [ctypes.c_void_p, ctypes.c_uint16, ctypes.c_uint16, ref, ref, ref]
    output.restype = ctypes.c_uint16
    update = getattr(lib, f"{prefix}_smc_update")
    update.argtypes = [ctypes.c_void_p]
    update.restype = None
    return output, update


def _words(fw, state) -> list[int]:
    buf = (ctypes.c_int32 * 256)()
    n = fw.lib.pzc_smc_export_words(state, buf, 256)
    return list(buf[:n])


def test_output_then_update_is_the_step_and_the_models_split(firmware, default_design):
    records = random_extreme_records(default_design, STEPS, seed=zlib.crc32(b"output_update")).tolist()
    output, update = _bind(firmware.lib, "pzc", ctypes.c_int32)
    whole, split = firmware.state("smc"), firmware.state("smc")
    for state in (whole, split):
        firmware.lib.pzc_smc_reset(state)
    model = BitTrueSmc(default_design.fixed_point)
    changed_by_update = 0
    for k, rec in enumerate(records):
        code = output(split, *rec)
        assert code == model.output(*rec), (k, rec)
        at_write = _words(firmware, split)
        assert at_write == model.words(), (k, "state words at the DAC write")
        update(split)
        model.update()
        assert _words(firmware, split) == model.words(), (k, "state words after the update")
        changed_by_update += at_write != model.words()
        assert firmware.lib.pzc_smc_step(whole, *rec) == code, k
        assert _words(firmware, whole) == _words(firmware, split), k
    assert changed_by_update > STEPS // 2  # the update does the prediction: it changes the words


def test_double_flavour_halves_are_its_step(firmware, default_design):
    fp = default_design.fixed_point
    fmt = fp.formats
    records = random_extreme_records(default_design, STEPS, seed=zlib.crc32(b"output_update_f64"))
    si = [(int(p), int(f), from_q(int(xd), fmt["position"]), from_q(int(vd), fmt["velocity"]),
           from_q(int(ad), fmt["acceleration"])) for p, f, xd, vd, ad in records.tolist()]
    output, update = _bind(firmware.lib, "pzc_f64", ctypes.c_double)
    whole, split = firmware.state("smc", "double"), firmware.state("smc", "double")
    for state in (whole, split):
        firmware.lib.pzc_f64_smc_reset(state)
    size = firmware.lib.pzc_f64_smc_state_bytes()
    codes = []
    for rec in si:
        code = output(split, *rec)
        update(split)
        assert firmware.lib.pzc_f64_smc_step(whole, *rec) == code
        assert ctypes.string_at(whole, size) == ctypes.string_at(split, size)  # every double, bit for bit
        codes.append(code)
    assert len(set(codes)) > 100  # the stream moves the output
    assert np.ptp(codes) > 1000
