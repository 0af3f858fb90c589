"""Modified Prandtl-Ishlinskii (PI) model: identification and analytic inverse (DESIGN 3.1-3.2).

Model, from input voltage x to output y (any units, e.g. V -> m):

    u = (x - input_offset) / input_scale                 normalised input, u = 0 at rest
    H(u) = sum_i w_i * z_i,  z_i = play_{r_i}(u)           play superposition, r_0 = 0
    S(v) = sum_j s_j * S_{d_j}(v)                          dead-zone superposition, one d_j = 0
    y = output_offset + output_scale * S(H(u) + play_offset)

Initial-state convention: every play state is zero before the first sample, i.e. the actuator
rests at x = input_offset on its initial loading curve. The inverse starts the same way (its
play states zero at H = 0), which is what makes forward(inverse(y)) == y exact.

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

from design.errors import DataError, ModelError
from design.pi_operators import deadzone, play_response, play_update

SCHEMA = "piezo-fw/pi-model/1"
MIN_SLOPE = 1e-3  # margin for the strict inequalities W_i > 0 in the fit (normalised units)
WARMUP_LIMIT = 0.05  # see default_skip
RIDGE = 1e-10  # relative Tikhonov weight of the fit: harmless, but makes the QP strictly convex
SOLVERS = ("casadi", "scipy")


# ----------------------------------------------------------------------------- inversion tables


def invert_superposition(t, w) -> tuple[np.ndarray, np.ndarray]:
    """Invert one side of a superposition (initial-loading-curve method, DESIGN 3.2).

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

    def forward(self, x) -> np.ndarray:
        """Output over an input sequence, starting at rest (all play states zero).

        Parameters
        ----------
        x : array_like
            Input sequence (V, or the record's input unit).

        Returns
        -------
        numpy.ndarray
            Output sequence (m, or the record's output unit).
        """
        u = np.ascontiguousarray(self.normalise_input(x))
        v = play_response(u, self.r, np.zeros(len(self.r))) @ self.w + self.play_offset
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


# ------------------------------------------------------------------------------ identification


@dataclass(frozen=True)
class FitProblem:
    """min_theta mean((A theta - b)^2) + ridge |theta|^2 subject to theta >= lower.

    theta = [W_0..W_{n-1}, c, P_1..P_m, Q_1..Q_m]: cumulative play weights W (the loading-curve
    slopes), the play offset c, and the cumulative slopes P, Q of the inverse dead zone above and
    below zero (its central slope is normalised to 1). In these coordinates the invertibility
    constraints are simple bounds. The tiny ridge keeps the problem strictly convex when a play
    never moves in the fitted samples (its feature is then constant, like the offset's).
    """

    A: np.ndarray
    b: np.ndarray
    lower: np.ndarray
    n_play: int
    n_deadzone: int
    ridge: float

    def objective(self, theta) -> float:
        """The fit's objective at theta.

        Parameters
        ----------
        theta : numpy.ndarray
            [W_0..W_{n-1}, c, P_1..P_m, Q_1..Q_m] (normalised units).

        Returns
        -------
        float
            mean((A theta - b)^2) + ridge |theta|^2 (normalised output units squared).
        """
        return float(np.mean((self.A @ theta - self.b) ** 2) + self.ridge * theta @ theta)


def _cumulative_features(F: np.ndarray) -> np.ndarray:
    """Features for cumulative weights: sum_i w_i F_i = sum_i W_i (F_i - F_{i+1})."""
    return F - np.concatenate([F[:, 1:], np.zeros((F.shape[0], 1))], axis=1)


def warmup_samples(x) -> int:
    """Samples until the input has reached both its record maximum and minimum.

    From then on every play state (thresholds up to half the input range) is independent of the
    unknown state the actuator was in before the record.

    Parameters
    ----------
    x : array_like
        Input sequence.

    Returns
    -------
    int
        Number of samples, up to and including the later of the first maximum and minimum.
    """
    x = np.asarray(x)
    return int(max(np.argmax(x), np.argmin(x))) + 1


def default_skip(x) -> int:
    """Leading samples to leave out of a fit or check: the warm-up, if it is short.

    A measured record starts in an unknown state, so its warm-up is skipped; if the warm-up
    takes more than WARMUP_LIMIT of the record it holds most of the information about the
    large loops, and the record is instead taken to start at rest (the model's convention).

    Parameters
    ----------
    x : array_like
        Input sequence.

    Returns
    -------
    int
        `warmup_samples(x)`, or 0 if that exceeds WARMUP_LIMIT of the record.
    """
    k = warmup_samples(x)
    return k if k <= WARMUP_LIMIT * len(x) else 0


def check_data(x, y, n_unknowns: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Raise DataError for a record that cannot be identified; return float arrays.

    Parameters
    ----------
    x : array_like
        Input sequence (V, or the record's input unit).
    y : array_like
        Output sequence, same length (m, or the record's output unit).
    n_unknowns : int
        Parameters to be fitted; at least 10 samples are needed for each.

    Returns
    -------
    tuple of numpy.ndarray
        (x, y) as float arrays.
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if x.ndim != 1 or y.ndim != 1 or x.shape != y.shape:
        raise DataError(f"input and output must be 1-D and of equal length, got {x.shape} and {y.shape}")
    needed = max(10, 10 * n_unknowns)
    if len(x) < needed:
        raise DataError(f"{len(x)} samples, at least {needed} are needed for {n_unknowns} parameters")
    for name, a in (("input", x), ("output", y)):
        bad = int(np.count_nonzero(~np.isfinite(a)))
        if bad:
            raise DataError(f"{name} has {bad} NaN or inf value(s)", name)
        if np.ptp(a) <= 1e-12 * np.max(np.abs(a)):  # relative: outputs may be in metres
            raise DataError(f"{name} is constant ({a[0]:.6g}): nothing to identify", name)
    return x, y


def fit_problem(record_input, record_output, n_play: int, n_deadzone: int, skip: int | None = None):
    """Normalise a record and build the convex fit problem (Kuhnen's equation-error form).

    With fixed play thresholds r_i = i/n on the normalised input and fixed inverse-dead-zone
    thresholds +-k/(m+1) on the normalised output ytil, the model H(u) + c = S^-1(ytil) is
    linear in the weights. Returns (problem, (x0, xs, y0, ys), skip): the normalisation
    u = (x - x0)/xs, ytil = (y - y0)/ys and the number of leading samples left out.

    Parameters
    ----------
    record_input : array_like
        Input sequence (V, or the record's input unit).
    record_output : array_like
        Output sequence, same length (m, or the record's output unit).
    n_play : int
        Play operators (>= 1).
    n_deadzone : int
        Dead zones on each side of zero (>= 0).
    skip : int, optional
        Leading samples left out; `default_skip` if None.

    Returns
    -------
    tuple
        (FitProblem, (x0, xs, y0, ys), skip): offsets and scales in the record's input and
        output units, skip an int.
    """
    if int(n_play) != n_play or n_play < 1:
        raise ModelError(f"n_play must be an integer >= 1, got {n_play}")
    if int(n_deadzone) != n_deadzone or n_deadzone < 0:
        raise ModelError(f"n_deadzone must be an integer >= 0, got {n_deadzone}")
    n, m = int(n_play), int(n_deadzone)
    x, y = check_data(record_input, record_output, n + 1 + 2 * m)
    # The record is taken to start at rest: the plays are zero at the first input.
    x0, xs = x[0], np.ptp(x) / 2
    sign = 1.0 if np.cov(x, y)[0, 1] >= 0 else -1.0  # a falling output gets a negative scale
    y0, ys = (y.max() + y.min()) / 2, sign * np.ptp(y) / 2
    u, yt = (x - x0) / xs, (y - y0) / ys

    r = np.arange(n) / n
    Z = play_response(np.ascontiguousarray(u), r, np.zeros(n))
    dk = np.arange(1, m + 1) / (m + 1)
    upper = np.maximum(yt[:, None] - dk, 0.0)  # S^-1 features above zero ...
    lower = np.minimum(yt[:, None] + dk, 0.0)  # ... and below
    # Terms with the fixed central slope 1 of S^-1 go to the right-hand side.
    b = np.clip(yt, -dk[0], dk[0]) if m else yt
    A = np.hstack([_cumulative_features(Z), np.ones((len(u), 1)),
                   -_cumulative_features(upper), -_cumulative_features(lower)])
    lower_bounds = np.concatenate([np.full(n, MIN_SLOPE), [-np.inf], np.full(2 * m, MIN_SLOPE)])

    skip = default_skip(x) if skip is None else int(skip)
    if not 0 <= skip <= len(x) - 10 * A.shape[1]:
        raise DataError(f"skip = {skip} leaves too few samples of {len(x)}")
    A, b = A[skip:], b[skip:]
    ridge = RIDGE * float(np.mean(A**2))  # relative to the mean diagonal of A^T A / N
    problem = FitProblem(A, b, lower_bounds, n, m, ridge)
    return problem, (x0, xs, y0, ys), skip


def solve(problem: FitProblem, solver: str = "casadi") -> np.ndarray:
    """Solve the bound-constrained least squares with casadi (QP) or scipy (BVLS).

    Parameters
    ----------
    problem : FitProblem
        The fit (`fit_problem`).
    solver : str
        "casadi" (qrqp) or "scipy" (BVLS).

    Returns
    -------
    numpy.ndarray
        theta, on or above `problem.lower`.
    """
    if solver == "casadi":
        import casadi

        N, dim = problem.A.shape
        H = problem.A.T @ problem.A / N + problem.ridge * np.eye(dim)
        g = -problem.A.T @ problem.b / N
        scale = np.mean(np.diag(H))  # same minimiser; qrqp's singularity test is absolute
        H, g = H / scale, g / scale
        qp = {"h": casadi.DM(H).sparsity(), "a": casadi.Sparsity(0, H.shape[0])}
        opts = {"print_iter": False, "print_header": False, "print_info": False, "error_on_fail": True}
        qpsol = casadi.conic("pi_fit", "qrqp", qp, opts)
        ubx = np.full(H.shape[0], np.inf)
        try:
            theta = np.array(qpsol(h=H, g=g, lbx=problem.lower, ubx=ubx)["x"]).ravel()
        except RuntimeError as exc:  # reported as a data problem: the record does not fit the model
            raise DataError(f"the casadi fit failed ({qpsol.stats()['return_status']}); "
                            "try fewer play operators or dead zones") from exc
        return np.maximum(theta, problem.lower)  # active bounds exactly on the bound
    if solver == "scipy":
        from scipy.optimize import lsq_linear

        N, dim = problem.A.shape
        # the same objective as rows: [A / sqrt(N); sqrt(ridge) I] theta ~ [b / sqrt(N); 0]
        A = np.vstack([problem.A / np.sqrt(N), np.sqrt(problem.ridge) * np.eye(dim)])
        b = np.concatenate([problem.b / np.sqrt(N), np.zeros(dim)])
        res = lsq_linear(A, b, bounds=(problem.lower, np.inf), method="bvls", tol=1e-12)
        if not res.success:
            raise DataError(f"the scipy fit failed ({res.message}); try fewer play operators or dead zones")
        return res.x
    raise ModelError(f"solver must be one of {SOLVERS}, got {solver!r}")


def prediction_error(model: PIModel, x, y, skip: int = 0) -> dict:
    """Forward-prediction errors in % of the record's output range (max - min).

    Parameters
    ----------
    model : PIModel
        The model, run from rest over `x`.
    x : array_like
        Input sequence (V, or the model's input unit).
    y : array_like
        Measured output, same length (m, or the model's output unit).
    skip : int
        Leading samples left out of `rms_pct` and `max_pct`.

    Returns
    -------
    dict
        `rms_pct`, `max_pct` (% of the output range, after `skip`), `samples`, `skipped`, and
        `rms_pct_all`, `max_pct_all` over the whole record.
    """
    err = 100.0 * (model.forward(x) - y) / np.ptp(y)
    part = err[skip:]
    return {
        "rms_pct": float(np.sqrt(np.mean(part**2))),
        "max_pct": float(np.max(np.abs(part))),
        "samples": int(len(part)),
        "skipped": int(skip),
        "rms_pct_all": float(np.sqrt(np.mean(err**2))),
        "max_pct_all": float(np.max(np.abs(err))),
    }


def identify(record_input, record_output, n_play: int = 10, n_deadzone: int = 3, *,
             solver: str = "casadi", skip: int | None = None) -> PIModel:
    """Fit a modified PI model to a record (all samples, no subsampling: 10^5 take < 1 s).

    `n_play` play operators, `n_deadzone` dead zones on each side of zero (plus the linear term).
    `skip` leading samples are left out of the fit and of the fit figures; by default the
    transient until the input has reached its maximum and minimum, if that is short (see
    `default_skip`), since the actuator's state before a measured record is unknown.
    The returned model's `fit` holds the forward-prediction errors ("rms_pct", "max_pct" after
    the skipped samples, "..._all" over the whole record from rest) and the fit objective.

    Parameters
    ----------
    record_input : array_like
        Input sequence (V, or the record's input unit).
    record_output : array_like
        Output sequence, same length (m, or the record's output unit).
    n_play : int
        Play operators (>= 1).
    n_deadzone : int
        Dead zones on each side of zero (>= 0).
    solver : str
        "casadi" or "scipy" (`solve`).
    skip : int, optional
        Leading samples left out of the fit; `default_skip` if None.

    Returns
    -------
    PIModel
        Record input to record output (V to m for the plant's records), with `fit` filled in.
    """
    problem, (x0, xs, y0, ys), skip = fit_problem(record_input, record_output, n_play, n_deadzone, skip)
    theta = solve(problem, solver)
    n, m = problem.n_play, problem.n_deadzone
    W, c = theta[:n], theta[n]
    w = np.diff(np.concatenate([[0.0], W]))
    # Inverse dead zone from its cumulative slopes; the model carries the forward one.
    p = np.diff(np.concatenate([[1.0], theta[n + 1:n + 1 + m]]))
    q = np.diff(np.concatenate([[1.0], theta[n + 1 + m:]]))
    dk = np.arange(1, m + 1) / (m + 1)
    d, s = invert_deadzone(np.concatenate([-dk[::-1], [0.0], dk]), np.concatenate([q[::-1], [1.0], p]))
    model = PIModel(np.arange(n) / n, w, d, s, c, x0, xs, y0, ys)
    x, y = np.asarray(record_input, dtype=float), np.asarray(record_output, dtype=float)
    fit = prediction_error(model, x, y, skip)
    fit.update(objective=problem.objective(theta), solver=solver, n_play=n, n_deadzone=m)
    return replace(model, fit=fit)
