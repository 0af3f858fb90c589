"""Float reference controllers: what the firmware computes each sample, in double precision.

Both laws share the signal chain and the hysteresis compensator, so Table 2 compares the
feedback laws alone:

    codes -> SI (position y, contact force Fe)
    SMC:  observer -> x^, v^, a^, Pest = d^ (docs/laws.md, 2.7), impedance error Ie, sliding S,
          force command u (N), displacement asked of the actuator x_cmd = u / k
    PID:  x_cmd = xd + kp e + ki int(e) + kd de/dt (filtered),  e = xd - y
    both: clamp x_cmd to the actuator's displacement range, the notch if the design has one
          (docs/laws.md, 5; clamped again), Gamma^-1 (inverse PI, per sample), clamp the voltage,
          DAC code.

Anti-windup: when x_cmd is clamped, S (SMC) or the integral (PID) is not advanced in the
direction that deepens the saturation (conditional integration), and the observer is fed the
force actually asked of the actuator (k times the clamped displacement), so Pest does not
absorb the saturation.

The step takes the reference as position, velocity and acceleration (SI); the harness computes
them from the scenario's trajectory. Each is first clamped to its declared range (design.json's
`ranges`), as the firmware does: the fixed-point design proves its words only for those.
"""
from __future__ import annotations

import math

import mpmath
import numpy as np

from design.numerics import MP_DIGITS, exp
from design.observer import ObserverFloat
from design.pi_model import PIModel
from design.typed import Converters as ConvertersSpec
from design.typed import Design, typed_design


def sat(value: float) -> float:
    """`value` clamped to [-1, 1].

    Parameters
    ----------
    value : float
        Any real number (dimensionless: S / phi).

    Returns
    -------
    float
        The clamped value.
    """
    return -1.0 if value < -1.0 else 1.0 if value > 1.0 else value


class Compensator:
    """Gamma^-1 per sample: target displacement (m) -> piezo voltage (V), from a PI model dict."""

    def __init__(self, pi_model: dict, voltage_min: float, voltage_max: float):
        inv = pi_model["inverse"]
        self.r = [float(v) for v in inv["play"]["r"]]
        self.w = [float(v) for v in inv["play"]["w"]]
        self.d = [float(v) for v in inv["deadzone"]["d"]]
        self.s = [float(v) for v in inv["deadzone"]["s"]]
        self.play_offset = float(pi_model["play_offset"])
        self.in_off, self.in_scale = float(pi_model["input"]["offset"]), float(pi_model["input"]["scale"])
        self.out_off, self.out_scale = float(pi_model["output"]["offset"]), float(pi_model["output"]["scale"])
        self.v_min, self.v_max = voltage_min, voltage_max
        self.reset()

    def reset(self) -> None:
        """Play states to zero: the model's rest (its input offset)."""
        self.z = [0.0] * len(self.r)  # rest at the model's input offset

    def __call__(self, target: float) -> tuple[float, bool]:
        """(voltage, clamped) for a target displacement."""
        y = (target - self.out_off) / self.out_scale
        g = -self.play_offset
        for d, s in zip(self.d, self.s):  # inverse dead zone S^-1
            g += s * (max(y - d, 0.0) if d > 0 else min(y - d, 0.0) if d < 0 else y)
        u = 0.0
        for i, r in enumerate(self.r):  # inverse plays H^-1
            self.z[i] = max(g - r, min(g + r, self.z[i]))
            u += self.w[i] * self.z[i]
        volts = self.in_off + self.in_scale * u
        clamped = min(max(volts, self.v_min), self.v_max)
        return clamped, clamped != volts


class Converters:
    """Code <-> SI conversions the controller uses (from the design's typed `converters`)."""

    def __init__(self, conv: ConvertersSpec):
        pos, force, dac = conv.position_adc, conv.force_adc, conv.dac
        self.pos_low, self.pos_lsb = pos.min, (pos.max - pos.min) / 2 ** pos.bits
        self.force_low, self.force_lsb = force.min, (force.max - force.min) / 2 ** force.bits
        self.dac_low, self.dac_lsb = dac.min, (dac.max - dac.min) / 2 ** dac.bits
        self.dac_top = 2 ** dac.bits - 1
        self.gain = conv.amplifier_gain

    def position(self, code: int) -> float:
        """Position that a position-ADC code stands for.

        Parameters
        ----------
        code : int
            Position ADC code.

        Returns
        -------
        float
            Position (m).
        """
        return self.pos_low + code * self.pos_lsb

    def force(self, code: int) -> float:
        """Contact force that a force-ADC code stands for.

        Parameters
        ----------
        code : int
            Force ADC code.

        Returns
        -------
        float
            Force (N).
        """
        return self.force_low + code * self.force_lsb

    def dac_code(self, volts: float) -> int:
        """Nearest DAC code to a piezo voltage, through the amplifier gain, saturated.

        Parameters
        ----------
        volts : float
            Piezo voltage at the amplifier output (V).

        Returns
        -------
        int
            DAC code in 0 .. 2**bits - 1.
        """
        code = math.floor((volts / self.gain - self.dac_low) / self.dac_lsb + 0.5)
        return min(max(code, 0), self.dac_top)


def notch_coefficients(centre_Hz: float, q: float, depth_dB: float, ts: float) -> dict:
    """The notch H(z) = (b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2) (docs/laws.md, 5).

    Poles at radius rp = exp(-pi (centre/q) Ts) and zeros at rz = 1 - 10^(-depth/20) (1 - rp),
    both at the angle w0 = 2 pi centre Ts; the gain makes H(1) = 1. Computed with mpmath
    (machine-independent), rounded once to double.

    Parameters
    ----------
    centre_Hz : float
        Centre frequency (Hz), below Nyquist.
    q : float
        Quality factor (the -3 dB width is about centre_Hz / q).
    depth_dB : float
        Attenuation at the centre (dB; about, exact as the notch narrows).
    ts : float
        Sample time (s).

    Returns
    -------
    dict
        centre_Hz, q, depth_dB as given; b (b0, b1, b2) and a (a1, a2), dimensionless.
    """
    with mpmath.workdps(MP_DIGITS):
        w0 = 2 * mpmath.pi * mpmath.mpf(centre_Hz) * mpmath.mpf(ts)
        rp = mpmath.exp(-mpmath.pi * mpmath.mpf(centre_Hz) / mpmath.mpf(q) * mpmath.mpf(ts))
        rz = 1 - mpmath.power(10, -mpmath.mpf(depth_dB) / 20) * (1 - rp)
        c = mpmath.cos(w0)
        a1, a2 = -2 * rp * c, rp * rp
        num = (1, -2 * rz * c, rz * rz)
        gain = (1 + a1 + a2) / (num[0] + num[1] + num[2])
        b = [float(gain * v) for v in num]
        return {"centre_Hz": centre_Hz, "q": q, "depth_dB": depth_dB, "b": b, "a": [float(a1), float(a2)]}


class Notch:
    """The notch's recursion, direct form I: y = b0 x + b1 x1 + b2 x2 - a1 y1 - a2 y2 (SI units)."""

    def __init__(self, notch):
        self.b, self.a = tuple(notch.b), tuple(notch.a)
        self.reset()

    def reset(self) -> None:
        """At rest: every past input and output 0."""
        self.x1 = self.x2 = self.y1 = self.y2 = 0.0

    def __call__(self, x: float) -> float:
        (b0, b1, b2), (a1, a2) = self.b, self.a
        y = b0 * x + b1 * self.x1 + b2 * self.x2 - a1 * self.y1 - a2 * self.y2
        self.x2, self.x1, self.y2, self.y1 = self.x1, x, self.y1, y
        return y


class _Law:
    """Common plumbing: converters, compensator, displacement clamp, exposed internals.

    Built from the typed `Design` (`design.typed.typed_design` checks it is one);
    `self.design` is that design.
    """

    def __init__(self, design: Design):
        design = self.design = typed_design(design)
        self.ts = design.sample_time_s
        self.k = design.stage.k
        self.conv = Converters(design.converters)
        lim = design.compensator
        self.x_min, self.x_max = lim.displacement_min_m, lim.displacement_max_m
        self.compensator = Compensator(design.pi_model, design.converters.voltage_min_V,
                                       design.converters.voltage_max_V)
        self.notch = None if design.notch is None else Notch(design.notch)
        self.u = self.s = self.p_est = 0.0
        self.volts = 0.0
        r = design.ranges  # the references are held to their declared ranges, as in the firmware
        self.reference_limits = ((r.position_min_m, r.position_max_m), (-r.velocity_max_m_per_s, r.velocity_max_m_per_s),
                                 (-r.acceleration_max_m_per_s2, r.acceleration_max_m_per_s2))

    def _references(self, xd: float, vd: float, ad: float) -> tuple[float, float, float]:
        """The references clamped to their declared ranges (m, m/s, m/s^2)."""
        return tuple(min(max(value, lo), hi) for value, (lo, hi) in zip((xd, vd, ad), self.reference_limits))

    def _reset_output(self) -> None:
        """The compensator's plays and the notch's past values back to rest."""
        self.compensator.reset()
        if self.notch is not None:
            self.notch.reset()

    def _actuate(self, x_cmd: float) -> tuple[int, float, int]:
        """DAC code for a displacement command; returns (code, clamped x, clamp direction).
        The notch, if any, filters the clamped command on its way to the compensator only."""
        direction = -1 if x_cmd < self.x_min else 1 if x_cmd > self.x_max else 0
        x_cmd = min(max(x_cmd, self.x_min), self.x_max)
        x_out = x_cmd if self.notch is None else min(max(self.notch(x_cmd), self.x_min), self.x_max)
        self.volts, _ = self.compensator(x_out)
        return self.conv.dac_code(self.volts), x_cmd, direction


class SmcFloat(_Law):
    """Impedance sliding-mode control with perturbation estimation (docs/laws.md, 2; as implemented: 2.8)."""

    def __init__(self, design: Design):
        super().__init__(design)
        design = self.design
        st, imp, g = design.stage, design.impedance, design.smc
        self.m, self.b = st.m, st.b
        self.mb, self.bb, self.kb = imp.mb, imp.bb, imp.kb
        self.lam, self.gamma, self.phi = g.lambda_, g.gamma, g.phi
        self.s_limit = g.sliding_limit  # S saturates at its declared range, as in the firmware
        self.force_alpha = exp(-2 * math.pi * g.force_filter_Hz * self.ts)
        self.observer = ObserverFloat(design.observer)
        self.reset()

    def reset(self) -> None:
        """Back to the state before the first sample: observer, compensator, notch, S and the force filter."""
        self._reset_output()
        self.observer.reset()
        self.u_prev = self.s = self.u = self.p_est = self.fe = 0.0
        self.first = True

    def step(self, pos_code: int, force_code: int, xd: float, vd: float, ad: float) -> int:
        """One control sample: ADC codes and the reference in, DAC code out.

        Parameters
        ----------
        pos_code : int
            Position ADC code.
        force_code : int
            Force ADC code.
        xd : float
            Reference position (m).
        vd : float
            Reference velocity (m/s).
        ad : float
            Reference acceleration (m/s^2).

        Returns
        -------
        int
            DAC code to hold over the next sample. Sets `u` (N), `s` (S, m/s) and `p_est` (N).
        """
        xd, vd, ad = self._references(xd, vd, ad)
        y, fe_raw = self.conv.position(pos_code), self.conv.force(force_code)
        # Load-cell low-pass: the law feeds Fe straight into u, so its noise would reach the DAC.
        self.fe = fe_raw if self.first else self.force_alpha * self.fe + (1 - self.force_alpha) * fe_raw
        fe = self.fe
        if self.first:  # start at rest: the disturbance state holds the measured equilibrium
            self.u_prev = 0.0
            self.observer.reset((y, 0.0, self.k * y + fe - self.u_prev), fe)
            self.first = False
        x_hat, v_hat, a_hat, d_hat = self.observer.step(y, fe, self.u_prev)
        self.x_hat, self.v_hat, self.a_hat = x_hat, v_hat, a_hat
        self.p_est = d_hat  # = m a^ + b v^ + k x^ + Fe - u(k-1), by the observer's construction
        e, de, dde = x_hat - xd, v_hat - vd, a_hat - ad
        s_new = self.s + self.ts * (self.mb * dde + self.bb * de + self.kb * e + fe) / self.mb
        s_new = min(max(s_new, -self.s_limit), self.s_limit)
        u = (self.b * v_hat + self.k * x_hat + fe - self.p_est + self.m * ad
             - (self.m / self.mb) * (self.bb * de + self.kb * e + fe)
             - self.lam * s_new - self.gamma * sat(s_new / self.phi))
        code, x_applied, direction = self._actuate(u / self.k)
        # Conditional integration: S grows -> u falls, so S may not grow at the low clamp
        # nor fall at the high clamp.
        if not ((direction < 0 and s_new > self.s) or (direction > 0 and s_new < self.s)):
            self.s = s_new
        self.u = u
        self.u_prev = self.k * x_applied
        return code


class PidFloat(_Law):
    """PID on the position error, through the same inverse-PI feedforward."""

    def __init__(self, design: Design):
        super().__init__(design)
        p = self.design.pid
        self.kp, self.ki, self.kd = p.kp, p.ki_per_s, p.kd_s
        self.alpha = exp(-2 * math.pi * p.derivative_filter_Hz * self.ts)
        self.reset()

    def reset(self) -> None:
        """Back to the state before the first sample: integral, derivative filter, notch, compensator."""
        self._reset_output()
        self.integral = self.deriv = 0.0
        self.e_prev = None
        self.u = self.s = self.p_est = 0.0

    def step(self, pos_code: int, force_code: int, xd: float, vd: float, ad: float) -> int:
        """One control sample: ADC codes and the reference in, DAC code out.

        Parameters
        ----------
        pos_code : int
            Position ADC code.
        force_code : int
            Force ADC code; not used (the interface is the SMC's).
        xd : float
            Reference position (m).
        vd, ad : float
            Reference velocity (m/s) and acceleration (m/s^2); not used.

        Returns
        -------
        int
            DAC code to hold over the next sample. Sets `u` = k x_cmd (N) and `s`, the error
            integral (m s).
        """
        xd = self._references(xd, vd, ad)[0]
        e = xd - self.conv.position(pos_code)
        if self.e_prev is None:
            self.e_prev = e
        self.deriv = self.alpha * self.deriv + (1 - self.alpha) * (e - self.e_prev) / self.ts
        self.e_prev = e
        integral = self.integral + self.ts * e
        x_cmd = xd + self.kp * e + self.ki * integral + self.kd * self.deriv
        code, _, direction = self._actuate(x_cmd)
        if not ((direction > 0 and e > 0) or (direction < 0 and e < 0)):
            self.integral = integral
        self.u = self.k * x_cmd
        self.s = self.integral
        return code


LAWS = {"smc-float": SmcFloat, "pid-float": PidFloat}


def impedance_facts(mb: float, bb: float, kb: float) -> dict:
    """Natural frequency and damping ratio of the target impedance, with a warning if lightly damped.

    Parameters
    ----------
    mb : float
        Target mass (kg).
    bb : float
        Target damping (N s/m).
    kb : float
        Target stiffness (N/m).

    Returns
    -------
    dict
        `natural_frequency_Hz` (Hz), `damping_ratio` (dimensionless) and `warnings` (list of str).
    """
    wn = math.sqrt(kb / mb)
    zeta = bb / (2 * math.sqrt(kb * mb))
    warnings = []
    if zeta < 0.1:
        warnings.append(f"target impedance damping ratio {zeta:.4f} is below 0.1: contact will ring "
                        f"at {wn / (2 * math.pi):.0f} Hz (bb = {bb:g} N s/m; 0.1 needs bb >= {0.2 * math.sqrt(kb * mb):.0f})")
    return {"natural_frequency_Hz": wn / (2 * math.pi), "damping_ratio": zeta, "warnings": warnings}


def displacement_range(pi_model: dict, v_min: float, v_max: float) -> tuple[float, float]:
    """Displacements reached at v_min and v_max on the initial loading curves of the model.

    Parameters
    ----------
    pi_model : dict
        PI model, voltage (V) to displacement (m), as `PIModel.to_dict` writes it.
    v_min, v_max : float
        Lowest and highest piezo voltage (V).

    Returns
    -------
    tuple of float
        (lowest, highest) displacement (m).
    """

    model = PIModel.from_dict(pi_model)
    rest = model.input_offset
    up = model.forward(np.linspace(rest, v_max, 200))[-1]
    down = model.forward(np.linspace(rest, v_min, 200))[-1]
    return float(min(up, down)), float(max(up, down))
