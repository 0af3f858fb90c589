"""Reproducible design numerics: every real the design writes depends on its inputs alone.

A firmware generator must give the same firmware for the same spec on every machine. Three
things in a Python process pick their arithmetic by the CPU, and each moved design.json's last
digits before this module existed:

- BLAS (numpy's `@`, `lstsq`, `eig`, scipy's `place_poles`, `expm`, `solve_discrete_lyapunov`):
  OpenBLAS picks a kernel per CPU, with or without FMA and with another summation order;
- libm (`math.exp`, `np.exp`, `math.log2`): glibc picks FMA variants by CPU feature;
- numpy's own SIMD loops, picked at run time (transcendental ufuncs on AVX-512, for example).

So the design keeps to operations whose result IEEE 754 fixes: the elementwise + - * / and sqrt
(products as multiply-adds in index order, `matmul`), numpy's sums (`np.sum` along an axis: its
pairwise order is fixed by the array's shape, not by the CPU), and mpmath's arbitrary-precision
arithmetic (pure Python integers) for the few small problems that need a transcendental
function, a matrix function or a linear solve: the observer (design/observer.py), the PI fit's
final solve (`design.pi_identification.polish`) and `exp` below. The values are not rounded
further: the firmware's 64-bit dots hold coefficients of up to 44 significant bits, so a
rounding far above what the firmware needs would lie within a few bits of double's own noise and
could not absorb it (docs/fixed-point.md, "Canonical design numbers"). The one exception is a
measured quantity, a simulated maximum (`round_up`).
"""
from __future__ import annotations

import math

import mpmath
import numpy as np

# Working precision (decimal digits) of the mpmath routes: far beyond double, so their results,
# rounded once to double, are the correctly rounded values (and the same on every machine).
MP_DIGITS = 40


def round_up(value: float, bits: int) -> float:
    """The smallest double >= |value| with a `bits`-bit significand, signed as value.

    For measured maxima (a simulated range): rounding away from zero keeps them bounds, and a
    coarse grid keeps the machine's last-bit noise from reaching the design.

    Parameters
    ----------
    value : float
        Any finite double.
    bits : int
        Significand bits kept (1 .. 53).

    Returns
    -------
    float
        The rounded value.
    """
    value = float(value)
    if value == 0.0 or not math.isfinite(value):
        return value
    significand, exponent = math.frexp(abs(value))
    return math.copysign(math.ldexp(math.ceil(math.ldexp(significand, bits)), exponent - bits), value)


def matmul(a, b) -> np.ndarray | float:
    """a @ b without BLAS: the products of each contracted index added in index order.

    Parameters
    ----------
    a, b : array_like
        1-D or 2-D, as for `@` (a's last axis against b's first).

    Returns
    -------
    numpy.ndarray or float
        The product; a float for two vectors.
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    rows = a if a.ndim == 2 else a[None, :]
    cols = b if b.ndim == 2 else b[:, None]
    # One elementwise multiply-add per contracted index, over whole columns: a fixed order, and
    # fast for the tall, narrow products of the PI fit (100,000 samples x a few weights).
    out = np.zeros((rows.shape[0], cols.shape[1]))
    if rows.shape[1]:
        out = rows[:, 0:1] * cols[0:1, :]
    for j in range(1, rows.shape[1]):
        out = out + rows[:, j:j + 1] * cols[j:j + 1, :]
    if a.ndim == 1 and b.ndim == 1:
        return float(out[0, 0])
    if a.ndim == 1:
        return out[0]
    return out[:, 0] if b.ndim == 1 else out


def gram(A, b) -> tuple[np.ndarray, np.ndarray]:
    """(A^T A, A^T b) without BLAS, each entry one pairwise sum over the rows (exactly symmetric).

    Parameters
    ----------
    A : array_like
        (N, n) regressors.
    b : array_like
        (N,) targets.

    Returns
    -------
    tuple of numpy.ndarray
        A^T A (n, n) and A^T b (n,).
    """
    columns = np.ascontiguousarray(np.asarray(A, dtype=float).T)
    b = np.asarray(b, dtype=float)
    H = np.array([np.sum(columns * column, axis=1) for column in columns]).reshape(len(columns), len(columns))
    return H, np.sum(columns * b, axis=1)


def least_squares(A, b) -> np.ndarray:
    """argmin |A theta - b|^2 by the normal equations: `gram`, then an mpmath solve.

    For the small, well-posed fits of the design (a handful of unknowns); the normal equations
    square the condition number, so use it where the minimiser's last digits do not matter
    beyond being the same on every machine.

    Parameters
    ----------
    A : array_like
        (N, n) regressors, full column rank.
    b : array_like
        (N,) targets.

    Returns
    -------
    numpy.ndarray
        theta (n,).
    """
    H, g = gram(A, b)
    with mpmath.workdps(MP_DIGITS):
        theta = mpmath.lu_solve(mpmath.matrix(H.tolist()), mpmath.matrix(g.tolist()))
        return np.array([float(v) for v in theta])


def exp(x: float) -> float:
    """e**x correctly rounded (mpmath), the same on every machine whatever its libm.

    Parameters
    ----------
    x : float
        The exponent.

    Returns
    -------
    float
        exp(x).
    """
    with mpmath.workdps(MP_DIGITS):
        return float(mpmath.exp(mpmath.mpf(float(x))))


def ceil_log2(x: float) -> int:
    """ceil(log2(x)) for x > 0, exactly (from the binary exponent; no libm).

    Parameters
    ----------
    x : float
        Positive and finite.

    Returns
    -------
    int
        The smallest integer e with x <= 2**e.
    """
    significand, exponent = math.frexp(x)
    return exponent - 1 if significand == 0.5 else exponent


def floor_log2(x: float) -> int:
    """floor(log2(x)) for x > 0, exactly (from the binary exponent; no libm).

    Parameters
    ----------
    x : float
        Positive and finite.

    Returns
    -------
    int
        The largest integer e with 2**e <= x.
    """
    return math.frexp(x)[1] - 1
