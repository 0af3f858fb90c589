"""Packed layouts of the arrays the compiled plant kernels share, and the two per-sample laws
both kernels use (thermal terms, contact force of the nominal plant).

`prm` (P_*) holds the nominal plant's numbers; `fx` (FX_*) those of the effects of
`sim.plant.effects`; `aux` (AX_*) the effects' states beside the stage's (x, v).
"""
from __future__ import annotations

import numpy as np
from numba import njit

# The nominal plant's packed parameters.
P_M, P_B, P_K, P_KC, P_BC, P_GAP, P_LOAD, P_FORCE, P_CREEP_W, P_CREEP_PER_K, P_TREF, P_EXPANSION, P_H = range(13)
N_PARAMS = 13
MAX_SWITCHES = 16

# The effects' packed parameters (SI units; rad/s for the bandwidths).
(FX_ON, FX_DELAY, FX_AMP_W, FX_SLEW, FX_SENSOR_W, FX_DRIFT, FX_MODE_W, FX_MODE_ZETA, FX_MODE_GAIN, FX_FAMILY,
 FX_SCAN, FX_BW_DV, FX_BW_BETA, FX_BW_GAMMA, FX_IQ, FX_IS, FX_DIM) = range(17)
N_FX = 17
FAMILY_PI, FAMILY_BOUC_WEN = 0.0, 1.0

# The effects' states: second mode q, q' (m, m/s), sensor output (m), piezo voltage (V), the
# two previous DAC commands (V), the Bouc-Wen state h (m), the contact mode (0 free, 1 in contact)
# and the hysteresis output at the end of the last sample (m).
AX_Q, AX_QD, AX_SENSOR, AX_VP, AX_U1, AX_U2, AX_BW_H, AX_CONTACT, AX_HX = range(9)
N_AUX = 9


@njit(cache=True)
def _thermal_terms(prm, tau, temp, cw):
    """Creep weights (into cw) and thermal expansion at temperature `temp`."""
    dt = temp - prm[P_TREF]
    scale = max(0.0, 1.0 + prm[P_CREEP_PER_K] * dt)
    for j in range(tau.shape[0]):
        cw[j] = prm[P_CREEP_W] * scale
    return prm[P_EXPANSION] * dt


@njit(cache=True)
def _contact_force(prm, x, v):
    if prm[P_LOAD] > 0.0 and x > prm[P_GAP]:
        return prm[P_KC] * (x - prm[P_GAP]) + prm[P_BC] * v
    return 0.0


@njit(cache=True)
def interp_at(x, xp, fp):
    """np.interp(x, xp, fp) for one float x and an increasing xp, with no allocation.

    numba's np.interp makes arrays of a scalar x and of its result (four allocations a call,
    two calls a sample: a quarter of the effects plant's sample); this is its arithmetic
    (NumPy's arr_interp) for one point, so the same bits (tests/test_plant_transition.py).

    Parameters
    ----------
    x : float
        Where (units of xp).
    xp : numpy.ndarray
        Strictly increasing abscissae.
    fp : numpy.ndarray
        Values at xp, same length.

    Returns
    -------
    float
        The linear interpolant at x, held at the ends.
    """
    n = xp.shape[0]
    if n == 1:
        return fp[0]
    if np.isnan(x):
        return x
    if x < xp[0]:
        return fp[0]
    if x >= xp[n - 1]:
        return fp[n - 1]
    lo, hi = 0, n - 1  # xp[lo] <= x < xp[hi]
    while hi - lo > 1:
        mid = (lo + hi) >> 1
        if xp[mid] <= x:
            lo = mid
        else:
            hi = mid
    if xp[lo] == x:
        return fp[lo]
    slope = (fp[lo + 1] - fp[lo]) / (xp[lo + 1] - xp[lo])
    y = slope * (x - xp[lo]) + fp[lo]
    if np.isnan(y):  # NaN one way: the other (as NumPy)
        y = slope * (x - xp[lo + 1]) + fp[lo + 1]
        if np.isnan(y) and fp[lo] == fp[lo + 1]:
            y = fp[lo]
    return y
