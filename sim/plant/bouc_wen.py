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
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit
from scipy.optimize import fsolve

from sim.plant.hysteresis import loop_target, temperature_grid
from sim.plant.scenario import ScenarioError

BETA_VMAX = 3.0     # beta * stroke_voltage_V: how fast a branch bends after a reversal
GAMMA_RATIO = 0.3   # gamma / beta: asymmetry of the loop (|gamma| < beta keeps it stable)
LOOP_POINTS = 400   # voltage points per branch where the loop width is measured (as the PI truth's)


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
        """(v, ascending Hx, descending Hx) of the periodic 0..stroke_voltage_V loop.

        The loop is periodic once h at 0 V is the fixed point of a whole cycle (a contraction:
        each half cycle multiplies the distance to it by exp(-rho V_max)).

        Parameters
        ----------
        d : float
            Piezo coefficient (m/V).
        alpha : float
            Bouc-Wen alpha (dimensionless).
        points : int
            Voltage steps per branch.

        Returns
        -------
        tuple of numpy.ndarray
            Voltages (V), the ascending and the descending branch there (m).
        """
        vmax = self.hyst.stroke_voltage_V
        h0 = 0.0
        for _ in range(200):
            h1 = _cycle(h0, vmax, d, alpha, self.beta, self.gamma)
            if abs(h1 - h0) <= 1e-15 * abs(alpha * d / self.beta):
                break
            h0 = h1
        up = np.linspace(0.0, vmax, points + 1)
        asc = np.empty_like(up)
        h, v = h1, 0.0
        for i, u in enumerate(up):
            h, v = _bw_advance(h, v, u, d, alpha, self.beta, self.gamma), u
            asc[i] = d * u - h
        desc = np.empty_like(up)
        for i, u in enumerate(up[::-1]):
            h, v = _bw_advance(h, v, u, d, alpha, self.beta, self.gamma), u
            desc[points - i] = d * u - h
        return up, asc, desc

    def _calibrate(self, temperature_C):
        stroke, width = self.target(temperature_C)
        vmax = self.hyst.stroke_voltage_V

        def residual(p):
            d, alpha = math.exp(p[0]), 0.5 / (1.0 + math.exp(-p[1]))  # alpha in (0, 1/2): Hx rises with V
            _, asc, desc = self.major_loop(d, alpha)
            return [(desc.max() - asc.min()) / stroke - 1.0, (desc - asc).max() / width - 1.0]

        guess = [math.log(stroke / vmax), 0.0]
        solution, _, ok, msg = fsolve(residual, guess, full_output=True, xtol=1e-12)
        if ok != 1 or max(abs(r) for r in residual(solution)) > 1e-8:
            raise ScenarioError(f"cannot calibrate the Bouc-Wen hysteresis to stroke {stroke:.3g} m and width "
                                f"{width:.3g} m at {temperature_C} degC: {msg}")
        return math.exp(solution[0]), 0.5 / (1.0 + math.exp(-solution[1]))
