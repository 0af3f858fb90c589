"""The plant's continuous dynamics integrated by scipy's solve_ivp, once per sample.

An independent check of the closed-form stepping in `sim.plant`: the same equations, written
directly as an ODE with the state [x, v, z_1..z_n], integrated at tight tolerance with
contact events. Held inputs per sample are the hysteresis output Hx(k) and the temperature.
Used by the tests (integration error) and by the benchmark (speed ratio).
"""
from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from sim.plant.scenario import Scenario


class IvpPlant:
    def __init__(self, scenario: Scenario, rtol: float = 1e-10, atol: float = 1e-16):
        self.s = scenario
        self.rtol, self.atol = rtol, atol
        self.tau = np.array(scenario.creep.time_constants_s)

    def _terms(self, temperature):
        th, dt = self.s.thermal, temperature - self.s.hysteresis.reference_temperature_C
        creep_w = self.s.creep.weight_per_decade * max(0.0, 1 + th.creep_per_K * dt)
        return creep_w, th.expansion_um_per_K * 1e-6 * dt

    def contact_force(self, x, v):
        ld = self.s.load
        gap = ld.gap_um * 1e-6
        return ld.stiffness_N_per_m * (x - gap) + ld.damping_Ns_per_m * v if ld.enabled and x > gap else 0.0

    def run(self, x0, v0, hx, temperatures):
        """Positions at the sample instants 1..n, starting from rest creep states (z = 0)."""
        st = self.s.stage
        m, b, k, p = st.mass_kg, st.damping_Ns_per_m, st.stiffness_N_per_m, st.disturbance_force_N
        gap = self.s.load.gap_um * 1e-6
        ts = self.s.run.sample_time_s
        y = np.concatenate([[x0, v0], np.zeros_like(self.tau)])
        out = np.empty(len(hx))
        for n, (h, temp) in enumerate(zip(hx, temperatures)):
            creep_w, expansion = self._terms(temp)

            def rhs(t, s, h=h, creep_w=creep_w, expansion=expansion):
                z = s[2:]
                w = h + creep_w * z.sum() + expansion
                acc = (k * w + p - self.contact_force(s[0], s[1]) - b * s[1] - k * s[0]) / m
                return np.concatenate([[s[1], acc], (h - z) / self.tau])

            def touch(t, s):
                return s[0] - gap
            touch.terminal = True

            t = 0.0
            while t < ts:
                events = [touch] if self.s.load.enabled else None
                sol = solve_ivp(rhs, (t, ts), y, method="DOP853", rtol=self.rtol, atol=self.atol, events=events)
                y = sol.y[:, -1]
                if sol.status == 1 and sol.t[-1] < ts:  # contact made or broken: restart past the event
                    t_event = sol.t[-1]
                    y[0] = gap
                    # Nudge off the boundary in the direction of motion so the event is not re-hit.
                    step = min(1e-12, ts - t_event)
                    y = y + np.asarray(rhs(t_event, y)) * step
                    t = t_event + step
                else:
                    t = ts
            out[n] = y[0]
        return out
