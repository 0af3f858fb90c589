"""Modified Prandtl-Ishlinskii (PI) model and its analytic inverse (docs/laws.md, 1).

Model, from input voltage x to output y (any units, e.g. V -> m):

    u = (x - input_offset) / input_scale                 normalised input, u = 0 at rest
    H(u) = sum_i w_i * z_i,  z_i = play_{r_i}(u)           play superposition, r_0 = 0
    S(v) = sum_j s_j * S_{d_j}(v)                          dead-zone superposition, one d_j = 0
    y = output_offset + output_scale * S(H(u) + play_offset)

Initial-state convention: every play state is zero before the first sample, i.e. the actuator
rests at x = input_offset on its initial loading curve. The inverse, and so the firmware's
compensator, starts the same way (its play states zero at H = 0), which is what makes
forward(inverse(y)) == y exact. A record that starts elsewhere in its history is handled by the
identification (design.pi_identification: a warm-up, or an estimated initial state); the model
it returns keeps this convention.

Invertibility: w_0 > 0 and every cumulative sum W_i = sum_{j<=i} w_j > 0 (the loading-curve
slopes); for the dead zone, s_0 > 0 (weight at d = 0) and the cumulative sums outwards from zero
on each side > 0. Thresholds and weights are kept in normalised units so that the fit is well
conditioned and the firmware tables are O(1).
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np
from numba import njit

from design.errors import ModelError
from design.numerics import matmul
from design.pi_operators import deadzone, play_response, play_update

SCHEMA = "piezo-fw/pi-model/1"


# ----------------------------------------------------------------------------- inversion tables


def invert_superposition(t, w) -> tuple[np.ndarray, np.ndarray]:
    """Invert one side of a superposition (initial-loading-curve method, docs/laws.md, 1.3).

    `t` are thresholds with t[0] = 0 and |t| increasing (all >= 0 for plays or the upper side of
    the dead zone, all <= 0 for its lower side), `w` the weights. The loading curve has slopes
    W_i on the segments starting at t_i; its inverse has breakpoints t'_i = sum_{j<=i} w_j (t_i - t_j)
    (the curve's values there) and slopes 1/W_i, hence w'_0 = 1/w_0, w'_i = -w_i / (W_i W_{i-1}).
    The map is its own inverse.

    Parameters
    ----------
    t : array_like
        Thresholds (normalised units).
    w : array_like
        Weights (dimensionless), same length.

    Returns
    -------
    tuple of numpy.ndarray
        (t', w'): the inverse's thresholds and weights.
    """
    t, w = np.asarray(t, dtype=float), np.asarray(w, dtype=float)
    W = np.cumsum(w)
    t_inv = np.cumsum(W[:-1] * np.diff(t))  # = sum_{j<=i} w_j (t_i - t_j), as a running sum
    t_inv = np.concatenate([[0.0], t_inv])
    w_inv = np.concatenate([[1.0 / w[0]], -w[1:] / (W[1:] * W[:-1])])
    return t_inv, w_inv


def _deadzone_sides(d, s):
    """Split an ascending dead-zone table into (upper, lower) sides, each starting at d = 0."""
    k = int(np.flatnonzero(d == 0.0)[0])
    upper = (d[k:], s[k:])
    lower = (d[k::-1], s[k::-1])
    return upper, lower


def invert_deadzone(d, s) -> tuple[np.ndarray, np.ndarray]:
    """Invert a dead-zone superposition: each side of zero like `invert_superposition`.

    Parameters
    ----------
    d : array_like
        Dead-zone thresholds, ascending, one of them 0 (normalised units).
    s : array_like
        Dead-zone weights (dimensionless), same length.

    Returns
    -------
    tuple of numpy.ndarray
        (d', s'): the inverse's thresholds (ascending) and weights.
    """
    d, s = np.asarray(d, dtype=float), np.asarray(s, dtype=float)
    (du, su), (dl, sl) = _deadzone_sides(d, s)
    du, su = invert_superposition(du, su)
    dl, sl = invert_superposition(dl, sl)
    return np.concatenate([dl[:0:-1], du]), np.concatenate([sl[:0:-1], su])


def play_state_map(w) -> np.ndarray:
    """Matrix M with z' = M z between the inverse's and the forward's play states.

    z'_i = W_i z_i + sum_{j>i} w_j z_j holds at every sample when both start at rest; the
    compensator uses it to resynchronise its states after a voltage clamp.

    Parameters
    ----------
    w : array_like
        Forward play weights (dimensionless).

    Returns
    -------
    numpy.ndarray
        M, (n, n), upper triangular.
    """
    w = np.asarray(w, dtype=float)
    M = np.triu(np.broadcast_to(w, (len(w), len(w))), k=1)
    M[np.diag_indices(len(w))] = np.cumsum(w)
    return M


# ----------------------------------------------------------------------------------- the model


class Compensation(NamedTuple):
    voltage: np.ndarray  # the (clamped) input that realises the target
    saturated: np.ndarray  # True where the voltage was clamped to [v_min, v_max]


@dataclass(frozen=True)
class InverseTable:
    """What the compensator (and the firmware) carries: Gamma^-1 = H^-1 o S^-1."""

    r: np.ndarray  # inverse play thresholds r'_i
    w: np.ndarray  # inverse play weights w'_i
    d: np.ndarray  # inverse dead-zone thresholds (ascending, one is 0)
    s: np.ndarray  # inverse dead-zone weights


def _array(name, value) -> np.ndarray:
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ModelError(f"{name} must be a list of numbers, got {value!r}") from None
    if a.ndim != 1 or a.size == 0:
        raise ModelError(f"{name} must be a non-empty 1-D list of numbers")
    if not np.all(np.isfinite(a)):
        raise ModelError(f"{name} has NaN or inf entries")
    return a


def _scalar(name, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ModelError(f"{name} must be a number, got {value!r}") from None
    if not np.isfinite(v):
        raise ModelError(f"{name} must be finite, got {v}")
    return v


@dataclass(frozen=True, eq=False)
class PIModel:
    """A validated, invertible modified PI model (see the module docstring for the equations)."""

    r: np.ndarray  # play thresholds, normalised input units: r[0] = 0, increasing
    w: np.ndarray  # play weights
    d: np.ndarray  # dead-zone thresholds, ascending, exactly one is 0
    s: np.ndarray  # dead-zone weights
    play_offset: float = 0.0  # added to H(u) before the dead zone (locates its zero)
    input_offset: float = 0.0  # rest input x at which the play states are zero
    input_scale: float = 1.0  # > 0
    output_offset: float = 0.0
    output_scale: float = 1.0  # non-zero; negative for a record whose output falls with input
    fit: dict | None = field(default=None, compare=False)

    def __post_init__(self):
        for name in ("r", "w", "d", "s"):
            object.__setattr__(self, name, _array(name, getattr(self, name)))
        for name in ("play_offset", "input_offset", "input_scale", "output_offset", "output_scale"):
            object.__setattr__(self, name, _scalar(name, getattr(self, name)))
        self._validate()
        for name in ("r", "w", "d", "s"):
            getattr(self, name).setflags(write=False)

    def _validate(self):
        r, w, d, s = self.r, self.w, self.d, self.s
        if len(r) != len(w):
            raise ModelError(f"play: {len(r)} thresholds r but {len(w)} weights w")
        if r[0] != 0.0 or np.any(np.diff(r) <= 0):
            raise ModelError(f"play thresholds must start at r_0 = 0 and increase strictly: {r.tolist()}")
        if len(d) != len(s):
            raise ModelError(f"dead zone: {len(d)} thresholds d but {len(s)} weights s")
        if np.count_nonzero(d == 0.0) != 1 or np.any(np.diff(d) <= 0):
            raise ModelError(f"dead-zone thresholds must increase strictly and contain 0 once: {d.tolist()}")
        if self.input_scale <= 0:
            raise ModelError(f"input_scale must be > 0, got {self.input_scale}")
        if self.output_scale == 0:
            raise ModelError("output_scale must be non-zero")
        _check_positive_sums("play weights", w)
        (_, su), (_, sl) = _deadzone_sides(d, s)
        _check_positive_sums("dead-zone weights above zero", su)
        _check_positive_sums("dead-zone weights below zero", sl)

    # -- evaluation ------------------------------------------------------------------------

    def normalise_input(self, x) -> np.ndarray:
        """Normalised input u = (x - input_offset) / input_scale.

        Parameters
        ----------
        x : array_like
            Input (V, or the record's input unit).

        Returns
        -------
        numpy.ndarray
            u (dimensionless), 0 at rest.
        """
        return (np.asarray(x, dtype=float) - self.input_offset) / self.input_scale

    def forward(self, x, play_state=None) -> np.ndarray:
        """Output over an input sequence, from rest (all play states zero) unless told otherwise.

        Parameters
        ----------
        x : array_like
            Input sequence (V, or the record's input unit).
        play_state : array_like, optional
            Play states before the first sample (normalised input units), one per play; zero
            (rest at x = input_offset, the model's convention) if None.

        Returns
        -------
        numpy.ndarray
            Output sequence (m, or the record's output unit).
        """
        u = np.ascontiguousarray(self.normalise_input(x))
        z0 = np.zeros(len(self.r)) if play_state is None else np.asarray(play_state, dtype=float)
        if z0.shape != self.r.shape:
            raise ModelError(f"play_state has {z0.size} entries, the model has {self.r.size} plays")
        v = matmul(play_response(u, self.r, z0), self.w) + self.play_offset
        return self.output_offset + self.output_scale * deadzone(v, self.d, self.s)

    def inverse_table(self) -> InverseTable:
        """Thresholds and weights of Gamma^-1 (normalised units), derived from the model.

        Returns
        -------
        InverseTable
            r', w' of the inverse plays and d', s' of the inverse dead zone.
        """
        r_inv, w_inv = invert_superposition(self.r, self.w)
        d_inv, s_inv = invert_deadzone(self.d, self.s)
        return InverseTable(r_inv, w_inv, d_inv, s_inv)

    def inverse(self, target, v_min: float | None = None, v_max: float | None = None) -> Compensation:
        """Compensator Gamma^-1 = H^-1 o S^-1: the input sequence whose output is `target`.

        Starts at rest like `forward`, so forward(inverse(y).voltage) == y. Where the voltage
        needed lies outside [v_min, v_max] it is clamped and flagged, and the inverse's play
        states are resynchronised to the clamped voltage (through `play_state_map`), so the
        inversion is exact again as soon as the target is reachable.

        Parameters
        ----------
        target : array_like
            Target output sequence (m, or the record's output unit).
        v_min, v_max : float, optional
            Input limits (V, or the input unit); no limit if None.

        Returns
        -------
        Compensation
            `voltage`, the input sequence (V, or the input unit), and `saturated` (bool per sample).
        """
        inv = self.inverse_table()
        ytil = (np.asarray(target, dtype=float) - self.output_offset) / self.output_scale
        g = np.ascontiguousarray(deadzone(ytil, inv.d, inv.s) - self.play_offset)
        lo = -np.inf if v_min is None else (v_min - self.input_offset) / self.input_scale
        hi = np.inf if v_max is None else (v_max - self.input_offset) / self.input_scale
        if not lo <= hi:
            raise ModelError(f"v_min = {v_min} must not exceed v_max = {v_max}")
        M = play_state_map(self.w)
        u, saturated = _compensate(g, inv.r, inv.w, self.r, M, np.linalg.inv(M), lo, hi)
        voltage = self.input_offset + self.input_scale * u
        # clamped samples exactly on the bound (the round trip through u may be off by an ulp)
        if v_min is not None:
            voltage[saturated & (u <= lo)] = v_min
        if v_max is not None:
            voltage[saturated & (u >= hi)] = v_max
        return Compensation(voltage, saturated)

    # -- JSON ------------------------------------------------------------------------------

    def to_dict(self) -> dict:
        """JSON-ready model: its parameters, the derived inverse table and the fit figures.

        Returns
        -------
        dict
            The model file's content (schema piezo-fw/pi-model/1).
        """
        inv = self.inverse_table()
        return {
            "schema": SCHEMA,
            "equations": "u = (x - input.offset) / input.scale; "
            "y = output.offset + output.scale * S(H(u) + play_offset); "
            "play states start at zero (rest at x = input.offset)",
            "input": {"offset": self.input_offset, "scale": self.input_scale},
            "output": {"offset": self.output_offset, "scale": self.output_scale},
            "play": {"r": self.r.tolist(), "w": self.w.tolist()},
            "play_offset": self.play_offset,
            "deadzone": {"d": self.d.tolist(), "s": self.s.tolist()},
            "inverse": {  # derived, for the firmware; checked against the model on loading
                "play": {"r": inv.r.tolist(), "w": inv.w.tolist()},
                "deadzone": {"d": inv.d.tolist(), "s": inv.s.tolist()},
            },
            "fit": self.fit,
        }

    def to_json(self) -> str:
        """The model as JSON text (`to_dict`), with a final newline.

        Returns
        -------
        str
            JSON text.
        """
        return json.dumps(self.to_dict(), indent=2) + "\n"

    @classmethod
    def from_dict(cls, data) -> PIModel:
        """A model from `to_dict`'s form; ModelError if malformed or its inverse table disagrees.

        Parameters
        ----------
        data : dict
            The model file's content.

        Returns
        -------
        PIModel
            The validated model.
        """
        if not isinstance(data, dict):
            raise ModelError("a PI model must be a JSON object")
        if data.get("schema") != SCHEMA:
            raise ModelError(f"schema is {data.get('schema')!r}, expected {SCHEMA!r}")
        try:
            model = cls(
                r=data["play"]["r"], w=data["play"]["w"],
                d=data["deadzone"]["d"], s=data["deadzone"]["s"],
                play_offset=data["play_offset"],
                input_offset=data["input"]["offset"], input_scale=data["input"]["scale"],
                output_offset=data["output"]["offset"], output_scale=data["output"]["scale"],
                fit=data.get("fit"),
            )
        except (KeyError, TypeError) as exc:
            raise ModelError(f"PI model entry missing or malformed: {exc}") from None
        if "inverse" in data:
            _check_inverse(model, data["inverse"])
        return model

    @classmethod
    def from_json(cls, text: str) -> PIModel:
        """A model from JSON text (`from_dict`); ModelError if it is not valid JSON.

        Parameters
        ----------
        text : str
            JSON text of a model file.

        Returns
        -------
        PIModel
            The validated model.
        """
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ModelError(f"not valid JSON: {exc}") from None
        return cls.from_dict(data)


def _check_positive_sums(name: str, weights: np.ndarray) -> None:
    sums = np.cumsum(weights)
    if weights[0] <= 0:
        raise ModelError(f"not invertible: {name}: the first weight is {weights[0]:.6g}, it must be > 0")
    bad = np.flatnonzero(sums <= 0)
    if bad.size:
        raise ModelError(f"not invertible: {name}: cumulative sum {bad[0]} is {sums[bad[0]]:.6g}, it must be > 0")


def _check_inverse(model: PIModel, stored) -> None:
    inv = model.inverse_table()
    try:
        pairs = [(stored["play"]["r"], inv.r), (stored["play"]["w"], inv.w),
                 (stored["deadzone"]["d"], inv.d), (stored["deadzone"]["s"], inv.s)]
        ok = all(np.shape(a) == b.shape and np.allclose(a, b, rtol=1e-9, atol=1e-12) for a, b in pairs)
    except (KeyError, TypeError, ValueError):
        ok = False
    if not ok:
        raise ModelError("the stored inverse table does not match the model's parameters")


@njit(cache=True)
def _compensate(g, r_inv, w_inv, r, M, M_inv, lo, hi):
    """Inverse plays over `g`, clamping u to [lo, hi] and resynchronising the states there."""
    n = r_inv.shape[0]
    zi = np.zeros(n)
    z = np.empty(n)
    u_out = np.empty(g.shape[0])
    saturated = np.zeros(g.shape[0], dtype=np.bool_)
    for k in range(g.shape[0]):
        previous = zi.copy()
        play_update(zi, r_inv, g[k])
        u = 0.0
        for i in range(n):
            u += w_inv[i] * zi[i]
        if u < lo or u > hi:
            u = min(max(u, lo), hi)
            saturated[k] = True
            # forward states before this sample, moved to the clamped input, mapped back
            for i in range(n):
                z[i] = 0.0
                for j in range(n):
                    z[i] += M_inv[i, j] * previous[j]
            play_update(z, r, u)
            for i in range(n):
                zi[i] = 0.0
                for j in range(i, n):
                    zi[i] += M[i, j] * z[j]
        u_out[k] = u
    return u_out, saturated
