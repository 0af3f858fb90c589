"""Modified Prandtl-Ishlinskii operators (Kuhnen): play operators, then a dead-zone superposition.

    y(k)  = sum_i w_i * z_i(k),   z_i(k) = max(x(k) - r_i, min(x(k) + r_i, z_i(k-1)))
    H(k)  = sum_j s_j * S_dj(y(k)),  S_d(y) = max(y - d, 0) (d > 0), y (d = 0), min(y - d, 0) (d < 0)

The kernels are numba-compiled so that the plant can call them once per sample; the
numpy-array versions (`play_response`, `deadzone`) run whole sequences for design and tests.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from design.numerics import matmul


@njit(cache=True)
def play_update(z: np.ndarray, r: np.ndarray, x: float) -> None:
    """Advance every play operator state `z` (in place) to the input `x`.

    Parameters
    ----------
    z : numpy.ndarray
        Play states, one per operator (input units), updated in place.
    r : numpy.ndarray
        Play thresholds (input units), same length.
    x : float
        Input at this sample (V for the plant, normalised for a model).
    """
    for i in range(z.shape[0]):
        z[i] = max(x - r[i], min(x + r[i], z[i]))


@njit(cache=True)
def deadzone_superposition(y: float, d: np.ndarray, s: np.ndarray) -> float:
    """sum_j s_j * S_dj(y): one-sided dead zones, d_j > 0 act above zero, d_j < 0 below.

    Parameters
    ----------
    y : float
        Input of the dead zones (the play superposition's output).
    d : numpy.ndarray
        Thresholds (units of y).
    s : numpy.ndarray
        Weights (dimensionless), same length.

    Returns
    -------
    float
        The superposition (units of y).
    """
    out = 0.0
    for j in range(d.shape[0]):
        if d[j] > 0.0:
            out += s[j] * max(y - d[j], 0.0)
        elif d[j] < 0.0:
            out += s[j] * min(y - d[j], 0.0)
        else:
            out += s[j] * y
    return out


@njit(cache=True)
def play_response(x: np.ndarray, r: np.ndarray, z0: np.ndarray) -> np.ndarray:
    """States z_i(k) of all play operators over an input sequence: shape (len(x), len(r)).

    Parameters
    ----------
    x : numpy.ndarray
        Input sequence (V for the plant, normalised for a model).
    r : numpy.ndarray
        Play thresholds (units of x).
    z0 : numpy.ndarray
        Initial play states (units of x); not modified.

    Returns
    -------
    numpy.ndarray
        States (units of x), shape (len(x), len(r)).
    """
    z = z0.copy()
    out = np.empty((x.shape[0], r.shape[0]))
    for k in range(x.shape[0]):
        play_update(z, r, x[k])
        out[k, :] = z
    return out


def deadzone(y: np.ndarray, d: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Vectorised dead-zone superposition of a sequence `y`.

    Parameters
    ----------
    y : array_like
        Input sequence.
    d : array_like
        Thresholds (units of y).
    s : array_like
        Weights (dimensionless), same length.

    Returns
    -------
    numpy.ndarray
        The superposition at each sample (units of y), shape of `y`.
    """
    y = np.asarray(y, dtype=float)[..., None]
    d = np.asarray(d, dtype=float)
    parts = np.where(d > 0, np.maximum(y - d, 0.0), np.where(d < 0, np.minimum(y - d, 0.0), y))
    return matmul(parts, np.asarray(s, dtype=float))
