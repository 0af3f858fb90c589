"""Bit-true numpy float32 model of the float32 firmware flavour (docs/fixed-point.md, "The
float32 flavour").

Written from that section, the steps it refers to and the design's real values only (each
rounded once to float32 here, with `np.float32`), independently of the C templates and of
codegen. Every value of a step is an `np.float32` and every operation a numpy float32 scalar
operation, so each rounds once to binary32, nearest even, as the firmware's do under
FLT_EVAL_METHOD == 0 and -ffp-contract=off; no Python float takes part in a step.

    dot        out = ((bias + c_0 * s_0) + c_1 * s_1) + ...   (term order of the design), clamp
    max2(a, b) a if a > b else b;  min2(a, b) a if a < b else b;  clamp = min2(max2(x, lo), hi)
    DAC        code = clamp(bias + c * un, code_min, code_max); int(code + 0.5f) (truncation)

The state is exported as float32 values in the fixed flavour's word order (`values()`), and as
their bit patterns (`bits()`, uint32), which is how the tests compare them with the firmware.
"""
from __future__ import annotations

import numpy as np

from design.errors import DesignError
from design.typed import Design, typed_design

F32 = np.float32
ZERO = F32(0.0)
HALF = F32(0.5)
CODE_MAX = (1 << 16) - 1


def f32(value: float) -> np.float32:
    """A design real rounded once to float32 (0 for a value that is not finite).

    Parameters
    ----------
    value : float
        The real value (SI units).

    Returns
    -------
    numpy.float32
        The nearest float32.
    """
    value = float(value)
    return F32(value) if np.isfinite(value) else ZERO


def max2(a: np.float32, b: np.float32) -> np.float32:
    """a if a > b else b (with equal operands, +0 and -0 included: b)."""
    return a if a > b else b


def min2(a: np.float32, b: np.float32) -> np.float32:
    """a if a < b else b (with equal operands: b)."""
    return a if a < b else b


def clamp(x: np.float32, lo: np.float32, hi: np.float32) -> np.float32:
    """min2(max2(x, lo), hi)."""
    return min2(max2(x, lo), hi)


class Dot32:
    """One product sum in float32: bias, then each term's product added, in the design's order.

    Parameters
    ----------
    name : str
        The dot's name (design.json's fixed_point.dots key).
    entry : design.typed.Dot
        Its fields: `bias_value`, `terms` (each `signal`, `value`) and `clamp_value`.
    """

    def __init__(self, name: str, entry):
        self.name = name
        self.bias = f32(entry.bias_value)
        self.terms = tuple((t.signal, f32(t.value)) for t in entry.terms)
        self.clamp = None if entry.clamp_value is None else (f32(entry.clamp_value[0]), f32(entry.clamp_value[1]))

    def __call__(self, env: dict) -> np.float32:
        """Evaluate with the signal values of `env` (name -> np.float32).

        Parameters
        ----------
        env : dict
            Signal name -> float32 value, for every term's signal.

        Returns
        -------
        numpy.float32
            The sum, clamped if the dot has a clamp.
        """
        acc = self.bias
        for signal, coef in self.terms:
            acc = acc + coef * env[signal]
        if self.clamp is not None:
            acc = clamp(acc, *self.clamp)
        return acc


class _Base32:
    """Shared: the constants, the reference clamp and the compensator (both laws)."""

    def __init__(self, design: Design):
        design = typed_design(design, fixed_point_required=True)
        fp = design.fixed_point
        self.dots = {name: Dot32(name, entry) for name, entry in fp.dots.items()}
        real = fp.constants_real
        self.x_app_min, self.x_app_max = f32(real.x_app_min), f32(real.x_app_max)
        self.u_min, self.u_max = f32(real.u_min), f32(real.u_max)
        self.code_min, self.code_max = f32(real.code_min), f32(real.code_max)
        self.play_r = tuple(f32(r) for r in real.play_r)
        self.deadzone_d = tuple(f32(d) for d in real.deadzone_d)
        sides = fp.deadzone_side
        if sides is None:
            sides = [(float(v) > 0) - (float(v) < 0) for v in real.deadzone_d]
        self.deadzone_side = tuple(int(s) for s in sides)
        if len(self.deadzone_side) != len(self.deadzone_d):
            raise DesignError("deadzone_side: one entry per dead-zone threshold expected")
        self.n_plays = len(self.play_r)
        r = design.ranges
        self.clamp_refs = fp.reference_clamp is not None
        self.xd_range = (f32(r.position_min_m), f32(r.position_max_m))
        self.vd_range = (f32(-r.velocity_max_m_per_s), f32(r.velocity_max_m_per_s))
        self.ad_range = (f32(-r.acceleration_max_m_per_s2), f32(r.acceleration_max_m_per_s2))
        dac = self.dots["dac"]
        if len(dac.terms) != 1:
            raise DesignError("dot dac: one term (un) expected")
        self.dac_bias, self.dac_coef = dac.bias, dac.terms[0][1]
        self.has_notch = "notch" in self.dots
        self.reset()

    def reset(self) -> None:  # pragma: no cover - each law defines its own
        raise NotImplementedError

    @staticmethod
    def _inputs(pos_code: int, force_code: int, xd, vd, ad) -> tuple:
        if not (0 <= int(pos_code) <= CODE_MAX and 0 <= int(force_code) <= CODE_MAX):
            raise DesignError(f"ADC codes {pos_code}, {force_code} are not uint16")
        refs = tuple(v if isinstance(v, np.float32) else F32(v) for v in (xd, vd, ad))
        return F32(int(pos_code)), F32(int(force_code)), refs

    def _reset_notch(self) -> None:
        self.notch = [ZERO] * 4  # notch_x1, notch_x2, notch_y1, notch_y2

    def _notch(self, x_app: np.float32) -> np.float32:
        """The notch on the command (docs/fixed-point.md, Notch): x_app -> the compensator's x_app."""
        if not self.has_notch:
            return x_app
        x1, x2, y1, y2 = self.notch
        y = self.dots["notch"]({"x_app": x_app, "notch_x1": x1, "notch_x2": x2, "notch_y1": y1, "notch_y2": y2})
        self.notch = [x_app, x1, y, y1]
        return self.dots["notch_limit"]({"notch_y": y})

    def _compensator(self, x_app: np.float32) -> int:
        """Target displacement (m) -> DAC code; advances the plays z."""
        yn = self.dots["comp_in"]({"x_app": x_app})
        env = {}
        for j, (d, side) in enumerate(zip(self.deadzone_d, self.deadzone_side)):
            if side > 0:
                env[f"dz{j}"] = max2(yn - d, ZERO)
            elif side < 0:
                env[f"dz{j}"] = min2(yn - d, ZERO)
            else:
                env[f"dz{j}"] = yn
        g = self.dots["comp_deadzone"](env)
        z = self.z
        for i, r in enumerate(self.play_r):
            z[i] = max2(g - r, min2(g + r, z[i]))
        un = self.dots["comp_out"]({f"z{i}": z[i] for i in range(self.n_plays)})
        code = clamp(self.dac_bias + self.dac_coef * un, self.code_min, self.code_max)
        return int(code + HALF)  # truncation; code >= 0

    def bits(self) -> np.ndarray:
        """The state's bit patterns (uint32), in `values()` order.

        Returns
        -------
        numpy.ndarray
            One uint32 per state value; `first` as the integer itself.
        """
        first, *rest = self.values()
        return np.concatenate([[np.uint32(first)], np.asarray(rest, dtype=np.float32).view(np.uint32)])


class BitTrueSmc32(_Base32):
    """The SMC step in float32. step(...) -> DAC code; u, S (m/s), d = P_est (N) are np.float32.

    Parameters
    ----------
    design : Design
        The design (its fixed_point section's dots and real constants, and its ranges).
    """

    def __init__(self, design: Design):
        super().__init__(design)
        self.sliding_max = f32(typed_design(design).fixed_point.constants_real.sliding_max)

    def reset(self) -> None:
        """At rest, first step pending: every value +0.0, first = 1."""
        self.first = 1
        self.x = self.v = self.d = self.fe = self.u_prev = self.S = self.u = ZERO
        self.xp = self.vp = self.dp = ZERO
        self.z = [ZERO] * self.n_plays
        self._reset_notch()

    def values(self) -> list:
        """first, x, v, d, fe, u_prev, S, u, xp, vp, dp, (notch_x1, notch_x2, notch_y1, notch_y2,) z[0..] (the
        firmware struct's order).

        Returns
        -------
        list
            `first` (int), then np.float32 values in SI units.
        """
        return [self.first, self.x, self.v, self.d, self.fe, self.u_prev, self.S, self.u, self.xp, self.vp, self.dp,
                *(self.notch if self.has_notch else ()), *self.z]

    def step(self, pos_code: int, force_code: int, xd, vd, ad) -> int:
        """One sample: `output` then `update`.

        Parameters
        ----------
        pos_code, force_code : int
            ADC codes (uint16).
        xd, vd, ad : numpy.float32 or float
            References (m, m/s, m/s^2); a Python float is rounded to float32 first.

        Returns
        -------
        int
            The DAC code.
        """
        code = self.output(pos_code, force_code, xd, vd, ad)
        self.update()
        return code

    def output(self, pos_code: int, force_code: int, xd, vd, ad) -> int:
        """The new measurements to the DAC code (docs/fixed-point.md, SMC step, output).

        Parameters
        ----------
        pos_code, force_code : int
            ADC codes (uint16).
        xd, vd, ad : numpy.float32 or float
            References (m, m/s, m/s^2).

        Returns
        -------
        int
            The DAC code.
        """
        pos, force, (xd, vd, ad) = self._inputs(pos_code, force_code, xd, vd, ad)
        dots = self.dots
        if self.clamp_refs:
            xd, vd, ad = clamp(xd, *self.xd_range), clamp(vd, *self.vd_range), clamp(ad, *self.ad_range)
        y = dots["pos_adc"]({"pos_code": pos})
        fe_raw = dots["force_adc"]({"force_code": force})
        if self.first:
            fe = fe_raw
            self.xp, self.vp = y, ZERO
            self.dp = dots["obs_init_d"]({"y": y, "fe_raw": fe_raw})
            self.u_prev = ZERO
            self.first = 0
        else:
            fe = dots["force_filter"]({"fe": self.fe, "fe_raw": fe_raw})
        self.fe = fe
        innov = y - self.xp
        self.x = dots["obs_correct_x"]({"xp": self.xp, "innov": innov})
        self.v = dots["obs_correct_v"]({"vp": self.vp, "innov": innov})
        self.d = dots["obs_correct_d"]({"dp": self.dp, "innov": innov})
        wa = self.u_prev - fe
        a = dots["obs_accel"]({"x": self.x, "v": self.v, "d": self.d, "wa": wa})
        e, de, dde = self.x - xd, self.v - vd, a - ad
        s_new = dots["sliding"]({"S": self.S, "dde": dde, "de": de, "e": e, "fe": fe})
        r = dots["ratio"]({"S_new": s_new})
        u = dots["law"]({"v": self.v, "x": self.x, "fe": fe, "d": self.d, "ad": ad, "de": de, "e": e,
                         "S_new": s_new, "r": r})
        direction = -1 if u < self.u_min else 1 if u > self.u_max else 0
        x_app = dots["command"]({"u": u})
        if not ((direction < 0 and s_new > self.S) or (direction > 0 and s_new < self.S)):
            self.S = s_new
        self.u_prev = dots["applied"]({"x_app": x_app})
        self.u = u
        return self._compensator(self._notch(x_app))

    def update(self) -> None:
        """The observer's prediction for the next sample, the output's force held."""
        w = self.u_prev - self.fe
        env = {"x": self.x, "v": self.v, "d": self.d, "w": w}
        self.xp = self.dots["obs_predict_x"](env)
        self.vp = self.dots["obs_predict_v"](env)
        self.dp = self.dots["obs_predict_d"](env)


class BitTruePid32(_Base32):
    """The PID step in float32. step(...) -> DAC code; u (N) and I (m s) are np.float32.

    Parameters
    ----------
    design : Design
        The design.
    """

    def reset(self) -> None:
        """At rest: every value +0.0, first = 1."""
        self.first = 1
        self.e_prev = self.D = self.I = self.u = ZERO
        self.z = [ZERO] * self.n_plays
        self._reset_notch()

    def values(self) -> list:
        """first, e_prev, D, I, u, (notch_x1, notch_x2, notch_y1, notch_y2,) z[0..] (the firmware struct's order).

        Returns
        -------
        list
            `first` (int), then np.float32 values in SI units.
        """
        return [self.first, self.e_prev, self.D, self.I, self.u, *(self.notch if self.has_notch else ()), *self.z]

    def step(self, pos_code: int, force_code: int, xd, vd=ZERO, ad=ZERO) -> int:
        """One PID sample (docs/fixed-point.md, PID step); force_code, vd and ad are unused.

        Parameters
        ----------
        pos_code, force_code : int
            ADC codes (uint16).
        xd, vd, ad : numpy.float32 or float
            References (m, m/s, m/s^2).

        Returns
        -------
        int
            The DAC code.
        """
        pos, _, (xd, _, _) = self._inputs(pos_code, force_code, xd, vd, ad)
        dots = self.dots
        if self.clamp_refs:
            xd = clamp(xd, *self.xd_range)
        y = dots["pos_adc"]({"pos_code": pos})
        e = xd - y
        if self.first:
            self.e_prev = e
            self.first = 0
        de = e - self.e_prev
        self.e_prev = e
        self.D = dots["pid_deriv"]({"pid_D": self.D, "pid_de": de})
        i_new = dots["pid_integral"]({"pid_I": self.I, "pid_e": e})
        x_cmd = dots["pid_out"]({"xd": xd, "pid_e": e, "pid_I_new": i_new, "pid_D": self.D})
        direction = -1 if x_cmd < self.x_app_min else 1 if x_cmd > self.x_app_max else 0
        x_app = clamp(x_cmd, self.x_app_min, self.x_app_max)
        if not ((direction > 0 and e > ZERO) or (direction < 0 and e < ZERO)):
            self.I = i_new
        self.u = dots["pid_applied"]({"pid_x_cmd": x_cmd})
        return self._compensator(self._notch(x_app))


def references_f32(design: Design, records: np.ndarray) -> np.ndarray:
    """The Q references of vector records as float32 SI values: q * 2^-f, rounded once.

    Parameters
    ----------
    design : Design
        The design (its formats).
    records : numpy.ndarray
        Rows pos_code, force_code, xd_q, vd_q, ad_q (make verify's vectors).

    Returns
    -------
    numpy.ndarray
        float32 rows xd (m), vd (m/s), ad (m/s^2).
    """
    f = typed_design(design, fixed_point_required=True).fixed_point.formats
    q = np.asarray(records, dtype=np.int64)[:, 2:5].astype(np.float64)  # |q| < 2^31: exact
    scale = np.array([2.0 ** -f["position"], 2.0 ** -f["velocity"], 2.0 ** -f["acceleration"]])
    return (q * scale).astype(np.float32)  # exact products (powers of two), one rounding each


def records_f32(design: Design, records: np.ndarray) -> np.ndarray:
    """Vector records with the references as float32 bit patterns, for the float32 runner.

    Parameters
    ----------
    design : Design
        The design.
    records : numpy.ndarray
        Rows pos_code, force_code, xd_q, vd_q, ad_q.

    Returns
    -------
    numpy.ndarray
        int64 rows pos_code, force_code, then the bits of xd, vd, ad (m, m/s, m/s^2) as signed
        32-bit integers (the runner reads each as a float32).
    """
    refs = references_f32(design, records).view(np.int32).astype(np.int64)
    return np.column_stack([np.asarray(records, dtype=np.int64)[:, :2], refs])


def expected_outputs_f32(design: Design, records: np.ndarray, law: str = "smc") -> np.ndarray:
    """The float32 runner's output file as the model computes it (little-endian int32 words).

    Parameters
    ----------
    design : Design
        The design.
    records : numpy.ndarray
        Rows pos_code, force_code, xd_q, vd_q, ad_q (Q references, converted by `references_f32`).
    law : str
        "smc" or "pid".

    Returns
    -------
    numpy.ndarray
        Per step: the DAC code, the number of state values, then the state's bit patterns.
    """
    model = (BitTrueSmc32 if law == "smc" else BitTruePid32)(design)
    refs = references_f32(design, records)
    rows = []
    for (pos, force), (xd, vd, ad) in zip(np.asarray(records)[:, :2].tolist(), refs):
        code = model.step(pos, force, xd, vd, ad)
        bits = model.bits()
        rows.append([code, len(bits), *bits.view(np.int32).tolist()])
    return np.asarray(rows, dtype="<i4")
