"""The plant's continuous dynamics integrated by scipy's solve_ivp, once per sample.

An independent check of the closed-form stepping in `sim.plant`: the same equations, written
directly as an ODE with the state [x, v, z_1..z_n], integrated at tight tolerance with
contact events. Held inputs per sample are the hysteresis output Hx(k) and the temperature.
Used by the tests (integration error) and by the benchmark (speed ratio).

`IvpPlant.run_chain` is the same check for the effects of `sim.plant.effects`: from the
amplifier voltages asked for, it splits each sample at the DAC delay by itself, integrates the
piezo voltage (lag and slew limit) as an ODE state with events where the slew limit lets go,
evaluates the hysteresis at that voltage inside the right-hand side (the PI truth's play
operators from the start of each held piece, along which the voltage is monotone; the
Bouc-Wen truth as one more ODE state, or in the voltage domain when the voltage steps), and
carries the second mode and the sensor lag as ODE states too.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from design.pi_operators import deadzone_superposition, play_update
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

    # ------------------------------------------------------------------ with the effects
    def _hysteresis_terms(self, truth, temperature):
        """The truth's parameters at this temperature: PI weights, or Bouc-Wen (d, alpha)."""
        if self.s.hysteresis.family == "pi":
            a = np.interp(temperature, truth.t_grid, truth.a_table)
            b = np.interp(temperature, truth.t_grid, truth.b_table)
            weights = b * truth.shape
            weights[0] = a
            return weights
        return np.interp(temperature, truth.t_grid, truth.d_table), np.interp(temperature, truth.t_grid, truth.alpha_table)

    def _bw_rate(self, truth, terms, h, sigma):
        """dh/dV of the Bouc-Wen truth (n = 1) moving in direction sigma."""
        d, alpha = terms
        return alpha * d - truth.beta * sigma * h - truth.gamma * abs(h)

    def _bw_volts(self, truth, terms, h, v0, v1):
        """Bouc-Wen state after a voltage step v0 -> v1, by solve_ivp in the voltage domain."""
        if v1 == v0:
            return h
        sigma = 1.0 if v1 > v0 else -1.0

        def crossing(v, y):
            return y[0]
        crossing.terminal, crossing.direction = True, sigma
        events = [crossing] if h * sigma < 0 else None
        sol = solve_ivp(lambda v, y: [self._bw_rate(truth, terms, y[0], sigma)], (v0, v1), [h], method="DOP853",
                        rtol=1e-13, atol=1e-20, events=events)
        if sol.status == 1:  # h crossed zero: the |h| term changes branch there
            sol = solve_ivp(lambda v, y: [self._bw_rate(truth, terms, y[0], sigma)], (sol.t[-1], v1), [0.0],
                            method="DOP853", rtol=1e-13, atol=1e-20)
        return float(sol.y[0, -1])

    def run_chain(self, volts, temperatures, forces, gaps, truth) -> dict[str, np.ndarray]:
        """The plant with its effects, from rest, driven by the amplifier voltages asked for.

        Parameters
        ----------
        volts : array_like
            Amplifier voltage asked for at each of n sampling instants (V).
        temperatures : array_like
            Temperature held over each sample (degC).
        forces : array_like
            Disturbance force held over each sample (N), beside stage.disturbance_force_N.
        gaps : array_like
            Load-cell position held over each sample (m).
        truth : HysteresisTruth or BoucWenTruth
            The plant's calibrated hysteresis (its tables).

        Returns
        -------
        dict of str to numpy.ndarray
            At the instants 1..n: position (m, stage plus second mode), sensor (m, the sensor's
            lagged output, drift left out) and piezo_voltage (V).
        """
        s, c = self.s, _Chain(self.s, truth, self.tau)
        ts = s.run.sample_time_s
        _, e0 = self._terms(temperatures[0])
        x0 = e0 + s.stage.disturbance_force_N / c.k
        y = np.zeros(7 + c.nc)
        y[c.ix], y[c.iq] = x0, c.g * e0
        y[c.i_s] = x0 + y[c.iq]
        atol = np.full(7 + c.nc, 1e-18)
        atol[[c.iv, c.iqd]], atol[c.ivp] = 1e-15, 1e-13
        play_z = np.zeros_like(truth.thresholds) if c.pi else None
        p = _Piece()
        p.chain, p.contact = c, False
        history = [0.0, 0.0]  # the two previous voltages asked for
        n_delay = math.floor(s.signal_chain.dac_delay_samples)
        frac = s.signal_chain.dac_delay_samples - n_delay
        ideal = c.wa == 0 and c.slew == 0
        out = {name: np.empty(len(volts)) for name in ("position", "sensor", "piezo_voltage")}
        for n, (u, temp, force, gap) in enumerate(zip(volts, temperatures, forces, gaps)):
            p.creep_w, p.expansion = self._terms(temp)
            p.terms, p.force, p.gap = self._hysteresis_terms(truth, temp), force, gap
            held = [u, *history]
            pieces = ([(frac * ts, held[n_delay + 1])] if frac > 0 else []) + [((1 - frac) * ts, held[n_delay])]
            history = [u, history[0]]
            if s.load.enabled and y[c.ix] + y[c.iq] != gap:  # the gap may have moved past the stage
                p.contact = y[c.ix] + y[c.iq] > gap
            for duration, vin in pieces:
                if ideal:  # the voltage steps, and the hysteresis with it
                    if c.pi:
                        play_update(play_z, truth.thresholds, vin)
                    else:
                        y[c.ih] = self._bw_volts(truth, p.terms, y[c.ih], y[c.ivp], vin)
                    y[c.ivp] = vin
                p.vin, p.z_start = vin, play_z.copy() if c.pi else None
                p.sigma = 1.0 if vin > y[c.ivp] else -1.0
                p.amp = "hold" if y[c.ivp] == vin or ideal else \
                    "slew" if c.slew > 0 and (c.wa == 0 or abs(vin - y[c.ivp]) * c.wa > c.slew) else "lag"
                h_event = (not c.pi) and p.amp != "hold" and y[c.ih] * p.sigma < 0
                t = 0.0
                for _ in range(64):
                    events = ([(_touch_down if p.contact else _touch_up, "contact")] if s.load.enabled else []) + \
                        ([(_let_go, "amplifier")] if p.amp == "slew" else []) + \
                        ([(_h_zero_up if p.sigma > 0 else _h_zero_down, "bouc_wen")] if h_event else [])
                    sol = solve_ivp(c.rhs, (t, duration), y, method="DOP853", rtol=self.rtol, atol=atol, args=(p,),
                                    events=[e for e, _ in events] or None)
                    y = sol.y[:, -1].copy()
                    if sol.status != 1:
                        break
                    t = sol.t[-1]
                    fired = events[next(i for i, te in enumerate(sol.t_events) if len(te))][1]
                    if fired == "contact":
                        p.contact = not p.contact
                    elif fired == "amplifier":  # the slew limit lets go: the lag (or the target) from here
                        p.amp = "lag" if c.wa > 0 else "hold"
                        if p.amp == "hold":
                            y[c.ivp] = vin
                    else:
                        h_event = False
                if c.pi:
                    play_update(play_z, truth.thresholds, y[c.ivp])
            out["position"][n] = y[c.ix] + y[c.iq]
            out["sensor"][n] = y[c.i_s] if c.ws > 0 else y[c.ix] + y[c.iq]
            out["piezo_voltage"][n] = y[c.ivp]
        return out


class _Piece:
    """What is held over one part of a sample: the amplifier's target and mode, the contact
    mode, the hysteresis and creep terms at the sample's temperature, force and gap."""


class _Chain:
    """The effects as one ODE in [x, x', z_1..z_n, q, q', s, Vp, h] (Bouc-Wen h; unused with PI)."""

    def __init__(self, s, truth, tau):
        st, ld, sc, sm = s.stage, s.load, s.signal_chain, s.second_mode
        self.truth, self.tau, self.nc = truth, tau, len(tau)
        self.m, self.b, self.k, self.p0 = st.mass_kg, st.damping_Ns_per_m, st.stiffness_N_per_m, st.disturbance_force_N
        self.kc, self.bc = ld.stiffness_N_per_m, ld.damping_Ns_per_m
        self.wa = 2 * math.pi * sc.amplifier_bandwidth_Hz
        self.slew = sc.amplifier_current_limit_mA * 1e-3 / (sc.piezo_capacitance_uF * 1e-6)
        self.ws = 2 * math.pi * sc.position_sensor_bandwidth_Hz
        self.wq, self.zeta, self.g = 2 * math.pi * sm.frequency_Hz, sm.damping_ratio, sm.modal_gain
        self.pi = s.hysteresis.family == "pi"
        nc = self.nc
        self.ix, self.iv, self.iz, self.iq, self.iqd, self.i_s, self.ivp, self.ih = 0, 1, 2, 2 + nc, 3 + nc, 4 + nc, 5 + nc, 6 + nc

    def rhs(self, t, yy, p):
        vp = yy[self.ivp]
        dvp = 0.0 if p.amp == "hold" else p.sigma * self.slew if p.amp == "slew" else self.wa * (p.vin - vp)
        dh = 0.0
        if self.pi:  # the voltage is monotone over the piece: the plays from its start give Hx
            zz = p.z_start.copy()
            play_update(zz, self.truth.thresholds, vp)
            hx = deadzone_superposition(float(zz @ p.terms), self.truth.dz_thresholds, self.truth.dz_weights)
        else:
            d_bw, alpha = p.terms
            h = yy[self.ih]
            hx = d_bw * vp - h
            dh = (alpha * d_bw - self.truth.beta * p.sigma * h - self.truth.gamma * abs(h)) * dvp
        z = yy[self.iz:self.iz + self.nc]
        w = hx + p.creep_w * z.sum() + p.expansion
        pos, vel = yy[self.ix] + yy[self.iq], yy[self.iv] + yy[self.iqd]
        fe = self.kc * (pos - p.gap) + self.bc * vel if p.contact else 0.0
        d = np.empty_like(yy)
        d[self.ix] = yy[self.iv]
        d[self.iv] = (self.k * w + self.p0 + p.force - fe - self.b * yy[self.iv] - self.k * yy[self.ix]) / self.m
        d[self.iz:self.iz + self.nc] = (hx - z) / self.tau
        d[self.iq] = yy[self.iqd]
        d[self.iqd] = self.g * self.wq**2 * w - 2 * self.zeta * self.wq * yy[self.iqd] - self.wq**2 * yy[self.iq]
        d[self.i_s] = self.ws * (pos - yy[self.i_s])
        d[self.ivp], d[self.ih] = dvp, dh
        return d


def _gap_distance(t, yy, p):
    c = p.chain
    return yy[c.ix] + yy[c.iq] - p.gap


def _touch_up(t, yy, p):
    return _gap_distance(t, yy, p)


def _touch_down(t, yy, p):
    return _gap_distance(t, yy, p)


def _let_go(t, yy, p):
    """Zero where the linear lag asks for less than the slew rate (or, without a lag, at the target)."""
    c = p.chain
    return (abs(p.vin - yy[c.ivp]) * c.wa - c.slew) if c.wa > 0 else (p.vin - yy[c.ivp]) * p.sigma


def _h_zero_up(t, yy, p):
    return yy[p.chain.ih]


def _h_zero_down(t, yy, p):
    return yy[p.chain.ih]


# Terminal events; a direction keeps an event from firing again where it just fired.
for _event, _direction in ((_touch_up, 1), (_touch_down, -1), (_let_go, -1), (_h_zero_up, 1), (_h_zero_down, -1)):
    _event.terminal, _event.direction = True, _direction
