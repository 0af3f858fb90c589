"""The closed loop compiled end to end: numba plant + the C firmware called through ctypes.

Same timing and the same arithmetic as `sim.loop.closed_loop.run_closed_loop` (a test checks the
two agree to the bit), without Python in the per-sample path: a 75 s run at 10 kHz with the
firmware in the loop takes seconds. Only for `FirmwareController`s; every other controller
runs in the Python harness.
"""
from __future__ import annotations

import ctypes
import math

import numpy as np
from numba import njit

from sim.loop.closed_loop import SIGNALS, start_loop
from sim.loop.firmware import FLAVOURS
from sim.plant.borrowed import borrowed
from sim.plant.effects import _outputs_fx, _step_fx, borrowed_tables
from sim.plant.model import _contact_force, _step
from sim.plant.signals import reference, sample_times


def _prototype(flavour: str, restype):
    """Entry points re-declared with the state pointer as uint64, so numba can pass an address."""
    ref = FLAVOURS[flavour][1]
    step = ctypes.CFUNCTYPE(ctypes.c_uint16, ctypes.c_uint64, ctypes.c_uint16, ctypes.c_uint16, ref, ref, ref)
    getter = ctypes.CFUNCTYPE(restype, ctypes.c_uint64)
    return step, getter


@njit(cache=True)
def _code(value, low, lsb, top):
    code = math.floor((value - low) / lsb + 0.5)
    return 0 if code < 0 else top if code > top else code


def run_firmware_loop(scenario, controller, stop_beyond_m: float | None = None, settle_s: float = 0.5) -> dict:
    """Run a scenario with a `sim.loop.firmware.FirmwareController` in the loop (compiled).

    Parameters
    ----------
    scenario : Scenario
        The plant, the reference and the run's length.
    controller : FirmwareController
        The firmware adapter (either law, either flavour); it is reset first.
    stop_beyond_m : float, optional
        Stop the run after the first sample at or after `settle_s` whose |position - xd|
        exceeds this (m) or is not finite: a campaign's divergence limit, so that a diverged
        run costs no more steps. None (default): run to the end.
    settle_s : float
        Start of the window `stop_beyond_m` watches (s).

    Returns
    -------
    dict of str to numpy.ndarray
        The same signals as `sim.loop.closed_loop.run_closed_loop` (SI units; u, s and p_est
        converted from the firmware's words). A stopped run's signals end at the sample that
        stopped it; up to there they are the full run's, sample for sample.
    """
    plant = start_loop(scenario, controller)
    lib, law, flavour = controller.fw.lib, controller.law, controller.flavour
    prefix, ref = FLAVOURS[flavour]
    step_t, get_t = _prototype(flavour, ref)
    step = step_t(ctypes.cast(getattr(lib, f"{prefix}_{law}_step"), ctypes.c_void_p).value)
    get_u = get_t(ctypes.cast(getattr(lib, f"{prefix}_{law}_u"), ctypes.c_void_p).value)
    get_s = get_t(ctypes.cast(getattr(lib, f"{prefix}_{law}_s"), ctypes.c_void_p).value)
    get_p = get_t(ctypes.cast(getattr(lib, f"{prefix}_smc_p_est" if law == "smc" else f"{prefix}_{law}_s"), ctypes.c_void_p).value)
    loop = _compile(step, get_u, get_s, get_p, law == "smc", flavour == "fixed")

    t = sample_times(scenario)
    xd, vd, ad = reference(scenario, t)
    fp = controller._word, controller._f_ref
    scales = np.array([controller._scale_force, controller._scale_s])
    n = len(t)
    out = np.zeros((n, 11))
    codes = np.zeros((n, 3), dtype=np.int64)
    pa, fa = plant.position_adc, plant.force_adc
    conv = np.array([pa.low, pa.lsb, pa.max_code, fa.low, fa.lsb, fa.max_code,
                     plant.dac.low, plant.dac.lsb, plant.dac.max_code,
                     plant.amplifier.gain, plant.amplifier.low, plant.amplifier.high])
    temps = np.array(plant._temps[:n])
    stop = np.array([math.inf if stop_beyond_m is None else float(stop_beyond_m),
                     float(np.searchsorted(t, settle_s, side="left"))])
    done = loop(stop, ctypes.cast(controller._state, ctypes.c_void_p).value, plant.state, plant.play_z, plant.creep_z, plant.params,
         *plant._tables, plant._cw, temps, plant._position_noise, plant._force_noise, conv,
         xd, vd, ad, np.array(fp[1], dtype=np.int64), np.array(fp[0], dtype=np.int64), scales, out, codes,
         plant.effects, plant.aux, plant.fx, plant._bw_tables, plant._modal, plant._buffers, plant._forces[:n], plant._gaps[:n],
         plant._transitions)
    plant.k += done
    rec = {"time": t[:done], "xd": xd[:done], "vd": vd[:done], "ad": ad[:done]}
    for i, name in enumerate(("position", "velocity", "contact_force", "temperature", "volts", "u", "s", "p_est")):
        rec[name] = out[:done, i]
    for i, name in enumerate(("pos_code", "force_code", "dac_code")):
        rec[name] = codes[:done, i]
    assert set(rec) == set(SIGNALS)
    return rec


_CACHE: dict = {}


def _compile(step, get_u, get_s, get_p, has_p_est: bool, fixed: bool):
    """A numba loop bound to these C entry points (numba freezes ctypes functions at compile time)."""
    key = (ctypes.cast(step, ctypes.c_void_p).value, fixed, has_p_est)
    if key in _CACHE:
        return _CACHE[key][0]

    @njit
    def loop(stop, state_addr, st, play_z, creep_z, prm, play_r, shape, dz_d, dz_s, tau, t_grid, a_tab, b_tab, cw,
             temps, pos_noise, force_noise, conv, xd, vd, ad, f_ref, word, scales, out, codes,
             effects, aux, fx, bw_tables, modal, buffers, forces, gaps, pre):
        n = xd.shape[0]
        # Borrowed views (sim.plant.borrowed): the per-sample calls pass them with no reference counting.
        st, play_z, creep_z, prm, cw, aux, fx = (borrowed(st), borrowed(play_z), borrowed(creep_z), borrowed(prm), borrowed(cw),
                                                 borrowed(aux), borrowed(fx))
        tables, bw_tables, modal, buffers = borrowed_tables((play_r, shape, dz_d, dz_s, tau, t_grid, a_tab, b_tab), bw_tables,
                                                            modal, buffers)
        play_r, shape, dz_d, dz_s, tau, t_grid, a_tab, b_tab = tables
        pre = borrowed(pre)
        limit, settle_k = stop[0], stop[1]
        for k in range(n):
            if effects:  # Plant.measure's path with the effects: end effector, sensor lag and drift
                x, v, fe, sensed = _outputs_fx(st, aux, prm, fx, temps[k], gaps[k])
            else:
                x, v = st[0], st[1]
                fe = _contact_force(prm, x, v)
                sensed = x
            out[k, 0], out[k, 1], out[k, 2], out[k, 3] = x, v, fe, temps[k]
            pos_code = _code(sensed + pos_noise[k], conv[0], conv[1], conv[2])
            force_code = _code(fe + force_noise[k], conv[3], conv[4], conv[5])
            if fixed:
                lo, hi = word[0], word[1]
                q0 = min(max(math.floor(xd[k] * 2.0 ** f_ref[0] + 0.5), lo), hi)
                q1 = min(max(math.floor(vd[k] * 2.0 ** f_ref[1] + 0.5), lo), hi)
                q2 = min(max(math.floor(ad[k] * 2.0 ** f_ref[2] + 0.5), lo), hi)
                dac = step(state_addr, pos_code, force_code, q0, q1, q2)
                out[k, 5] = get_u(state_addr) * scales[0]
                out[k, 6] = get_s(state_addr) * scales[1]
                out[k, 7] = get_p(state_addr) * scales[0] if has_p_est else 0.0
            else:
                dac = step(state_addr, pos_code, force_code, xd[k], vd[k], ad[k])
                out[k, 5] = get_u(state_addr)
                out[k, 6] = get_s(state_addr)
                out[k, 7] = get_p(state_addr) if has_p_est else 0.0
            code = min(max(dac, 0), conv[8])
            volts = min(max((conv[6] + code * conv[7]) * conv[9], conv[10]), conv[11])
            out[k, 4] = volts
            codes[k, 0], codes[k, 1], codes[k, 2] = pos_code, force_code, dac
            if effects:
                _step_fx(st, play_z, creep_z, aux, prm, fx, tables, bw_tables, modal, buffers, cw, volts, temps[k], forces[k],
                         gaps[k])
            else:
                _step(st, play_z, creep_z, prm, play_r, shape, dz_d, dz_s, tau, t_grid, a_tab, b_tab, cw, volts, temps[k], pre)
            if limit < math.inf and k >= settle_k and not abs(x - xd[k]) <= limit:  # beyond the limit, or not finite
                return k + 1
        return n

    _CACHE[key] = (loop, step, get_u, get_s, get_p)  # keep the ctypes objects alive
    return loop
