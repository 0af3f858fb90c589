"""A Bouc-Wen hysteresis truth ([hysteresis] family = "bouc_wen"): a plant outside the PI class.

Rate-independent Bouc-Wen with exponent n = 1, in the voltage domain:

    Hx = d V - h,        dh/dV = alpha d - beta sigma h - gamma |h|,     sigma = sign(dV)

Along a monotone voltage step V = V0 + sigma s (s >= 0) this is linear in h on each side of
h = 0: dh/ds = sigma alpha d - rho h with rho = beta + gamma while h has the sign of sigma and
beta - gamma otherwise, so h(s) = h_inf + (h0 - h_inf) exp(-rho s), h_inf = sigma alpha d / rho,
with one switch where h crosses zero. `_bw_advance` integrates each held-voltage step in this
closed form: exact, no sub-division.

The shape is fixed (beta * stroke_voltage_V = BETA_VMAX, gamma = GAMMA_RATIO * beta; gamma > 0
makes the loop asymmetric, as the PI truth's dead zones do); d(T) and alpha(T) are calibrated on
the PI truth's temperature grid so that the periodic 0..stroke_voltage_V loop has the scenario's
stroke and width (`sim.plant.hysteresis.loop_target`), as the PI truth's weights are.

The calibration is two one-dimensional steps, not a joint solve. h is linear in d (every h_inf
and h0 above scales with d), so the loop's stroke and width are d times those of d = 1 and their
ratio depends on alpha alone. alpha is the root of width / stroke = the target's, bracketed on
(0, 1/2], where the ratio rises continuously from 0 to `max_width_fraction()` (about 0.235); then
d = stroke / the stroke at d = 1. (A joint fsolve on both stalled at some targets well inside
this range: campaign draw 253 at 15 degC, width 8.6 % of stroke.) A wider loop than
`max_width_fraction()` is outside this family: `sim.plant.calibration` refuses it when the
scenario is loaded.
"""
from __future__ import annotations

import functools
import math

import numpy as np
from numba import njit
from scipy.optimize import brentq

from design.errors import ScenarioError
from sim.plant.hysteresis import loop_target, temperature_grid

BETA_VMAX = 3.0     # beta * stroke_voltage_V: how fast a branch bends after a reversal
GAMMA_RATIO = 0.3   # gamma / beta: asymmetry of the loop (|gamma| < beta keeps it stable)
LOOP_POINTS = 400   # voltage points per branch where the loop width is measured (as the PI truth's)
ALPHA_MAX = 0.5     # alpha in (0, 1/2]: Hx rises with V on both branches
ALPHA_MIN = 1e-9    # the bracket's low end: a loop of width 3.5e-10 of its stroke


@njit(cache=True)
def _bw_advance(h, v0, v1, d, alpha, beta, gamma):
    """Bouc-Wen state h after the voltage moves monotonically from v0 to v1 (closed form).

    Parameters
    ----------
    h : float
        State at v0 (m).
    v0, v1 : float
        Start and end voltage (V).
    d : float
        Piezo coefficient (m/V).
    alpha, beta, gamma : float
        Bouc-Wen parameters (alpha dimensionless, beta and gamma in 1/V).

    Returns
    -------
    float
        State at v1 (m).
    """
    if v1 == v0:
        return h
    sigma = 1.0 if v1 > v0 else -1.0
    s = abs(v1 - v0)
    for _ in range(2):  # at most one switch of region (where h crosses zero)
        outward = (h > 0.0 and sigma > 0.0) or (h < 0.0 and sigma < 0.0) or h == 0.0
        rho = beta + gamma if outward else beta - gamma
        h_inf = sigma * alpha * d / rho
        if not outward:
            # h moves towards h_inf, of the other sign: it crosses zero after s0.
            s0 = math.log1p(-h / h_inf) / rho
            if s0 < s:
                h, s = 0.0, s - s0
                continue
        return h_inf + (h - h_inf) * math.exp(-rho * s)
    return h


def _cycle(h, vmax, d, alpha, beta, gamma):
    return _bw_advance(_bw_advance(h, 0.0, vmax, d, alpha, beta, gamma), vmax, 0.0, d, alpha, beta, gamma)


class BoucWenTruth:
    """Plant hysteresis Hx(v, T) = d(T) V - h, Bouc-Wen (n = 1), calibrated like the PI truth."""

    def __init__(self, hyst, thermal, temperatures_C):
        self.hyst, self.thermal = hyst, thermal
        vmax = hyst.stroke_voltage_V
        self.beta = BETA_VMAX / vmax
        self.gamma = GAMMA_RATIO * self.beta
        self.node_dv = vmax / 1000.0  # node spacing when the voltage moves continuously (lagging amplifier)
        self.t_grid = temperature_grid(temperatures_C)
        da = [self._calibrate(t) for t in self.t_grid]
        self.d_table = np.array([d for d, _ in da])
        self.alpha_table = np.array([a for _, a in da])

    def target(self, temperature_C):
        """(stroke, width) the scenario asks for at this temperature.

        Parameters
        ----------
        temperature_C : float
            Temperature (degC).

        Returns
        -------
        tuple of float
            Stroke (m) and loop width (m), from `sim.plant.hysteresis.loop_target`.
        """
        return loop_target(self.hyst, self.thermal, temperature_C)

    def major_loop(self, d, alpha, points=LOOP_POINTS):
        """`periodic_loop` at this truth's stroke voltage and shape, d in m/V: (v V, ascending Hx m, descending Hx m)."""
        return periodic_loop(self.hyst.stroke_voltage_V, d, alpha, self.beta, self.gamma, points)

    def _calibrate(self, temperature_C):
        stroke, width = self.target(temperature_C)
        alpha = alpha_for_width_fraction(width / stroke)
        d = stroke / (self.hyst.stroke_voltage_V * unit_loop(alpha)[0])
        _, asc, desc = self.major_loop(d, alpha)  # the loop itself, at scale, as the plant will run it
        misfit = max(abs((desc.max() - asc.min()) / stroke - 1.0), abs((desc - asc).max() / width - 1.0))
        if not misfit <= 1e-8:
            raise ScenarioError(f"cannot calibrate the Bouc-Wen hysteresis to stroke {stroke:.3g} m and width "
                                f"{width:.3g} m at {temperature_C} degC: the loop misses them by {misfit:.3g}")
        return d, alpha


def periodic_loop(vmax, d, alpha, beta, gamma, points=LOOP_POINTS):
    """(v, ascending Hx, descending Hx) of the periodic 0..vmax loop.

    The loop is periodic once h at 0 V is the fixed point of a whole cycle (a contraction:
    each half cycle multiplies the distance to it by exp(-rho V_max)).

    Parameters
    ----------
    vmax : float
        Upper voltage of the loop (V).
    d : float
        Piezo coefficient (m/V).
    alpha : float
        Bouc-Wen alpha (dimensionless).
    beta, gamma : float
        Bouc-Wen shape (1/V).
    points : int
        Voltage steps per branch.

    Returns
    -------
    tuple of numpy.ndarray
        Voltages (V), the ascending and the descending branch there (m).
    """
    h0 = 0.0
    for _ in range(200):
        h1 = _cycle(h0, vmax, d, alpha, beta, gamma)
        if abs(h1 - h0) <= 1e-15 * abs(alpha * d / beta):
            break
        h0 = h1
    up = np.linspace(0.0, vmax, points + 1)
    asc = np.empty_like(up)
    h, v = h1, 0.0
    for i, u in enumerate(up):
        h, v = _bw_advance(h, v, u, d, alpha, beta, gamma), u
        asc[i] = d * u - h
    desc = np.empty_like(up)
    for i, u in enumerate(up[::-1]):
        h, v = _bw_advance(h, v, u, d, alpha, beta, gamma), u
        desc[points - i] = d * u - h
    return up, asc, desc


def unit_loop(alpha: float) -> tuple[float, float]:
    """Stroke and width of the periodic loop for d = 1 m/V and stroke_voltage_V = 1 V.

    The loop scales with d * stroke_voltage_V (beta and gamma are fixed per stroke_voltage_V), so
    these two numbers are a function of alpha alone.

    Parameters
    ----------
    alpha : float
        Bouc-Wen alpha (dimensionless), in (0, ALPHA_MAX].

    Returns
    -------
    tuple of float
        Stroke and largest distance between the branches, per (m/V * V) of d * stroke_voltage_V.
    """
    _, asc, desc = periodic_loop(1.0, 1.0, alpha, BETA_VMAX, GAMMA_RATIO * BETA_VMAX)
    return float(desc.max() - asc.min()), float((desc - asc).max())


def width_fraction(alpha: float) -> float:
    """Loop width / stroke (dimensionless) of the family at this alpha, in (0, ALPHA_MAX]: any d, any voltage."""
    stroke, width = unit_loop(alpha)
    return width / stroke


@functools.cache
def max_width_fraction() -> float:
    """The widest loop the family makes, as a fraction of its stroke: alpha = ALPHA_MAX (about 0.235).

    Returns
    -------
    float
        Width / stroke (dimensionless).
    """
    return width_fraction(ALPHA_MAX)


def alpha_for_width_fraction(fraction: float) -> float:
    """The alpha whose loop is this wide for its stroke (bracketed root, always found in range).

    Parameters
    ----------
    fraction : float
        Loop width / stroke (dimensionless), in (width_fraction(ALPHA_MIN), max_width_fraction()).

    Returns
    -------
    float
        alpha (dimensionless).
    """
    low, high = width_fraction(ALPHA_MIN), max_width_fraction()
    if not low < fraction < high:
        raise ScenarioError(f"the Bouc-Wen hysteresis cannot make a loop {fraction:.4g} of its stroke wide: "
                            f"the family spans {low:.3g} .. {high:.4g}")
    return brentq(lambda a: width_fraction(a) - fraction, ALPHA_MIN, ALPHA_MAX, xtol=1e-15, rtol=4 * np.finfo(float).eps)
