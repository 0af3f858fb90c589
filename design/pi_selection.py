"""Choosing a PI model's orders and smoothing by validation on blocks of whole input cycles.

A model is judged by how well it predicts samples it was not fitted to. The record, after its
warm-up (design.pi_identification), is cut at input turning points into FOLDS contiguous
blocks of whole cycles. Each candidate (plays n, dead zones m, smoothing) is fitted on all
blocks but one and its forward prediction is scored on the one left out, each block in turn
(k-fold over blocks). A block's play states come from the input before it, which is known, so
no output of the block being scored enters its fit. The candidate's validation error pools the
scored blocks.

For each (n, m) the smoothing with the lowest validation RMS is kept. The model chosen is the
smallest (fewest weights, n + 2m) whose validation RMS is within ORDER_TOLERANCE of the best
one's; it is then refitted on every block.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from design.errors import DataError, ModelError
from design.numerics import gram, matmul
from design.pi_identification import (RIDGE, FitProblem, check_data, check_orders, choose_initial_state, identify,
                                      input_reversals, normalisation, play_features, predict, regressors,
                                      solve_normal)
from design.pi_model import PIModel

PLAY_CANDIDATES = (1, 2, 3, 4, 5, 6, 8, 10, 12, 16, 20)
DEADZONE_CANDIDATES = (0, 1, 2, 3, 4)
SMOOTHING_CANDIDATES = (0.0, 1e-5, 1e-4, 1e-3, 1e-2)
FOLDS = 5
ORDER_TOLERANCE = 0.05  # "within 5 % of the best" (relative)


def validation_blocks(x, start: int, folds: int = FOLDS) -> list[tuple[int, int]]:
    """Contiguous blocks of whole input cycles covering samples start..len(x).

    Parameters
    ----------
    x : array_like
        Input sequence.
    start : int
        First sample scored (after the warm-up).
    folds : int
        Number of blocks (>= 2).

    Returns
    -------
    list of tuple of int
        (first, end) sample index of each block, end exclusive; blocks meet at turning points
        of one kind (maxima, or minima), each holding at least one whole cycle.
    """
    if int(folds) != folds or folds < 2:
        raise ModelError(f"folds must be an integer >= 2, got {folds}")
    turns = input_reversals(x)
    turns = turns[turns > start]
    cycles = turns[::2]  # turning points of one kind: one per cycle
    if len(cycles) < folds + 1:
        raise DataError(f"too few cycles to validate: {max(len(turns) - 1, 0) // 2} whole input cycle(s) after "
                        f"the warm-up, at least {folds} are needed (one per validation block); "
                        "record more cycles, or fix the orders with --play and --deadzone")
    cuts = cycles[np.round(np.linspace(0, len(cycles) - 1, folds + 1)).astype(int)[1:-1]]
    edges = [int(start), *map(int, cuts), len(np.asarray(x))]
    return list(zip(edges[:-1], edges[1:]))


def penalty_rows(n_play: int, n_deadzone: int) -> tuple[np.ndarray, np.ndarray]:
    """(D, e) of FitProblem's smoothing term for these orders.

    Parameters
    ----------
    n_play, n_deadzone : int
        The orders.

    Returns
    -------
    tuple of numpy.ndarray
        D and e (FitProblem.penalty_rows).
    """
    empty = FitProblem(np.zeros((1, n_play + 1 + 2 * n_deadzone)), np.zeros(1), np.zeros(1), n_play, n_deadzone, 0.0)
    return empty.penalty_rows()


def _validate(Z, yt, y, norm, m, smoothings, blocks, solver):
    """Per smoothing: (smoothing, validation RMS, validation max, fit RMS), % of the output range.

    The validation figures pool the k folds; the fit RMS is that of the fit on every block.
    """
    A, b, lower = regressors(Z, yt, m)
    first, end = blocks[0][0], blocks[-1][1]
    ridge = RIDGE * float(np.mean(A[first:] ** 2))
    grams = [(*gram(A[i:j], b[i:j]), j - i) for i, j in blocks]
    D, e = penalty_rows(Z.shape[1], m)
    span = float(np.ptp(y))

    def fit(leave_out, smoothing):
        kept = [g for q, g in enumerate(grams) if q != leave_out]
        n_fit = sum(g[2] for g in kept)
        H = sum(g[0] for g in kept) / n_fit + ridge * np.eye(A.shape[1]) + smoothing * matmul(D.T, D)
        g = -sum(g[1] for g in kept) / n_fit - smoothing * matmul(D.T, e)
        return solve_normal(H, g, lower, solver)

    results = []
    for smoothing in smoothings:
        try:
            errors = [predict(Z[i:j], fit(k, smoothing), m, norm) - y[i:j] for k, (i, j) in enumerate(blocks)]
            fitted = predict(Z[first:end], fit(None, smoothing), m, norm) - y[first:end]
        except (DataError, ModelError):
            results.append((smoothing, np.inf, np.inf, np.inf))  # this candidate cannot be fitted
            continue
        err = 100.0 * np.concatenate(errors) / span
        results.append((smoothing, float(np.sqrt(np.mean(err**2))), float(np.max(np.abs(err))),
                        float(np.sqrt(np.mean((100.0 * fitted / span) ** 2)))))
    return results


def identify_by_validation(record_input, record_output, plays=PLAY_CANDIDATES, deadzones=DEADZONE_CANDIDATES,
                           smoothings=SMOOTHING_CANDIDATES, *, folds: int = FOLDS,
                           tolerance: float = ORDER_TOLERANCE, skip: int | None = None,
                           initial_state: str | None = None, solver: str = "casadi",
                           progress=None) -> PIModel:
    """Fit a modified PI model, its orders and smoothing chosen by k-fold validation over blocks.

    Parameters
    ----------
    record_input : array_like
        Input sequence (V, or the record's input unit).
    record_output : array_like
        Output sequence, same length (m, or the record's output unit).
    plays, deadzones : sequence of int
        Candidate numbers of play operators (>= 1) and of dead zones per side (>= 0); one of
        each fixes the orders (the smoothing is still chosen).
    smoothings : sequence of float
        Candidate relative smoothing weights (FitProblem), >= 0.
    folds : int
        Validation blocks.
    tolerance : float
        A model is "as good" as the best if its validation RMS is within this fraction of it.
    skip : int, optional
        Explicit warm-up length (0: the record starts at rest); see `fit_problem`.
    initial_state : str, optional
        One of design.pi_identification.INITIAL_STATES, or None for the default rule.
    solver : str
        "casadi" or "scipy".
    progress : callable, optional
        Called with a one-line message after each play count.

    Returns
    -------
    PIModel
        The chosen model, refitted on every block. Its `fit` holds the fit figures, the
        validation RMS and max of the chosen candidate (`validation_rms_pct`,
        `validation_max_pct`) and `selection`: the candidates table, the blocks and the reason.
    """
    orders = sorted({check_orders(n, m) for n in plays for m in deadzones})
    smoothings = tuple(float(s) for s in smoothings)
    if not smoothings or any(not (np.isfinite(s) and s >= 0) for s in smoothings):
        raise ModelError(f"smoothing candidates must be finite numbers >= 0, got {smoothings}")
    x, y = check_data(record_input, record_output, max(n + 1 + 2 * m for n, m in orders))
    norm = normalisation(x, y)
    u, yt = (x - norm.x0) / norm.xs, (y - norm.y0) / norm.ys
    state = choose_initial_state(u, yt, skip, initial_state)
    try:
        blocks = validation_blocks(x, state.skip, folds)
    except DataError as exc:
        if len(orders) > 1:
            raise
        return _unvalidated(x, y, *orders[0], smoothings[0], state, norm, solver, str(exc))

    table = []
    for n in sorted({n for n, _ in orders}):
        Z = play_features(u, n, state)
        for m in sorted(m for q, m in orders if q == n):
            smoothing, rms, worst, fit_rms = min(_validate(Z, yt, y, norm, m, smoothings, blocks, solver),
                                                 key=lambda r: r[1])
            table.append({"n_play": n, "n_deadzone": m, "weights": n + 2 * m, "smoothing": smoothing,
                          "fit_rms_pct": fit_rms, "validation_rms_pct": rms, "validation_max_pct": worst})
        if progress:
            progress(f"identify: {n} play(s) validated ({len(table)} of {len(orders)} order pairs)")
    fitted = [row for row in table if np.isfinite(row["validation_rms_pct"])]
    if not fitted:
        raise DataError("no candidate model could be fitted to the record")
    best = min(fitted, key=lambda row: row["validation_rms_pct"])
    limit = (1.0 + tolerance) * best["validation_rms_pct"]
    chosen = min((row for row in fitted if row["validation_rms_pct"] <= limit),
                 key=lambda row: (row["weights"], row["validation_rms_pct"]))

    # the refit keeps the selection's initial state (a bare skip would turn "estimated" into rest)
    model = identify(x, y, chosen["n_play"], chosen["n_deadzone"], solver=solver, smoothing=chosen["smoothing"],
                     initial_state=state)
    fit = dict(model.fit, initial_state=state.to_dict(norm),
               validation_rms_pct=chosen["validation_rms_pct"], validation_max_pct=chosen["validation_max_pct"])
    fit["selection"] = {
        "method": f"k-fold over {folds} contiguous blocks of whole input cycles; fit on {folds - 1}, "
                  "score the forward prediction on the one left out; errors pooled",
        "blocks": [list(b) for b in blocks],
        "tolerance": tolerance,
        "smoothing_candidates": list(smoothings),
        "candidates": table,
        "best": {k: best[k] for k in ("n_play", "n_deadzone", "smoothing", "validation_rms_pct")},
        "chosen": {k: chosen[k] for k in ("n_play", "n_deadzone", "smoothing", "validation_rms_pct")},
        "reason": _reason(chosen, best, tolerance) if len(table) > 1 else
        "orders fixed by the caller; smoothing chosen by validation",
    }
    return replace(model, fit=fit)


def _reason(chosen: dict, best: dict, tolerance: float) -> str:
    model = (f"{chosen['weights']} weights: {chosen['n_play']} plays, {chosen['n_deadzone']} dead zone(s) per side")
    if chosen is best:
        return (f"the smallest model ({model}) within {100 * tolerance:g} % of the best validation RMS, "
                f"which is its own: {best['validation_rms_pct']:.3f} %")
    return (f"the smallest model ({model}) whose validation RMS {chosen['validation_rms_pct']:.3f} % is within "
            f"{100 * tolerance:g} % of the best, {best['validation_rms_pct']:.3f} % ({best['n_play']} plays, "
            f"{best['n_deadzone']} dead zone(s))")


def _unvalidated(x, y, n, m, smoothing, state, norm, solver, why: str) -> PIModel:
    """Orders fixed by the caller on a record too short to validate: fitted, and said so."""
    model = identify(x, y, n, m, solver=solver, smoothing=smoothing, initial_state=state)
    fit = dict(model.fit, initial_state=state.to_dict(norm), validation_rms_pct=None, validation_max_pct=None)
    fit["selection"] = {"method": "none", "candidates": [], "reason": f"orders fixed by the caller; not validated: {why}"}
    return replace(model, fit=fit)
