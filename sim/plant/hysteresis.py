"""The plant's hysteresis truths, calibrated to the scenario's loop at every temperature.

`HysteresisTruth` is the modified Prandtl-Ishlinskii truth (the default, [hysteresis]
family = "pi"); `sim.plant.bouc_wen.BoucWenTruth` the Bouc-Wen one. Both are calibrated on the
same temperature grid so that the periodic 0..stroke_voltage_V loop has `loop_target`'s stroke
and width there; the kernels interpolate their weights linearly in temperature in between.
"""
from __future__ import annotations

import functools
import math

import numpy as np
from scipy.optimize import fsolve

from design.errors import ScenarioError
from design.pi_operators import deadzone, play_response


def temperature_grid(temperatures_C) -> np.ndarray:
    """Calibration temperatures: 10 K beyond every temperature the run can see, 2.5 K apart.

    Parameters
    ----------
    temperatures_C : sequence of float
        Temperatures the run can see (degC).

    Returns
    -------
    numpy.ndarray
        The grid (degC), increasing.
    """
    low, high = min(temperatures_C) - 10.0, max(temperatures_C) + 10.0
    return np.linspace(low, high, int(math.ceil((high - low) / 2.5)) + 1)


def loop_target(hyst, thermal, temperature_C) -> tuple[float, float]:
    """(stroke, width) of the periodic 0..stroke_voltage_V loop the scenario asks for.

    Parameters
    ----------
    hyst : Hysteresis
        The scenario's [hysteresis] section.
    thermal : Thermal
        The scenario's [thermal] section.
    temperature_C : float
        Temperature (degC).

    Returns
    -------
    tuple of float
        Stroke (m) and the largest vertical distance between the loop's branches (m).
    """
    dt = temperature_C - hyst.reference_temperature_C
    stroke = hyst.stroke_um * 1e-6 * (1 + thermal.stroke_per_K * dt)
    width_frac = hyst.loop_width_pct / 100 * (1 + thermal.width_per_K * dt)
    if stroke <= 0 or not 0 < width_frac < 0.5:
        raise ScenarioError(f"temperature {temperature_C} degC gives a non-physical loop "
                         f"(stroke {stroke:.3g} m, width {width_frac:.3g} of stroke): check [thermal]")
    return stroke, width_frac * stroke


class HysteresisTruth:
    """Plant hysteresis Hx(v, T): play weights a(T) (linear) and b(T)*shape_i, then dead zones."""

    def __init__(self, hyst, thermal, temperatures_C=()):
        self.hyst, self.thermal = hyst, thermal
        n = hyst.play_operators
        half = hyst.stroke_voltage_V / 2
        self.thresholds = np.arange(n) * half / n
        self.shape = np.exp(-hyst.play_weight_decay * self.thresholds / half)
        self.shape[0] = 0.0  # operator 0 (r = 0) carries the linear weight a(T)
        stroke = hyst.stroke_um * 1e-6
        self.dz_thresholds = np.array([0.0] + [p / 100 * stroke for p in hyst.deadzone_thresholds_pct])
        self.dz_weights = np.array([1.0] + list(hyst.deadzone_weights))
        self.t_grid = temperature_grid(temperatures_C) if len(temperatures_C) else np.zeros(0)  # () : the shape alone
        ab = [self._calibrate(t) for t in self.t_grid]
        self.a_table = np.array([a for a, _ in ab])
        self.b_table = np.array([b for _, b in ab])

    def target(self, temperature_C):
        """(stroke m, width m) the scenario asks for at this temperature."""
        return loop_target(self.hyst, self.thermal, temperature_C)

    def major_loop(self, a, b, points=400):
        """(v, ascending H, descending H) of the periodic 0..stroke_voltage_V loop."""
        vmax = self.hyst.stroke_voltage_V
        up = np.linspace(0.0, vmax, points + 1)
        sweep = np.concatenate([up, up[::-1][1:], up[1:], up[::-1][1:]])  # second cycle is periodic
        z = play_response(sweep, self.thresholds, np.zeros_like(self.thresholds))
        weights = b * self.shape
        weights[0] = a
        h = deadzone(z @ weights, self.dz_thresholds, self.dz_weights)
        second = h[2 * points:]
        return up, second[: points + 1], second[points:][::-1]

    def _calibrate(self, temperature_C):
        stroke, width = self.target(temperature_C)
        vmax = self.hyst.stroke_voltage_V

        def residual(log_ab):
            _, asc, desc = self.major_loop(*np.exp(log_ab))
            return [(desc.max() - asc.min()) / stroke - 1.0, (desc - asc).max() / width - 1.0]

        guess = np.log([stroke / vmax, stroke / vmax * 0.3])
        solution, info, ok, msg = fsolve(residual, guess, full_output=True, xtol=1e-12)
        if ok != 1 or max(abs(r) for r in residual(solution)) > 1e-8:
            raise ScenarioError(f"cannot calibrate the hysteresis to stroke {stroke:.3g} m and width "
                             f"{width:.3g} m at {temperature_C} degC: {msg}")
        return tuple(np.exp(solution))


@functools.lru_cache(maxsize=1024)
def pi_weights(hyst, thermal, temperature_C: float) -> tuple[float, float]:
    """The PI truth's weights (a, b), m/V, at one temperature (degC) of a scenario's [hysteresis] and
    [thermal]: the loop has `loop_target`'s stroke and width, or ScenarioError. Cached: the scenario
    check (`sim.plant.calibration`) asks on every load."""
    return HysteresisTruth(hyst, thermal)._calibrate(temperature_C)
