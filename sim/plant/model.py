"""The floating-point reference plant: piezo stage, hysteresis, creep, temperature, load cell.

    m x'' + b x' + k x = k w + P - Fe                      (paper eq. 5)
    w  = Hx(v, T) + sum_j c_j(T) z_j + e(T)                 actuator displacement
    z_j' = (Hx - z_j) / tau_j                               linear creep operator (Kuhnen)
    Fe = kc (x - gap) + bc x'  while x > gap, else 0        load cell behind a gap

Hx is a modified Prandtl-Ishlinskii model (play operators, then a dead-zone superposition)
whose weights are calibrated so that the periodic 0..stroke_voltage_V loop has the scenario's
stroke and width at every temperature; e(T) is the stack's thermal expansion.

Stepping: the amplifier voltage and the temperature are held over a sample (zero-order hold;
both come from sampled signals). Over a sample the model is then linear, with a known
constant-plus-exponentials force, so each sample is integrated exactly in closed form. When
the stage makes or breaks contact, the crossing time is found by a safeguarded Newton search
on the closed-form solution and the step continues in the other mode (sub-steps).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from design.pi_operators import deadzone_superposition, play_update
from sim.plant.hysteresis import HysteresisTruth
from sim.plant.layout import (
    MAX_SWITCHES,
    N_PARAMS,
    P_B,
    P_BC,
    P_CREEP_PER_K,
    P_CREEP_W,
    P_EXPANSION,
    P_FORCE,
    P_GAP,
    P_H,
    P_K,
    P_KC,
    P_LOAD,
    P_M,
    P_TREF,
    _contact_force,
    _thermal_terms,
)
from sim.plant.scenario import Scenario, ScenarioError
from sim.plant.signal_chain import converters


# ----------------------------------------------------------------------------- mechanics
@njit(cache=True)
def _transition(m, b, k, t):
    """exp([[0, 1], [-k/m, -b/m]] t), in closed form for any damping."""
    alpha = b / (2.0 * m)
    w0sq = k / m
    disc = alpha * alpha - w0sq
    if disc < -1e-12 * w0sq:
        wd = math.sqrt(-disc)
        c, s = math.cos(wd * t), math.sin(wd * t) / wd
    elif disc > 1e-12 * w0sq:
        g = math.sqrt(disc)
        c, s = math.cosh(g * t), math.sinh(g * t) / g
    else:
        c, s = 1.0, t
    e = math.exp(-alpha * t)
    return e * (c + alpha * s), e * s, -e * w0sq * s, e * (c - alpha * s)


@njit(cache=True)
def _segment(x0, v0, z0, hx, cw, tau, force0, k_act, m, b, k, t):
    """State (x, v) after time t in one contact mode with mode damping b, stiffness k.

    The force is force0 + sum_j k_act cw_j (z0_j - hx) exp(-t/tau_j): a particular solution
    follows each exponential; the 2x2 transition matrix carries the rest.
    """
    xp0 = force0 / k
    vp0 = 0.0
    xp = xp0
    vp = 0.0
    for j in range(tau.shape[0]):
        amp = k_act * cw[j] * (z0[j] - hx) / (m / tau[j] ** 2 - b / tau[j] + k)
        decay = math.exp(-t / tau[j])
        xp0 += amp
        vp0 -= amp / tau[j]
        xp += amp * decay
        vp -= amp / tau[j] * decay
    f00, f01, f10, f11 = _transition(m, b, k, t)
    ex, ev = x0 - xp0, v0 - vp0
    return xp + f00 * ex + f01 * ev, vp + f10 * ex + f11 * ev


@njit(cache=True)
def _mode_terms(prm, contact, hx, cw, expansion):
    """(damping, stiffness, constant force) of the free or the contact mode."""
    k_act = prm[P_K]
    csum = 0.0
    for j in range(cw.shape[0]):
        csum += cw[j]
    force0 = k_act * (hx * (1.0 + csum) + expansion) + prm[P_FORCE]
    if contact:
        return prm[P_B] + prm[P_BC], k_act + prm[P_KC], force0 + prm[P_KC] * prm[P_GAP]
    return prm[P_B], k_act, force0


@njit(cache=True)
def _crossing(x0, v0, z0, hx, cw, tau, force0, k_act, m, b, k, gap, t_lo, t_hi):
    """Time in [t_lo, t_hi] where x = gap; x - gap changes sign over the bracket."""
    f_lo = _segment(x0, v0, z0, hx, cw, tau, force0, k_act, m, b, k, t_lo)[0] - gap
    t = 0.5 * (t_lo + t_hi)
    for _ in range(100):
        x, v = _segment(x0, v0, z0, hx, cw, tau, force0, k_act, m, b, k, t)
        f = x - gap
        if (f < 0.0) == (f_lo < 0.0):
            t_lo, f_lo = t, f
        else:
            t_hi = t
        t_new = t - f / v if v != 0.0 else -1.0
        if not (t_lo < t_new < t_hi):
            t_new = 0.5 * (t_lo + t_hi)  # Newton left the bracket: bisect
        if abs(t_new - t) < 1e-16 or t_hi - t_lo < 1e-15:
            return t_new
        t = t_new
    return t


@njit(cache=True)
def _velocity_zero(x0, v0, z0, hx, cw, tau, force0, k_act, m, b, k, t_lo, t_hi):
    """Time in [t_lo, t_hi] where the velocity changes sign (an extremum of x), by bisection."""
    v_lo = _segment(x0, v0, z0, hx, cw, tau, force0, k_act, m, b, k, t_lo)[1]
    for _ in range(60):
        t = 0.5 * (t_lo + t_hi)
        v = _segment(x0, v0, z0, hx, cw, tau, force0, k_act, m, b, k, t)[1]
        if (v < 0.0) == (v_lo < 0.0):
            t_lo, v_lo = t, v
        else:
            t_hi = t
    return 0.5 * (t_lo + t_hi)


@njit(cache=True)
def _advance(state, creep_z, prm, tau, hx, cw, expansion):
    """Integrate one sample of length prm[P_H] with contact switching; returns sub-step count."""
    x, v = state[0], state[1]
    m, k_act, gap = prm[P_M], prm[P_K], prm[P_GAP]
    load = prm[P_LOAD] > 0.0
    z = creep_z.copy()
    remaining = prm[P_H]
    segments = 0
    while remaining > 0.0 and segments < MAX_SWITCHES:
        segments += 1
        contact = load and (x > gap or (x == gap and v > 0.0))
        b, k, force0 = _mode_terms(prm, contact, hx, cw, expansion)
        x1, v1 = _segment(x, v, z, hx, cw, tau, force0, k_act, m, b, k, remaining)
        t_switch = -1.0
        if load:
            inside0 = contact
            inside1 = x1 > gap
            if inside0 != inside1:
                t_switch = _crossing(x, v, z, hx, cw, tau, force0, k_act, m, b, k, gap, 0.0, remaining)
            elif (v > 0.0) != (v1 > 0.0) and v != 0.0:
                # Extremum inside the sample: the stage may touch and leave within it.
                t_ext = _velocity_zero(x, v, z, hx, cw, tau, force0, k_act, m, b, k, 0.0, remaining)
                x_ext = _segment(x, v, z, hx, cw, tau, force0, k_act, m, b, k, t_ext)[0]
                if (x_ext > gap) != inside0:
                    t_switch = _crossing(x, v, z, hx, cw, tau, force0, k_act, m, b, k, gap, 0.0, t_ext)
        if t_switch <= 0.0 or t_switch >= remaining:
            x, v = x1, v1
            for j in range(z.shape[0]):
                z[j] = hx + (z[j] - hx) * math.exp(-remaining / tau[j])
            remaining = 0.0
        else:
            x, v = _segment(x, v, z, hx, cw, tau, force0, k_act, m, b, k, t_switch)
            x = gap  # exactly on the boundary; the sign of v picks the next mode
            for j in range(z.shape[0]):
                z[j] = hx + (z[j] - hx) * math.exp(-t_switch / tau[j])
            remaining -= t_switch
    if remaining > 0.0:  # chattering on the boundary: finish in the current mode
        contact = load and v > 0.0
        b, k, force0 = _mode_terms(prm, contact, hx, cw, expansion)
        x, v = _segment(x, v, z, hx, cw, tau, force0, k_act, m, b, k, remaining)
        for j in range(z.shape[0]):
            z[j] = hx + (z[j] - hx) * math.exp(-remaining / tau[j])
    state[0], state[1] = x, v
    creep_z[:] = z
    return segments


@njit(cache=True)
def _hysteresis(play_z, play_r, shape, dz_d, dz_s, t_grid, a_tab, b_tab, volts, temp):
    """Advance the play operators to `volts` and return Hx at temperature `temp`."""
    play_update(play_z, play_r, volts)
    a = np.interp(temp, t_grid, a_tab)
    b = np.interp(temp, t_grid, b_tab)
    y = a * play_z[0]
    for i in range(1, play_z.shape[0]):
        y += b * shape[i] * play_z[i]
    return deadzone_superposition(y, dz_d, dz_s)


@njit(cache=True)
def _step(state, play_z, creep_z, prm, play_r, shape, dz_d, dz_s, tau, t_grid, a_tab, b_tab, cw, volts, temp):
    """One sample: hysteresis at the held voltage, then exact integration. Returns Hx."""
    hx = _hysteresis(play_z, play_r, shape, dz_d, dz_s, t_grid, a_tab, b_tab, volts, temp)
    expansion = _thermal_terms(prm, tau, temp, cw)
    _advance(state, creep_z, prm, tau, hx, cw, expansion)
    return hx


@njit(cache=True)
def _run(state, play_z, creep_z, prm, play_r, shape, dz_d, dz_s, tau, t_grid, a_tab, b_tab, cw, volts, temps, out):
    """Open loop over a voltage sequence; out[k] = (x, v, Fe, Hx) at the start of sample k+1."""
    for n in range(volts.shape[0]):
        hx = _step(state, play_z, creep_z, prm, play_r, shape, dz_d, dz_s, tau, t_grid, a_tab, b_tab, cw,
                   volts[n], temps[n])
        out[n, 0] = state[0]
        out[n, 1] = state[1]
        out[n, 2] = _contact_force(prm, state[0], state[1])
        out[n, 3] = hx


# ----------------------------------------------------------------------------- the plant
def temperature_profile(scenario: Scenario, time):
    """Temperature (degC) at `time` (s): piecewise linear, held beyond the breakpoints."""
    t = scenario.temperature
    return np.interp(time, t.times_s, t.values_C)


class Plant:
    """The stage with its signal chain. Units are SI inside; the controller sees only codes.

    Use `measure()` for the ADC codes at the current sample instant and `apply(dac_code)` to
    hold a DAC code over one sample; `run_voltages()` drives it open loop at the amplifier
    output. `constant_temperature` overrides the scenario's profile (open-loop experiments).
    """

    def __init__(self, scenario: Scenario, constant_temperature: float | None = None):
        self.scenario = scenario
        self.constant_temperature = constant_temperature
        self.dac, self.amplifier, self.position_adc, self.force_adc = converters(scenario.signal_chain)
        temps = list(scenario.temperature.values_C) + list(scenario.openloop.temperatures_C)
        if constant_temperature is not None:
            temps.append(constant_temperature)
        self.hysteresis = HysteresisTruth(scenario.hysteresis, scenario.thermal, temps)
        st, ld, cr, th = scenario.stage, scenario.load, scenario.creep, scenario.thermal
        prm = np.zeros(N_PARAMS)
        prm[[P_M, P_B, P_K, P_FORCE]] = st.mass_kg, st.damping_Ns_per_m, st.stiffness_N_per_m, st.disturbance_force_N
        prm[[P_KC, P_BC, P_GAP, P_LOAD]] = ld.stiffness_N_per_m, ld.damping_Ns_per_m, ld.gap_um * 1e-6, float(ld.enabled)
        prm[[P_CREEP_W, P_CREEP_PER_K, P_TREF]] = cr.weight_per_decade, th.creep_per_K, scenario.hysteresis.reference_temperature_C
        prm[[P_EXPANSION, P_H]] = th.expansion_um_per_K * 1e-6, scenario.run.sample_time_s
        self.params = prm
        self._load, self._gap = ld.enabled, ld.gap_um * 1e-6
        self._kc, self._bc = ld.stiffness_N_per_m, ld.damping_Ns_per_m
        run_times = np.arange(scenario.steps + 1) * scenario.run.sample_time_s
        self._temps = (np.full(len(run_times), float(constant_temperature)) if constant_temperature is not None
                       else temperature_profile(scenario, run_times)).tolist()
        self.tau = np.array(cr.time_constants_s, dtype=float)
        h = self.hysteresis
        self._tables = (h.thresholds, h.shape, h.dz_thresholds, h.dz_weights, self.tau, h.t_grid, h.a_table, h.b_table)
        self.reset()

    # -- state
    def reset(self) -> None:
        """Rest at 0 V with the play operators relaxed; the stage sits at its static position."""
        self.k = 0
        self.play_z = np.zeros_like(self.hysteresis.thresholds)
        self.creep_z = np.zeros_like(self.tau)
        self._cw = np.zeros_like(self.tau)
        expansion = _thermal_terms(self.params, self.tau, self.temperature(0.0), self._cw)
        x0 = expansion + self.params[P_FORCE] / self.params[P_K]
        self.state = np.array([x0, 0.0])
        if _contact_force(self.params, x0, 0.0) != 0.0:
            raise ScenarioError("the stage starts inside the load-cell gap: set load.gap_um above the rest position")
        rng = np.random.default_rng(self.scenario.run.seed)
        n = self.scenario.steps + 1
        chain = self.scenario.signal_chain
        self._position_noise = rng.standard_normal(n) * chain.position_noise_nm * 1e-9
        self._force_noise = rng.standard_normal(n) * chain.force_noise_mN * 1e-3

    @property
    def time(self) -> float:
        """Time of the current sample instant (s)."""
        return self.k * self.scenario.run.sample_time_s

    @property
    def position(self) -> float:
        """Stage position now (m), noise-free."""
        return float(self.state[0])

    @property
    def velocity(self) -> float:
        """Stage velocity now (m/s)."""
        return float(self.state[1])

    @property
    def contact_force(self) -> float:
        """Load-cell force now (N), noise-free; 0 out of contact."""
        x, v = float(self.state[0]), float(self.state[1])
        if self._load and x > self._gap:  # same law as _contact_force, on Python floats (per-sample path)
            return self._kc * (x - self._gap) + self._bc * v
        return 0.0

    def temperature(self, time: float) -> float:
        """Stage temperature at a time: the constant one if set, else the scenario's profile.

        Parameters
        ----------
        time : float
            Time (s).

        Returns
        -------
        float
            Temperature (degC).
        """
        if self.constant_temperature is not None:
            return float(self.constant_temperature)
        return float(temperature_profile(self.scenario, time))

    def temperature_now(self) -> float:
        """Temperature at the current sample instant (tabulated for the scenario's run).

        Returns
        -------
        float
            Temperature (degC).
        """
        return self._temps[self.k] if self.k < len(self._temps) else self.temperature(self.time)

    # -- one sample
    def measure(self) -> tuple[int, int]:
        """(position code, force code) sampled now, with sensor noise.

        Returns
        -------
        tuple of int
            Position ADC code and force ADC code.
        """
        i = min(self.k, len(self._position_noise) - 1)
        pos = self.position_adc.code_of(float(self.state[0]) + self._position_noise[i])
        force = self.force_adc.code_of(self.contact_force + self._force_noise[i])
        return pos, force

    def apply(self, dac_code: int) -> float:
        """Hold `dac_code` for one sample; returns the amplifier voltage applied.

        Parameters
        ----------
        dac_code : int
            DAC code; clamped to the code range.

        Returns
        -------
        float
            Amplifier output voltage held over the sample (V), after its saturation.
        """
        code = min(max(int(dac_code), 0), self.dac.max_code)
        volts = self.amplifier.volts(self.dac.low + code * self.dac.lsb)
        self.apply_voltage(volts)
        return volts

    def apply_voltage(self, volts: float) -> float:
        """Hold an amplifier output voltage for one sample (bypasses the DAC); returns Hx.

        Parameters
        ----------
        volts : float
            Amplifier output voltage (V), applied as given (no saturation).

        Returns
        -------
        float
            Hysteresis output Hx at the held voltage (m).
        """
        hx = _step(self.state, self.play_z, self.creep_z, self.params, *self._tables, self._cw,
                   float(volts), self.temperature_now())
        self.k += 1
        return hx

    # -- whole runs
    def run_voltages(self, volts) -> dict[str, np.ndarray]:
        """Drive the stage open loop with amplifier voltages (one per sample), from the current state.

        Returns arrays over samples 0..n: time, volts (held from each instant), temperature,
        position, velocity, contact_force, hysteresis output, and the ADC readings in SI units.

        Parameters
        ----------
        volts : array_like
            Amplifier output voltage for each of n samples (V), applied as given.

        Returns
        -------
        dict of str to numpy.ndarray
            n + 1 entries each: time (s), volts (V), temperature (degC), position (m), velocity
            (m/s), contact_force (N), hysteresis Hx (m; NaN at the first instant),
            measured_position (m) and measured_force (N).
        """
        volts = np.asarray(volts, dtype=float)
        n = len(volts)
        ts = self.scenario.run.sample_time_s
        time = (self.k + np.arange(n + 1)) * ts
        temps = temperature_profile(self.scenario, time) if self.constant_temperature is None \
            else np.full(n + 1, float(self.constant_temperature))
        out = np.empty((n, 4))
        first = (self.position, self.velocity, self.contact_force)
        start = self.k
        _run(self.state, self.play_z, self.creep_z, self.params, *self._tables, self._cw, volts, temps[:n], out)
        self.k += n
        position = np.concatenate([[first[0]], out[:, 0]])
        force = np.concatenate([[first[2]], out[:, 2]])
        noise_index = np.minimum(np.arange(start, start + n + 1), len(self._position_noise) - 1)
        measured_pos = self.position_adc.to_value(self.position_adc.to_code(position + self._position_noise[noise_index]))
        measured_force = self.force_adc.to_value(self.force_adc.to_code(force + self._force_noise[noise_index]))
        return {
            "time": time, "volts": np.concatenate([volts, [volts[-1] if n else 0.0]]), "temperature": temps,
            "position": position, "velocity": np.concatenate([[first[1]], out[:, 1]]), "contact_force": force,
            "hysteresis": np.concatenate([[np.nan], out[:, 3]]),
            "measured_position": measured_pos, "measured_force": measured_force,
        }
