"""Packed layout of the parameter array the compiled plant kernels share (P_*), and two
per-sample laws of the nominal plant (thermal terms, contact force)."""
from __future__ import annotations

from numba import njit

# The nominal plant's packed parameters.
P_M, P_B, P_K, P_KC, P_BC, P_GAP, P_LOAD, P_FORCE, P_CREEP_W, P_CREEP_PER_K, P_TREF, P_EXPANSION, P_H = range(13)
N_PARAMS = 13
MAX_SWITCHES = 16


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
