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

The kernels here are the nominal plant. A scenario that sets any of the effects of issue 14
(DAC delay, amplifier lag and slew limit, sensor lag and drift, a second structural mode, a
disturbance force, a moving load cell, the Bouc-Wen truth) is stepped by `sim.plant.effects`
instead; with every effect key at its default this module runs alone, as before.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from design.pi_operators import deadzone_superposition, play_update
from sim.plant.bouc_wen import BoucWenTruth
from sim.plant.effects import (
    _outputs_fx,
    _run_fx,
    _step_fx,
    effect_parameters,
    modal_tables,
    no_transition_tables,
    transition_tables,
    work_buffers,
)
from sim.plant.hysteresis import HysteresisTruth
from sim.plant.layout import (
    AX_Q,
    AX_SENSOR,
    AX_VP,
    FAMILY_BOUC_WEN,
    FAMILY_PI,
    FX_MODE_GAIN,
    MAX_SWITCHES,
    N_AUX,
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
    interp_at,
)
from sim.plant.scenario import Scenario, ScenarioError
from sim.plant.signal_chain import converters
from sim.plant.signals import disturbance_force, load_position

# Tables of the effects kernel when no effect is on (the kernel is then never called).
_NO_MODAL = (np.zeros((2, 2), complex), np.zeros((2, 2, 2), complex), np.zeros((2, 2, 2), complex),
             np.zeros((2, 2), complex), np.zeros((2, 2), complex), np.zeros((2, 2)), -1, -1, 1e300)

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
def _segment(x0, v0, z0, hx, cw, tau, force0, k_act, m, b, k, t, pre):
    """State (x, v) after time t in one contact mode with mode damping b, stiffness k.

    The force is force0 + sum_j k_act cw_j (z0_j - hx) exp(-t/tau_j): a particular solution
    follows each exponential; the 2x2 transition matrix carries the rest. `pre` row 2 is the
    scratch row `_segment_at` reads (`sample_transitions`).
    """
    row = pre[2]
    row[0], row[1], row[2], row[3] = _transition(m, b, k, t)
    nc = tau.shape[0]
    for j in range(nc):
        row[4 + j] = math.exp(-t / tau[j])
        row[4 + nc + j] = m / tau[j] ** 2 - b / tau[j] + k
    return _segment_at(x0, v0, z0, hx, cw, tau, force0, k_act, k, row)


@njit(cache=True)
def _segment_at(x0, v0, z0, hx, cw, tau, force0, k_act, k, row):
    """`_segment` from a row of `sample_transitions`: the transition (4), e^(-t/tau_j), and the
    particular solution's denominators m / tau_j^2 - b / tau_j + k, all at its t."""
    nc = tau.shape[0]
    xp0 = force0 / k
    vp0 = 0.0
    xp = xp0
    vp = 0.0
    for j in range(nc):
        amp = k_act * cw[j] * (z0[j] - hx) / row[4 + nc + j]
        decay = row[4 + j]
        xp0 += amp
        vp0 -= amp / tau[j]
        xp += amp * decay
        vp -= amp / tau[j] * decay
    f00, f01, f10, f11 = row[0], row[1], row[2], row[3]
    ex, ev = x0 - xp0, v0 - vp0
    return xp + f00 * ex + f01 * ev, vp + f10 * ex + f11 * ev


@njit(cache=True)
def sample_transitions(prm, tau):
    """`_segment`'s numbers over one whole sample, per contact mode, computed once per plant.

    Row 0 free, row 1 in contact: the 2x2 transition at t = prm[P_H], e^(-h/tau_j) and the
    denominators, by the same expressions as `_segment` (so the same bits); row 2 is scratch.

    Parameters
    ----------
    prm : numpy.ndarray
        The packed parameters (P_*).
    tau : numpy.ndarray
        Creep time constants (s).

    Returns
    -------
    numpy.ndarray
        (3, 4 + 2 n_creep).
    """
    nc = tau.shape[0]
    pre = np.zeros((3, 4 + 2 * nc))
    for contact in range(2):
        b = prm[P_B] + prm[P_BC] if contact else prm[P_B]
        k = prm[P_K] + prm[P_KC] if contact else prm[P_K]
        _segment(0.0, 0.0, np.zeros(nc), 0.0, np.zeros(nc), tau, 0.0, prm[P_K], prm[P_M], b, k, prm[P_H], pre)
        pre[contact] = pre[2]
    return pre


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
def _crossing(x0, v0, z0, hx, cw, tau, force0, k_act, m, b, k, gap, t_lo, t_hi, pre):
    """Time in [t_lo, t_hi] where x = gap; x - gap changes sign over the bracket."""
    f_lo = _segment(x0, v0, z0, hx, cw, tau, force0, k_act, m, b, k, t_lo, pre)[0] - gap
    t = 0.5 * (t_lo + t_hi)
    for _ in range(100):
        x, v = _segment(x0, v0, z0, hx, cw, tau, force0, k_act, m, b, k, t, pre)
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
def _velocity_zero(x0, v0, z0, hx, cw, tau, force0, k_act, m, b, k, t_lo, t_hi, pre):
    """Time in [t_lo, t_hi] where the velocity changes sign (an extremum of x), by bisection."""
    v_lo = _segment(x0, v0, z0, hx, cw, tau, force0, k_act, m, b, k, t_lo, pre)[1]
    for _ in range(60):
        t = 0.5 * (t_lo + t_hi)
        v = _segment(x0, v0, z0, hx, cw, tau, force0, k_act, m, b, k, t, pre)[1]
        if (v < 0.0) == (v_lo < 0.0):
            t_lo, v_lo = t, v
        else:
            t_hi = t
    return 0.5 * (t_lo + t_hi)


@njit(cache=True)
def _stays_on_its_side(x0, v0, z0, hx, cw, tau, force0, k_act, m, k, row, gap, inside):
    """Whether x stays on its side of the gap all through the sample (then no extremum search).

    x = xp + the free response of m x'' + b x' + k x = 0, whose energy (m x'^2 + k x^2)/2 cannot
    grow (b >= 0): so |x - xp| <= sqrt(ex^2 + (m/k) ev^2), with ex, ev the free response's start;
    and |xp - force0/k| <= sum_j |amp_j|. A relative margin of 1e-9 covers rounding.
    """
    nc = tau.shape[0]
    centre = force0 / k
    reach = 0.0
    xp0, vp0 = centre, 0.0
    for j in range(nc):
        amp = k_act * cw[j] * (z0[j] - hx) / row[4 + nc + j]
        reach += abs(amp)
        xp0 += amp
        vp0 -= amp / tau[j]
    ex, ev = x0 - xp0, v0 - vp0
    reach += math.sqrt(ex * ex + m / k * ev * ev)
    reach += 1e-9 * (abs(centre) + reach) + 1e-18
    return centre - reach > gap if inside else centre + reach < gap


@njit(cache=True)
def _advance(state, creep_z, prm, tau, hx, cw, expansion, pre):
    """Integrate one sample of length prm[P_H] with contact switching; returns sub-step count.

    A whole sample in one mode reads its transition from `pre` (`sample_transitions`); only
    the pieces of a sample that switches contact compute theirs.
    """
    x, v = state[0], state[1]
    m, k_act, gap = prm[P_M], prm[P_K], prm[P_GAP]
    load = prm[P_LOAD] > 0.0
    z = creep_z  # advanced in place (each z_j is read only at the segment's start)
    h = prm[P_H]
    remaining = h
    segments = 0
    while remaining > 0.0 and segments < MAX_SWITCHES:
        segments += 1
        contact = load and (x > gap or (x == gap and v > 0.0))
        b, k, force0 = _mode_terms(prm, contact, hx, cw, expansion)
        whole = remaining == h
        row = pre[1 if contact else 0] if whole else pre[2]
        if whole:
            x1, v1 = _segment_at(x, v, z, hx, cw, tau, force0, k_act, k, row)
        else:
            x1, v1 = _segment(x, v, z, hx, cw, tau, force0, k_act, m, b, k, remaining, pre)
        t_switch = -1.0
        if load:
            inside0 = contact
            inside1 = x1 > gap
            if inside0 != inside1:
                t_switch = _crossing(x, v, z, hx, cw, tau, force0, k_act, m, b, k, gap, 0.0, remaining, pre)
            elif (v > 0.0) != (v1 > 0.0) and v != 0.0 and not _stays_on_its_side(x, v, z, hx, cw, tau, force0, k_act, m, k,
                                                                                   row, gap, inside0):
                # Extremum inside the sample: the stage may touch and leave within it.
                t_ext = _velocity_zero(x, v, z, hx, cw, tau, force0, k_act, m, b, k, 0.0, remaining, pre)
                x_ext = _segment(x, v, z, hx, cw, tau, force0, k_act, m, b, k, t_ext, pre)[0]
                if (x_ext > gap) != inside0:
                    t_switch = _crossing(x, v, z, hx, cw, tau, force0, k_act, m, b, k, gap, 0.0, t_ext, pre)
        if t_switch <= 0.0 or t_switch >= remaining:
            x, v = x1, v1
            for j in range(z.shape[0]):
                z[j] = hx + (z[j] - hx) * (row[4 + j] if whole else math.exp(-remaining / tau[j]))
            remaining = 0.0
        else:
            x, v = _segment(x, v, z, hx, cw, tau, force0, k_act, m, b, k, t_switch, pre)
            x = gap  # exactly on the boundary; the sign of v picks the next mode
            for j in range(z.shape[0]):
                z[j] = hx + (z[j] - hx) * math.exp(-t_switch / tau[j])
            remaining -= t_switch
    if remaining > 0.0:  # chattering on the boundary: finish in the current mode
        contact = load and v > 0.0
        b, k, force0 = _mode_terms(prm, contact, hx, cw, expansion)
        x, v = _segment(x, v, z, hx, cw, tau, force0, k_act, m, b, k, remaining, pre)
        for j in range(z.shape[0]):
            z[j] = hx + (z[j] - hx) * math.exp(-remaining / tau[j])
    state[0], state[1] = x, v
    return segments


@njit(cache=True)
def _hysteresis(play_z, play_r, shape, dz_d, dz_s, t_grid, a_tab, b_tab, volts, temp):
    """Advance the play operators to `volts` and return Hx at temperature `temp`."""
    play_update(play_z, play_r, volts)
    a = interp_at(temp, t_grid, a_tab)
    b = interp_at(temp, t_grid, b_tab)
    y = a * play_z[0]
    for i in range(1, play_z.shape[0]):
        y += b * shape[i] * play_z[i]
    return deadzone_superposition(y, dz_d, dz_s)


@njit(cache=True)
def _step(state, play_z, creep_z, prm, play_r, shape, dz_d, dz_s, tau, t_grid, a_tab, b_tab, cw, volts, temp, pre):
    """One sample: hysteresis at the held voltage, then exact integration. Returns Hx.

    `pre` is the plant's `sample_transitions` (its row 2 is scratch)."""
    hx = _hysteresis(play_z, play_r, shape, dz_d, dz_s, t_grid, a_tab, b_tab, volts, temp)
    expansion = _thermal_terms(prm, tau, temp, cw)
    _advance(state, creep_z, prm, tau, hx, cw, expansion, pre)
    return hx


@njit(cache=True)
def _run(state, play_z, creep_z, prm, play_r, shape, dz_d, dz_s, tau, t_grid, a_tab, b_tab, cw, volts, temps, out, pre):
    """Open loop over a voltage sequence; out[k] = (x, v, Fe, Hx) at the start of sample k+1."""
    for n in range(volts.shape[0]):
        hx = _step(state, play_z, creep_z, prm, play_r, shape, dz_d, dz_s, tau, t_grid, a_tab, b_tab, cw,
                   volts[n], temps[n], pre)
        out[n, 0] = state[0]
        out[n, 1] = state[1]
        out[n, 2] = _contact_force(prm, state[0], state[1])
        out[n, 3] = hx


# ----------------------------------------------------------------------------- the plant
def temperature_profile(scenario: Scenario, time):
    """Temperature (degC) at `time` (s): piecewise linear, held beyond the breakpoints."""
    t = scenario.temperature
    return np.interp(time, t.times_s, t.values_C)


def effects_on(scenario: Scenario) -> bool:
    """Whether any effect beyond the nominal plant is set (then `sim.plant.effects` steps it).

    Parameters
    ----------
    scenario : Scenario
        The scenario.

    Returns
    -------
    bool
        False when every effect key has its default: the nominal kernel runs, as before.
    """
    sc = scenario.signal_chain
    return (sc.dac_delay_samples > 0 or sc.amplifier_bandwidth_Hz > 0 or sc.amplifier_current_limit_mA > 0
            or sc.position_sensor_bandwidth_Hz > 0 or sc.position_drift_nm_per_K != 0
            or scenario.second_mode.modal_gain > 0 or scenario.disturbance.kind != "none"
            or scenario.load.motion != "fixed" or scenario.hysteresis.family != "pi")


class Plant:
    """The stage with its signal chain. Units are SI inside; the controller sees only codes.

    Use `measure()` for the ADC codes at the current sample instant and `apply(dac_code)` to
    hold a DAC code over one sample; `run_voltages()` drives it open loop at the amplifier
    output. `constant_temperature` overrides the scenario's profile (open-loop experiments).
    With every effect key at its default the nominal kernel above steps the plant; otherwise
    `sim.plant.effects` does (`effects` tells which). `position` is then the end effector's
    (stage plus second mode), and the sensor reads it through its lag and drift.
    """

    def __init__(self, scenario: Scenario, constant_temperature: float | None = None):
        self.scenario = scenario
        self.constant_temperature = constant_temperature
        self.effects = effects_on(scenario)
        self.dac, self.amplifier, self.position_adc, self.force_adc = converters(scenario.signal_chain)
        temps = list(scenario.temperature.values_C) + list(scenario.openloop.temperatures_C)
        if constant_temperature is not None:
            temps.append(constant_temperature)
        st, ld, cr, th = scenario.stage, scenario.load, scenario.creep, scenario.thermal
        self.tau = np.array(cr.time_constants_s, dtype=float)
        if scenario.hysteresis.family == "bouc_wen":
            self.hysteresis = h = BoucWenTruth(scenario.hysteresis, scenario.thermal, temps)
            none = np.zeros(1)  # the PI tables the kernels take, unused
            self._tables = (none, none, none, np.ones(1), self.tau, h.t_grid, np.zeros_like(h.t_grid), np.zeros_like(h.t_grid))
            self._bw_tables = (h.t_grid, h.d_table, h.alpha_table)
            truth = (FAMILY_BOUC_WEN, h.node_dv, h.beta, h.gamma)
        else:
            self.hysteresis = h = HysteresisTruth(scenario.hysteresis, scenario.thermal, temps)
            self._tables = (h.thresholds, h.shape, h.dz_thresholds, h.dz_weights, self.tau, h.t_grid, h.a_table, h.b_table)
            self._bw_tables = (h.t_grid, np.zeros_like(h.t_grid), np.zeros_like(h.t_grid))
            truth = (FAMILY_PI, 0.0, 0.0, 0.0)
        prm = np.zeros(N_PARAMS)
        prm[[P_M, P_B, P_K, P_FORCE]] = st.mass_kg, st.damping_Ns_per_m, st.stiffness_N_per_m, st.disturbance_force_N
        prm[[P_KC, P_BC, P_GAP, P_LOAD]] = ld.stiffness_N_per_m, ld.damping_Ns_per_m, ld.gap_um * 1e-6, float(ld.enabled)
        prm[[P_CREEP_W, P_CREEP_PER_K, P_TREF]] = cr.weight_per_decade, th.creep_per_K, scenario.hysteresis.reference_temperature_C
        prm[[P_EXPANSION, P_H]] = th.expansion_um_per_K * 1e-6, scenario.run.sample_time_s
        self.params = prm
        self._transitions = sample_transitions(prm, self.tau)  # the nominal kernel's per-sample numbers
        self._load, self._gap = ld.enabled, ld.gap_um * 1e-6
        self._kc, self._bc = ld.stiffness_N_per_m, ld.damping_Ns_per_m
        run_times = np.arange(scenario.steps + 1) * scenario.run.sample_time_s
        self._temps = (np.full(len(run_times), float(constant_temperature)) if constant_temperature is not None
                       else temperature_profile(scenario, run_times)).tolist()
        # Effects: the linear part diagonalised, their parameters, and the held inputs per sample.
        gain = scenario.second_mode.modal_gain if self.effects else 0.0
        self._modal = modal_tables(scenario, gain) if self.effects else _NO_MODAL
        self.fx = effect_parameters(scenario, *truth, self._modal)
        # and the transition of each piece of a sample, precomputed (sim.plant.effects.transition_tables)
        self._modal = self._modal[:6] + (transition_tables(self._modal, self.fx, self.tau, scenario.run.sample_time_s)
                                         if self.effects else no_transition_tables())
        self._buffers = work_buffers(self.fx, len(self._tables[0]), len(self._tables[2]), len(self.tau))
        self._forces = disturbance_force(scenario, np.arange(scenario.steps + 1))
        self._gaps = load_position(scenario, run_times)
        self.reset()

    # -- state
    def reset(self) -> None:
        """Rest at 0 V with the play operators relaxed; the stage sits at its static position."""
        self.k = 0
        self.play_z = np.zeros_like(self._tables[0])
        self.creep_z = np.zeros_like(self.tau)
        self._cw = np.zeros_like(self.tau)
        expansion = _thermal_terms(self.params, self.tau, self.temperature(0.0), self._cw)
        x0 = expansion + self.params[P_FORCE] / self.params[P_K]
        self.state = np.array([x0, 0.0])
        # The second mode at rest deflects by g times the actuator's displacement (its expansion).
        self.aux = np.zeros(N_AUX)
        self.aux[AX_Q] = self.fx[FX_MODE_GAIN] * expansion if self.effects else 0.0
        self.aux[AX_SENSOR] = x0 + self.aux[AX_Q]
        gap0 = float(self._gaps[0])
        if self._load and x0 + self.aux[AX_Q] > gap0:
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

    def _held(self, k: int) -> tuple[float, float]:
        """(disturbance force N, load-cell position m) held over sample k."""
        if k < len(self._gaps):
            return float(self._forces[k]), float(self._gaps[k])
        return (float(disturbance_force(self.scenario, [k])[0]),
                float(load_position(self.scenario, k * self.scenario.run.sample_time_s)))

    def _outputs(self) -> tuple[float, float, float, float]:
        """(position m, velocity m/s, contact force N, sensor output m) now, with the effects."""
        return _outputs_fx(self.state, self.aux, self.params, self.fx, self.temperature_now(), self._held(self.k)[1])

    @property
    def position(self) -> float:
        """End-effector position now (m), noise-free: the stage's, plus the second mode's q."""
        if self.effects:
            return self._outputs()[0]
        return float(self.state[0])

    @property
    def velocity(self) -> float:
        """End-effector velocity now (m/s)."""
        if self.effects:
            return self._outputs()[1]
        return float(self.state[1])

    @property
    def contact_force(self) -> float:
        """Load-cell force now (N), noise-free; 0 out of contact."""
        if self.effects:
            return self._outputs()[2]
        x, v = float(self.state[0]), float(self.state[1])
        if self._load and x > self._gap:  # same law as _contact_force, on Python floats (per-sample path)
            return self._kc * (x - self._gap) + self._bc * v
        return 0.0

    @property
    def piezo_voltage(self) -> float:
        """Voltage on the piezo now (V): the amplifier's lagging, slewing output (effects path only; NaN otherwise)."""
        return float(self.aux[AX_VP]) if self.effects else math.nan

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
        if self.effects:
            _, _, fe, sensed = self._outputs()
            return (self.position_adc.code_of(sensed + self._position_noise[i]),
                    self.force_adc.code_of(fe + self._force_noise[i]))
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
            Amplifier output voltage asked for over the sample (V), after its saturation (the
            piezo voltage lags it when [signal_chain] sets a delay, bandwidth or current limit).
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
            Amplifier output voltage (V), applied as given (no saturation); with the effects,
            what the amplifier is asked for at this instant (delayed, lagged, slew-limited).

        Returns
        -------
        float
            Hysteresis output Hx (m): at the held voltage; with the effects, at the sample's end.
        """
        if self.effects:
            force, gap = self._held(self.k)
            hx = _step_fx(self.state, self.play_z, self.creep_z, self.aux, self.params, self.fx, self._tables,
                          self._bw_tables, self._modal, self._buffers, self._cw, float(volts), self.temperature_now(), force, gap)
        else:
            hx = _step(self.state, self.play_z, self.creep_z, self.params, *self._tables, self._cw,
                       float(volts), self.temperature_now(), self._transitions)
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
            n + 1 entries each: time (s), volts (V, asked for from each instant), temperature
            (degC), position (m), velocity (m/s), contact_force (N), hysteresis Hx (m, of the
            sample ending at each instant; NaN at the first), piezo_voltage (V, at each instant;
            NaN at the first), sensor_position (m, the sensor's analog output before noise),
            measured_position (m) and measured_force (N).
        """
        volts = np.asarray(volts, dtype=float)
        n = len(volts)
        ts = self.scenario.run.sample_time_s
        time = (self.k + np.arange(n + 1)) * ts
        temps = temperature_profile(self.scenario, time) if self.constant_temperature is None \
            else np.full(n + 1, float(self.constant_temperature))
        start = self.k
        if self.effects:
            index = np.arange(start, start + n + 1)
            forces = np.where(index < len(self._forces), self._forces[np.minimum(index, len(self._forces) - 1)],
                              disturbance_force(self.scenario, index))
            gaps = np.where(index < len(self._gaps), self._gaps[np.minimum(index, len(self._gaps) - 1)],
                            load_position(self.scenario, time))
            first = _outputs_fx(self.state, self.aux, self.params, self.fx, temps[0], gaps[0])
            out = np.empty((n, 6))
            _run_fx(self.state, self.play_z, self.creep_z, self.aux, self.params, self.fx, self._tables, self._bw_tables,
                    self._modal, self._buffers, self._cw, volts, temps, forces, gaps, out)
            sensed = np.concatenate([[first[3]], out[:, 4]])
            piezo = np.concatenate([[np.nan], out[:, 5]])
        else:
            out = np.empty((n, 4))
            first = (self.position, self.velocity, self.contact_force)
            _run(self.state, self.play_z, self.creep_z, self.params, *self._tables, self._cw, volts, temps[:n], out,
                 self._transitions)
        self.k += n
        position = np.concatenate([[first[0]], out[:, 0]])
        force = np.concatenate([[first[2]], out[:, 2]])
        if not self.effects:
            sensed, piezo = position, np.concatenate([[np.nan], volts])
        noise_index = np.minimum(np.arange(start, start + n + 1), len(self._position_noise) - 1)
        measured_pos = self.position_adc.to_value(self.position_adc.to_code(sensed + self._position_noise[noise_index]))
        measured_force = self.force_adc.to_value(self.force_adc.to_code(force + self._force_noise[noise_index]))
        return {
            "time": time, "volts": np.concatenate([volts, [volts[-1] if n else 0.0]]), "temperature": temps,
            "position": position, "velocity": np.concatenate([[first[1]], out[:, 1]]), "contact_force": force,
            "hysteresis": np.concatenate([[np.nan], out[:, 3]]), "piezo_voltage": piezo, "sensor_position": sensed,
            "measured_position": measured_pos, "measured_force": measured_force,
        }
